"""What a checkpoint holds beyond SB3's model file, so that a resumed run continues as the
uninterrupted run would have (issue 32).

SB3's ``save`` leaves out what a continued ``learn`` needs to repeat itself: the random number
generators (torch's samples the actions), the episode-statistics buffers behind
``rollout/ep_rew_mean``, the logger's values not yet written (the ``train/`` values of the last
update, which SB3 writes with the next iteration's row), the last observation (``load(env=...)``
discards it, so the env is reset onto new tasks) and the vector env's own state (its robots'
tasks and generators). Checkpoints write those to ``checkpoint_state.pkl`` next to
``checkpoint.zip``; a resume restores them when they belong to the checkpoint. Only sb3_rmp2's
native vector envs can hand over their state; for others (the Panda's PyBullet envs under
``make_vec_env``) the env is reset as before and the resumed rows are a continuation, not a copy.
"""

from __future__ import annotations

import copy
import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["STATE_FILE", "capture_resume_state", "restore_resume_state"]

STATE_FILE = "checkpoint_state.pkl"
MONITOR_FIELDS = ("episode_returns", "episode_lengths", "episode_count")
LOGGER_FIELDS = ("name_to_value", "name_to_count", "name_to_excluded")


def _env_state(env) -> dict[str, Any] | None:
    """The state of ``VecMonitor(ReachingVecEnv)``, or None for any other env."""
    inner = getattr(env, "venv", None)
    if inner is None or not hasattr(inner, "get_state"):
        return None
    return {"monitor": {name: copy.deepcopy(getattr(env, name)) for name in MONITOR_FIELDS}, "env": inner.get_state()}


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
    env.venv.set_state(state["env"]["env"])
    for name, value in state["env"]["monitor"].items():
        setattr(env, name, copy.deepcopy(value))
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
