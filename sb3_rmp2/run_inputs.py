"""Checks of what ``train.py`` is given, made before any file is written.

Each refuses bad input with one line that names the argument or file and what was expected
(issue 32), where the library underneath would fail later with a traceback of its own: numpy's
seeding, SB3's action-space assertion, the robot registry after the run directory exists, or
``zipfile`` deep inside ``PPO.load``.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_SEED",
    "check_model_file",
    "check_model_fits_env",
    "check_reaching_env",
    "check_seeds",
    "reaching_env_ids",
    "read_run_config",
]

MAX_SEED = 2**31 - 1
"""The largest seed of a run: numpy seeds below 2**32, and a run seeds its envs and evaluation
tasks at offsets from its own seed."""


def check_seeds(seeds: Iterable[int]) -> None:
    """``--seeds``: integers in ``[0, MAX_SEED]``."""
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ValueError(f"--seeds must be integers in [0, 2**31 - 1], got {seed!r}")


def reaching_env_ids() -> list[str]:
    """The registered Gymnasium ids of reaching envs: sb3_rmp2's and every robot file's registered so far."""
    from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS, EVALUATION_TASKS

    return sorted(set(EVALUATION_TASKS) | set(EPISODE_EVALUATION_TASKS))


def check_reaching_env(env_id: str, env_kwargs: dict[str, Any], policy: str, graph: str | None) -> None:
    """``--env`` can train: a registered reaching env that ``env_kwargs`` can make, whose robot
    has ``graph`` for RMP2Policy (None: the robot's default); for the neural net also any env with
    a Box action space (trained unevaluated, as docs/training.md says). Makes the env once (and closes it)."""
    import gymnasium as gym

    from sb3_rmp2.envs import registered_env_id
    from sb3_rmp2.robots.registry import UnknownRobotError, robot_for_spec

    choices = ", ".join(reaching_env_ids())
    if registered_env_id(env_id) not in gym.registry:
        raise ValueError(f"--env {env_id} is not a registered Gymnasium id; train.py trains on a reaching env: {choices}")
    try:
        env = gym.make(env_id, **env_kwargs)
    except TypeError as error:  # an argument the env does not take
        raise ValueError(f"--env-kwargs {json.dumps(env_kwargs)} cannot make {env_id}: {error}") from None
    try:
        # Where RMP2Policy reads it: the observation space.
        spec = getattr(env.observation_space, "task_spec", None)
        action_space = env.action_space
    finally:
        env.close()
    if spec is None and policy == "rmp2":
        raise ValueError(
            f"--env {env_id} is not a reaching env of sb3_rmp2: RMP2Policy needs one (its robot's graph reads the "
            f"task); registered reaching envs: {choices}"
        )
    if spec is None:
        if not isinstance(action_space, gym.spaces.Box):
            raise ValueError(
                f"--env {env_id} has a {type(action_space).__name__} action space: train.py's policies act in a Box "
                f"(continuous actions); its reaching envs: {choices}"
            )
        return
    if policy != "rmp2":
        return
    try:
        robot = robot_for_spec(spec)
    except UnknownRobotError as error:
        raise ValueError(f"--env {env_id}: {error}") from None
    if graph is not None and graph not in robot.graphs:
        raise ValueError(f"--graph must be one of {sorted(robot.graphs)} for {env_id} (the {robot.name} robot), got {graph!r}")


def check_model_file(path: Path) -> None:
    """``path`` is a model archive as SB3 saves it: a zip holding ``data``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model at {path}")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not a saved model: expected the zip archive model.save() writes (truncated?)")
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            broken = archive.testzip()
    except (zipfile.BadZipFile, OSError) as error:
        raise ValueError(f"{path} is not a readable zip archive: {error}") from None
    if "data" not in names:
        raise ValueError(f"{path} is a zip archive but not a saved SB3 model: it holds no 'data' entry")
    if broken is not None:
        raise ValueError(f"{path} is damaged: its entry {broken!r} fails its checksum")


def read_run_config(model_path: Path) -> dict[str, Any] | None:
    """The ``config.json`` that train.py wrote beside a saved model, or None where there is none."""
    config_path = Path(model_path).parent / "config.json"
    if not config_path.exists():
        return None
    try:
        saved = json.loads(config_path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{config_path} is not valid JSON ({error}): restore the file train.py wrote") from None
    if not isinstance(saved, dict):
        raise ValueError(f"{config_path} must hold a JSON object of train.py's options, got {type(saved).__name__}")
    return saved


def check_model_fits_env(model: Any, env_id: str, env_kwargs: dict[str, Any], model_path: Path) -> None:
    """The model's observation and action spaces are those of ``env_id`` made with ``env_kwargs``,
    the env its run's config.json names (a model copied beside another robot's run fails here)."""
    import gymnasium as gym

    env = gym.make(env_id, **env_kwargs)
    try:
        spaces = {"observation": env.observation_space, "action": env.action_space}
    finally:
        env.close()
    for name, space in spaces.items():
        saved = getattr(model, f"{name}_space")
        if saved.shape != space.shape:
            raise ValueError(
                f"{model_path} does not fit {env_id}, the env of {Path(model_path).parent / 'config.json'}: "
                f"its {name} space has shape {saved.shape}, the env's {space.shape}"
            )
