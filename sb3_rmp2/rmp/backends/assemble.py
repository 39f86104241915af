"""Pullback of leaf RMPs through explicit Jacobians (Algorithm 4, line 8), shared by two backends."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from sb3_rmp2.rmp.contract import metric_vector_product

__all__ = ["pullback_explicit"]


def pullback_explicit(
    jacobians: Sequence[torch.Tensor],
    metrics: Sequence[torch.Tensor],
    forces: Sequence[torch.Tensor],
    curvatures: Sequence[torch.Tensor],
) -> tuple[torch.Tensor, torch.Tensor]:
    """``M_r = sum_i J_i^T M_i J_i`` and ``f_r = sum_i J_i^T (f_i - M_i c_i)``.

    :param jacobians: ``J_i (B, m_i, d)``.
    :param metrics: ``M_i (B, m_i, m_i)``, or its diagonal ``(B, m_i)`` (then ``J^T diag(m) J``
        is one product of ``(B, d, m)`` and ``(B, m, d)``, no ``m x m`` matrix).
    :param forces: ``f_i (B, m_i)``.
    :param curvatures: ``c_i = Jdot_i qd (B, m_i)``.
    :return: ``M_r (B, d, d)``, ``f_r (B, d)``.
    """
    root_metric = 0
    root_force = 0
    for jacobian, metric, force, curvature in zip(jacobians, metrics, forces, curvatures, strict=True):
        if metric.dim() == 2:
            weighted = jacobian * metric.unsqueeze(-1)  # diag(m) J
        else:
            weighted = metric @ jacobian
        root_metric = root_metric + jacobian.transpose(1, 2) @ weighted
        corrected_force = force - metric_vector_product(metric, curvature)
        root_force = root_force + torch.einsum("bmk,bm->bk", jacobian, corrected_force)
    return root_metric, root_force
