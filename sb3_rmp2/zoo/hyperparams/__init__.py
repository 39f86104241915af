"""RL Zoo's hyperparameters of sb3_rmp2, computed from the settings train.py uses: one place.

``python -m sb3_rmp2.zoo train --algo npg ...`` passes ``--conf-file sb3_rmp2.zoo.hyperparams.npg``
(RL Zoo imports a Python module's ``hyperparams`` as it reads a YAML file), so the zoo trains with
exactly what ``train.py --algorithm npg`` trains with: :class:`~sb3_rmp2.run_config.TrainConfig`'s
defaults and :func:`~sb3_rmp2.run_factories.algorithm_settings`. One entry per registered reaching
env, and ``default`` for the others (a robot file a user registers). To start a YAML file of your
own: ``python -m sb3_rmp2.zoo hyperparams --algo npg > mine.yml``, then ``-conf mine.yml``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ZOO_ALGORITHMS", "hyperparams_yaml", "zoo_hyperparams"]

ZOO_ALGORITHMS = ("npg", "ppo", "a2c", "trpo")
"""The algorithms with a module here (``sb3_rmp2.zoo.hyperparams.<algorithm>``)."""


def zoo_hyperparams(algorithm: str) -> dict[str, dict[str, Any]]:
    """RL Zoo's hyperparameter table of ``algorithm``: env id (and ``"default"``) -> the zoo's entry
    (``policy``, ``policy_kwargs`` as the zoo's ``dict(...)`` text, ``n_envs``, ``n_timesteps``,
    ``env_kwargs`` where train.py gives the env any, and the algorithm's arguments)."""
    if algorithm not in ZOO_ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ZOO_ALGORITHMS}, got {algorithm!r}")
    from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS, EVALUATION_TASKS
    from sb3_rmp2.run_config import TrainConfig
    from sb3_rmp2.run_factories import algorithm_settings, training_env_kwargs

    table: dict[str, dict[str, Any]] = {}
    for env_id in ["default", *sorted({*EVALUATION_TASKS, *EPISODE_EVALUATION_TASKS})]:
        config = TrainConfig(algorithm=algorithm) if env_id == "default" else TrainConfig(algorithm=algorithm, env=env_id)
        entry: dict[str, Any] = dict(
            policy="RMP2Policy",
            # no graph named where train.py names none: RMP2Policy builds the env's robot's default
            policy_kwargs="dict(log_std_init=0.0)"
            if config.graph is None
            else f"dict(log_std_init=0.0, graph={config.graph!r})",
            n_envs=config.n_envs,
            n_timesteps=config.total_timesteps,
            **algorithm_settings(config),
        )
        env_kwargs = {} if env_id == "default" else training_env_kwargs(config)
        if env_kwargs:
            entry["env_kwargs"] = env_kwargs
        table[env_id] = entry
    return table


def hyperparams_yaml(algorithm: str) -> str:
    """:func:`zoo_hyperparams` as the text of a YAML file RL Zoo reads with ``-conf``."""
    import yaml

    header = (
        f"# RL Zoo hyperparameters of sb3_rmp2 for {algorithm}: the settings `train.py --algorithm {algorithm}` uses\n"
        f"# (written by `python -m sb3_rmp2.zoo hyperparams --algo {algorithm}`)\n"
    )
    return header + yaml.safe_dump(zoo_hyperparams(algorithm), sort_keys=False)
