"""Any URDF arm of a robot file reaching among spheres, simulated by PyBullet (the ``[panda]`` extra).

One generic env for every robot file (:mod:`sb3_rmp2.envs.robot_file`): the Panda's
``sb3_rmp2/PandaReach-v0``, the iiwa's ``sb3_rmp2/IiwaReach-v0`` and a user's own robot are this
class with another file. A single-robot Gymnasium env (vectorise it with SB3's ``DummyVecEnv`` or
``SubprocVecEnv``); train.py evaluates it episode by episode (``sb3_rmp2.evaluation.evaluate_episodes_on``).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .observation_box import ReachingObservationBox
from .robot_file import RobotDescription, read_robot_file
from .spec import PLACEHOLDER_RADIUS, URDFReachSpec

__all__ = ["URDFReachConfig", "URDFReachEnv"]


@dataclass(frozen=True)
class URDFReachConfig:
    """The task: reach a goal the arm can reach, among ``obstacles`` spheres, within ``horizon``
    steps. A robot file's ``[task]`` and ``[envs.<id>]`` tables set these fields."""

    horizon: int = 100
    dt: float = 0.1
    """Control period (s); PyBullet steps at 1/240 s inside it."""
    obstacles: tuple[int, int] = (0, 3)
    """Fewest and most spheres per episode."""
    radius_range: tuple[float, float] = (0.05, 0.1)
    goal_tolerance: float = 0.05
    collision_penalty: float = 100.0
    terminate_on_collision: bool = True
    count_self_collisions: bool = True
    """Check for self-collisions at the end of each step: PyBullet finds two links of the arm that
    are not joined to each other in contact. One is a collision (penalty, termination) and is
    reported as ``info["self_collision"]``. ``False`` skips the query (about 1 ms per step)."""
    obstacle_region: tuple[tuple[float, float, float], tuple[float, float, float]] = ((-0.8, -0.8, 0.1), (0.8, 0.8, 1.0))
    """Lowest and highest corner of the box obstacle centres are drawn from (m, world frame)."""
    start_margin: float = 0.2
    """Start and goal configurations are drawn this fraction of each joint's range inside its limits."""
    floor_clearance: float = 0.05
    """Start and goal configurations keep every link but the floor-free ones this far above the floor (m)."""
    max_obstacles: int = 3

    def __post_init__(self) -> None:
        low, high = self.obstacles
        if not 0 <= low <= high <= self.max_obstacles:
            raise ValueError(
                f"obstacles must be (fewest, most) with 0 <= fewest <= most <= {self.max_obstacles}, got {self.obstacles}"
            )
        if not 0 <= self.start_margin < 0.5:
            raise ValueError(f"start_margin must be in [0, 0.5), got {self.start_margin}")
        if self.horizon < 1 or self.dt <= 0:
            raise ValueError(f"horizon must be >= 1 and dt > 0, got horizon={self.horizon}, dt={self.dt}")


CONFIG_FIELDS = tuple(item.name for item in fields(URDFReachConfig))


class URDFReachEnv(gym.Env):
    """Reach a random end-effector goal with a robot file's arm among up to ``max_obstacles`` spheres.

    ## Description
    Start and goal configurations keep every link but the floor-free ones ``floor_clearance`` above
    the floor and are free of self-contact. The actuated joints are driven by PyBullet's velocity
    servo towards ``qd + u dt`` each control step (``u = action_scale * action`` rad/s², the robot
    file's ``action_scale``), velocities clipped to the URDF's limits (and the file's
    ``max_joint_speed``). The goal is the end effector's position at a random joint configuration
    (so it is reachable); obstacles are static spheres placed clear of the start configuration and
    of the goal. A collision is any contact PyBullet reports between the arm and an obstacle or the
    floor (but for the floor-free links), checked at every physics step, or between two links of
    the arm that no joint connects (a self-collision), checked at the end of each step.

    ## Action Space
    ``Box(-1, 1, (d,))``: joint accelerations divided by ``action_scale``.

    ## Observation Space
    ``Box(2 d + 3 + 4 K,)`` float32: joint angles (d), joint velocities (d), goal (3), then
    ``(centre x, y, z, radius)`` of K obstacle slots (an empty slot: radius -1), as every reaching
    env lays it out; its ``task_spec`` is a :class:`~sb3_rmp2.envs.spec.URDFReachSpec` carrying the
    robot file.

    ## Rewards
    ``-|ee - goal|`` per step, ``-collision_penalty`` on a collision.

    ## Episode End
    Terminated on a collision (``terminate_on_collision``); truncated after ``horizon`` steps.
    ``info["is_success"]``: the end effector within ``goal_tolerance`` of the goal;
    ``info["joint_limit_violation"]``: a joint past its URDF limit; ``info["collision"]``: any
    collision, ``info["self_collision"]``: a self-collision among them.

    :param robot_file: the robot file (a path) or its :class:`RobotDescription`.
    :param config: the task; or give its fields as keyword arguments.
    :param render_mode: ``"rgb_array"`` or None.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    RENDER_SIZE = (320, 240)
    """Width and height of ``render()``'s images."""

    def __init__(
        self,
        robot_file: str | Path | RobotDescription,
        config: URDFReachConfig | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        try:
            import pybullet
            import pybullet_data
        except ImportError as error:
            raise ImportError("the URDF arms' envs simulate with PyBullet: pip install 'sb3_rmp2[panda]'") from error
        robot = robot_file if isinstance(robot_file, RobotDescription) else read_robot_file(robot_file)
        unknown = sorted(set(overrides) - set(CONFIG_FIELDS))
        if unknown:
            raise TypeError(
                f"{type(self).__name__} got unknown argument {unknown[0]!r}; the task's fields: {list(CONFIG_FIELDS)}"
            )
        self.config = config = URDFReachConfig(**overrides) if config is None else config
        self.robot_description = robot
        spec = self.task_spec = URDFReachSpec(robot, max_obstacles=config.max_obstacles)
        self._p = pybullet
        self.client = pybullet.connect(pybullet.DIRECT)
        self.floor = pybullet.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"), physicsClientId=self.client)
        self.robot = pybullet.loadURDF(str(robot.urdf_path()), useFixedBase=True, physicsClientId=self.client)
        pybullet.setTimeStep(1 / 240, physicsClientId=self.client)
        names = {}
        for index in range(pybullet.getNumJoints(self.robot, physicsClientId=self.client)):
            info = pybullet.getJointInfo(self.robot, index, physicsClientId=self.client)
            names[info[1].decode()] = index
            names[info[12].decode()] = index  # a link shares its parent joint's index
        base = pybullet.getBodyInfo(self.robot, physicsClientId=self.client)[0].decode()
        names[base] = -1
        for key, wanted in (("actuated_joints", robot.actuated_joints), ("held_joints", dict(robot.held_joints))):
            for name in wanted:
                if name not in names:
                    raise ValueError(f"{robot.source}: {key}: {name!r} is not a joint of {robot.urdf_path()}")
        for key, link in [("end_effector", robot.end_effector)] + [
            ("floor_free_links", name) for name in robot.floor_free_links
        ]:
            if link not in names:
                raise ValueError(f"{robot.source}: {key}: {link!r} is not a link of {robot.urdf_path()}")
        self.joints = [names[name] for name in robot.actuated_joints]
        self.held = {names[name]: position for name, position in robot.held_joints}
        self.end_effector = names[robot.end_effector]
        self.floor_free = {-1, *(names[link] for link in robot.floor_free_links)}
        self.self_collision_pairs = self._links_not_joined()
        infos = [pybullet.getJointInfo(self.robot, j, physicsClientId=self.client) for j in self.joints]
        self.lower = np.array([info[8] for info in infos])
        self.upper = np.array([info[9] for info in infos])
        self.max_velocity = np.array([info[11] for info in infos])
        if robot.max_joint_speed is not None:
            self.max_velocity = np.minimum(self.max_velocity, robot.max_joint_speed)
        self.max_force = np.array([info[10] for info in infos])
        self.obstacle_bodies: list[int] = []
        self.action_space = spaces.Box(-1.0, 1.0, (spec.configuration_dim,), dtype=np.float32)
        bound = np.full(spec.size, 50.0, dtype=np.float32)
        self.observation_space = ReachingObservationBox(-bound, bound, spec)
        self.goal = np.zeros(3)
        self.centers = np.zeros((spec.max_obstacles, 3))
        self.radii = np.full(spec.max_obstacles, PLACEHOLDER_RADIUS)
        self.steps = 0

    # --- simulator helpers -----------------------------------------------------------------------
    def _set_configuration(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        qd = np.zeros_like(q) if qd is None else qd
        for joint, angle, speed in zip(self.joints, q, qd, strict=True):
            self._p.resetJointState(self.robot, joint, angle, speed, physicsClientId=self.client)
        for joint, position in self.held.items():
            self._p.resetJointState(self.robot, joint, position, physicsClientId=self.client)

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        states = self._p.getJointStates(self.robot, self.joints, physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def end_effector_position(self) -> np.ndarray:
        """The end effector's position (3,) in the world frame, as PyBullet computes it now."""
        link = self._p.getLinkState(self.robot, self.end_effector, computeForwardKinematics=True, physicsClientId=self.client)
        return np.array(link[4])

    def _links_not_joined(self) -> set[tuple[int, int]]:
        """Pairs of the arm's links (PyBullet indices, base -1) that no joint connects: a link
        and its parent, counting links fixed to each other as one body, touch by design."""
        p, robot, client = self._p, self.robot, self.client
        count = p.getNumJoints(robot, physicsClientId=client)
        infos = [p.getJointInfo(robot, j, physicsClientId=client) for j in range(count)]

        def body(link: int) -> int:  # the link that a chain of fixed joints hangs from
            while link != -1 and infos[link][2] == p.JOINT_FIXED:
                link = infos[link][16]
            return link

        def parent_body(link: int) -> int | None:
            return None if link == -1 else body(infos[link][16])

        links = range(-1, count)
        return {
            (a, b)
            for a in links
            for b in links
            if a < b and body(a) != body(b) and parent_body(body(a)) != body(b) and parent_body(body(b)) != body(a)
        }

    def _in_self_contact(self) -> bool:
        points = self._p.getClosestPoints(self.robot, self.robot, 0.0, physicsClientId=self.client)
        return any((min(pt[3], pt[4]), max(pt[3], pt[4])) in self.self_collision_pairs for pt in points)

    def _in_contact(self) -> bool:
        bodies = [self.floor, *self.obstacle_bodies]
        for body in bodies:
            for contact in self._p.getContactPoints(self.robot, body, physicsClientId=self.client):
                if body == self.floor and contact[3] in self.floor_free:  # the base stands on the floor
                    continue
                return True
        return False

    def _free_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A random configuration ``start_margin`` inside the joint limits (a continuous joint: in
        [-pi, pi]) with every link but the floor-free ones ``floor_clearance`` above the floor (before
        this, the Panda's start of env seed 10011 had a finger 8 mm into it) and no self-contact."""
        bounded = self.upper > self.lower  # PyBullet gives a continuous joint lower 0, upper -1
        lower, upper = np.where(bounded, self.lower, -np.pi), np.where(bounded, self.upper, np.pi)
        margin = self.config.start_margin * (upper - lower)
        for _ in range(10_000):
            q = rng.uniform(lower + margin, upper - margin)
            self._set_configuration(q)
            near = self._p.getClosestPoints(self.robot, self.floor, self.config.floor_clearance, physicsClientId=self.client)
            if all(point[3] in self.floor_free for point in near) and not self._in_self_contact():
                return q
        raise RuntimeError(
            f"{self.robot_description.source}: no free configuration in 10,000 draws (is the base in the floor?)"
        )

    def _sphere(self, center: np.ndarray, radius: float) -> int:
        shape = self._p.createCollisionShape(self._p.GEOM_SPHERE, radius=float(radius), physicsClientId=self.client)
        visual = -1  # TinyRenderer draws visual shapes only; physics reads the collision shape alone
        if self.render_mode is not None:
            visual = self._p.createVisualShape(
                self._p.GEOM_SPHERE, radius=float(radius), rgbaColor=[0.6, 0.6, 0.65, 1.0], physicsClientId=self.client
            )
        return self._p.createMultiBody(0, shape, visual, basePosition=center.tolist(), physicsClientId=self.client)

    def _clear_of(self, center: np.ndarray, radius: float) -> bool:
        """No link of the arm (its current configuration) within 5 cm of the sphere."""
        probe = self._sphere(center, radius + 0.05)
        clear = not self._p.getClosestPoints(self.robot, probe, 0.0, physicsClientId=self.client)
        self._p.removeBody(probe, physicsClientId=self.client)
        return clear

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng, config, spec = self.np_random, self.config, self.task_spec
        for body in self.obstacle_bodies:
            self._p.removeBody(body, physicsClientId=self.client)
        self.obstacle_bodies = []
        start_q = self._free_configuration(rng)
        goal_q = self._free_configuration(rng)
        self._set_configuration(goal_q)
        self.goal = self.end_effector_position()
        count = int(rng.integers(config.obstacles[0], config.obstacles[1] + 1))
        self.centers = np.zeros((spec.max_obstacles, 3))
        self.radii = np.full(spec.max_obstacles, PLACEHOLDER_RADIUS)
        placed = 0
        for _ in range(50 * spec.max_obstacles):
            if placed == count:
                break
            radius = float(rng.uniform(*config.radius_range))
            center = rng.uniform(*config.obstacle_region)
            if np.linalg.norm(center - self.goal) < radius + 0.1 or not self._clear_of(center, radius):
                continue  # clear of the goal configuration (set now) ...
            self._set_configuration(start_q)
            clear = self._clear_of(center, radius)  # ... and of the start
            self._set_configuration(goal_q)
            if not clear:
                continue
            self.centers[placed], self.radii[placed] = center, radius
            placed += 1
        return self.start_task(start_q, np.zeros_like(start_q), self.goal, self.centers, self.radii), {}

    def start_task(
        self, q: np.ndarray, qd: np.ndarray, goal: np.ndarray, centers: np.ndarray, radii: np.ndarray
    ) -> np.ndarray:
        """Start an episode of the given task from the given state, as :meth:`reset` ends: a
        planner's copy of the env plays a task it read off an observation this way
        (:mod:`sb3_rmp2.robots.urdf_arm_rollout`). Returns the observation.

        :param q: ``(d,)`` joint angles; ``qd``: ``(d,)`` joint velocities.
        :param goal: ``(3,)``; ``centers``: ``(K, 3)``; ``radii``: ``(K,)``, empty slots last with radius
            ``PLACEHOLDER_RADIUS`` (``K`` the env's ``max_obstacles``).
        """
        centers, radii = np.asarray(centers, dtype=np.float64), np.asarray(radii, dtype=np.float64)
        if centers.shape != self.centers.shape or radii.shape != self.radii.shape:
            raise ValueError(
                f"centers and radii must have shapes {self.centers.shape} and {self.radii.shape}, "
                f"got {centers.shape} and {radii.shape}"
            )
        for body in self.obstacle_bodies:
            self._p.removeBody(body, physicsClientId=self.client)
        self.goal, self.centers, self.radii = np.array(goal, dtype=np.float64), centers.copy(), radii.copy()
        placed = int((self.radii > 0).sum())
        self.obstacle_bodies = [self._sphere(c, r) for c, r in zip(self.centers[:placed], self.radii[:placed], strict=True)]
        self._set_configuration(np.asarray(q, dtype=np.float64), np.asarray(qd, dtype=np.float64))
        self.steps = 0
        if self.render_mode is not None:
            self._mark_goal()
        return self._observe()

    # --- rendering -------------------------------------------------------------------------------
    def _mark_goal(self) -> None:
        """A green sphere at the goal, seen by the camera only (no collision shape: the simulation
        is the same with and without it)."""
        if getattr(self, "_goal_marker", None) is None:
            shape = self._p.createVisualShape(
                self._p.GEOM_SPHERE, radius=0.03, rgbaColor=[0.15, 0.7, 0.25, 1.0], physicsClientId=self.client
            )
            self._goal_marker = self._p.createMultiBody(0, -1, shape, physicsClientId=self.client)
        self._p.resetBasePositionAndOrientation(
            self._goal_marker, self.goal.tolist(), [0.0, 0.0, 0.0, 1.0], physicsClientId=self.client
        )

    def render(self) -> np.ndarray | None:
        """``render_mode="rgb_array"``: the scene as a ``(240, 320, 3)`` uint8 image from a fixed
        camera, drawn by PyBullet's TinyRenderer (a CPU renderer: no display, no GPU)."""
        if self.render_mode is None:
            return None
        width, height = self.RENDER_SIZE
        view = self._p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[0.0, 0.0, 0.4], distance=2.2, yaw=45, pitch=-35, roll=0, upAxisIndex=2
        )
        projection = self._p.computeProjectionMatrixFOV(fov=55, aspect=width / height, nearVal=0.1, farVal=6.0)
        image = self._p.getCameraImage(
            width, height, view, projection, renderer=self._p.ER_TINY_RENDERER, physicsClientId=self.client
        )[2]
        return np.asarray(image, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def _observe(self) -> np.ndarray:
        q, qd = self._state()
        obstacles = np.concatenate([self.centers, self.radii[:, None]], axis=1).reshape(-1)
        return np.concatenate([q, qd, self.goal, obstacles]).astype(np.float32)

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        config = self.config
        _, qd = self._state()
        target = np.clip(qd + self.task_spec.action_scale * action * config.dt, -self.max_velocity, self.max_velocity)
        self._p.setJointMotorControlArray(
            self.robot,
            self.joints,
            self._p.VELOCITY_CONTROL,
            targetVelocities=target.tolist(),
            forces=self.max_force.tolist(),
            physicsClientId=self.client,
        )
        collision = False
        for _ in range(round(config.dt * 240)):
            self._p.stepSimulation(physicsClientId=self.client)
            collision = collision or self._in_contact()
        self_collision = config.count_self_collisions and self._in_self_contact()
        collision = collision or self_collision
        self.steps += 1
        distance = float(np.linalg.norm(self.end_effector_position() - self.goal))
        reward = -distance - config.collision_penalty * collision
        terminated = bool(collision and config.terminate_on_collision)
        truncated = self.steps >= config.horizon
        q, _ = self._state()
        info = {
            "collision": collision,
            "joint_limit_violation": bool((((q < self.lower) | (q > self.upper)) & (self.upper > self.lower)).any()),
            "self_collision": self_collision,
            "distance_to_goal": distance,
            "is_success": distance <= config.goal_tolerance,
        }
        return self._observe(), reward, terminated, truncated, info

    # --- resuming a run exactly (sb3_rmp2.resume_state) ------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """Everything the next steps depend on: the task, the step count, the generator and the
        simulator's state as PyBullet saves it (``saveBullet``: positions, velocities and the
        contact solver's warm start; a joint reset alone drifted by 3e-5 within 6 steps)."""
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "world.bullet")
            self._p.saveBullet(path, physicsClientId=self.client)
            with open(path, "rb") as handle:
                world = handle.read()
        return {
            "goal": self.goal.copy(),
            "centers": self.centers.copy(),
            "radii": self.radii.copy(),
            "steps": self.steps,
            "np_random": self.np_random.bit_generator.state,
            "world": world,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`get_state`'s ``state`` (of an env of the same robot file and task)."""
        for body in self.obstacle_bodies:
            self._p.removeBody(body, physicsClientId=self.client)
        self.goal, self.centers, self.radii = (np.array(state[key]) for key in ("goal", "centers", "radii"))
        self.steps = int(state["steps"])
        placed = int((self.radii > 0).sum())
        self.obstacle_bodies = [self._sphere(c, r) for c, r in zip(self.centers[:placed], self.radii[:placed], strict=True)]
        if self.render_mode is not None:
            self._mark_goal()
        with tempfile.TemporaryDirectory() as folder:  # restoreState reads a file, not bytes
            path = os.path.join(folder, "world.bullet")
            with open(path, "wb") as handle:
                handle.write(state["world"])
            self._p.restoreState(fileName=path, physicsClientId=self.client)
        self.np_random.bit_generator.state = state["np_random"]

    def close(self) -> None:
        if getattr(self, "client", None) is not None and self._p.isConnected(self.client):
            self._p.disconnect(self.client)
        self.client = None
