"""The solver's contract: what a task map and a leaf RMP are, and the checks that enforce it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import torch

__all__ = [
    "GoalRMP",
    "LeafRMP",
    "TaskMap",
    "bind_goal_rmp",
    "check_leaf_outputs",
    "check_leaf_rmp",
    "check_state",
    "check_task_map_outputs",
    "evaluate_leaves",
    "metric_vector_product",
]

TaskMap = Callable[[torch.Tensor], Sequence[torch.Tensor]]
"""``q (B, d) -> [x_1 (B, m_1), ..., x_L (B, m_L)]``."""

LeafRMP = Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
"""``(x (B, m), xd (B, m)) -> (M (B, m, m), f (B, m))``, natural form.

A leaf whose metric is diagonal (every elementwise barrier, damping, velocity cap) declares it
with a second method, ``diagonal_rmp(x, xd) -> (m (B, m), f (B, m))``, the diagonal of the same
``M``. The fast backends call that one, so ``J^T diag(m) J`` never builds an ``m x m`` matrix (the
Panda's self-collision leaf has m = 126); the Direct reference calls the dense form, so the two
are checked against each other."""


@runtime_checkable
class GoalRMP(Protocol):
    """A leaf RMP that needs per-sample context (the goal) besides ``x`` and ``xd``.

    ``bind(goal (B, m))`` returns the plain :data:`LeafRMP` for that batch of goals, so a graph
    treats every goal RMP alike (the attractor works on ``x - g``, a learned one reads ``g``).
    """

    def bind(self, goal: torch.Tensor) -> LeafRMP: ...


def bind_goal_rmp(
    goal_rmp: GoalRMP, goal: torch.Tensor, centers: torch.Tensor, radii: torch.Tensor, active: torch.Tensor
) -> LeafRMP:
    """The goal leaf of a reaching graph: a goal RMP with a ``bind_scene(goal, centers, radii,
    active)`` method (one that reads the obstacles, e.g. ``ObstacleAwareResidualGoalRMP``) is bound
    to the obstacles too, any other with ``bind(goal)``. Shapes: goal ``(B, w)``, centers
    ``(B, K, w)``, radii and active ``(B, K)``."""
    bind_scene = getattr(goal_rmp, "bind_scene", None)
    if bind_scene is not None:
        return bind_scene(goal, centers, radii, active)
    return goal_rmp.bind(goal)


def check_state(q: torch.Tensor, qd: torch.Tensor) -> None:
    """Raise a clear error unless ``q`` and ``qd`` are floating tensors of one shape ``(B, d)``."""
    for name, value in (("q", q), ("qd", qd)):
        if not isinstance(value, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape (B, d), got {type(value).__name__}")
        if value.dim() != 2:
            raise ValueError(f"{name} must have shape (B, d), got shape {tuple(value.shape)}")
        if not value.is_floating_point():
            raise TypeError(f"{name} must be a floating-point tensor, got dtype {value.dtype}")
    if q.shape != qd.shape:
        raise ValueError(f"q and qd must have the same shape (B, d), got {tuple(q.shape)} and {tuple(qd.shape)}")
    if q.dtype != qd.dtype or q.device != qd.device:
        raise ValueError(f"q and qd must share dtype and device, got {q.dtype}/{q.device} and {qd.dtype}/{qd.device}")


def check_task_map_outputs(xs: Sequence[torch.Tensor], q: torch.Tensor, n_leaves: int) -> list[torch.Tensor]:
    """Validate ``task_map(q)``: a sequence of ``n_leaves`` tensors ``(B, m_i)``."""
    if isinstance(xs, torch.Tensor) or not isinstance(xs, Sequence):
        raise TypeError(f"task_map must return a sequence of tensors (B, m_i), got {type(xs).__name__}")
    xs = list(xs)
    if len(xs) != n_leaves:
        raise ValueError(f"task_map returned {len(xs)} leaves but leaf_rmps has {n_leaves} entries")
    batch = q.shape[0]
    for index, x in enumerate(xs):
        if not isinstance(x, torch.Tensor) or x.dim() != 2 or x.shape[0] != batch:
            shape = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
            raise ValueError(f"task_map output {index} must have shape (B={batch}, m), got {shape}")
    return xs


def check_leaf_outputs(
    label: str, x: torch.Tensor, metric: torch.Tensor, force: torch.Tensor, *, diagonal: bool = False
) -> None:
    """Validate the RMP of the leaf called ``label``: ``M (B, m, m)`` (``diagonal``: its diagonal
    ``(B, m)``) and ``f (B, m)`` for ``x (B, m)``."""
    batch, dim = x.shape
    expected = (batch, dim) if diagonal else (batch, dim, dim)
    if not isinstance(metric, torch.Tensor) or tuple(metric.shape) != expected:
        shape = tuple(metric.shape) if isinstance(metric, torch.Tensor) else type(metric).__name__
        what = "the diagonal of M" if diagonal else "M"
        raise ValueError(f"{label} must return {what} of shape {expected}, got {shape}")
    if not isinstance(force, torch.Tensor) or tuple(force.shape) != (batch, dim):
        shape = tuple(force.shape) if isinstance(force, torch.Tensor) else type(force).__name__
        raise ValueError(f"{label} must return f of shape ({batch}, {dim}), got {shape}")


def check_leaf_rmp(index: int, leaf: object) -> None:
    """Raise a TypeError unless ``leaf_rmps[index]`` is callable."""
    if not callable(leaf):
        raise TypeError(f"leaf_rmps[{index}] must be callable (x, xd) -> (M, f), got {type(leaf).__name__}")


def evaluate_leaves(
    leaf_rmps: Sequence[LeafRMP], xs: Sequence[torch.Tensor], xds: Sequence[torch.Tensor], *, structured: bool = True
) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """``rmp_eval`` of Algorithm 1: each leaf RMP at its leaf state, checked for shape.

    :param structured: where a leaf has ``diagonal_rmp`` (see :data:`LeafRMP`), return its metric
        as the diagonal ``(B, m)``; ``False``: every metric dense ``(B, m, m)``.
    :return: the metrics (``(B, m, m)`` or ``(B, m)``) and forces ``(B, m)``.
    """
    metrics, forces = [], []
    for index, (leaf, x, xd) in enumerate(zip(leaf_rmps, xs, xds, strict=True)):
        check_leaf_rmp(index, leaf)
        diagonal_rmp = getattr(leaf, "diagonal_rmp", None) if structured else None
        metric, force = leaf(x, xd) if diagonal_rmp is None else diagonal_rmp(x, xd)
        check_leaf_outputs(f"leaf_rmps[{index}]", x, metric, force, diagonal=diagonal_rmp is not None)
        metrics.append(metric)
        forces.append(force)
    return metrics, forces


def metric_vector_product(metric: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
    """``M v (B, m)`` for a metric from :func:`evaluate_leaves`: dense ``(B, m, m)`` or diagonal ``(B, m)``."""
    if metric.dim() == 2:
        return metric * vector
    return torch.einsum("bmn,bn->bm", metric, vector)
