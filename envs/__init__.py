"""Gymnasium environments of sb3_rmp2: numpy and Gymnasium only (no torch).

This folder sits at the top of the repository and is installed as ``sb3_rmp2.envs`` (so a
user's own ``envs`` package never shadows it); its modules import each other relatively.
Importing it registers the ids below (idempotently):

| id                           | variant | horizon |
|------------------------------|---------|---------|
| ``sb3_rmp2/PointReach-v0``    | train   | 100     |
| ``sb3_rmp2/PointReachOOD-v0`` | ood     | 150     |
| ``sb3_rmp2/PlanarArmReach-v0``| 3 links | 100     |
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .planar_arm import PlanarArmEnv
from .planar_arm_core import PlanarArmConfig
from .point_reach import PointReachEnv
from .point_reach_core import OUT_OF_DISTRIBUTION, TRAINING, VARIANTS, PointReachConfig
from .reaching_task import ReachingEnv, ReachingTask
from .spec import DEFAULT_SPEC, PLACEHOLDER_RADIUS, PlanarArmSpec, PointReachSpec, ReachingObservationBox, ReachingSpec

__all__ = [
    "DEFAULT_SPEC",
    "ENV_IDS",
    "EVALUATION_TASKS",
    "OUT_OF_DISTRIBUTION",
    "PLACEHOLDER_RADIUS",
    "TRAINING",
    "VARIANTS",
    "PlanarArmConfig",
    "PlanarArmEnv",
    "PlanarArmSpec",
    "PointReachConfig",
    "PointReachEnv",
    "PointReachSpec",
    "ReachingEnv",
    "ReachingObservationBox",
    "ReachingSpec",
    "ReachingTask",
    "register_envs",
]

ENV_IDS = {"sb3_rmp2/PointReach-v0": "train", "sb3_rmp2/PointReachOOD-v0": "ood"}

_POINT_REACH_EVALUATION = {
    "train": ("sb3_rmp2/PointReach-v0", {"collision_check": "full"}),
    "ood": ("sb3_rmp2/PointReachOOD-v0", {"collision_check": "full"}),
}
EVALUATION_TASKS: dict[str, dict[str, tuple[str, dict]]] = {
    "sb3_rmp2/PointReach-v0": _POINT_REACH_EVALUATION,
    "sb3_rmp2/PointReachOOD-v0": _POINT_REACH_EVALUATION,
    "sb3_rmp2/PlanarArmReach-v0": {"arm": ("sb3_rmp2/PlanarArmReach-v0", {})},
}
"""How a policy trained on an id is evaluated: label -> (env id, arguments on top of the training
env's). Point reach: in and out of distribution, with every sub-frame checked for collisions."""


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` that is not registered yet."""
    for env_id, variant in ENV_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="sb3_rmp2.envs.point_reach:PointReachEnv",
                kwargs={"variant": variant},
                max_episode_steps=VARIANTS[variant].horizon,
            )
    if "sb3_rmp2/PlanarArmReach-v0" not in registry:
        register(
            id="sb3_rmp2/PlanarArmReach-v0",
            entry_point="sb3_rmp2.envs.planar_arm:PlanarArmEnv",
            max_episode_steps=PlanarArmConfig().horizon,
        )


register_envs()
