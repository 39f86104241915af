"""The 2-D cluttered reaching task of the RMP² paper (Appendix D.1) as a Gymnasium env."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from envs.point_reach_core import (
    VARIANTS,
    PointReachConfig,
    Tasks,
    apply_reset_options,
    observe,
    sample_task,
    step_tasks,
    variant_config,
)
from envs.rendering import render_scene
from envs.task_batch import check_actions, refuse_horizon

__all__ = ["PointReachEnv", "action_space", "observation_space"]


def observation_space(config: PointReachConfig) -> gym.spaces.Box:
    """Float32 box with finite bounds: the arena for positions, ``max_speed`` for velocities."""
    bound = max(config.arena, config.max_speed)
    low = np.full(config.task_spec.size, -bound, dtype=np.float32)
    high = np.full(config.task_spec.size, bound, dtype=np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def action_space(config: PointReachConfig) -> gym.spaces.Box:
    """Normalised: the acceleration is ``config.max_acceleration * action``."""
    return gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


class PointReachEnv(gym.Env):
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
    ``Box(15,)`` float32, laid out as in :mod:`envs.spec` (position, velocity, goal, then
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
    :class:`envs.point_reach_core.PointReachConfig` as a keyword overrides it; ``render_mode``:
    ``"rgb_array"`` or ``"human"``.

    ## Version History
    - v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, variant: str = "train", render_mode: str | None = None, **overrides: Any) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        unknown = set(overrides) - set(PointReachConfig.__dataclass_fields__)
        if unknown:
            raise TypeError(f"unknown PointReachEnv arguments {sorted(unknown)}; see PointReachConfig")
        refuse_horizon(overrides)
        self.config = variant_config(variant, **overrides)
        self.task_spec = self.config.task_spec
        self.observation_space = observation_space(self.config)
        self.action_space = action_space(self.config)
        self.render_mode = render_mode
        self.tasks = Tasks.empty(1, self.config.max_obstacles)
        self.trail: list[np.ndarray] = []
        self._figure = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.tasks = sample_task(self.np_random, self.config)
        if options:
            apply_reset_options(self.tasks, options, self.config)
        self.trail = [self.tasks.position[0].copy()]
        return observe(self.tasks)[0], {}

    def step(self, action):
        actions = check_actions(action, None)
        sampled = self.np_random.integers(self.config.substeps, size=1) if self.config.collision_check == "sampled" else None
        transition = step_tasks(self.tasks, actions, self.config, sampled)
        self.trail.append(self.tasks.position[0].copy())
        info = transition.info(0)
        if self.render_mode == "human":
            self.render()
        return observe(self.tasks)[0], float(transition.reward[0]), bool(transition.terminated[0]), False, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        image = render_scene(
            self.tasks.position[0],
            self.tasks.goal[0],
            self.tasks.centers[0],
            self.tasks.radii[0],
            self.trail,
            self.config.view,
        )
        if self.render_mode == "rgb_array":
            return image
        return self._show(image)

    def _show(self, image: np.ndarray) -> None:
        import matplotlib.pyplot as plt  # only "human" rendering needs a window

        if self._figure is None:
            self._figure, axis = plt.subplots()
            axis.set_axis_off()
            self._artist = axis.imshow(image)
        else:
            self._artist.set_data(image)
        plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None
