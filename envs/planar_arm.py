"""A planar N-link arm reaching a goal among circular obstacles (the RMP² follow-up's 3-link task)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .observation_box import ReachingObservationBox
from .planar_arm_core import (
    ArmTasks,
    PlanarArmConfig,
    apply_reset_options,
    joint_positions,
    observe,
    sample_task,
    segment_distances,
    step_tasks,
)
from .reaching_task import ReachingEnv, ReachingTask
from .rendering import render_arm
from .spec import PlanarArmSpec
from .task_batch import Transition

__all__ = [
    "PlanarArmConfig",
    "PlanarArmEnv",
    "PlanarArmSpec",
    "PlanarArmTask",
    "joint_positions",
    "observation_space",
    "segment_distances",
]


def observation_space(config: PlanarArmConfig) -> ReachingObservationBox:
    """Float32 box, tight per field: angles in ``[-pi, pi]``, speeds within the limit, goal and
    obstacle centres within the reach, radii in ``[-1, max radius]`` (-1: empty slot)."""
    spec = config.task_spec
    low = np.empty(spec.size, dtype=np.float32)
    high = np.empty(spec.size, dtype=np.float32)
    low[spec.configuration], high[spec.configuration] = -np.pi, np.pi
    low[spec.velocity], high[spec.velocity] = -config.max_joint_speed, config.max_joint_speed
    low[spec.goal], high[spec.goal] = -config.reach, config.reach
    obstacle_low = np.tile([-config.reach, -config.reach, -1.0], config.max_obstacles)
    obstacle_high = np.tile([config.reach, config.reach, config.radius_range[1]], config.max_obstacles)
    low[spec.obstacles], high[spec.obstacles] = obstacle_low, obstacle_high
    return ReachingObservationBox(low, high, config.task_spec)


class PlanarArmTask(ReachingTask):
    """The planar arm as a :class:`ReachingTask`: the functions of :mod:`.planar_arm_core`."""

    config_class = PlanarArmConfig

    @property
    def view(self) -> float:
        return self.config.n_links * self.config.link_length + 0.05

    def observation_space(self) -> ReachingObservationBox:
        return observation_space(self.config)

    def empty(self, n: int) -> ArmTasks:
        return ArmTasks.empty(n, self.config)

    def sample(self, rng: np.random.Generator, options: dict[str, Any] | None) -> ArmTasks:
        tasks = sample_task(rng, self.config)
        if options:
            apply_reset_options(tasks, options, self.config)
        return tasks

    def step(self, tasks: ArmTasks, actions: np.ndarray, generators: Sequence[np.random.Generator]) -> Transition:
        return step_tasks(tasks, actions, self.config)

    def observe(self, tasks: ArmTasks) -> np.ndarray:
        return observe(tasks)

    def robot_positions(self, observations: np.ndarray) -> np.ndarray:
        """The end effector's position."""
        q = observations[:, self.task_spec.configuration].astype(np.float64)
        return joint_positions(q, self.config.link_length)[:, -1]

    def render(self, tasks: ArmTasks, index: int, trail: list[np.ndarray]) -> np.ndarray:
        return render_arm(tasks, index, self.config.link_length)


class PlanarArmEnv(ReachingEnv):
    """A planar N-link arm (default 3 links of 0.25 m) reaching a goal among circular obstacles.

    ## Action Space
    ``Box(-1, 1, (N,))``: joint accelerations ``qdd = 10 * action`` (``task_spec.action_scale``).

    ## Observation Space
    ``Box(2N + 2 + 3K,)`` float32: joint angles (wrapped to ``[-pi, pi)``), joint velocities,
    goal, then ``(centre x, centre y, radius)`` per obstacle slot (radius -1: empty), see
    :class:`sb3_rmp2.envs.spec.PlanarArmSpec`.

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
    Any field of :class:`sb3_rmp2.envs.planar_arm_core.PlanarArmConfig`; ``render_mode`` ``"rgb_array"``
    or ``"human"``.
    """

    task_class = PlanarArmTask
