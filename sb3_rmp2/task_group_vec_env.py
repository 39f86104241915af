"""SB3's ``DummyVecEnv`` whose envs run each task in groups: for Gymnasium envs that draw their
task from their reset seed (the robot files' PyBullet envs).

:class:`sb3_rmp2.vec_env.ReachingVecEnv` groups its robots itself (``task_repeats``); this is the
same contract for envs it does not run, so that :class:`sb3_rmp2.npg.NPG`'s ``sibling_baseline``
works on them too.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_rmp2.resume_state import set_wrapped_env_state, wrapped_env_state

__all__ = ["TaskGroupVecEnv", "check_task_repeats", "group_any"]


def check_task_repeats(task_repeats: int, num_envs: int) -> None:
    """Refuse a group size that is not a positive int dividing ``num_envs``."""
    if not isinstance(task_repeats, int) or task_repeats < 1 or num_envs % task_repeats:
        raise ValueError(f"task_repeats must be a positive int that divides num_envs={num_envs}, got {task_repeats!r}")


def group_any(flags: np.ndarray, task_repeats: int) -> np.ndarray:
    """``(N,) bool -> (N,) bool``: whether any env of each env's group of ``task_repeats``
    consecutive ones has the flag."""
    return np.repeat(flags.reshape(-1, task_repeats).any(axis=1), task_repeats)


class TaskGroupVecEnv(DummyVecEnv):
    """Envs ``0..G-1``, ``G..2G-1``, ... run the same task, in step.

    A group resets together, every env of it with one seed drawn from this vec env's generator
    (seeded by :meth:`seed`), so envs whose task depends only on the reset seed start the same
    task; a group's episodes end together (an env whose group-mate terminates is truncated at that
    step, ``TimeLimit.truncated`` with its ``terminal_observation``). The envs are stepped and
    reset here, not by ``DummyVecEnv``'s automatic reset, so wrap this in ``VecMonitor`` (not each
    env in ``Monitor``) to count every episode, those cut short included.

    :param env_fns: functions that build the envs (``num_envs`` of them).
    :param task_repeats: envs per task ``G``; must divide ``num_envs``.
    """

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], task_repeats: int) -> None:
        super().__init__(list(env_fns))
        check_task_repeats(task_repeats, self.num_envs)
        self.task_repeats = task_repeats
        self.group_generator = np.random.default_rng()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self.group_generator = np.random.default_rng(seed)
        return super().seed(seed)

    def reset(self):
        for leader in range(0, self.num_envs, self.task_repeats):
            self._reset_group(leader)
        self._reset_seeds()
        self._reset_options()
        return self._obs_from_buf()

    def step_wait(self) -> VecEnvStepReturn:
        last_observations = []
        for index, env in enumerate(self.envs):
            observation, self.buf_rews[index], terminated, truncated, self.buf_infos[index] = env.step(self.actions[index])
            self.buf_dones[index] = terminated or truncated
            self.buf_infos[index]["TimeLimit.truncated"] = truncated and not terminated
            last_observations.append(observation)
            self._save_obs(index, observation)
        group_done = group_any(self.buf_dones, self.task_repeats)
        for index in np.flatnonzero(group_done & ~self.buf_dones):  # cut short with its group
            self.buf_infos[index]["TimeLimit.truncated"] = True
        self.buf_dones = group_done
        for index in np.flatnonzero(group_done):
            self.buf_infos[index]["terminal_observation"] = last_observations[index]
        for leader in np.flatnonzero(group_done)[:: self.task_repeats]:
            self._reset_group(leader)
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), copy.deepcopy(self.buf_infos)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """``task_repeats`` is this vec env's (one value per env, as ReachingVecEnv answers); other
        attributes are the envs'."""
        if attr_name == "task_repeats":
            return [self.task_repeats] * len(self._get_indices(indices))
        return super().get_attr(attr_name, indices)

    def _reset_group(self, leader: int) -> None:
        """Reset envs ``leader .. leader + G - 1`` with one seed; the leader's reset options for all."""
        seed = int(self.group_generator.integers(2**31))
        for index in range(leader, leader + self.task_repeats):
            observation, self.reset_infos[index] = self.envs[index].reset(seed=seed, options=self._options[leader])
            self._save_obs(index, observation)

    def get_state(self) -> dict[str, Any]:
        """The group generator and every env's state with its wrappers' counters, for
        :meth:`set_state` (resuming a run, :mod:`sb3_rmp2.resume_state`; the envs must have ``get_state``)."""
        return {
            "group_generator": copy.deepcopy(self.group_generator.bit_generator.state),
            "envs": [wrapped_env_state(env) for env in self.envs],
        }

    def set_state(self, state: dict[str, Any]) -> None:
        self.group_generator.bit_generator.state = copy.deepcopy(state["group_generator"])
        for env, its_state in zip(self.envs, state["envs"], strict=True):
            set_wrapped_env_state(env, its_state)
