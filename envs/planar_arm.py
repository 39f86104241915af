"""A planar N-link arm reaching a goal among circular obstacles (the RMP² follow-up's 3-link task)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from envs.planar_arm_core import (
    ArmTasks,
    PlanarArmConfig,
    apply_reset_options,
    joint_positions,
    observe,
    sample_task,
    segment_distances,
    step_tasks,
)
from envs.rendering import render_arm
from envs.spec import PlanarArmSpec
from envs.task_batch import check_actions, refuse_horizon

__all__ = [
    "PlanarArmConfig",
    "PlanarArmEnv",
    "PlanarArmSpec",
    "action_space",
    "joint_positions",
    "observation_space",
    "segment_distances",
]


def observation_space(config: PlanarArmConfig) -> gym.spaces.Box:
    """Float32 box, tight per field: angles in ``[-pi, pi]``, speeds within the limit, goal and
    obstacle centres within the reach, radii in ``[-1, max radius]`` (-1: empty slot)."""
    spec = config.task_spec
    low = np.empty(spec.size, dtype=np.float32)
    high = np.empty(spec.size, dtype=np.float32)
    low[spec.joint_angles], high[spec.joint_angles] = -np.pi, np.pi
    low[spec.joint_velocities], high[spec.joint_velocities] = -config.max_joint_speed, config.max_joint_speed
    low[spec.goal], high[spec.goal] = -config.reach, config.reach
    obstacle_low = np.tile([-config.reach, -config.reach, -1.0], config.max_obstacles)
    obstacle_high = np.tile([config.reach, config.reach, config.radius_range[1]], config.max_obstacles)
    low[spec.obstacles], high[spec.obstacles] = obstacle_low, obstacle_high
    return gym.spaces.Box(low, high, dtype=np.float32)


def action_space(config: PlanarArmConfig) -> gym.spaces.Box:
    """Normalised: the joint acceleration is ``config.max_joint_acceleration * action``."""
    return gym.spaces.Box(-1.0, 1.0, shape=(config.n_links,), dtype=np.float32)


class PlanarArmEnv(gym.Env):
    """A planar N-link arm (default 3 links of 0.25 m) reaching a goal among circular obstacles.

    ## Action Space
    ``Box(-1, 1, (N,))``: joint accelerations ``qdd = 10 * action`` (``task_spec.action_scale``).

    ## Observation Space
    ``Box(2N + 2 + 3K,)`` float32: joint angles (wrapped to ``[-pi, pi)``), joint velocities,
    goal, then ``(centre x, centre y, radius)`` per obstacle slot (radius -1: empty), see
    :class:`envs.spec.PlanarArmSpec`.

    ## Dynamics and Rewards
    ``q' = q + qd dt``, ``qd' = clip(qd + qdd dt, ±1)``, ``dt = 0.1``. Reward ``-|ee - g|`` minus
    100 per step in which any link comes within an obstacle's radius at any of 10 sub-frames.

    ## Starting State
    ``q0 ~ U(-pi, pi)^N``, ``qd0 = 0``; goal uniform on the disk of radius 0.75 (the reach of
    3 x 0.25 m); 3 obstacles of radius U(0.05, 0.1) with centres uniform on that disk, each
    redrawn (up to 100 times, then left out) until it clears the start links, the goal and the
    base by 0.05, so every task starts collision-free with a free goal.
    ``reset(options=...)`` fixes parts of it: ``q``, ``qd`` (N numbers), ``goal`` (2),
    ``obstacles`` (up to K rows of centre x, centre y, radius).

    ## Episode End
    Truncation after 100 steps (``max_episode_steps``). ``info``: ``collision``,
    ``distance_to_goal``, ``is_success`` (within 0.05 of the goal).

    ## Arguments
    Any field of :class:`envs.planar_arm_core.PlanarArmConfig`; ``render_mode`` ``"rgb_array"``
    or ``"human"``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **overrides: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        unknown = set(overrides) - set(PlanarArmConfig.__dataclass_fields__)
        if unknown:
            raise TypeError(f"unknown PlanarArmEnv arguments {sorted(unknown)}; see PlanarArmConfig")
        refuse_horizon(overrides)
        self.config = replace(PlanarArmConfig(), **overrides)
        self.task_spec = self.config.task_spec
        self.observation_space = observation_space(self.config)
        self.action_space = action_space(self.config)
        self.render_mode = render_mode
        self.tasks = ArmTasks.empty(1, self.config)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.tasks = sample_task(self.np_random, self.config)
        if options:
            apply_reset_options(self.tasks, options, self.config)
        return observe(self.tasks)[0], {}

    def step(self, action):
        transition = step_tasks(self.tasks, check_actions(action, None, self.config.n_links), self.config)
        info = transition.info(0)
        if self.render_mode == "human":
            self.render()
        return observe(self.tasks)[0], float(transition.reward[0]), False, False, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        image = render_arm(self.tasks, 0, self.config.link_length)
        if self.render_mode == "rgb_array":
            return image
        import matplotlib.pyplot as plt  # only "human" rendering needs a window

        plt.imshow(image)
        plt.pause(1.0 / self.metadata["render_fps"])
        return None
