"""Configurations of the planar three-link arm: wrapped angles, goal configurations, link clearances.

Shared by the joint-space routes (:mod:`sb3_rmp2.robots.planar_arm_route`, straight lines) and
(:mod:`sb3_rmp2.robots.planar_arm_grid`, a grid search).
"""

from __future__ import annotations

import math

import torch

from sb3_rmp2.rmp.taskmaps import distance_to_circles
from sb3_rmp2.robots.planar_arm_kinematics import planar_arm_joint_positions, planar_arm_link_points

__all__ = ["link_clearances", "three_link_goal_configurations", "wrap_angles"]


def wrap_angles(angles: torch.Tensor) -> torch.Tensor:
    """Angles wrapped to ``[-pi, pi)``, as the arm's env keeps them (``sb3_rmp2.envs.planar_arm_core.wrap_angles``
    is its numpy twin: the envs do not import torch)."""
    return torch.remainder(angles + math.pi, 2 * math.pi) - math.pi


def three_link_goal_configurations(
    goal: torch.Tensor, link_lengths: torch.Tensor, orientations: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Joint angles that put a three-link arm's end effector on ``goal``, for a ring of last-link directions.

    :param goal: ``(B, 2)``. :param link_lengths: ``(3,)``. :param orientations: directions of the
        last link, evenly spaced over the circle.
    :return: configurations ``(B, 2 * orientations, 3)`` (wrapped; elbow-up ones first) and
        ``(B, 2 * orientations)`` bool, True where the wrist is within the first two links' reach.
    """
    l1, l2, l3 = link_lengths.to(goal.dtype).unbind()
    phi = torch.arange(orientations, dtype=goal.dtype, device=goal.device) * (2 * math.pi / orientations)
    wrist = goal.unsqueeze(1) - l3 * torch.stack((torch.cos(phi), torch.sin(phi)), dim=-1)  # (B, O, 2)
    cos_elbow = ((wrist * wrist).sum(-1) - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    reachable = cos_elbow.abs() <= 1.0
    cos_elbow = cos_elbow.clamp(-1.0, 1.0)
    configurations = []
    for sign in (1.0, -1.0):
        elbow = sign * torch.acos(cos_elbow)
        shoulder = torch.atan2(wrist[..., 1], wrist[..., 0]) - torch.atan2(l2 * torch.sin(elbow), l1 + l2 * torch.cos(elbow))
        configurations.append(wrap_angles(torch.stack((shoulder, elbow, phi - shoulder - elbow), dim=-1)))
    return torch.cat(configurations, dim=1), torch.cat((reachable, reachable), dim=1)


def link_clearances(
    configurations: torch.Tensor, link_lengths: torch.Tensor, fractions: torch.Tensor, centers, radii, active
) -> torch.Tensor:
    """Smallest clearance of the links' points to the active obstacles: ``(B, C, 3)`` -> ``(B, C)``.

    :param configurations: ``(B, C, 3)`` joint angles, ``C`` per task. :param link_lengths: ``(3,)``.
    :param fractions: ``(P,)`` points along each link (1: its end). :param centers: ``(B, K, 2)``.
    :param radii: ``(B, K)``. :param active: ``(B, K)`` bool (an inactive slot is never near).
    """
    batch, count, joints = configurations.shape
    flat = configurations.reshape(batch * count, joints)
    points = planar_arm_link_points(planar_arm_joint_positions(flat, link_lengths), fractions)  # (B C, P, 2)
    distances = distance_to_circles(
        points, centers.repeat_interleave(count, dim=0), radii.repeat_interleave(count, dim=0)
    )  # (B C, P, K)
    free = torch.full_like(distances, math.inf)
    distances = torch.where(active.repeat_interleave(count, dim=0).unsqueeze(1), distances, free)
    return distances.amin(dim=(1, 2)).reshape(batch, count)
