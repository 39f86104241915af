"""Gymnasium environments of sb3_rmp2: numpy and Gymnasium only (no torch).

This folder sits at the top of the repository and is installed as ``sb3_rmp2.envs`` (so a
user's own ``envs`` package never shadows it); its modules import each other relatively.
The ids below are registered with Gymnasium (idempotently) once Gymnasium is imported
(:mod:`sb3_rmp2.envs.registration`; ``import sb3_rmp2`` arranges it in either import order):

| id                           | variant | horizon |
|------------------------------|---------|---------|
| ``sb3_rmp2/PointReach-v0``    | train   | 100     |
| ``sb3_rmp2/PointReachOOD-v0`` | ood     | 150     |
| ``sb3_rmp2/PlanarArmReach-v0``| 3 links | 100     |
| ``sb3_rmp2/PandaReach-v0``    | train   | 100     |
| ``sb3_rmp2/PandaReachOOD-v0`` | ood     | 100     |
| ``sb3_rmp2/IiwaReach-v0``     | train   | 100     |
| ``sb3_rmp2/IiwaReachOOD-v0``  | ood     | 100     |

The URDF arms' are robot files (``robots/<name>.toml``) registered by :func:`register_robot_file`
and made by one generic PyBullet env (the ``[panda]`` extra), imported only when one is made.

The package is lazy (PEP 562): a name is imported from its module when first used, so the specs
(``sb3_rmp2.envs.spec``, ``sb3_rmp2.envs.robot_file``: standard library only) cost no numpy or
Gymnasium, and the robots layer, which reads them, loads no Gymnasium. Any other name
registers the ids first.
"""

from __future__ import annotations

import importlib
from typing import Any

if __name__ != "sb3_rmp2.envs":
    # From the repository's root, ``import envs`` would give a second copy of every env class
    # (a spec of one copy is not an instance of the other's), beside the one the ids make.
    raise ImportError(f"import sb3_rmp2.envs, not {__name__!r}: this folder is installed as sb3_rmp2.envs")

_LAZY = {
    "DEFAULT_SPEC": "spec",
    "PLACEHOLDER_RADIUS": "spec",
    "PlanarArmSpec": "spec",
    "PointReachSpec": "spec",
    "ReachingSpec": "spec",
    "URDFReachSpec": "spec",
    "RobotDescription": "robot_file",
    "RobotFileError": "robot_file",
    "read_robot_file": "robot_file",
    "shipped_robot_file": "robot_file",
    "OUT_OF_DISTRIBUTION": "point_reach_core",
    "TRAINING": "point_reach_core",
    "VARIANTS": "point_reach_core",
    "PointReachConfig": "point_reach_core",
    "PlanarArmConfig": "planar_arm_core",
    "PlanarArmEnv": "planar_arm",
    "PointReachEnv": "point_reach",
    "ReachingEnv": "reaching_task",
    "ReachingTask": "reaching_task",
    "ReachingObservationBox": "observation_box",
    "ENV_IDS": "registration",
    "EVALUATION_TASKS": "registration",
    "SHIPPED_ROBOT_FILES": "registration",
    "register_envs": "registration",
    "register_reaching_env": "registration",
    "EPISODE_EVALUATION_TASKS": "robot_registration",
    "register_robot_file": "robot_registration",
    "registered_env_id": "robot_registration",
}
_NO_GYMNASIUM = {"spec", "robot_file", "point_reach_core", "planar_arm_core"}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'sb3_rmp2.envs' has no attribute {name!r}")
    if module not in _NO_GYMNASIUM:
        importlib.import_module(".registration", __name__)  # the registries are filled before use
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
