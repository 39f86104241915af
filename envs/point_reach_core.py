"""The point-reach task as batched numpy functions, shared by the single and the vector env.

Both envs call exactly these functions, with one random generator per robot and the same
order of draws, so a vector env of N robots equals N single envs step by step.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import task_batch
from .checks import at_least, boolean, check_fields, integer, number, one_of, pair
from .spec import PLACEHOLDER_RADIUS, PointReachSpec
from .task_batch import TaskRows, Transition

__all__ = [
    "OUT_OF_DISTRIBUTION",
    "TRAINING",
    "VARIANTS",
    "PointReachConfig",
    "Tasks",
    "apply_reset_options",
    "collides",
    "integrate",
    "observe",
    "sample_task",
    "step_tasks",
    "variant_config",
]


REQUIRED_REDRAW_FACTOR = 100
"""Whole tasks drawn before a reset gives up placing the ``min_obstacles`` obstacles (the
out-of-distribution variant's obstacle in the way finds no place in 100 draws in ~2 of 1000 tasks)."""

MAX_MAGNITUDE = 1e6
"""Largest arena and speed limit: the observation box stays within what the RMP² policy accepts
(``RMPGraph.max_observation``)."""


@dataclass(frozen=True)
class PointReachConfig:
    """Every constant of a point-reach task (paper Appendix D.1 unless noted)."""

    dt: float = 0.1
    """Control period of the double integrator, seconds."""
    substeps: int = 10
    """Collision sub-frames per control step (the check runs every dt / substeps)."""
    horizon: int = 100
    """Control steps per episode (10 s), registered as ``max_episode_steps``."""
    max_obstacles: int = 3
    """Obstacle slots in the observation; the number present is drawn from 0..max_obstacles."""
    min_obstacles: int = 0
    """Fewest obstacles present."""
    start_position_range: float = 0.1
    """x0 ~ U(-range, range)^2."""
    start_velocity_range: float = 0.05
    """xd0 ~ U(-range, range)^2."""
    goal_range: tuple[float, float] = (0.0, 5.0)
    """Goal: each coordinate's magnitude in [low, high], so (0, 5) is U(-5, 5)^2 and (5, 8) a ring
    outside it (a point is redrawn until its largest coordinate magnitude is at least ``low``)."""
    obstacle_range: float = 5.0
    """Obstacle centres ~ U(-range, range)^2."""
    radius_range: tuple[float, float] = (1.0, 2.0)
    """Obstacle radii ~ U(low, high)."""
    obstacle_in_the_way: bool = False
    """Place the first obstacle near the start-goal midpoint (out-of-distribution variant)."""
    clearance: float = 0.3
    """Start and goal keep at least this distance from every obstacle (this project's rule, so
    every task is solvable): an obstacle that violates it is redrawn, up to ``max_redraws`` times,
    then dropped (its slot becomes a placeholder); if one of the first ``min_obstacles`` would be
    dropped, the whole task is drawn again (see :func:`sample_task`)."""
    max_redraws: int = 100
    """Redraws of one obstacle before it is dropped."""
    collision_check: str = "full"
    """``"full"``: every sub-frame is checked; ``"sampled"``: one random sub-frame per step (the
    paper's training mode)."""
    collision_penalty: float | None = None
    """Penalty per colliding step; ``None`` means 100 for the full check, 1000 for the sampled one."""
    terminate_on_collision: bool = False
    """End the episode at the first collision (default: keep going, as in the paper)."""
    goal_tolerance: float = 0.25
    """The goal counts as reached when ``|x - g| <= goal_tolerance`` (``info["is_success"]``)."""
    max_acceleration: float = 50.0
    """Acceleration at full action: u = max_acceleration * action, action in [-1, 1]^2 (see the
    env's docstring for why it is this large)."""
    arena: float = 50.0
    """The robot's position is kept in [-arena, arena]^2: at a wall the velocity into it is zeroed."""
    max_speed: float = 50.0
    """Each velocity coordinate is clipped to [-max_speed, max_speed]."""

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "dt": at_least(0.0, open=True),
                "substeps": integer(1),
                "horizon": integer(1),
                "max_obstacles": integer(0),
                "min_obstacles": integer(0, self.max_obstacles if isinstance(self.max_obstacles, int) else 0),
                "start_position_range": at_least(0.0),
                "start_velocity_range": at_least(0.0),
                "goal_range": pair(0.0),
                "obstacle_range": at_least(0.0),
                "radius_range": pair(0.0, low_open=True),
                "obstacle_in_the_way": boolean(),
                "clearance": at_least(0.0),
                "max_redraws": integer(1),
                "collision_check": one_of("full", "sampled"),
                "collision_penalty": (lambda v: v is None or at_least(0.0)[0](v), "None or a finite number >= 0"),
                "terminate_on_collision": boolean(),
                "goal_tolerance": at_least(0.0, open=True),
                "max_acceleration": at_least(0.0, open=True),
                "max_speed": number(0.0, MAX_MAGNITUDE, low_open=True),
            },
        )
        # The arena holds every drawn position, and bounds the observation box with max_speed.
        inner = max(self.goal_range[1], self.obstacle_range, self.start_position_range, self.radius_range[1])
        check_fields(self, {"arena": number(inner, MAX_MAGNITUDE, low_open=True)})

    @property
    def penalty(self) -> float:
        if self.collision_penalty is not None:
            return self.collision_penalty
        return 100.0 if self.collision_check == "full" else 1000.0

    @property
    def view(self) -> float:
        """Half-width of the square that rendering shows."""
        return max(self.obstacle_range, self.goal_range[1]) + 3.0

    @property
    def task_spec(self) -> PointReachSpec:
        return PointReachSpec(dim=2, max_obstacles=self.max_obstacles, action_scale=self.max_acceleration)


TRAINING = PointReachConfig()
"""The training distribution of the paper (Appendix D.1)."""

OUT_OF_DISTRIBUTION = replace(
    TRAINING,
    horizon=150,
    min_obstacles=3,
    start_position_range=2.0,
    goal_range=(5.0, 8.0),
    obstacle_range=8.0,
    radius_range=(1.5, 2.5),
    obstacle_in_the_way=True,
)
"""Out of distribution (paper Figure 1, right): starts up to 2 away from the origin, goals outside
the training square, always 3 obstacles of radius 1.5 to 2.5, one of them across the straight
path, 15 s to get there."""

VARIANTS = {"train": TRAINING, "ood": OUT_OF_DISTRIBUTION}


def variant_config(variant: str, **overrides: Any) -> PointReachConfig:
    """The config of ``variant`` with ``overrides`` (fields of :class:`PointReachConfig`).

    Fewer obstacle slots (``max_obstacles``) without a ``min_obstacles`` fill every slot where the
    variant fills all of them (out of distribution) and otherwise keep the variant's minimum.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    unknown = set(overrides) - set(PointReachConfig.__dataclass_fields__)
    if unknown:
        raise TypeError(f"unknown PointReachConfig fields {sorted(unknown)}; see PointReachConfig")
    base = VARIANTS[variant]
    slots = overrides.get("max_obstacles")
    if "min_obstacles" not in overrides and isinstance(slots, int) and not isinstance(slots, bool) and slots >= 0:
        overrides = {**overrides, "min_obstacles": min(base.min_obstacles, slots)}
    return replace(base, **overrides)


@dataclass
class Tasks(TaskRows):
    """State and task of N robots: arrays with a leading dimension N."""

    position: np.ndarray  # (N, 2)
    velocity: np.ndarray  # (N, 2)
    goal: np.ndarray  # (N, 2)
    centers: np.ndarray  # (N, K, 2)
    radii: np.ndarray  # (N, K), PLACEHOLDER_RADIUS for empty slots

    @classmethod
    def empty(cls, n: int, max_obstacles: int) -> Tasks:
        return cls(
            position=np.zeros((n, 2)),
            velocity=np.zeros((n, 2)),
            goal=np.zeros((n, 2)),
            centers=np.zeros((n, max_obstacles, 2)),
            radii=np.full((n, max_obstacles), PLACEHOLDER_RADIUS),
        )


def _sample_goal(rng: np.random.Generator, config: PointReachConfig) -> np.ndarray:
    low, high = config.goal_range
    while True:
        goal = rng.uniform(-high, high, size=2)
        if np.abs(goal).max() >= low:
            return goal


def sample_task(rng: np.random.Generator, config: PointReachConfig) -> Tasks:
    """One robot's initial state and task, all randomness from ``rng``.

    A task whose first ``min_obstacles`` obstacles cannot all be placed is drawn again, start and
    goal included (up to ``REQUIRED_REDRAW_FACTOR`` times, then a ValueError).
    """
    for _ in range(REQUIRED_REDRAW_FACTOR):
        tasks = _draw_task(rng, config)
        if tasks is not None:
            return tasks
    raise ValueError(
        f"could not place min_obstacles={config.min_obstacles} obstacles clear of the start and goal by "
        f"clearance={config.clearance} in {REQUIRED_REDRAW_FACTOR} tasks: lower clearance, radius_range or min_obstacles"
    )


def _draw_task(rng: np.random.Generator, config: PointReachConfig) -> Tasks | None:
    """A task, or None if a required obstacle (slot < ``min_obstacles``) found no place in ``max_redraws`` draws."""
    tasks = Tasks.empty(1, config.max_obstacles)
    tasks.position[0] = rng.uniform(-config.start_position_range, config.start_position_range, size=2)
    tasks.velocity[0] = rng.uniform(-config.start_velocity_range, config.start_velocity_range, size=2)
    tasks.goal[0] = _sample_goal(rng, config)
    count = int(rng.integers(config.min_obstacles, config.max_obstacles + 1))
    start, goal = tasks.position[0], tasks.goal[0]
    for slot in range(count):
        for _ in range(config.max_redraws):
            if config.obstacle_in_the_way and slot == 0:
                center = (start + goal) / 2 + rng.uniform(-1.0, 1.0, size=2)
            else:
                center = rng.uniform(-config.obstacle_range, config.obstacle_range, size=2)
            radius = rng.uniform(*config.radius_range)
            keeps_clear = min(np.linalg.norm(start - center), np.linalg.norm(goal - center)) - radius >= config.clearance
            if keeps_clear:
                tasks.centers[0, slot] = center
                tasks.radii[0, slot] = radius
                break
        else:
            if slot < config.min_obstacles:
                return None
    return tasks


def apply_reset_options(tasks: Tasks, options: dict, config: PointReachConfig) -> None:
    """Fix parts of robot 0's task: ``position``, ``velocity``, ``goal`` (2,), ``obstacles`` (k, 3)."""
    arena, speed = (-config.arena, config.arena), (-config.max_speed, config.max_speed)
    bounds = {"position": arena, "velocity": speed, "goal": arena, "center": arena, "radius": (0.0, config.arena)}
    task_batch.apply_reset_options(tasks, options, {"position": 2, "velocity": 2, "goal": 2}, config.max_obstacles, bounds)


def observe(tasks: Tasks) -> np.ndarray:
    """Flat float32 observations ``(N, spec.size)`` in the order of :mod:`sb3_rmp2.envs.spec`."""
    return task_batch.observe((tasks.position, tasks.velocity, tasks.goal), tasks.centers, tasks.radii)


def integrate(tasks: Tasks, acceleration: np.ndarray, config: PointReachConfig) -> np.ndarray:
    """Advance the double integrator in place (paper Eq. 5): ``x' = x + xd dt``, ``xd' = xd + u dt``.

    :param acceleration: ``(N, 2)``.
    :return: the displacement ``xd dt (N, 2)`` of this step; the position moved along it on a
        straight line, so sub-frame ``s`` of ``S`` sat at ``x + xd dt s / S``.
    """
    displacement = tasks.velocity * config.dt
    position = tasks.position + displacement
    velocity = np.clip(tasks.velocity + acceleration * config.dt, -config.max_speed, config.max_speed)
    at_wall = np.abs(position) >= config.arena
    tasks.position = np.clip(position, -config.arena, config.arena)
    tasks.velocity = np.where(at_wall & (np.sign(velocity) == np.sign(position)), 0.0, velocity)
    return displacement


def collides(
    start: np.ndarray, displacement: np.ndarray, fractions: np.ndarray, centers: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Whether a sub-frame ``x_t = start + t displacement`` lies in an obstacle, ``|x_t - o| <= r``.

    ``|x_t - o|^2`` is a quadratic in ``t``, evaluated at every fraction without forming positions.

    :param start: ``(N, 2)``. :param displacement: ``(N, 2)``.
    :param fractions: ``(S,)`` or ``(N, S)`` values of ``t`` in (0, 1].
    :param centers: ``(N, K, 2)``. :param radii: ``(N, K)``; placeholders (radius -1) never collide.
    :return: ``(N,)`` bool.
    """
    offset = start[:, None, :] - centers  # (N, K, 2)
    constant = np.einsum("nkd,nkd->nk", offset, offset)
    linear = 2.0 * np.einsum("nkd,nd->nk", offset, displacement)
    quadratic = np.einsum("nd,nd->n", displacement, displacement)[:, None]
    t = np.broadcast_to(fractions, (len(start), np.shape(fractions)[-1]))[:, None, :]  # (N, 1, S)
    squared = constant[..., None] + t * (linear[..., None] + t * quadratic[..., None])  # (N, K, S)
    inside = (squared <= (radii**2)[..., None]) & (radii >= 0)[..., None]
    return inside.any(axis=(1, 2))


def step_tasks(
    tasks: Tasks, action: np.ndarray, config: PointReachConfig, sampled_frames: np.ndarray | None = None
) -> Transition:
    """One control step of N robots in place: dynamics, collision check, reward.

    :param action: normalised actions ``(N, 2)``, clipped here to ``[-1, 1]``.
    :param sampled_frames: ``(N,)`` sub-frame index per robot for the ``"sampled"`` check.
    """
    acceleration = config.max_acceleration * np.clip(action, -1.0, 1.0)
    start = tasks.position
    displacement = integrate(tasks, acceleration, config)
    fractions = np.arange(1, config.substeps + 1) / config.substeps
    if config.collision_check == "sampled":
        fractions = fractions[sampled_frames][:, None]  # (N, 1): one sub-frame per robot
    collision = collides(start, displacement, fractions, tasks.centers, tasks.radii)
    distance = np.linalg.norm(tasks.position - tasks.goal, axis=1)
    return Transition(
        reward=-distance - config.penalty * collision,
        terminated=collision & config.terminate_on_collision,
        collision=collision,
        distance_to_goal=distance,
        is_success=distance <= config.goal_tolerance,
    )
