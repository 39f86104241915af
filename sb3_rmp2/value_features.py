"""Inputs of the value function (critic) that make the return easy to fit.

The return of a reaching episode is mostly a function of where the robot is relative to its goal
and to its obstacles; the raw observation gives absolute positions (an arm's: joint angles, from
which the end effector's position is a trigonometric sum), from which a tanh MLP has to learn
differences, norms and forward kinematics. :class:`RelativeValueFeatures` (point robot) and
:class:`ArmRelativeValueFeatures` (planar arm) hand it those directly. The actor (the RMP² graph)
is untouched: these features only change the value fit and through it the advantage estimates
(docs/learning.md, section 3: the fit and the return improved, the measured gradient
signal-to-noise did not change; docs/results.md for the arm).
"""

from __future__ import annotations

import torch
from torch import nn

from sb3_rmp2.envs.spec import PlanarArmSpec, PointReachSpec, ReachingSpec
from sb3_rmp2.robots.planar_arm import planar_arm_joint_positions, planar_arm_link_points

__all__ = ["VALUE_FEATURES", "ArmRelativeValueFeatures", "RelativeValueFeatures", "value_features_module"]

VALUE_FEATURES = ("observation", "relative")
"""What the critic reads: the raw observation, or the relative features of the robot
(:class:`RelativeValueFeatures`, :class:`ArmRelativeValueFeatures`)."""


def goal_features(position: torch.Tensor, velocity: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """``e = x - g`` (w), ``|e|``, ``xd`` (w) and the speed towards the goal ``-xd . e / |e|``.

    :param position: ``(B, w)``. :param velocity: ``(B, w)``. :param goal: ``(B, w)``.
    :return: ``(B, 2 w + 2)``.
    """
    offset = position - goal
    distance = offset.norm(dim=1, keepdim=True)
    approach = -(velocity * offset).sum(dim=1, keepdim=True) / distance.clamp(min=1e-3)
    return torch.cat([offset, distance, velocity, approach], dim=1)


def obstacle_features(to_obstacle: torch.Tensor, clearance: torch.Tensor, radii: torch.Tensor) -> torch.Tensor:
    """Per obstacle slot the vector to it, a clearance and a presence flag, zero for empty slots.

    :param to_obstacle: ``(B, K, w)``. :param clearance: ``(B, K, 1)``. :param radii: ``(B, K)``
        (empty slots: not positive). :return: ``(B, K * (w + 2))``.
    """
    present = (radii > 0).to(to_obstacle.dtype).unsqueeze(-1)  # (B, K, 1)
    return torch.cat([to_obstacle * present, clearance * present, present], dim=-1).flatten(1)


class RelativeValueFeatures(nn.Module):
    """Goal- and obstacle-relative features of a point robot's observation.

    Per sample: ``e = x - g`` (w), ``|e|``, ``xd`` (w), the speed towards the goal
    ``-xd . e / |e|``, and per obstacle slot ``o_k - x`` (w), the distance to its surface
    ``|o_k - x| - r_k`` and a presence flag (all zero for an empty slot).

    :param spec: the point robot's observation layout.
    """

    def __init__(self, spec: PointReachSpec) -> None:
        super().__init__()
        if not isinstance(spec, PointReachSpec):
            raise ValueError(
                f"value_features='relative' needs a point robot (PointReachSpec), got {type(spec).__name__}: "
                "an arm's goal is in the workspace, its configuration in joint space"
            )
        self.spec = spec
        w, k = spec.workspace_dim, spec.max_obstacles
        self.size = 2 * w + 2 + k * (w + 2)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """:param observation: ``(B, spec.size)``. :return: ``(B, self.size)``."""
        spec = self.spec
        position, velocity, goal = (observation[:, part] for part in (spec.configuration, spec.velocity, spec.goal))
        radii = spec.obstacle_radii(observation)
        to_obstacle = spec.obstacle_centers(observation) - position.unsqueeze(1)  # (B, K, w)
        clearance = to_obstacle.norm(dim=-1, keepdim=True) - radii.unsqueeze(-1)
        return torch.cat([goal_features(position, velocity, goal), obstacle_features(to_obstacle, clearance, radii)], dim=1)


class ArmRelativeValueFeatures(nn.Module):
    """Workspace features of a planar arm's observation, through its forward kinematics.

    Per sample: :func:`goal_features` of the end effector (its offset to the goal, whose norm is
    the env's per-step cost, its velocity ``J(q) qd``, its speed towards the goal), ``sin q`` and
    ``cos q`` (n each; the observation's angles wrap), ``qd`` (n), and per obstacle slot
    ``o_k - x_ee`` (2), the smallest distance of the arm's control points (``fractions`` along each
    link) to its surface and a presence flag (all zero for an empty slot).

    :param spec: the arm's observation layout.
    :param fractions: control points along each link for the clearance (0: its joint, 1: its end,
        which is the next joint).
    """

    def __init__(self, spec: PlanarArmSpec, fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)) -> None:
        super().__init__()
        if not isinstance(spec, PlanarArmSpec):
            raise ValueError(f"ArmRelativeValueFeatures needs a PlanarArmSpec, got {type(spec).__name__}")
        self.spec = spec
        n, k = spec.n_links, spec.max_obstacles
        self.size = 6 + 3 * n + 4 * k
        # Buffers (not saved): they follow the policy's .to(device / dtype).
        self.register_buffer("link_lengths", torch.full((n,), spec.link_length), persistent=False)
        self.register_buffer("fractions", torch.tensor(tuple(fractions)), persistent=False)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """:param observation: ``(B, spec.size)``. :return: ``(B, self.size)``."""
        spec = self.spec
        q, qd, goal = (observation[:, part] for part in (spec.configuration, spec.velocity, spec.goal))
        lengths = self.link_lengths.to(observation.dtype)
        joints = planar_arm_joint_positions(q, lengths)  # (B, n + 1, 2)
        end_effector = joints[:, -1]
        # d/dt of sum_i l_i (cos phi_i, sin phi_i), phi = cumsum(q): sum_i l_i phid_i (-sin phi_i, cos phi_i).
        angles, angle_rates = torch.cumsum(q, dim=1), torch.cumsum(qd, dim=1)
        link_velocity = (lengths * angle_rates).unsqueeze(-1) * torch.stack((-torch.sin(angles), torch.cos(angles)), dim=-1)
        end_effector_velocity = link_velocity.sum(dim=1)
        # Fraction 1 of each link is its end joint, so these points include the joints.
        points = planar_arm_link_points(joints, self.fractions.to(observation.dtype))  # (B, n * P, 2)
        centers, radii = spec.obstacle_centers(observation), spec.obstacle_radii(observation)
        to_points = points.unsqueeze(1) - centers.unsqueeze(2)  # (B, K, P, 2)
        clearance = to_points.norm(dim=-1).amin(dim=-1, keepdim=True) - radii.unsqueeze(-1)  # (B, K, 1)
        per_obstacle = obstacle_features(centers - end_effector.unsqueeze(1), clearance, radii)
        return torch.cat(
            [goal_features(end_effector, end_effector_velocity, goal), torch.sin(q), torch.cos(q), qd, per_obstacle], dim=1
        )


RELATIVE_FEATURES: dict[type[ReachingSpec], type[nn.Module]] = {
    PointReachSpec: RelativeValueFeatures,
    PlanarArmSpec: ArmRelativeValueFeatures,
}
"""The relative features module of each robot's spec class."""


def value_features_module(kind: str, spec: ReachingSpec | None) -> nn.Module | None:
    """The critic's input module for ``kind`` (one of :data:`VALUE_FEATURES`); None: the raw observation."""
    if kind not in VALUE_FEATURES:
        raise ValueError(f"value_features must be one of {VALUE_FEATURES}, got {kind!r}")
    if kind == "observation":
        return None
    for spec_class, module in RELATIVE_FEATURES.items():
        if isinstance(spec, spec_class):
            return module(spec)
    raise ValueError(
        f"value_features='relative' is built for {sorted(cls.__name__ for cls in RELATIVE_FEATURES)}, "
        f"got {type(spec).__name__}: use value_features='observation'"
    )
