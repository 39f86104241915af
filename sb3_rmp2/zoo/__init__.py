"""RL Zoo as a front end of sb3_rmp2: ``python -m sb3_rmp2.zoo train|enjoy ...``.

RL Zoo's own ``train`` and ``enjoy`` (``rl_zoo3``, the ``[zoo]`` extra), with three additions made
at run time, in this process (no file of the zoo changes):

- ``npg`` in the zoo's algorithm table (:class:`sb3_rmp2.NPG`), and its Optuna sampler;
- the package's hyperparameters (:mod:`sb3_rmp2.zoo.hyperparams`: one entry per registered env,
  computed from the settings ``train.py`` uses) as the default ``--conf-file``;
- ``--optimize`` with ``RMP2Policy``: the zoo's samplers propose ``net_arch=dict(pi=[...], vf=[...])``,
  which RMP2Policy refuses (its mean is the RMP² graph); :mod:`sb3_rmp2.zoo.samplers` keeps ``pi``
  empty, samples the value net only, and keeps the file's policy settings (graph, initial std).

Optuna's journal (``--storage study.log``) and RDB (``--storage sqlite:///study.db``) storages are
the zoo's; with one of them and ``--study-name``, several machines share one study.
"""

from __future__ import annotations

from sb3_rmp2.zoo.hyperparams import ZOO_ALGORITHMS

__all__ = ["hyperparams_module", "register_with_zoo"]


def hyperparams_module(algorithm: str) -> str | None:
    """The ``--conf-file`` of ``algorithm`` (``"npg"``, ``"ppo"``, ...): a module of
    :mod:`sb3_rmp2.zoo.hyperparams`, or None for an algorithm sb3_rmp2 has no settings for."""
    return f"sb3_rmp2.zoo.hyperparams.{algorithm}" if algorithm in ZOO_ALGORITHMS else None


def register_with_zoo() -> None:
    """Add NPG and the RMP2Policy-aware samplers to RL Zoo's tables (idempotent)."""
    try:
        from rl_zoo3 import hyperparams_opt, utils
    except ImportError:
        raise ImportError("sb3_rmp2.zoo runs RL Zoo, which is not installed: pip install 'sb3_rmp2[zoo]'") from None

    import sb3_rmp2
    from sb3_rmp2.zoo.samplers import convert_npg_params, sample_npg_params

    utils.ALGOS.setdefault("npg", sb3_rmp2.NPG)
    hyperparams_opt.HYPERPARAMS_SAMPLER.setdefault("npg", sample_npg_params)
    hyperparams_opt.HYPERPARAMS_CONVERTER.setdefault("npg", convert_npg_params)
