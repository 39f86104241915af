"""Reusable pieces of task maps: plain batched torch functions of ``q (B, d)``.

A task map is any code built from such pieces (see :data:`sb3_rmp2.rmp.contract.TaskMap`);
nothing here knows about trees or the solver.
"""

from __future__ import annotations

import torch

__all__ = ["distance_to_circles", "safe_norm"]


def safe_norm(x: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """Euclidean norm with a finite gradient at 0 (where ``torch.linalg.norm``'s is NaN).

    Equal to the norm wherever ``|x|^2`` exceeds the dtype's smallest normal number.
    """
    squared = (x * x).sum(dim=dim)
    return squared.clamp(min=torch.finfo(x.dtype).tiny).sqrt()


def distance_to_circles(points: torch.Tensor, centers: torch.Tensor, radii: torch.Tensor) -> torch.Tensor:
    """Signed distances ``z_k = |p - o_k| - r_k`` from points to circles (negative inside).

    :param points: ``(B, 2)`` or ``(B, P, 2)``.
    :param centers: ``(B, K, 2)``.
    :param radii: ``(B, K)``.
    :return: ``(B, K)`` for ``(B, 2)`` points, ``(B, P, K)`` for ``(B, P, 2)``.
    """
    if points.dim() == 2:
        return safe_norm(points.unsqueeze(1) - centers) - radii
    return safe_norm(points.unsqueeze(2) - centers.unsqueeze(1)) - radii.unsqueeze(1)
