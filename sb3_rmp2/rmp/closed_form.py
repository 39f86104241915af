"""The point-robot RMP² policy in closed form, with hand-derived Jacobians and curvatures.

The reference for tests of the point-robot graph and the practical speed limit in the benchmark:
no automatic differentiation at all, only the leaf RMPs and a few vector operations.
"""

from __future__ import annotations

import torch

from sb3_rmp2.rmp.rmps import CollisionBarrier, Damping, LearnedGoalRMP
from sb3_rmp2.rmp.taskmaps import safe_norm

__all__ = ["point_robot_closed_form_root"]


def point_robot_closed_form_root(
    goal_rmp,
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    q: torch.Tensor,
    qd: torch.Tensor,
    barrier: CollisionBarrier,
    damping: Damping,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Root RMP ``(M_r (B, 2, 2), f_r (B, 2))`` of :func:`sb3_rmp2.robots.point_reach.point_robot_graph`.

    Goal and damping leaves have the identity Jacobian and no curvature. Distance ``k``,
    ``z_k = |q - o_k| - r_k``, has Jacobian ``u_k^T`` (``u_k`` the unit vector from the centre) and
    curvature ``Jdot_k qd = (|qd|^2 - (u_k . qd)^2) / |q - o_k|``; all K distances go through one
    call of the (diagonal) barrier RMP.

    :param centers: ``(B, K, 2)``. :param radii: ``(B, K)``. :param active: ``(B, K)`` bool.
    """
    if isinstance(goal_rmp, LearnedGoalRMP):
        metric, force = goal_rmp(q, qd, goal)
    else:
        metric, force = goal_rmp(q - goal, qd)
    damping_metric, damping_force = damping(q, qd)
    offsets = q.unsqueeze(1) - centers  # (B, K, 2)
    lengths = safe_norm(offsets)  # (B, K)
    units = offsets / lengths.unsqueeze(-1)
    z = lengths - radii
    zd = (units * qd.unsqueeze(1)).sum(-1)
    curvature = ((qd * qd).sum(-1, keepdim=True) - zd**2) / lengths
    barrier_metric, barrier_force = barrier(z, zd)
    scalar_metric = torch.where(active, torch.diagonal(barrier_metric, dim1=1, dim2=2), 0.0)  # (B, K)
    scalar_force = torch.where(active, barrier_force - scalar_metric * curvature, 0.0)
    metric = metric + damping_metric + torch.einsum("bk,bki,bkj->bij", scalar_metric, units, units)
    force = force + damping_force + torch.einsum("bk,bki->bi", scalar_force, units)
    return metric, force
