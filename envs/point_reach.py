"""The 2-D cluttered reaching task of the RMP² paper (Appendix D.1) as a Gymnasium env."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .observation_box import ReachingObservationBox
from .point_reach_core import (
    PointReachConfig,
    Tasks,
    apply_reset_options,
    observe,
    sample_task,
    step_tasks,
    variant_config,
)
from .reaching_task import ReachingEnv, ReachingTask
from .rendering import render_scene
from .task_batch import Transition

__all__ = ["PointReachEnv", "PointReachTask", "observation_space"]


def observation_space(config: PointReachConfig) -> ReachingObservationBox:
    """Float32 box carrying the spec, with finite bounds: the arena for positions, ``max_speed`` for velocities."""
    bound = max(config.arena, config.max_speed)
    low = np.full(config.task_spec.size, -bound, dtype=np.float32)
    high = np.full(config.task_spec.size, bound, dtype=np.float32)
    return ReachingObservationBox(low, high, config.task_spec)


class PointReachTask(ReachingTask):
    """Point reach as a :class:`ReachingTask`: the functions of :mod:`.point_reach_core`."""

    config_class = PointReachConfig

    @classmethod
    def from_arguments(cls, variant: str = "train", **overrides: Any) -> PointReachTask:
        """``variant``: ``"train"`` or ``"ood"`` (checked by ``variant_config``); ``overrides``: fields
        of :class:`PointReachConfig`."""
        unknown = set(overrides) - set(PointReachConfig.__dataclass_fields__)
        if unknown:
            raise TypeError(
                f"unknown env arguments {sorted(unknown)}; the arguments are variant and the fields of PointReachConfig"
            )
        return cls(variant_config(variant, **overrides))

    @property
    def view(self) -> float:
        return self.config.view

    def observation_space(self) -> ReachingObservationBox:
        return observation_space(self.config)

    def empty(self, n: int) -> Tasks:
        return Tasks.empty(n, self.config.max_obstacles)

    def sample(self, rng: np.random.Generator, options: dict[str, Any] | None) -> Tasks:
        tasks = sample_task(rng, self.config)
        if options:
            apply_reset_options(tasks, options, self.config)
        return tasks

    def step(self, tasks: Tasks, actions: np.ndarray, generators: Sequence[np.random.Generator]) -> Transition:
        sampled = None
        if self.config.collision_check == "sampled":  # one random sub-frame per robot, from its own generator
            sampled = np.array([int(g.integers(self.config.substeps, size=1)[0]) for g in generators])
        return step_tasks(tasks, actions, self.config, sampled)

    def observe(self, tasks: Tasks) -> np.ndarray:
        return observe(tasks)

    def robot_positions(self, observations: np.ndarray) -> np.ndarray:
        return observations[:, self.task_spec.configuration].astype(np.float64)

    def render(self, tasks: Tasks, index: int, trail: list[np.ndarray]) -> np.ndarray:
        return render_scene(
            tasks.position[index], tasks.goal[index], tasks.centers[index], tasks.radii[index], trail, self.config.view
        )


class PointReachEnv(ReachingEnv):
    """A point robot reaching a goal among up to three circular obstacles (RMP² paper, Appendix D.1).

    ## Description
    A discrete-time double integrator, ``x' = x + xd dt``, ``xd' = xd + u dt`` with ``dt = 0.1``,
    must reach the goal ``g`` without touching an obstacle. A collision is ``|x - o_i| <= r_i``,
    checked on ``substeps = 10`` sub-frames per step, along the straight segment the robot moves.

    ## Action Space
    | index | action                                      | bounds  |
    |-------|---------------------------------------------|---------|
    | 0, 1  | acceleration u (x and y) / max_acceleration | [-1, 1] |

    Normalised, as SB3 and Gymnasium recommend; ``u = 50 * action`` (``max_acceleration``, also
    published as ``task_spec.action_scale``). The range is wide on purpose: SB3 clips actions to the box,
    and the barrier RMP asks for large decelerations when the robot approaches an obstacle fast; a
    tight box would clip exactly the actions that keep it safe. With random learned-RMP weights the
    deterministic RMP² policy asked for at most 14 (``docs/envs.md``).

    ## Observation Space
    ``Box(15,)`` float32, laid out as in :mod:`sb3_rmp2.envs.spec` (position, velocity, goal, then
    ``(centre x, centre y, radius)`` of 3 obstacle slots; an empty slot has radius -1).

    ## Rewards
    ``-|x - g|`` after each step, minus ``collision_penalty`` if the step collided: 100 with the
    full check (evaluation), 1000 with ``collision_check="sampled"`` (paper's training mode: one
    random sub-frame of 10 is checked).

    ## Starting State
    ``x0 ~ U(-0.1, 0.1)^2``, ``xd0 ~ U(-0.05, 0.05)^2``, ``g ~ U(-5, 5)^2``, ``K ~ U{0..3}``
    obstacles with centres ``~ U(-5, 5)^2`` and radii ``~ U(1, 2)``. An obstacle closer than
    ``clearance = 0.3`` to the start or the goal is redrawn (100 times at most, then left out), so
    every task starts outside all obstacles with a reachable goal.

    ## Episode End
    Truncation after ``horizon`` steps (100, i.e. 10 s; 150 for the OOD variant), from
    ``max_episode_steps`` in the registration. Termination only with ``terminate_on_collision``.

    ## Info
    ``collision`` (this step), ``distance_to_goal``, and ``is_success``: ``|x - g| <= 0.25``
    now, so its value at the last step says whether the episode reached the goal.

    ## Reset options
    ``position``, ``velocity``, ``goal`` (2 numbers each) and ``obstacles`` (up to 3 rows of
    centre x, centre y, radius) fix those parts of the task; the rest is drawn as usual.

    ## Arguments
    ``variant``: ``"train"`` (default) or ``"ood"``; any field of
    :class:`sb3_rmp2.envs.point_reach_core.PointReachConfig` as a keyword overrides it; ``render_mode``:
    ``"rgb_array"`` or ``"human"``.

    ## Version History
    - v0: initial version.
    """

    task_class = PointReachTask

    def __init__(self, variant: str = "train", render_mode: str | None = None, **overrides: Any) -> None:
        super().__init__(render_mode=render_mode, variant=variant, **overrides)
