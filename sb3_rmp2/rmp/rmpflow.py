"""RMPflow by message passing on an explicit RMP-tree (paper Appendix A, Algorithm 2).

A reference for tests and the benchmark, not a training path: it computes values, and its edge
Jacobians are taken at detached parent states, so gradients reach leaf-RMP parameters but not
parameters of the edge maps. A DAG task map is written as a tree by a meta node that stacks the
shared coordinates (paper Appendix C.2).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from sb3_rmp2.rmp.backends.direct import explicit_jacobian
from sb3_rmp2.rmp.contract import LeafRMP, check_leaf_outputs, check_state
from sb3_rmp2.rmp.solver import DEFAULT_DAMPING, resolve

__all__ = ["RMPNode", "rmpflow", "rmpflow_root_rmp"]

EdgeMap = Callable[[torch.Tensor], torch.Tensor]
"""``x_parent (B, n) -> x_child (B, m)``."""


@dataclass(eq=False)
class RMPNode:
    """A node of an RMP-tree: the edge map from its parent, its children, or a leaf RMP.

    The root has no map. A node with an ``rmp`` is a leaf and has no children.
    """

    name: str
    edge_map: EdgeMap | None = None
    rmp: LeafRMP | None = None
    children: list[RMPNode] = field(default_factory=list)
    # Message-passing state, filled by rmpflow_root_rmp.
    position: torch.Tensor | None = field(default=None, repr=False)
    velocity: torch.Tensor | None = field(default=None, repr=False)
    metric: torch.Tensor | None = field(default=None, repr=False)
    force: torch.Tensor | None = field(default=None, repr=False)

    def add_child(self, name: str, edge_map: EdgeMap, rmp: LeafRMP | None = None) -> RMPNode:
        """Attach and return a child reached by ``edge_map``; give ``rmp`` to make it a leaf."""
        if self.rmp is not None:
            raise ValueError(f"node {self.name!r} is a leaf (it has an rmp) and cannot have children")
        child = RMPNode(name, edge_map, rmp)
        self.children.append(child)
        return child

    def topologically_sorted(self) -> list[RMPNode]:
        """This node and its descendants, every parent before its children."""
        order, stack = [], [self]
        while stack:
            node = stack.pop()
            order.append(node)
            stack.extend(reversed(node.children))
        return order


def _edge_jacobian_and_curvature(edge_map: EdgeMap, x: torch.Tensor, xd: torch.Tensor):
    """Child state, edge Jacobian ``J (B, m, n)`` and curvature ``Jdot xd (B, m)`` at ``(x, xd)``."""
    with torch.enable_grad():
        x_var = x.detach().requires_grad_()
        y = edge_map(x_var)
        jacobian = explicit_jacobian(y, x_var)
        yd = torch.einsum("bmn,bn->bm", jacobian, xd)
        curvature = torch.einsum("bmn,bn->bm", explicit_jacobian(yd, x_var), xd)
    return y.detach(), yd.detach(), jacobian.detach(), curvature.detach()


def rmpflow_root_rmp(root: RMPNode, q: torch.Tensor, qd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Root RMP ``(M_r (B, d, d), f_r (B, d))`` by pushforward, leaf evaluation and pullback.

    :param root: the tree's root; its coordinates are ``q``.
    :param q: ``(B, d)``. :param qd: ``(B, d)``.
    """
    check_state(q, qd)
    nodes = root.topologically_sorted()
    edges: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}  # id(child) -> (J, Jdot xd)
    root.position, root.velocity = q, qd
    for node in nodes:  # forward pass: pushforward, root to leaves
        for child in node.children:
            child.position, child.velocity, jacobian, curvature = _edge_jacobian_and_curvature(
                child.edge_map, node.position, node.velocity
            )
            edges[id(child)] = (jacobian, curvature)
    for node in nodes:  # leaf RMPs
        if node.rmp is not None:
            node.metric, node.force = node.rmp(node.position, node.velocity)
            check_leaf_outputs(f"leaf {node.name!r}", node.position, node.metric, node.force)
    for node in reversed(nodes):  # backward pass: pullback, leaves to root
        if node.rmp is not None:
            continue
        dim = node.position.shape[1]
        node.metric = q.new_zeros(q.shape[0], dim, dim)
        node.force = q.new_zeros(q.shape[0], dim)
        for child in node.children:
            jacobian, curvature = edges[id(child)]
            node.metric = node.metric + jacobian.transpose(1, 2) @ child.metric @ jacobian
            corrected = child.force - torch.einsum("bmn,bn->bm", child.metric, curvature)
            node.force = node.force + torch.einsum("bmn,bm->bn", jacobian, corrected)
    return root.metric, root.force


def rmpflow(root: RMPNode, q: torch.Tensor, qd: torch.Tensor, *, damping: float = DEFAULT_DAMPING) -> torch.Tensor:
    """The RMPflow policy ``qdd (B, d)`` of an RMP-tree (Algorithm 2), resolved like :func:`sb3_rmp2.rmp2`."""
    metric, force = rmpflow_root_rmp(root, q, qd)
    return resolve(metric, force, damping=damping)
