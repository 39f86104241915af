"""The ids of sb3_rmp2's reaching envs, registered with Gymnasium (idempotently) on import.

``import sb3_rmp2`` imports this module once Gymnasium is imported (``sb3_rmp2._import_hooks``), so
``gym.make("sb3_rmp2/...")`` works after ``import sb3_rmp2`` in any order. The ids and what
train.py evaluates a policy of each on are tabled in :mod:`sb3_rmp2.envs`.
"""

from __future__ import annotations

from typing import Any

from gymnasium.envs.registration import register, registry

from .planar_arm_core import PlanarArmConfig
from .point_reach_core import VARIANTS
from .robot_file import shipped_robot_file
from .robot_registration import register_robot_file

__all__ = ["ENV_IDS", "EVALUATION_TASKS", "SHIPPED_ROBOT_FILES", "register_envs", "register_reaching_env"]

ENV_IDS = {"sb3_rmp2/PointReach-v0": "train", "sb3_rmp2/PointReachOOD-v0": "ood"}

EVALUATION_TASKS: dict[str, dict[str, tuple[str, dict[str, Any]]]] = {}
"""Every reaching env registered through :func:`register_reaching_env`, and how a policy trained
on it is evaluated: label -> (env id, arguments on top of the training env's)."""


def register_reaching_env(
    env_id: str,
    entry_point: str,
    max_episode_steps: int,
    kwargs: dict[str, Any] | None = None,
    evaluation: dict[str, tuple[str, dict[str, Any]]] | None = None,
) -> None:
    """Register a reaching env (a :class:`ReachingEnv` subclass) with Gymnasium and with sb3_rmp2:
    train.py and the evaluation find its evaluation tasks here, and the robot conformance suite
    (tests/test_robot_conformance.py) tests every env registered here. Idempotent.

    :param evaluation: label -> (env id, arguments); default: the env itself, labelled ``"eval"``.
    """
    if env_id not in registry:
        register(id=env_id, entry_point=entry_point, kwargs=kwargs or {}, max_episode_steps=max_episode_steps)
    EVALUATION_TASKS[env_id] = dict(evaluation) if evaluation is not None else {"eval": (env_id, {})}


_POINT_REACH_EVALUATION = {  # in and out of distribution, every sub-frame checked for collisions
    "train": ("sb3_rmp2/PointReach-v0", {"collision_check": "full"}),
    "ood": ("sb3_rmp2/PointReachOOD-v0", {"collision_check": "full"}),
}


def register_envs() -> None:
    """Register the ids above (idempotently)."""
    for env_id, variant in ENV_IDS.items():
        register_reaching_env(
            env_id,
            "sb3_rmp2.envs.point_reach:PointReachEnv",
            VARIANTS[variant].horizon,
            kwargs={"variant": variant},
            evaluation=_POINT_REACH_EVALUATION,
        )
    register_reaching_env(
        "sb3_rmp2/PlanarArmReach-v0",
        "sb3_rmp2.envs.planar_arm:PlanarArmEnv",
        PlanarArmConfig().horizon,
        evaluation={"arm": ("sb3_rmp2/PlanarArmReach-v0", {})},
    )
    # The URDF arms are robot files read by one generic PyBullet env (imported when one is made).
    for robot in SHIPPED_ROBOT_FILES:
        register_robot_file(shipped_robot_file(robot), namespace="sb3_rmp2")


SHIPPED_ROBOT_FILES = ("panda", "iiwa")
"""The robot files this package ships and registers under ``sb3_rmp2/`` (``envs/robots/<name>.toml``)."""


register_envs()
