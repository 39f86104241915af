"""What the policy side needs to know of a point-reach env: observation layout and action scale.

| index            | field            | meaning                                          |
|------------------|------------------|--------------------------------------------------|
| 0:2              | position         | robot position x                                 |
| 2:4              | velocity         | robot velocity xd                                |
| 4:6              | goal             | goal position g                                  |
| 6 + 3k : 8 + 3k  | obstacle k centre| centre o_k of obstacle slot k (k = 0 .. K-1)     |
| 8 + 3k           | obstacle k radius| radius r_k; -1 marks an empty (placeholder) slot |

Code that reads observations uses :class:`PointReachSpec` instead of hard-coded offsets. Its
methods only slice and reshape, so they work on numpy arrays and torch tensors alike.

Actions are normalised to ``[-1, 1]^2`` (what SB3 and Gymnasium recommend); the robot's
acceleration is ``u = action_scale * action``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEFAULT_SPEC", "PLACEHOLDER_RADIUS", "PlanarArmSpec", "PointReachSpec"]

PLACEHOLDER_RADIUS = -1.0
"""Radius of an empty obstacle slot: no point is ever within distance -1 of its centre."""


@dataclass(frozen=True)
class PointReachSpec:
    """Where each field sits in a flat observation ``(..., size)``, and how actions scale."""

    dim: int = 2
    """Dimension of the workspace."""
    max_obstacles: int = 3
    """Number of obstacle slots K."""
    action_scale: float = 50.0
    """Acceleration per unit of action: ``u = action_scale * action``."""

    @property
    def position(self) -> slice:
        return slice(0, self.dim)

    @property
    def velocity(self) -> slice:
        return slice(self.dim, 2 * self.dim)

    @property
    def goal(self) -> slice:
        return slice(2 * self.dim, 3 * self.dim)

    @property
    def obstacles(self) -> slice:
        """All obstacle slots, ``K * (dim + 1)`` numbers: centre then radius, slot by slot."""
        start = 3 * self.dim
        return slice(start, start + self.max_obstacles * (self.dim + 1))

    @property
    def size(self) -> int:
        return self.obstacles.stop

    def obstacle_centers(self, observation):
        """``(..., size) -> (..., K, dim)``."""
        return self._obstacle_table(observation)[..., : self.dim]

    def obstacle_radii(self, observation):
        """``(..., size) -> (..., K)``; placeholders are ``PLACEHOLDER_RADIUS``."""
        return self._obstacle_table(observation)[..., self.dim]

    def _obstacle_table(self, observation):
        table = observation[..., self.obstacles]
        return table.reshape(*table.shape[:-1], self.max_obstacles, self.dim + 1)


DEFAULT_SPEC = PointReachSpec()
"""The spec of the registered point-reach envs."""


@dataclass(frozen=True)
class PlanarArmSpec:
    """What the policy side needs to know of a planar-arm env (:mod:`envs.planar_arm`).

    Observation layout ``[q (N), qd (N), goal (2), K x (centre x, centre y, radius)]``; joint
    acceleration ``action_scale * action``; the arm's link length and joint speed limit.
    """

    n_links: int = 3
    max_obstacles: int = 3
    action_scale: float = 10.0
    """Joint acceleration per unit of action."""
    link_length: float = 0.25
    max_joint_speed: float = 1.0
    """Joint speeds are clipped to this, rad/s."""

    @property
    def joint_angles(self) -> slice:
        return slice(0, self.n_links)

    @property
    def joint_velocities(self) -> slice:
        return slice(self.n_links, 2 * self.n_links)

    @property
    def goal(self) -> slice:
        return slice(2 * self.n_links, 2 * self.n_links + 2)

    @property
    def obstacles(self) -> slice:
        start = 2 * self.n_links + 2
        return slice(start, start + 3 * self.max_obstacles)

    @property
    def size(self) -> int:
        return self.obstacles.stop

    def obstacle_centers(self, observation):
        """``(..., size) -> (..., K, 2)``."""
        table = observation[..., self.obstacles]
        return table.reshape(*table.shape[:-1], self.max_obstacles, 3)[..., :2]

    def obstacle_radii(self, observation):
        """``(..., size) -> (..., K)``; placeholders are -1."""
        table = observation[..., self.obstacles]
        return table.reshape(*table.shape[:-1], self.max_obstacles, 3)[..., 2]
