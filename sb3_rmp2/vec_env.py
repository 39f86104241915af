"""One native SB3 ``VecEnv`` for every reaching task: N robots stepped as one numpy operation.

:class:`ReachingVecEnv` runs a robot's :class:`sb3_rmp2.envs.ReachingTask` (the functions its
single Gymnasium env runs) with one random generator per robot drawn in the same order, so it
equals a ``DummyVecEnv`` of N single envs step by step: observations, rewards, dones, infos
(``TimeLimit.truncated``, ``terminal_observation``), resets and seeding. Wrap it in ``VecMonitor``
for episode statistics. :meth:`ReachingVecEnv.from_id` builds it for a registered env id;
:class:`PointReachVecEnv` and :class:`PlanarArmVecEnv` name the shipped ones.
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from sb3_rmp2.envs.planar_arm import PlanarArmTask
from sb3_rmp2.envs.point_reach import PointReachTask
from sb3_rmp2.envs.reaching_task import ReachingEnv, ReachingTask
from sb3_rmp2.envs.task_batch import check_actions
from sb3_rmp2.task_group_vec_env import check_task_repeats, group_any

__all__ = ["PlanarArmVecEnv", "PointReachVecEnv", "ReachingVecEnv", "reaching_env_class", "reaching_task_of"]


def reaching_env_class(env_id: str) -> type[ReachingEnv] | None:
    """The :class:`ReachingEnv` subclass registered as ``env_id``, or None for any other env."""
    from sb3_rmp2.envs import registered_env_id

    return _reaching_env_class(gym.spec(registered_env_id(env_id)))


def _reaching_env_class(spec: gym.envs.registration.EnvSpec) -> type[ReachingEnv] | None:
    entry_point = spec.entry_point
    if isinstance(entry_point, str):
        module, _, name = entry_point.partition(":")
        entry_point = getattr(importlib.import_module(module), name)
    return entry_point if isinstance(entry_point, type) and issubclass(entry_point, ReachingEnv) else None


def reaching_task_of(env_id: str, **arguments: Any) -> tuple[ReachingTask, int | None]:
    """The :class:`ReachingTask` of a registered reaching env id with ``arguments`` on top of its
    registered keyword arguments, and its registered ``max_episode_steps``."""
    spec = gym.spec(env_id)
    env_class = _reaching_env_class(spec)
    if env_class is None:
        raise ValueError(f"{env_id} is not a reaching env: its entry point is not a ReachingEnv subclass")
    return env_class.make_task(**{**spec.kwargs, **arguments}), spec.max_episode_steps


class ReachingVecEnv(VecEnv):
    """N robots of one :class:`ReachingTask` in one batch of arrays.

    :param task: the robot's task (its config included).
    :param num_envs: number of robots N.
    :param max_episode_steps: truncation horizon; defaults to the task's horizon.
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param task_repeats: robots per task. With ``G > 1`` the robots come in groups of ``G``
        consecutive ones (``0..G-1``, ``G..2G-1``, ...) that run the same task, drawn by the group's
        first robot: their episodes start together and end together (a robot whose group-mate
        terminates is truncated at that step), so a group's robots are at the same step of the same
        task throughout, which :class:`sb3_rmp2.npg.NPG`'s ``sibling_baseline`` relies on. The other
        robots' reset options and seeds' task draws are then unused; their random generators still
        drive their own steps.
    """

    def __init__(
        self,
        task: ReachingTask,
        num_envs: int,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        task_repeats: int = 1,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        check_task_repeats(task_repeats, num_envs)
        self.task_repeats = task_repeats
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task = task
        self.config = task.config
        self.task_spec = task.task_spec
        self.tasks = task.empty(num_envs)
        self.trails: list[list[np.ndarray]] = [[] for _ in range(num_envs)]
        self.max_episode_steps = task.horizon if max_episode_steps is None else max_episode_steps
        if self.max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        self.render_mode = render_mode
        super().__init__(num_envs, task.observation_space(), task.action_space())
        self.generators: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.episode_steps = np.zeros(num_envs, dtype=np.int64)
        self._actions = np.zeros((num_envs, self.action_space.shape[0]))

    @classmethod
    def from_id(
        cls,
        env_id: str,
        num_envs: int,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        task_repeats: int = 1,
        **arguments: Any,
    ) -> ReachingVecEnv:
        """The vec env of a registered reaching env id (``sb3_rmp2/PointReach-v0``, ...), with its
        registered arguments and ``max_episode_steps`` (unless given), and ``arguments`` on top."""
        task, registered_steps = reaching_task_of(env_id, **arguments)
        steps = registered_steps if max_episode_steps is None else max_episode_steps
        return cls(task, num_envs, steps, render_mode, task_repeats)

    def robot_positions(self, observations: np.ndarray) -> np.ndarray:
        """Where each robot is, ``(n, size) -> (n, w)``: the point, or the arm's end effector."""
        return self.task.robot_positions(observations)

    # --- VecEnv API ----------------------------------------------------------------------------
    def reset(self):
        for index in range(self.num_envs):
            if self._seeds[index] is not None:
                self.generators[index] = seeding.np_random(self._seeds[index])[0]
            self._reset_robot(index, self._options[index])
        self._reset_seeds()
        self._reset_options()
        return self.task.observe(self.tasks)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = check_actions(actions, self.num_envs, self.action_space.shape[0])

    def step_wait(self) -> VecEnvStepReturn:
        transition = self.task.step(self.tasks, self._actions, self.generators)
        self.episode_steps += 1
        truncated = self.episode_steps >= self.max_episode_steps
        if self.task_repeats > 1:  # a group's episodes end together
            truncated |= group_any(transition.terminated, self.task_repeats)
        dones = transition.terminated | truncated
        observations = self.task.observe(self.tasks)
        infos: list[dict[str, Any]] = [
            {"collision": collision, "distance_to_goal": distance, "is_success": success, "TimeLimit.truncated": cut}
            for collision, distance, success, cut in zip(
                transition.collision.tolist(),
                transition.distance_to_goal.tolist(),
                transition.is_success.tolist(),
                (truncated & ~transition.terminated).tolist(),
                strict=True,
            )
        ]
        if self.render_mode is not None:
            for index, position in enumerate(self.task.robot_positions(observations)):
                self.trails[index].append(position)
        for index in np.flatnonzero(dones):
            infos[index]["terminal_observation"] = observations[index].copy()
            observations[index] = self._reset_robot(index, None)
        return observations, transition.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    STATE_FIELDS = ("tasks", "episode_steps", "generators", "_seeds", "trails")
    """What :meth:`get_state` hands over: the robots' tasks, step counts and random generators."""

    def get_state(self) -> dict[str, Any]:
        """A copy of the robots' state, for :meth:`set_state` (a resumed run's env continues where
        the checkpointed one was, sb3_rmp2.resume_state)."""
        return {name: copy.deepcopy(getattr(self, name)) for name in self.STATE_FIELDS}

    def set_state(self, state: dict[str, Any]) -> None:
        for name in self.STATE_FIELDS:
            setattr(self, name, copy.deepcopy(state[name]))

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            raise ValueError(f"get_images needs render_mode='rgb_array', the render mode is {self.render_mode!r}")
        return [self.task.render(self.tasks, index, self.trails[index]) for index in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes shared by all robots (``render_mode``, ``config``, ``task_spec``, ...)."""
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"{type(self).__name__} shares one {attr_name!r} across robots; it cannot be set per robot")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"{type(self).__name__} holds no per-robot env objects to call {method_name!r} on")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _reset_robot(self, index: int, options: dict[str, Any] | None) -> np.ndarray:
        """Draw robot ``index``'s next task (or copy its group leader's, reset just before it) and
        return its first observation ``(size,)``."""
        leader = index - index % self.task_repeats
        if leader == index:
            task = self.task.sample(self.generators[index], options)
        else:
            task = self.tasks.row(leader)
        self.tasks.set_row(index, task)
        self.episode_steps[index] = 0
        observation = self.task.observe(task)
        self.trails[index] = [self.task.robot_positions(observation)[0]] if self.render_mode is not None else []
        return observation[0]


class PointReachVecEnv(ReachingVecEnv):
    """N point robots: ``variant`` ``"train"`` or ``"ood"`` and ``overrides`` (fields of
    :class:`sb3_rmp2.envs.point_reach_core.PointReachConfig`) as for :class:`sb3_rmp2.envs.PointReachEnv`."""

    def __init__(
        self,
        num_envs: int,
        variant: str = "train",
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        task_repeats: int = 1,
        **overrides: Any,
    ) -> None:
        task = PointReachTask.from_arguments(variant=variant, **overrides)
        super().__init__(task, num_envs, max_episode_steps, render_mode, task_repeats)


class PlanarArmVecEnv(ReachingVecEnv):
    """N planar arms; ``overrides``: fields of :class:`sb3_rmp2.envs.planar_arm_core.PlanarArmConfig`."""

    def __init__(
        self,
        num_envs: int,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        task_repeats: int = 1,
        **overrides: Any,
    ) -> None:
        super().__init__(PlanarArmTask.from_arguments(**overrides), num_envs, max_episode_steps, render_mode, task_repeats)
