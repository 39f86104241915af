"""Where a goal attractor should pull when obstacles hide its goal (2-D workspaces).

The point robot's failures out of distribution are robots held in a pocket between two obstacles
on the line to the goal: a local minimum of the goal attractor and the barriers, which a goal RMP
reading ``x - g`` and ``xd`` cannot see (docs/learning.md, section 6). :func:`detour_goal` moves
the attractor's target instead: seen from the robot, every obstacle nearer than the goal hides an
interval of directions (widened by a clearance margin); where the goal's direction lies in the
union of those intervals, the target turns to an edge of the union (the one on the robot's side
of motion), at the goal's distance. A pocket between two obstacles is one interval, so its edge
leads around both; a clear line leaves the goal where it is. Choosing by the goal's direction
(no velocity), the target moves continuously as the line clears (the nearer edge meets the goal's
direction there); by the motion, it can jump once, from the far edge, as the line clears on the
other side. The barriers are untouched: the detour only chooses where the goal
attractor pulls (:class:`sb3_rmp2.rmp.rmps.DetourAttractor`, and the residual on it).
"""

from __future__ import annotations

import torch

from sb3_rmp2.rmp.taskmaps import safe_norm

__all__ = ["MOVING_SPEED", "detour_goal"]

MOVING_SPEED = 0.1
"""Speed (m/s) from which :func:`detour_goal` keeps the edge on the robot's side of motion."""


def _rotate(vector: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """``vector (B, 2)`` rotated by ``angle (B,)`` radians, counter-clockwise."""
    cos, sin = angle.cos().unsqueeze(1), angle.sin().unsqueeze(1)
    x, y = vector[:, :1], vector[:, 1:]
    return torch.cat([cos * x - sin * y, sin * x + cos * y], dim=1)


def detour_goal(
    x: torch.Tensor,
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    margin: float = 0.15,
    velocity: torch.Tensor | None = None,
) -> torch.Tensor:
    """The target of a detouring attractor: ``goal``, or a point at the goal's distance past the
    edge of the obstacles that hide it.

    Which edge: the one nearer the robot's direction of motion (with ``velocity``; at rest, or
    without it, the one nearer the goal's direction). By the goal's direction alone, a robot
    heading at an obstacle's centre chose the other edge each step it crossed the line and zigzagged
    into the obstacle; by its motion, the side it has begun to turn to is kept.

    :param x: positions ``(B, 2)``.
    :param goal: ``(B, 2)``.
    :param centers: obstacle centres ``(B, K, 2)``.
    :param radii: ``(B, K)``.
    :param active: ``(B, K)`` bool (placeholder slots hide nothing).
    :param margin: clearance (m) added to every radius: the edge direction passes each obstacle at
        least this far off its surface (until the robot is nearer than that).
    :param velocity: the robot's velocities ``(B, 2)``, or ``None``.
    :return: ``(B, 2)``.
    """
    # Norms and roots with finite gradients at 0: the policy's gradients pass through here.
    to_goal = goal - x
    goal_distance = safe_norm(to_goal, dim=1)
    heading = to_goal / goal_distance.unsqueeze(1)  # (B, 2)
    to_center = centers - x.unsqueeze(1)  # (B, K, 2)
    center_distance = safe_norm(to_center, dim=2)
    along = (to_center * heading.unsqueeze(1)).sum(dim=2)
    across = heading[:, 0:1] * to_center[:, :, 1] - heading[:, 1:2] * to_center[:, :, 0]
    bearing = torch.atan2(across, along)  # (B, K), 0 = towards the goal, counter-clockwise positive
    reach = radii + margin
    # asin(reach / distance), pi / 2 from inside the grown circle on (the tangent's angle).
    tangent_length = (center_distance**2 - reach**2).clamp(min=torch.finfo(x.dtype).tiny).sqrt()
    half_width = torch.atan2(reach, tangent_length)
    # An obstacle hides the goal only if it is nearer than the goal is.
    nearer = (center_distance - reach) < goal_distance.unsqueeze(1)
    hides = active & nearer & (radii > 0)
    low, high = bearing - half_width, bearing + half_width
    union_low = torch.zeros_like(goal_distance)
    union_high = torch.zeros_like(goal_distance)
    for _ in range(centers.shape[1]):  # K passes merge every chain of overlapping intervals
        overlaps = hides & (low <= union_high.unsqueeze(1)) & (high >= union_low.unsqueeze(1))
        union_low = torch.minimum(union_low, torch.where(overlaps, low, union_low.unsqueeze(1)).amin(dim=1))
        union_high = torch.maximum(union_high, torch.where(overlaps, high, union_high.unsqueeze(1)).amax(dim=1))
    reference = torch.zeros_like(goal_distance)  # the goal's direction
    if velocity is not None:
        moving = ((velocity * velocity).sum(dim=1) > MOVING_SPEED**2).unsqueeze(1)
        # At rest the goal's direction (atan2(0, 0) is never evaluated). The reference only picks an
        # edge, by a comparison: no gradient flows through it.
        direction = torch.where(moving, velocity, heading)
        reference = torch.atan2(
            heading[:, 0] * direction[:, 1] - heading[:, 1] * direction[:, 0], (heading * direction).sum(dim=1)
        )
    turn = torch.where((union_high - reference).abs() < (union_low - reference).abs(), union_high, union_low)
    return x + goal_distance.unsqueeze(1) * _rotate(heading, turn)
