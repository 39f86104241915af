"""One call makes a robot file's arm a set of Gymnasium ids: :func:`register_robot_file`.

The ids' entry point is the generic :class:`~sb3_rmp2.envs.urdf_reach.URDFReachEnv`, their
arguments the file's path and its task tables; PyBullet is imported only when one is made. The
policy side needs no registration: the env's spec carries the robot description, and
:class:`sb3_rmp2.RMP2Policy` builds the generic URDF graph from it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .robot_file import read_robot_file

__all__ = ["EPISODE_EVALUATION_TASKS", "register_robot_file", "registered_env_id"]

ENTRY_POINT = "sb3_rmp2.envs.urdf_reach:URDFReachEnv"

EPISODE_EVALUATION_TASKS: dict[str, dict[str, tuple[str, dict[str, Any]]]] = {}
"""Envs without a native vec env (the robot files' PyBullet envs), and how a policy trained on one
is evaluated: label -> (env id, arguments), episode by episode through Gymnasium
(``sb3_rmp2.evaluation.evaluate_episodes_on``)."""


def registered_env_id(env_id: str) -> str:
    """The registry's id of ``env_id``: Gymnasium's ``"module:id"`` (an env that a user's module
    registers on import, as ``gym.make`` reads it) imports ``module`` and gives ``id``; an id as it is."""
    if ":" not in env_id:
        return env_id
    import importlib

    module, _, bare = env_id.partition(":")
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as error:
        raise ValueError(
            f"env id {env_id!r}: cannot import {module!r}, the module that registers {bare!r} ({error})"
        ) from None
    return bare


def register_robot_file(path: str | Path, namespace: str | None = None) -> list[str]:
    """Register the envs of the robot file at ``path`` as ``<namespace>/<env name>`` (``namespace``:
    the file's ``name`` unless given; env names: its ``[envs.<name>]`` tables, ``Reach-v0`` where it
    has none). Every id is evaluated on all of the file's envs, by their labels. Registering the
    same file again changes nothing; another file under a registered id is refused.

    :returns: the ids, in the file's order.
    :raises FileNotFoundError, RobotFileError: the file is missing or wrong (naming the key).
    :raises ValueError: an id is registered already with other arguments.
    """
    # Imported here, not at the top: this module is imported while Gymnasium's own import runs
    # sb3_rmp2's registration hook (sb3_rmp2.envs.registration), and must not import it back.
    from gymnasium.envs.registration import register, registry

    path = Path(path).resolve()
    robot = read_robot_file(path, check_urdf=False)
    namespace = robot.name if namespace is None else namespace
    ids = {name: f"{namespace}/{name}" for name, _ in robot.envs}
    for name, env_id in ids.items():
        arguments = {"robot_file": str(path), **robot.env_arguments(name)}
        if env_id in registry:
            if registry[env_id].entry_point != ENTRY_POINT or registry[env_id].kwargs != arguments:
                raise ValueError(f"env id {env_id!r} is registered already with other arguments; choose another namespace")
            continue
        register(id=env_id, entry_point=ENTRY_POINT, kwargs=arguments, max_episode_steps=arguments.get("horizon", 100))
    labels = robot.env_labels()
    suite = {labels[name]: (env_id, {"count_self_collisions": True}) for name, env_id in ids.items()}
    for env_id in ids.values():
        EPISODE_EVALUATION_TASKS[env_id] = dict(suite)
    return list(ids.values())
