"""The Direct algorithm (paper Algorithm 4): explicit Jacobians, one backward pass per row.

Its cost grows with the total leaf dimension; it is the plain-autograd reference the fast
backends are checked against.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from sb3_rmp2.rmp.backends.assemble import pullback_explicit
from sb3_rmp2.rmp.backends.reverse import gradient_or_zeros
from sb3_rmp2.rmp.contract import LeafRMP, TaskMap, check_task_map_outputs, evaluate_leaves

__all__ = ["direct_root_rmp", "explicit_jacobian"]


def explicit_jacobian(outputs: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
    """Per-sample Jacobian ``d outputs_b / d inputs_b``: ``(B, m)`` and ``(B, d)`` give ``(B, m, d)``.

    Row ``j`` is the gradient of ``outputs[:, j].sum()``; summing over the batch is exact because
    sample ``b`` depends on sample ``b`` alone. The graph is kept for further derivatives.
    """
    rows = [gradient_or_zeros(outputs[:, j].sum(), inputs, create_graph=True) for j in range(outputs.shape[1])]
    return torch.stack(rows, dim=1)


def direct_root_rmp(
    task_map: TaskMap, leaf_rmps: Sequence[LeafRMP], q: torch.Tensor, qd: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Root RMP ``(M_r (B, d, d), f_r (B, d))`` by Algorithm 4."""
    keep_graph = torch.is_grad_enabled()
    with torch.enable_grad():
        q_state = q.detach().requires_grad_()
        xs = check_task_map_outputs(task_map(q_state), q, len(leaf_rmps))
        jacobians = [explicit_jacobian(x, q_state) for x in xs]
        xds = [torch.einsum("bmd,bd->bm", jacobian, qd) for jacobian in jacobians]
        curvatures = [torch.einsum("bmd,bd->bm", explicit_jacobian(xd, q_state), qd) for xd in xds]
        # Dense metrics: the reference does not use the structure the fast backends exploit.
        metrics, forces = evaluate_leaves(leaf_rmps, xs, xds, structured=False)
        root_metric, root_force = pullback_explicit(jacobians, metrics, forces, curvatures)
    if not keep_graph:
        root_metric, root_force = root_metric.detach(), root_force.detach()
    return root_metric, root_force
