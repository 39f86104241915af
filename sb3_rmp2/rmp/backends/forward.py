"""RMP² by forward-mode automatic differentiation, written so that ``torch.compile`` can compile it."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence

import torch
from torch.func import jvp, vmap

from sb3_rmp2.rmp.backends.assemble import pullback_explicit
from sb3_rmp2.rmp.backends.composite_norms import CompositeNorms
from sb3_rmp2.rmp.contract import LeafRMP, TaskMap, check_task_map_outputs, evaluate_leaves

__all__ = ["forward_root_rmp"]


def composite_norms() -> contextlib.AbstractContextManager:
    """:class:`CompositeNorms` in eager mode; under ``torch.compile`` (which decomposes norms into
    elementary ops itself) nothing, so the compiled graph is traced as written."""
    return contextlib.nullcontext() if torch.compiler.is_compiling() else CompositeNorms()


def forward_root_rmp(
    task_map: TaskMap, leaf_rmps: Sequence[LeafRMP], q: torch.Tensor, qd: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Root RMP ``(M_r (B, d, d), f_r (B, d))`` from forward-mode Jacobians.

    Leaf velocities and curvatures come from a jvp of a jvp (``Jdot qd = d(J qd)/dq qd``), the
    Jacobians from ``d`` jvps along the basis vectors, vectorised with ``vmap``. No backward pass
    is taken, which is what ``torch.compile`` needs; the results remain differentiable by ordinary
    autograd with respect to parameters. Norms in the task map are evaluated by
    :class:`~sb3_rmp2.rmp.backends.composite_norms.CompositeNorms` (torch's fused norm kernels fail
    under this nesting when parameters need gradients).
    """
    batch, dim = q.shape
    n_leaves = len(leaf_rmps)
    # A fresh tensor, not a view of the caller's (e.g. a slice of an observation): under
    # torch.compile, forward-mode AD of a view with a differently laid out tangent trips an assert.
    q, qd = q.clone(), qd.clone()

    def leaves(configuration: torch.Tensor) -> tuple[torch.Tensor, ...]:
        with composite_norms():
            return tuple(check_task_map_outputs(task_map(configuration), configuration, n_leaves))

    def leaves_and_velocities(configuration: torch.Tensor):
        return jvp(leaves, (configuration,), (qd,))

    (xs, xds), (_, curvatures) = jvp(leaves_and_velocities, (q,), (qd,))

    def jacobian_column(direction: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return jvp(leaves, (q,), (direction,))[1]

    basis = torch.eye(dim, dtype=q.dtype, device=q.device).unsqueeze(1).expand(dim, batch, dim)
    columns = vmap(jacobian_column)(basis)  # each (d, B, m_i)
    jacobians = [column.permute(1, 2, 0) for column in columns]  # each (B, m_i, d)
    metrics, forces = evaluate_leaves(leaf_rmps, xs, xds)
    return pullback_explicit(jacobians, metrics, forces, curvatures)
