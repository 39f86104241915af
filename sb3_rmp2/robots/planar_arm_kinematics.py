"""Forward kinematics of a planar serial arm: joint positions and control points along the links.

Shared by the arm's task map (:mod:`sb3_rmp2.robots.planar_arm`), its value features and its
joint-space route (:mod:`sb3_rmp2.robots.planar_arm_route`).
"""

from __future__ import annotations

import torch

__all__ = ["planar_arm_joint_positions", "planar_arm_link_points"]


def planar_arm_joint_positions(q: torch.Tensor, link_lengths: torch.Tensor) -> torch.Tensor:
    """Forward kinematics of a planar serial arm with revolute joints, base at the origin.

    :param q: joint angles ``(B, n)``, each relative to the previous link.
    :param link_lengths: ``(n,)``.
    :return: positions of the base, every joint and the end effector, ``(B, n + 1, 2)``.
    """
    angles = torch.cumsum(q, dim=1)
    # The lengths enter as a function of q (with a zero derivative): a constant multiplied with
    # forward-mode duals made torch.compile's trace fail ("more than one element of the
    # written-to tensor refers to a single memory location", torch 2.13, as a bare (n,) tensor
    # and as one expanded to the batch, each in one grad mode). Values are unchanged.
    lengths = angles * 0 + link_lengths
    steps = torch.stack((lengths * torch.cos(angles), lengths * torch.sin(angles)), dim=-1)  # (B, n, 2)
    base = torch.zeros_like(steps[:, :1])
    return torch.cat((base, torch.cumsum(steps, dim=1)), dim=1)


def planar_arm_link_points(joint_positions: torch.Tensor, fractions: torch.Tensor) -> torch.Tensor:
    """Control points along each link, interpolated between its two joints.

    :param joint_positions: ``(B, n + 1, 2)`` from :func:`planar_arm_joint_positions`.
    :param fractions: ``(P,)`` positions along a link, 0 at its start and 1 at its end.
    :return: ``(B, n * P, 2)``, link by link.
    """
    start = joint_positions[:, :-1].unsqueeze(2)  # (B, n, 1, 2)
    end = joint_positions[:, 1:].unsqueeze(2)
    weights = (end - start)[..., :1] * 0 + fractions.view(1, 1, -1, 1)  # a function of q: see above
    points = start + weights * (end - start)  # (B, n, P, 2)
    return points.reshape(points.shape[0], -1, 2)
