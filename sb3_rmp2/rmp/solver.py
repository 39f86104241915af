"""The RMP² solver: the RMPflow policy of a task map and its leaf RMPs (paper Eq. 3).

``rmp2(task_map, leaf_rmps, q, qd)`` returns the root acceleration

    qdd = M_r^† f_r,   M_r = sum_i J_i^T M_i J_i,   f_r = sum_i J_i^T (f_i - M_i Jdot_i qd)

where ``J_i`` is the Jacobian of the i-th leaf of ``task_map`` at ``q`` and ``(M_i, f_i)`` the
natural-form leaf RMP evaluated at the leaf state ``(x_i, xd_i) = (psi_i(q), J_i qd)``.
The backends compute the same root RMP ``(M_r, f_r)`` by different automatic differentiation:

- ``"reverse"``: Algorithm 1 of the paper (reverse accumulation, double backward);
- ``"forward"``: forward-mode AD (``torch.func.jvp``), compilable with ``torch.compile``;
- ``"direct"``: Algorithm 4, explicit Jacobians row by row; a reference for tests.

``backend="auto"`` (the default) picks the faster eager backend for the batch size (see
:func:`auto_backend`). Compiled solves are the business of :class:`sb3_rmp2.rmp.graph.RMPGraph`:
a module whose task map is fixed, where a compiled function can be reused from call to call.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

from sb3_rmp2.rmp.backends import direct_root_rmp, forward_root_rmp, reverse_root_rmp
from sb3_rmp2.rmp.contract import LeafRMP, TaskMap, check_state

__all__ = ["AUTO_FORWARD_BATCH", "BACKENDS", "DEFAULT_DAMPING", "auto_backend", "resolve", "rmp2", "root_rmp"]

RootRMPFunction = Callable[[TaskMap, Sequence[LeafRMP], torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]

BACKENDS: dict[str, RootRMPFunction] = {
    "reverse": reverse_root_rmp,
    "forward": forward_root_rmp,
    "direct": direct_root_rmp,
}

AUTO_FORWARD_BATCH = 4096
"""From this batch size on, ``backend="auto"`` solves in forward mode. Eager, the reverse backend
was faster at B <= 1024 (its ~6 backward passes cost less Python overhead than the forward
backend's nested jvps) and the forward backend at B >= 4096, on the point-robot graph in float32
and float64, with and without gradients (docs/benchmarks.md); in NPG training on point reach
(updates of 3,200 samples) the reverse backend was faster (10 iterations: 11.0 s of CPU against
11.3-13.9 s), so the switch is at 4096, not 2048 as before."""


def auto_backend(batch_size: int) -> str:
    """The eager backend ``backend="auto"`` uses for ``batch_size`` samples."""
    return "forward" if batch_size >= AUTO_FORWARD_BATCH else "reverse"


# Tikhonov damping added to M_r before solving. Small against any metric a graph with a damping
# leaf produces (the point robot's is >= 0.1 I), large enough that an all-zero M_r gives qdd = 0.
DEFAULT_DAMPING = 1e-8


def root_rmp(
    task_map: TaskMap,
    leaf_rmps: Sequence[LeafRMP],
    q: torch.Tensor,
    qd: torch.Tensor,
    *,
    backend: str = "auto",
) -> tuple[torch.Tensor, torch.Tensor]:
    """The root RMP in natural form, before the resolve step.

    :param task_map: ``q (B, d) -> [x_1 (B, m_1), ..., x_L (B, m_L)]``, any batched torch code.
    :param leaf_rmps: L callables ``(x_i (B, m_i), xd_i (B, m_i)) -> (M_i (B, m_i, m_i), f_i (B, m_i))``.
    :param q: configuration, ``(B, d)``.
    :param qd: configuration velocity, ``(B, d)``.
    :param backend: ``"auto"`` (:func:`auto_backend`) or one of :data:`BACKENDS`.
    :return: ``M_r (B, d, d)`` and ``f_r (B, d)``.
    """
    if backend != "auto" and backend not in BACKENDS:
        raise ValueError(f"backend must be 'auto' or one of {sorted(BACKENDS)}, got {backend!r}")
    check_state(q, qd)
    if backend == "auto":
        backend = auto_backend(q.shape[0])
    if len(leaf_rmps) == 0:
        raise ValueError("leaf_rmps must hold at least one leaf RMP, got an empty sequence")
    return BACKENDS[backend](task_map, leaf_rmps, q, qd)


def resolve(metric: torch.Tensor, force: torch.Tensor, *, damping: float = DEFAULT_DAMPING) -> torch.Tensor:
    """Resolve a natural-form RMP to its acceleration: ``(M + damping I)^{-1} f``.

    This damped solve stands in for the paper's pseudo-inverse ``M^† f``. For the metrics RMP²
    produces, ``f`` lies in the range of ``M``, so as ``damping -> 0`` it converges to ``M^† f``;
    unlike ``torch.linalg.pinv`` it stays finite and differentiable when ``M`` is singular or has
    repeated eigenvalues (the backward of an eigendecomposition divides by eigenvalue gaps).

    A sample whose damped metric is singular to working precision (a barrier metric of 1e10 next
    to damping of 0.1 is, in float32: its round-off alone is ~1e3) would make the whole batch's
    solve raise; such a sample is solved with the damping raised by ``d * eps * max_i M_ii``
    (``eps`` the dtype's machine epsilon), the size of that round-off, and every other sample is
    left exactly as it was. Finding those samples costs one more ``d x d`` factorisation, without
    gradients.

    :param metric: ``M (B, d, d)``, symmetric positive semi-definite.
    :param force: ``f (B, d)``.
    :param damping: absolute Tikhonov damping, ``>= 0``.
    :return: acceleration ``(B, d)``.
    """
    if damping < 0:
        raise ValueError(f"damping must be >= 0, got {damping}")
    dim = metric.shape[-1]
    eye = torch.eye(dim, dtype=metric.dtype, device=metric.device)
    rhs = force.unsqueeze(-1)
    with torch.no_grad():
        trial, info = torch.linalg.solve_ex(metric + damping * eye, rhs)
        failed = (info != 0) | ~torch.isfinite(trial).all(dim=(-2, -1))  # (B,)
        scale = metric.diagonal(dim1=-2, dim2=-1).amax(dim=-1).clamp(min=0.0)
        regulariser = damping + torch.where(failed, dim * torch.finfo(metric.dtype).eps * scale, 0.0)
    return torch.linalg.solve(metric + regulariser[:, None, None] * eye, rhs).squeeze(-1)


def rmp2(
    task_map: TaskMap,
    leaf_rmps: Sequence[LeafRMP],
    q: torch.Tensor,
    qd: torch.Tensor,
    *,
    backend: str = "auto",
    damping: float = DEFAULT_DAMPING,
) -> torch.Tensor:
    """The RMPflow policy computed by RMP² (paper Algorithm 1): ``qdd = M_r^† f_r``.

    Jacobians, curvature terms and leaf RMPs are evaluated at the current state and are constants
    of the least-squares problem (paper Eq. 2), yet the result is differentiable with respect to
    every parameter used in ``task_map`` and ``leaf_rmps`` (and to ``qd``). It keeps the dtype and
    device of ``q`` and works under ``torch.no_grad()``, where it builds no graph for its caller.

    :param task_map: ``q (B, d) -> [x_1 (B, m_1), ..., x_L (B, m_L)]``; any DAG of batched torch ops.
        Sample ``b`` of each output may depend on sample ``b`` of ``q`` only.
    :param leaf_rmps: L callables ``(x_i (B, m_i), xd_i (B, m_i)) -> (M_i (B, m_i, m_i), f_i (B, m_i))``.
    :param q: configuration, ``(B, d)``.
    :param qd: configuration velocity, ``(B, d)``.
    :param backend: ``"auto"`` (the faster eager backend for the batch size, :func:`auto_backend`),
        ``"reverse"`` (paper), ``"forward"`` (compilable) or ``"direct"`` (reference).
    :param damping: Tikhonov damping of the resolve step, see :func:`resolve`.
    :return: root acceleration ``qdd (B, d)``.
    """
    metric, force = root_rmp(task_map, leaf_rmps, q, qd, backend=backend)
    return resolve(metric, force, damping=damping)
