"""The planar-arm task as batched numpy functions, shared by the single env and the vector env.

Every function works on :class:`ArmTasks`, the state and task of N arms with a leading
dimension N; :class:`envs.PlanarArmEnv` runs them with N = 1 and
:class:`sb3_rmp2.vec_env.PlanarArmVecEnv` with N arms at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import task_batch
from .checks import at_least, check_fields, integer, number, pair
from .spec import PLACEHOLDER_RADIUS, PlanarArmSpec
from .task_batch import TaskRows, Transition

__all__ = [
    "ArmTasks",
    "PlanarArmConfig",
    "apply_reset_options",
    "joint_positions",
    "observe",
    "sample_task",
    "segment_distances",
    "step_tasks",
    "wrap_angles",
]


@dataclass(frozen=True)
class PlanarArmConfig:
    """Constants of the arm task."""

    n_links: int = 3
    """Links (and revolute, continuous joints)."""
    link_length: float = 0.25
    """Length of every link, metres."""
    dt: float = 0.1
    """Control period, seconds."""
    substeps: int = 10
    """Collision sub-frames per step (joint angles interpolated linearly)."""
    horizon: int = 100
    """Steps per episode (10 s)."""
    max_obstacles: int = 3
    """Obstacle slots; every task has this many obstacles (fewer only if a placement fails)."""
    radius_range: tuple[float, float] = (0.05, 0.1)
    """Obstacle radii ~ U(low, high)."""
    goal_radius: float = 0.75
    """Goals ~ uniform on the disk of this radius (clipped to the arm's reach)."""
    max_joint_speed: float = 1.0
    """Joint velocities are clipped to [-max, max] (the follow-up's velocity limit)."""
    max_joint_acceleration: float = 10.0
    """Joint acceleration at full action."""
    clearance: float = 0.05
    """Obstacles keep this distance from the start configuration's links, the goal and the base."""
    max_redraws: int = 100
    """Tries to place an obstacle before its slot is left empty."""
    collision_penalty: float = 100.0
    """Penalty per colliding step."""
    goal_tolerance: float = 0.05
    """Reached: end effector within this distance of the goal."""

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "n_links": integer(1, 64),
                "link_length": number(0.0, 1e3, low_open=True),
                "dt": at_least(0.0, open=True),
                "substeps": integer(1),
                "horizon": integer(1),
                "max_obstacles": integer(0),
                "radius_range": pair(0.0, low_open=True),
                "goal_radius": at_least(0.0, open=True),
                "max_joint_speed": number(0.0, 1e6, low_open=True),
                "max_joint_acceleration": at_least(0.0, open=True),
                "clearance": at_least(0.0),
                "max_redraws": integer(1),
                "collision_penalty": at_least(0.0),
                "goal_tolerance": at_least(0.0, open=True),
            },
        )

    @property
    def reach(self) -> float:
        """Radius of the disk goals and obstacle centres are drawn from."""
        return min(self.goal_radius, self.n_links * self.link_length)

    @property
    def task_spec(self) -> PlanarArmSpec:
        return PlanarArmSpec(
            self.n_links, self.max_obstacles, self.max_joint_acceleration, self.link_length, self.max_joint_speed
        )


def joint_positions(q: np.ndarray, link_length: float) -> np.ndarray:
    """Forward kinematics: ``q (..., N)`` -> base, joints and end effector ``(..., N + 1, 2)``."""
    angles = np.cumsum(q, axis=-1)
    steps = link_length * np.stack((np.cos(angles), np.sin(angles)), axis=-1)
    base = np.zeros((*q.shape[:-1], 1, 2))
    return np.concatenate((base, np.cumsum(steps, axis=-2)), axis=-2)


def segment_distances(points: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Distance from each circle centre to each link segment.

    :param points: joint positions ``(..., N + 1, 2)``.
    :param centers: ``(..., K, 2)``, leading dimensions broadcast against those of ``points``.
    :return: ``(..., N, K)``.
    """
    start, end = points[..., :-1, None, :], points[..., 1:, None, :]  # (..., N, 1, 2)
    direction = end - start
    offset = centers[..., None, :, :] - start  # (..., N, K, 2)
    t = np.clip((offset * direction).sum(-1) / np.maximum((direction * direction).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(offset - t[..., None] * direction, axis=-1)


def wrap_angles(q: np.ndarray) -> np.ndarray:
    """Angles to ``[-pi, pi)``: the joints are continuous, so this is the same configuration."""
    return (q + np.pi) % (2 * np.pi) - np.pi


@dataclass
class ArmTasks(TaskRows):
    """State and task of N arms: arrays with a leading dimension N."""

    q: np.ndarray  # (N, n) joint angles
    qd: np.ndarray  # (N, n) joint velocities
    goal: np.ndarray  # (N, 2)
    centers: np.ndarray  # (N, K, 2)
    radii: np.ndarray  # (N, K), PLACEHOLDER_RADIUS for empty slots

    @classmethod
    def empty(cls, n: int, config: PlanarArmConfig) -> ArmTasks:
        return cls(
            q=np.zeros((n, config.n_links)),
            qd=np.zeros((n, config.n_links)),
            goal=np.zeros((n, 2)),
            centers=np.zeros((n, config.max_obstacles, 2)),
            radii=np.full((n, config.max_obstacles), PLACEHOLDER_RADIUS),
        )


def _uniform_in_disk(rng: np.random.Generator, radius: float) -> np.ndarray:
    angle = rng.uniform(0, 2 * np.pi)
    return np.sqrt(rng.uniform()) * radius * np.array([np.cos(angle), np.sin(angle)])


def sample_task(rng: np.random.Generator, config: PlanarArmConfig) -> ArmTasks:
    """One arm's start and task, all randomness from ``rng``.

    Obstacles are redrawn until they clear the start links, the goal and the base by
    ``config.clearance``, so the task starts collision-free with a free goal.
    """
    tasks = ArmTasks.empty(1, config)
    tasks.q[0] = rng.uniform(-np.pi, np.pi, size=config.n_links)
    tasks.goal[0] = _uniform_in_disk(rng, config.reach)
    links = joint_positions(tasks.q[0], config.link_length)
    for slot in range(config.max_obstacles):
        for _ in range(config.max_redraws):
            center = _uniform_in_disk(rng, config.reach)
            radius = rng.uniform(*config.radius_range)
            free_links = segment_distances(links, center[None]).min() - radius >= config.clearance
            free_points = min(np.linalg.norm(center - tasks.goal[0]), np.linalg.norm(center)) - radius >= config.clearance
            if free_links and free_points:
                tasks.centers[0, slot], tasks.radii[0, slot] = center, radius
                break
    return tasks


def apply_reset_options(tasks: ArmTasks, options: dict, config: PlanarArmConfig) -> None:
    """Fix parts of arm 0's task: ``q``, ``qd`` (n,), ``goal`` (2,), ``obstacles`` (k, 3) rows of centre x, y, radius.

    Any finite angle is a configuration: angles are wrapped to ``[-pi, pi)``, as the dynamics keep
    them. Speeds beyond the limit, goals and centres beyond the reach and radii beyond the largest
    drawn one lie outside the observation box and are refused.
    """
    widths = {"q": config.n_links, "qd": config.n_links, "goal": 2}
    reach, speed = (-config.reach, config.reach), (-config.max_joint_speed, config.max_joint_speed)
    bounds = {"q": (-np.inf, np.inf), "qd": speed, "goal": reach, "center": reach, "radius": (0.0, config.radius_range[1])}
    task_batch.apply_reset_options(tasks, options, widths, config.max_obstacles, bounds)
    tasks.q[0] = wrap_angles(tasks.q[0])


def observe(tasks: ArmTasks) -> np.ndarray:
    """Flat float32 observations ``(N, spec.size)`` in the order of :class:`sb3_rmp2.envs.spec.PlanarArmSpec`."""
    return task_batch.observe((tasks.q, tasks.qd, tasks.goal), tasks.centers, tasks.radii)


def step_tasks(tasks: ArmTasks, action: np.ndarray, config: PlanarArmConfig) -> Transition:
    """One control step of N arms in place: dynamics, collision check at every sub-frame, reward.

    ``q' = q + qd dt`` (the joints move on a straight line in joint space, checked at
    ``substeps`` sub-frames), ``qd' = clip(qd + qdd dt, ±max_joint_speed)``, as the point robot's
    explicit Euler step (paper Eq. 5).

    :param action: normalised actions ``(N, n)``, clipped here to ``[-1, 1]``.
    """
    acceleration = config.max_joint_acceleration * np.clip(action, -1.0, 1.0)
    fractions = np.arange(1, config.substeps + 1) / config.substeps
    frames = tasks.q[:, None, :] + fractions[None, :, None] * (tasks.qd * config.dt)[:, None, :]  # (N, S, n)
    positions = joint_positions(frames, config.link_length)  # (N, S, n + 1, 2)
    distances = segment_distances(positions, tasks.centers[:, None])  # (N, S, n, K)
    collision = (distances <= tasks.radii[:, None, None, :]).any(axis=(1, 2, 3))  # placeholders: radius -1 < 0
    tasks.q = wrap_angles(frames[:, -1])
    tasks.qd = np.clip(tasks.qd + acceleration * config.dt, -config.max_joint_speed, config.max_joint_speed)
    # The last sub-frame is the new configuration: its end effector, not a second forward kinematics.
    distance = np.linalg.norm(positions[:, -1, -1] - tasks.goal, axis=1)
    return Transition(
        reward=-distance - config.collision_penalty * collision,
        terminated=np.zeros(len(distance), dtype=bool),
        collision=collision,
        distance_to_goal=distance,
        is_success=distance <= config.goal_tolerance,
    )
