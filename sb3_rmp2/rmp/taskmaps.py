"""Reusable pieces of task maps: plain batched torch functions of ``q (B, d)``.

A task map is any code built from such pieces (see :data:`sb3_rmp2.rmp.contract.TaskMap`);
nothing here knows about trees or the solver.
"""

from __future__ import annotations

import torch

__all__ = ["distance_to_circles", "fusable_matmul", "safe_norm", "traced_constant"]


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


def traced_constant(constant: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """``constant`` as a function of ``like`` with zero derivative, while ``torch.compile`` traces;
    ``constant`` itself otherwise.

    Why: in a compiled forward-mode solve, a constant tensor contracted with a dual tensor (einsum,
    matmul) gets a storage-less "efficient zero" tangent, which Inductor then reads as memory: the
    compiled Panda solve crashed the process (segmentation fault, torch 2.13); broadcast products
    with a constant failed to trace ("more than one element of the written-to tensor refers to a
    single memory location"). Tied to ``like``, the tangent is an ordinary tensor of zeros. Eager
    and under plain autograd, nothing changes and nothing is added to the hot path.

    :param constant: any shape, in ``like``'s dtype and device.
    :param like: a tensor of the task map (e.g. ``q (B, d)``).
    """
    if not torch.compiler.is_compiling():
        return constant
    return constant + like.flatten()[:1].reshape((1,) * constant.dim()) * 0


def fusable_matmul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``a @ b`` for small matrices (``(..., n, k) @ (..., k, p)``), written so that ``torch.compile``
    fuses it with its neighbours: under compile a broadcast product and a sum, eagerly ``a @ b``.

    Why: Inductor leaves every matmul to an external kernel call; in the compiled Panda solve
    (forward-mode AD of the kinematics' 4 x 4 products, vectorised over 7 directions) they were
    ~80 calls of ~6 us each, most of a B = 1 solve. As elementwise loops they fuse.
    """
    if not torch.compiler.is_compiling():
        return a @ b
    return (a.unsqueeze(-1) * b.unsqueeze(-3)).sum(-2)
