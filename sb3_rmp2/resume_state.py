"""What a checkpoint holds beyond SB3's model file, so that a resumed run continues as the
uninterrupted run would have (issue 32).

SB3's ``save`` leaves out what a continued ``learn`` needs to repeat itself: the random number
generators (torch's samples the actions), the episode-statistics buffers behind
``rollout/ep_rew_mean``, the logger's values not yet written (the ``train/`` values of the last
update, which SB3 writes with the next iteration's row), the last observation (``load(env=...)``
discards it, so the env is reset onto new tasks) and the vector env's own state (its robots'
tasks and generators). Checkpoints write those to ``checkpoint_state.pkl`` next to
``checkpoint.zip``; a resume restores them when they belong to the checkpoint. The envs that
can hand over their state: sb3_rmp2's native vector envs, and ``make_vec_env``'s ``DummyVecEnv``
of the robot files' PyBullet envs (each env's simulator state, task and generator, and its
wrappers' counters); for other envs the env is reset as before and the resumed rows are a
continuation, not a copy.
"""

from __future__ import annotations

import copy
import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["STATE_FILE", "capture_resume_state", "restore_resume_state", "set_wrapped_env_state", "wrapped_env_state"]

STATE_FILE = "checkpoint_state.pkl"
MONITOR_FIELDS = ("episode_returns", "episode_lengths", "episode_count")
LOGGER_FIELDS = ("name_to_value", "name_to_count", "name_to_excluded")


WRAPPER_FIELDS = {
    # SB3's Monitor: the episode in progress and the finished ones' statistics
    "Monitor": ("rewards", "needs_reset", "episode_returns", "episode_lengths", "episode_times", "total_steps"),
    "TimeLimit": ("_elapsed_steps",),
    "OrderEnforcing": ("_has_reset",),
    # Gymnasium's checks of the first reset and steps (it compares a step's data with the previous one's)
    "PassiveEnvChecker": ("checked_reset", "checked_step", "checked_render", "checked_data_reuse", "_previous_data"),
}
"""The counters of the wrappers ``make_vec_env`` puts around an env, by wrapper class name."""


def _wrapper_chain(env) -> list:
    chain = [env]
    while hasattr(chain[-1], "env"):
        chain.append(chain[-1].env)
    return chain


def _wrapper_fields(layer) -> list[str]:
    """The counters of ``layer``, found through its classes (RL Zoo replaces Gymnasium's
    ``TimeLimit`` with a subclass of it once ``rl_zoo3`` is imported)."""
    return [name for cls in type(layer).__mro__ for name in WRAPPER_FIELDS.get(cls.__name__, ())]


def wrapped_env_state(env) -> dict[str, Any]:
    """One Gymnasium env's state (``env.unwrapped.get_state()``) and its wrappers' counters."""
    layers = [
        {name: copy.deepcopy(getattr(layer, name)) for name in _wrapper_fields(layer)} for layer in _wrapper_chain(env)[:-1]
    ]
    return {"wrappers": layers, "env": env.unwrapped.get_state()}


def set_wrapped_env_state(env, state: dict[str, Any]) -> None:
    """Restore what :func:`wrapped_env_state` gave."""
    for layer, fields in zip(_wrapper_chain(env)[:-1], state["wrappers"], strict=True):
        for name, value in fields.items():
            setattr(layer, name, copy.deepcopy(value))
    env.unwrapped.set_state(state["env"])


def _env_state(env) -> dict[str, Any] | None:
    """The state of ``VecMonitor(ReachingVecEnv)`` (or of ``VecMonitor(TaskGroupVecEnv)``), or of a
    ``DummyVecEnv`` whose envs can give theirs (``get_state``: the robot files' PyBullet envs), or
    None for any other env."""
    inner = getattr(env, "venv", None)
    if inner is not None and hasattr(inner, "get_state"):
        return {"monitor": {name: copy.deepcopy(getattr(env, name)) for name in MONITOR_FIELDS}, "env": inner.get_state()}
    envs = getattr(env, "envs", None)
    if envs and all(hasattr(one.unwrapped, "get_state") for one in envs):
        return {"envs": [wrapped_env_state(one) for one in envs]}
    return None


def _set_env_state(env, state: dict[str, Any]) -> None:
    if "envs" in state:
        for one, its_state in zip(env.envs, state["envs"], strict=True):
            set_wrapped_env_state(one, its_state)
        return
    env.venv.set_state(state["env"])
    for name, value in state["monitor"].items():
        setattr(env, name, copy.deepcopy(value))


def capture_resume_state(model) -> dict[str, Any]:
    """Everything a resumed ``learn`` needs from ``model`` and this process, at an iteration's start."""
    return {
        "num_timesteps": model.num_timesteps,
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()},
        "ep_info_buffer": list(model.ep_info_buffer or []),
        "ep_success_buffer": list(model.ep_success_buffer or []),
        "last_obs": copy.deepcopy(model._last_obs),
        "last_episode_starts": copy.deepcopy(model._last_episode_starts),
        "env": _env_state(model.get_env()),
        "logger": {name: copy.deepcopy(getattr(model.logger, name)) for name in LOGGER_FIELDS},
    }


def restore_resume_state(model, path: Path) -> bool:
    """Restore the state saved at ``path`` if it belongs to ``model``'s checkpoint (same timestep
    count) and its env can take it; return whether it did."""
    path = Path(path)
    if not path.exists():
        return False
    with open(path, "rb") as handle:
        state = pickle.load(handle)  # written by this package's checkpoints, next to the model it trusts
    env = model.get_env()
    if state["num_timesteps"] != model.num_timesteps or state["env"] is None or _env_state(env) is None:
        return False
    _set_env_state(env, state["env"])
    torch.set_rng_state(state["rng"]["torch"])
    np.random.set_state(state["rng"]["numpy"])
    random.setstate(state["rng"]["python"])
    from collections import deque

    model.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=model._stats_window_size)
    for name, value in state["logger"].items():  # model.set_logger(...) came first
        getattr(model.logger, name).update(value)
    model._last_obs = state["last_obs"]
    model._last_episode_starts = state["last_episode_starts"]
    return True
