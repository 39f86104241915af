"""What the policy side needs to know of a reaching env: its observation layout and action scale.

Every reaching robot shares one layout, described by :class:`ReachingSpec`:

| index                         | field          | meaning                                           |
|-------------------------------|----------------|---------------------------------------------------|
| ``configuration``  (d)        | q              | configuration: the point's position, joint angles |
| ``velocity``       (d)        | qd             | its time derivative                               |
| ``goal``           (w)        | g              | goal position in the workspace                    |
| ``obstacles``   (K (w + 1))   | o_k, r_k       | per slot: centre (w numbers), then radius         |

``d``: configuration dimension, ``w``: workspace dimension, ``K``: obstacle slots; a slot with
radius ``PLACEHOLDER_RADIUS`` (-1) is empty. Code that reads observations uses the spec instead
of hard-coded offsets; its methods only slice and reshape, so they work on numpy arrays and
torch tensors alike. Actions are normalised to ``[-1, 1]^d`` (what SB3 and Gymnasium
recommend); the commanded acceleration is ``action_scale * action``.

Each env publishes its spec as ``env.task_spec`` and on its observation space
(:class:`sb3_rmp2.envs.observation_box.ReachingObservationBox`), which is how
:class:`sb3_rmp2.RMP2Policy` finds the robot's graph from the spaces SB3 hands it.

This module imports the standard library only (no numpy, torch or Gymnasium): the envs and the
robots layer both read it, and the robots layer loads no Gymnasium.
"""

from __future__ import annotations

from dataclasses import dataclass

from .robot_file import RobotDescription, read_robot_file, shipped_robot_file

__all__ = [
    "DEFAULT_SPEC",
    "PLACEHOLDER_RADIUS",
    "REMOVED_SPECS",
    "PlanarArmSpec",
    "PointReachSpec",
    "ReachingSpec",
    "RemovedSpecError",
    "URDFReachSpec",
]

PLACEHOLDER_RADIUS = -1.0
"""Radius of an empty obstacle slot: no point is ever within distance -1 of its centre."""


class ReachingSpec:
    """The observation layout shared by every reaching robot (see the module docstring).

    A robot's spec is a frozen dataclass deriving from this class that defines
    ``configuration_dim`` (d), ``workspace_dim`` (w), ``max_obstacles`` (K) and ``action_scale``,
    plus whatever its graph needs (link lengths, speed limits).
    """

    configuration_dim: int
    workspace_dim: int
    max_obstacles: int
    action_scale: float
    """Acceleration per unit of action: ``u = action_scale * action``."""

    @property
    def configuration(self) -> slice:
        return slice(0, self.configuration_dim)

    @property
    def velocity(self) -> slice:
        return slice(self.configuration_dim, 2 * self.configuration_dim)

    @property
    def goal(self) -> slice:
        return slice(2 * self.configuration_dim, 2 * self.configuration_dim + self.workspace_dim)

    @property
    def obstacles(self) -> slice:
        """All obstacle slots, ``K * (w + 1)`` numbers: centre then radius, slot by slot."""
        start = self.goal.stop
        return slice(start, start + self.max_obstacles * (self.workspace_dim + 1))

    @property
    def size(self) -> int:
        return self.obstacles.stop

    def obstacle_centers(self, observation):
        """``(..., size) -> (..., K, w)``."""
        return self._obstacle_table(observation)[..., : self.workspace_dim]

    def obstacle_radii(self, observation):
        """``(..., size) -> (..., K)``; placeholders are ``PLACEHOLDER_RADIUS``."""
        return self._obstacle_table(observation)[..., self.workspace_dim]

    def _obstacle_table(self, observation):
        table = observation[..., self.obstacles]
        return table.reshape(*table.shape[:-1], self.max_obstacles, self.workspace_dim + 1)


@dataclass(frozen=True)
class PointReachSpec(ReachingSpec):
    """A point robot: the configuration is the position in a ``dim``-dimensional workspace."""

    dim: int = 2
    """Dimension of the workspace (and of the configuration)."""
    max_obstacles: int = 3
    action_scale: float = 50.0

    @property
    def configuration_dim(self) -> int:
        return self.dim

    @property
    def workspace_dim(self) -> int:
        return self.dim


DEFAULT_SPEC = PointReachSpec()
"""The spec of the registered point-reach envs."""


@dataclass(frozen=True)
class PlanarArmSpec(ReachingSpec):
    """A planar arm of ``n_links`` equal links (:mod:`sb3_rmp2.envs.planar_arm`): the configuration
    is its joint angles, the workspace the plane; joint acceleration ``action_scale * action``."""

    n_links: int = 3
    max_obstacles: int = 3
    action_scale: float = 10.0
    link_length: float = 0.25
    max_joint_speed: float = 1.0
    """Joint speeds are clipped to this, rad/s."""
    workspace_dim: int = 2

    @property
    def configuration_dim(self) -> int:
        return self.n_links


@dataclass(frozen=True)
class URDFReachSpec(ReachingSpec):
    """A URDF arm described by a robot file (:mod:`sb3_rmp2.envs.robot_file`): the configuration is
    its actuated joints' angles, the workspace 3-D; joint acceleration ``action_scale * action`` in
    rad/s². The spec carries the whole description, so the graph is built from the observation
    space alone, in any process, and a saved model holds the robot file it was trained with."""

    robot: RobotDescription
    max_obstacles: int = 3
    workspace_dim: int = 3

    @classmethod
    def from_file(cls, path, max_obstacles: int = 3) -> URDFReachSpec:
        """The spec of the robot file at ``path``."""
        return cls(read_robot_file(path), max_obstacles)

    @classmethod
    def shipped(cls, name: str, max_obstacles: int = 3) -> URDFReachSpec:
        """The spec of a robot file this package ships (``"panda"``, ``"iiwa"``)."""
        return cls.from_file(shipped_robot_file(name), max_obstacles)

    @property
    def configuration_dim(self) -> int:
        return self.robot.configuration_dim

    @property
    def action_scale(self) -> float:
        return self.robot.action_scale


class RemovedSpecError(ValueError):
    """A saved model's observation space holds a spec class this version no longer has."""


REMOVED_SPECS = {
    "PandaSpec": (
        "a Franka Panda model saved by sb3_rmp2 0.2.0: 0.3.0 made the Panda a robot file (envs/robots/panda.toml, "
        "URDFReachSpec) read by one generic graph, whose collision spheres differ from 0.2.0's PandaGraph by up to "
        "0.3 mm, so the saved policy cannot be rebuilt exactly; retrain it on sb3_rmp2/PandaReach-v0, or load it "
        "with sb3_rmp2 0.2.0"
    ),
}
"""Spec classes of earlier versions, and why a model holding one cannot load."""


def __getattr__(name: str):
    # Models saved by 0.2.0 pickled their observation space as sb3_rmp2.envs.spec.ReachingObservationBox.
    if name == "ReachingObservationBox":
        from .observation_box import ReachingObservationBox

        return ReachingObservationBox
    if name in REMOVED_SPECS:
        # A ValueError, not an AttributeError: SB3's loader turns the latter into a warning and a
        # KeyError about missing spaces that hides why.
        raise RemovedSpecError(f"sb3_rmp2.envs.spec.{name}: {REMOVED_SPECS[name]}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
