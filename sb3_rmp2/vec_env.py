"""Native SB3 ``VecEnv`` s for the reaching tasks: N robots stepped as one numpy operation.

:class:`PointReachVecEnv` and :class:`PlanarArmVecEnv` run the same batched functions as their
single envs (``envs.point_reach_core``, ``envs.planar_arm_core``), with one random generator
per robot drawn in the same order, so each equals a ``DummyVecEnv`` of N single envs step by
step: observations, rewards, dones, infos (``TimeLimit.truncated``, ``terminal_observation``),
resets and seeding. Wrap them in ``VecMonitor`` for episode statistics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from envs import planar_arm, planar_arm_core, point_reach, point_reach_core
from envs.point_reach_core import VARIANTS, variant_config
from envs.rendering import render_arm, render_scene
from envs.task_batch import Transition, check_actions

__all__ = ["BatchedTaskVecEnv", "PlanarArmVecEnv", "PointReachVecEnv"]


class BatchedTaskVecEnv(VecEnv):
    """The bookkeeping shared by the batched reaching envs: seeds, resets, horizons, infos.

    A subclass sets ``config``, ``task_spec`` and ``tasks`` (a batch with ``set_row``) and
    implements :meth:`_sample` (one robot's task), :meth:`_transition` (one step of all robots),
    :meth:`_observe`, :meth:`_image` and :meth:`robot_positions` (for trajectories).
    """

    def __init__(
        self,
        num_envs: int,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        horizon: int,
        max_episode_steps: int | None,
        render_mode: str | None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.max_episode_steps = horizon if max_episode_steps is None else max_episode_steps
        if self.max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        self.render_mode = render_mode
        super().__init__(num_envs, observation_space, action_space)
        self.generators: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.episode_steps = np.zeros(num_envs, dtype=np.int64)
        self._actions = np.zeros((num_envs, action_space.shape[0]))

    # --- hooks -------------------------------------------------------------------------------
    def _sample(self, index: int, options: dict[str, Any] | None):
        """Robot ``index``'s next task (a batch of one), from ``self.generators[index]``."""
        raise NotImplementedError

    def _transition(self, actions: np.ndarray) -> Transition:
        """Step every robot in place with checked actions ``(N, d)``."""
        raise NotImplementedError

    def _observe(self, tasks) -> np.ndarray:
        raise NotImplementedError

    def _image(self, index: int) -> np.ndarray:
        raise NotImplementedError

    def robot_positions(self, observations: np.ndarray) -> np.ndarray:
        """Where each robot is, ``(n, size) -> (n, 2)``: the point, or the arm's end effector."""
        raise NotImplementedError

    # --- VecEnv API ----------------------------------------------------------------------------
    def reset(self):
        for index in range(self.num_envs):
            if self._seeds[index] is not None:
                self.generators[index] = seeding.np_random(self._seeds[index])[0]
            self._reset_robot(index, self._options[index])
        self._reset_seeds()
        self._reset_options()
        return self._observe(self.tasks)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = check_actions(actions, self.num_envs, self.action_space.shape[0])

    def step_wait(self) -> VecEnvStepReturn:
        transition = self._transition(self._actions)
        self.episode_steps += 1
        truncated = self.episode_steps >= self.max_episode_steps
        dones = transition.terminated | truncated
        observations = self._observe(self.tasks)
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
        self._after_step()
        for index in np.flatnonzero(dones):
            infos[index]["terminal_observation"] = observations[index].copy()
            observations[index] = self._reset_robot(index, None)
        return observations, transition.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            raise ValueError(f"get_images needs render_mode='rgb_array', the render mode is {self.render_mode!r}")
        return [self._image(index) for index in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes shared by all robots (``render_mode``, ``config``, ``task_spec``, ...)."""
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"{type(self).__name__} shares one {attr_name!r} across robots; it cannot be set per robot")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"{type(self).__name__} holds no per-robot env objects to call {method_name!r} on")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    # --- helpers ---------------------------------------------------------------------------------
    def _after_step(self) -> None:
        """Called after every step, before finished robots are reset (for trails)."""

    def _reset_robot(self, index: int, options: dict[str, Any] | None) -> np.ndarray:
        """Draw robot ``index``'s next task and return its first observation ``(size,)``."""
        task = self._sample(index, options)
        self.tasks.set_row(index, task)
        self.episode_steps[index] = 0
        return self._observe(task)[0]


def _check_num_envs(num_envs: object) -> None:
    if not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")


class PointReachVecEnv(BatchedTaskVecEnv):
    """N point robots in one batch of numpy arrays.

    :param num_envs: number of robots N.
    :param variant: ``"train"`` or ``"ood"``, as for :class:`envs.PointReachEnv`.
    :param max_episode_steps: truncation horizon; defaults to the variant's registered horizon.
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param overrides: fields of :class:`envs.point_reach_core.PointReachConfig`.
    """

    def __init__(
        self,
        num_envs: int,
        variant: str = "train",
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        _check_num_envs(num_envs)
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
        self.config = variant_config(variant, **overrides)
        self.task_spec = self.config.task_spec
        self.tasks = point_reach_core.Tasks.empty(num_envs, self.config.max_obstacles)
        self.trails: list[list[np.ndarray]] = [[] for _ in range(num_envs)]
        super().__init__(
            num_envs,
            point_reach.observation_space(self.config),
            point_reach.action_space(self.config),
            self.config.horizon,
            max_episode_steps,
            render_mode,
        )

    def _sample(self, index: int, options: dict[str, Any] | None):
        task = point_reach_core.sample_task(self.generators[index], self.config)
        if options:
            point_reach_core.apply_reset_options(task, options, self.config)
        self.trails[index] = [task.position[0].copy()] if self.render_mode is not None else []
        return task

    def _transition(self, actions: np.ndarray) -> Transition:
        sampled = None
        if self.config.collision_check == "sampled":
            sampled = np.array([int(g.integers(self.config.substeps, size=1)[0]) for g in self.generators])
        return point_reach_core.step_tasks(self.tasks, actions, self.config, sampled)

    def _observe(self, tasks) -> np.ndarray:
        return point_reach_core.observe(tasks)

    def robot_positions(self, observations: np.ndarray) -> np.ndarray:
        return observations[:, self.task_spec.position].astype(np.float64)

    def _after_step(self) -> None:
        if self.render_mode is not None:
            for index in range(self.num_envs):
                self.trails[index].append(self.tasks.position[index].copy())

    def _image(self, index: int) -> np.ndarray:
        tasks, view = self.tasks, self.config.view
        return render_scene(
            tasks.position[index], tasks.goal[index], tasks.centers[index], tasks.radii[index], self.trails[index], view
        )


class PlanarArmVecEnv(BatchedTaskVecEnv):
    """N planar arms (``sb3_rmp2/PlanarArmReach-v0``) in one batch of numpy arrays.

    :param num_envs: number of arms N.
    :param max_episode_steps: truncation horizon; defaults to the config's (100).
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param overrides: fields of :class:`envs.planar_arm_core.PlanarArmConfig` (``n_links``, ...).
    """

    def __init__(
        self, num_envs: int, max_episode_steps: int | None = None, render_mode: str | None = None, **overrides: Any
    ) -> None:
        _check_num_envs(num_envs)
        unknown = set(overrides) - set(planar_arm_core.PlanarArmConfig.__dataclass_fields__)
        if unknown:
            raise TypeError(f"unknown PlanarArmVecEnv arguments {sorted(unknown)}; see PlanarArmConfig")
        self.config = replace(planar_arm_core.PlanarArmConfig(), **overrides)
        self.task_spec = self.config.task_spec
        self.tasks = planar_arm_core.ArmTasks.empty(num_envs, self.config)
        super().__init__(
            num_envs,
            planar_arm.observation_space(self.config),
            planar_arm.action_space(self.config),
            self.config.horizon,
            max_episode_steps,
            render_mode,
        )

    def _sample(self, index: int, options: dict[str, Any] | None):
        task = planar_arm_core.sample_task(self.generators[index], self.config)
        if options:
            planar_arm_core.apply_reset_options(task, options, self.config)
        return task

    def _transition(self, actions: np.ndarray) -> Transition:
        return planar_arm_core.step_tasks(self.tasks, actions, self.config)

    def _observe(self, tasks) -> np.ndarray:
        return planar_arm_core.observe(tasks)

    def robot_positions(self, observations: np.ndarray) -> np.ndarray:
        q = observations[:, self.task_spec.joint_angles].astype(np.float64)
        return planar_arm_core.joint_positions(q, self.config.link_length)[:, -1]

    def _image(self, index: int) -> np.ndarray:
        return render_arm(self.tasks, index, self.config.link_length)
