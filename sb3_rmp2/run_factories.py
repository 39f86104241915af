"""What a training run is made of: the algorithm class, the training vector env, the logger and
the model of a :class:`~sb3_rmp2.run_config.TrainConfig`."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rmp2.run_config import ALGORITHMS, MissingExtraError, TrainConfig

__all__ = [
    "algorithm_class",
    "algorithm_settings",
    "make_env",
    "make_logger",
    "make_model",
    "policy_settings",
    "training_env_kwargs",
]


def algorithm_class(name: str) -> type:
    """The SB3 algorithm class of ``name``; sb3-contrib's TRPO only when asked for (an extra)."""
    if name == "npg":
        from sb3_rmp2 import NPG

        return NPG
    if name == "trpo":
        try:
            from sb3_contrib import TRPO
        except ImportError:
            raise MissingExtraError(
                "--algorithm trpo needs sb3-contrib, which is not installed: pip install 'sb3_rmp2[trpo]'"
            ) from None
        import sb3_rmp2.policies

        sb3_rmp2.policies.register_policy_aliases()  # TRPO was imported after sb3_rmp2: add "RMP2Policy" now
        return TRPO
    if name in ("ppo", "a2c"):
        import stable_baselines3

        return getattr(stable_baselines3, name.upper())
    raise ValueError(f"--algorithm must be one of {ALGORITHMS}, got {name!r}")


def training_env_kwargs(config: TrainConfig) -> dict[str, Any]:
    """The training env's arguments: ``--env-kwargs``, and ``--training-collision-check`` as the
    env's ``collision_check`` where the env's config has one (point reach)."""
    from sb3_rmp2.vec_env import reaching_env_class

    env_class = reaching_env_class(config.env)
    if env_class is not None and "collision_check" in env_class.task_class.config_class.__dataclass_fields__:
        return {"collision_check": config.training_collision_check, **config.env_kwargs}
    return dict(config.env_kwargs)


def make_env(config: TrainConfig, seed: int, monitor_directory: Path | None = None):
    """The training vector env (arguments: :func:`training_env_kwargs`): the native batched one for
    reaching envs, SB3's make_vec_env otherwise (a :class:`~sb3_rmp2.task_group_vec_env.TaskGroupVecEnv`
    in ``VecMonitor`` with ``--task-repeats`` above 1). With ``monitor_directory``, the episodes are logged
    there as SB3's monitors log them (``monitor.csv``, or ``<k>.monitor.csv`` per env of
    ``make_vec_env``), which RL Zoo's plots read.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from sb3_rmp2.vec_env import ReachingVecEnv, reaching_env_class

    monitor = None if monitor_directory is None else str(monitor_directory)
    env_kwargs = training_env_kwargs(config)
    if reaching_env_class(config.env) is not None:
        env = ReachingVecEnv.from_id(config.env, config.n_envs, task_repeats=config.task_repeats, **env_kwargs)
    elif config.task_repeats > 1:
        import gymnasium as gym

        from sb3_rmp2.task_group_vec_env import TaskGroupVecEnv

        env = TaskGroupVecEnv([lambda: gym.make(config.env, **env_kwargs)] * config.n_envs, config.task_repeats)
    else:
        return make_vec_env(config.env, n_envs=config.n_envs, seed=seed, env_kwargs=env_kwargs, monitor_dir=monitor)
    env.seed(seed)
    return VecMonitor(env, filename=monitor)


_warned_about_tensorboard = False


def make_logger(directory: Path):
    """SB3's logger writing ``progress.csv`` and TensorBoard files into ``directory``; without
    tensorboard installed, CSV and stdout, with one warning per process."""
    global _warned_about_tensorboard
    from stable_baselines3.common import logger

    if logger.SummaryWriter is not None:
        return logger.configure(str(directory), ["csv", "tensorboard"])
    if not _warned_about_tensorboard:
        warnings.warn(
            "tensorboard is not installed: logging to progress.csv and stdout only (pip install 'sb3_rmp2[tensorboard]')",
            stacklevel=2,
        )
        _warned_about_tensorboard = True
    return logger.configure(str(directory), ["csv", "stdout"])


def algorithm_settings(config: TrainConfig) -> dict[str, Any]:
    """The algorithm's arguments of ``config`` (besides the policy, env, seed and device): train.py's
    tuned settings per algorithm, then ``--algorithm-kwargs``. RL Zoo's hyperparameters
    (:mod:`sb3_rmp2.zoo.hyperparams`) are these too."""
    batch = config.n_envs * config.n_steps
    common = dict(n_steps=config.n_steps, gamma=config.gamma, gae_lambda=config.gae_lambda, stats_window_size=config.n_envs)
    tuned: dict[str, Any] = {
        # Value-function fit: 10 epochs of minibatches of 128 at lr 3e-3 explained the returns
        # better early in training than SB3-like 5 x 256 at 1e-3 (docs/results.md).
        "npg": dict(
            batch_size=min(128, batch),
            learning_rate=3e-3,
            step_size=config.step_size or (0.1 if config.policy == "rmp2" else 0.05),
            n_critic_updates=10,
            # robots that share a task are each other's baseline (docs/learning.md, section 3)
            **({"sibling_baseline": True} if config.task_repeats > 1 else {}),
        ),
        "ppo": dict(batch_size=min(400, batch), n_epochs=10, learning_rate=3e-4),
        "trpo": dict(batch_size=min(256, batch), target_kl=0.01),
        "a2c": dict(learning_rate=7e-4),
    }[config.algorithm]
    return common | tuned | config.algorithm_kwargs


def policy_settings(config: TrainConfig, action_scale: float) -> tuple[str, dict[str, Any]]:
    """The policy (an SB3 alias) and its ``policy_kwargs`` of ``config`` on an env whose
    acceleration per unit of action is ``action_scale``."""
    import sb3_rmp2

    if config.policy == "rmp2":
        policy = "RMP2Policy"
        graph_kwargs = dict(backend=config.backend, compile_solve=True if config.compile else None)
        graph_kwargs |= config.graph_kwargs
        policy_kwargs: dict[str, Any] = dict(
            log_std_init=0.0, graph=config.graph, graph_kwargs=graph_kwargs, value_features=config.value_features
        )
    else:
        policy = "MlpPolicy"
        policy_kwargs = sb3_rmp2.mlp_baseline_kwargs(action_scale)
    if config.log_std_init is not None:
        # RMP2Policy takes the log std of the acceleration; MlpPolicy's is in units of the normalised action.
        shift = 0.0 if config.policy == "rmp2" else float(np.log(action_scale))
        policy_kwargs["log_std_init"] = config.log_std_init - shift
    return policy, policy_kwargs


def make_model(config: TrainConfig, seed: int, env, log_directory: Path):
    """The model of ``config`` on ``env``, logging into ``log_directory``."""
    # Our envs publish their observation layout and acceleration per unit of action (50 point
    # reach, 10 the arm) on the observation space; RMP2Policy finds the robot's graph from it.
    task_spec = getattr(env.observation_space, "task_spec", None)
    policy, policy_kwargs = policy_settings(config, task_spec.action_scale if task_spec is not None else 1.0)
    model = algorithm_class(config.algorithm)(
        policy, env, seed=seed, device=config.device, policy_kwargs=policy_kwargs, verbose=0, **algorithm_settings(config)
    )
    model.set_logger(make_logger(log_directory))
    return model
