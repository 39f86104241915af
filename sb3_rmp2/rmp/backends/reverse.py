"""The paper's backend: RMP² by reverse accumulation (Algorithm 1 with Algorithm 3's jvp)."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from sb3_rmp2.rmp.contract import LeafRMP, TaskMap, check_task_map_outputs, evaluate_leaves, metric_vector_product

__all__ = ["gradient_or_zeros", "reverse_jvp", "reverse_root_rmp"]


def gradient_or_zeros(output: torch.Tensor, inputs: torch.Tensor, *, create_graph: bool) -> torch.Tensor:
    """``d output / d inputs`` for a scalar ``output``; zeros where ``output`` does not depend on it."""
    if not output.requires_grad:
        return torch.zeros_like(inputs)
    (gradient,) = torch.autograd.grad(output, inputs, create_graph=create_graph, retain_graph=True, allow_unused=True)
    return torch.zeros_like(inputs) if gradient is None else gradient


def reverse_jvp(
    outputs: Sequence[torch.Tensor], inputs: torch.Tensor, tangent: torch.Tensor, *, create_graph: bool
) -> list[torch.Tensor]:
    """Jacobian-vector products ``(d y_i / d x) v`` of all outputs by two backward passes (Algorithm 3).

    One backward pass of ``sum_i lambda_i^T y_i`` gives ``z = sum_i J_i^T lambda_i``; the second,
    of ``z^T v`` with respect to the dummy ``lambda_i``, gives every ``J_i v`` at once.

    :param outputs: ``y_i (B, m_i)``, functions of ``inputs`` through the autograd graph.
    :param inputs: ``x (B, d)``, a tensor that requires grad.
    :param tangent: ``v (B, d)``.
    :param create_graph: keep the result differentiable (for higher derivatives and parameters).
    :return: ``[J_i v (B, m_i)]``.
    """
    dependent = [index for index, y in enumerate(outputs) if y.requires_grad]
    products = [torch.zeros_like(y) for y in outputs]
    if not dependent:
        return products
    # The value of lambda is irrelevant (z is linear in it); zeros keep the first pass cheap.
    dummies = [torch.zeros_like(outputs[index], requires_grad=True) for index in dependent]
    weighted = sum((dummy * outputs[index]).sum() for dummy, index in zip(dummies, dependent, strict=True))
    summed_vjp = gradient_or_zeros(weighted, inputs, create_graph=True)
    if not summed_vjp.requires_grad:
        return products
    second = torch.autograd.grad(
        (summed_vjp * tangent).sum(), dummies, create_graph=create_graph, retain_graph=True, allow_unused=True
    )
    for index, product in zip(dependent, second, strict=True):
        if product is not None:
            products[index] = product
    return products


def reverse_root_rmp(
    task_map: TaskMap, leaf_rmps: Sequence[LeafRMP], q: torch.Tensor, qd: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Root RMP ``(M_r (B, d, d), f_r (B, d))`` by Algorithm 1.

    The task map is evaluated on three copies of ``q``, each a fresh autograd leaf:
    ``q_state`` gives the leaf states, curvatures and leaf RMPs; ``q_jac`` and its mirror
    ``q_mirror`` give the Jacobians through ``M_r = jacobian(gradient(v, q_jac), q_mirror)``.
    Keeping ``q_state`` apart from ``q_jac`` is what makes the leaf RMPs constants of Eq. (2)
    while they stay differentiable with respect to parameters.
    """
    keep_graph = torch.is_grad_enabled()
    n_leaves = len(leaf_rmps)
    with torch.enable_grad():
        q_state = q.detach().requires_grad_()
        xs = check_task_map_outputs(task_map(q_state), q, n_leaves)
        xds = reverse_jvp(xs, q_state, qd, create_graph=True)  # leaf velocities J_i qd
        curvatures = reverse_jvp(xds, q_state, qd, create_graph=keep_graph)  # Jdot_i qd
        if keep_graph:
            metrics, forces = evaluate_leaves(leaf_rmps, xs, xds)
        else:
            # Rollouts: the leaf RMPs are plain values, so evaluate them without building a graph.
            with torch.no_grad():
                metrics, forces = evaluate_leaves(leaf_rmps, [x.detach() for x in xs], [xd.detach() for xd in xds])

        q_jac = q.detach().requires_grad_()
        q_mirror = q.detach().requires_grad_()
        xs_jac = check_task_map_outputs(task_map(q_jac), q, n_leaves)
        xs_mirror = check_task_map_outputs(task_map(q_mirror), q, n_leaves)
        metric_product = sum(
            (x * metric_vector_product(metric, x_m)).sum() for x, metric, x_m in zip(xs_jac, metrics, xs_mirror, strict=True)
        )
        force_product = sum(
            (x * (force - metric_vector_product(metric, c))).sum()
            for x, metric, force, c in zip(xs_jac, metrics, forces, curvatures, strict=True)
        )
        pulled_metric = gradient_or_zeros(metric_product, q_jac, create_graph=True)  # sum J^T M x'
        root_force = gradient_or_zeros(force_product, q_jac, create_graph=keep_graph)
        rows = [gradient_or_zeros(pulled_metric[:, k].sum(), q_mirror, create_graph=keep_graph) for k in range(q.shape[1])]
        root_metric = torch.stack(rows, dim=1)
    if not keep_graph:
        root_metric, root_force = root_metric.detach(), root_force.detach()
    return root_metric, root_force
