"""Gymnasium environments of sb3_rmp2: numpy only (no torch, no sb3_rmp2 import).

Importing this package registers the ids below (idempotently):

| id                           | variant | horizon |
|------------------------------|---------|---------|
| ``sb3_rmp2/PointReach-v0``    | train   | 100     |
| ``sb3_rmp2/PointReachOOD-v0`` | ood     | 150     |
| ``sb3_rmp2/PlanarArmReach-v0``| 3 links | 100     |
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from envs.planar_arm import PlanarArmEnv
from envs.planar_arm_core import PlanarArmConfig
from envs.point_reach import PointReachEnv
from envs.point_reach_core import OUT_OF_DISTRIBUTION, TRAINING, VARIANTS, PointReachConfig
from envs.spec import DEFAULT_SPEC, PLACEHOLDER_RADIUS, PlanarArmSpec, PointReachSpec

__all__ = [
    "DEFAULT_SPEC",
    "ENV_IDS",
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
    "register_envs",
]

ENV_IDS = {"sb3_rmp2/PointReach-v0": "train", "sb3_rmp2/PointReachOOD-v0": "ood"}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` that is not registered yet."""
    for env_id, variant in ENV_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="envs.point_reach:PointReachEnv",
                kwargs={"variant": variant},
                max_episode_steps=VARIANTS[variant].horizon,
            )
    if "sb3_rmp2/PlanarArmReach-v0" not in registry:
        register(
            id="sb3_rmp2/PlanarArmReach-v0",
            entry_point="envs.planar_arm:PlanarArmEnv",
            max_episode_steps=PlanarArmConfig().horizon,
        )


register_envs()
