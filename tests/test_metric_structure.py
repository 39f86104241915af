"""Leaves that declare a diagonal metric (``diagonal_rmp``): the same RMP as their dense form, and
backends that use the structure give the dense result to round-off, in values and gradients."""

from __future__ import annotations

import pytest
import torch

from sb3_rmp2 import CollisionBarrier, Damping, VelocityCap, rmp2, root_rmp
from sb3_rmp2.rmp.contract import evaluate_leaves
from sb3_rmp2.rmp.rmps import MaskedRMP
from tests.arm_fixtures import ArmProblem, arm_state

DIAGONAL_LEAVES = {
    "barrier": CollisionBarrier(),
    "barrier, lookahead and coasting": CollisionBarrier(lookahead=0.05, coast_when_leaving=True),
    "damping": Damping(mass=0.3, gain=2.0),
    "velocity cap": VelocityCap(max_speed=1.0, soft_speed=0.5),
}


def leaf_states(dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """Distances from inside an obstacle to far away, approaching and leaving fast and slowly."""
    z = torch.tensor([[-0.1, 0.0, 1e-6, 0.05, 0.5, 3.0], [2.0, 0.2, 1e-3, 1e-9, 10.0, 0.7]], dtype=dtype)
    zd = torch.tensor([[-1e4, -2.0, -1e-3, 0.0, 0.4, 5.0], [1.2, -0.9, 3.0, -50.0, 0.0, -0.2]], dtype=dtype)
    return z, zd


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("name", list(DIAGONAL_LEAVES))
def test_a_diagonal_leaf_is_its_dense_rmp(name, dtype):
    leaf = DIAGONAL_LEAVES[name]
    z, zd = leaf_states(dtype)
    dense_metric, dense_force = leaf(z, zd)
    diagonal, force = leaf.diagonal_rmp(z, zd)
    assert diagonal.shape == z.shape and diagonal.dtype == dtype
    assert torch.isfinite(diagonal).all() and torch.isfinite(force).all()
    assert torch.equal(torch.diag_embed(diagonal), dense_metric) and torch.equal(force, dense_force)


def test_a_masked_diagonal_leaf_stays_diagonal_and_masks_both_forms():
    z, zd = leaf_states(torch.float64)
    active = torch.tensor([[True, False, True, True, False, True], [False, True, True, False, True, True]])
    masked = MaskedRMP(CollisionBarrier(), active)
    diagonal, force = masked.diagonal_rmp(z, zd)
    dense_metric, dense_force = masked(z, zd)
    assert torch.equal(torch.diag_embed(diagonal), dense_metric) and torch.equal(force, dense_force)
    assert (diagonal[~active] == 0).all() and (force[~active] == 0).all() and (diagonal[active] > 0).all()
    assert not hasattr(MaskedRMP(lambda x, xd: (torch.diag_embed(x), x), active), "diagonal_rmp")


def test_evaluate_leaves_returns_diagonals_only_where_asked():
    z, zd = leaf_states(torch.float64)
    leaves = [CollisionBarrier(), lambda x, xd: CollisionBarrier()(x, xd)]  # the second hides its structure
    structured, _ = evaluate_leaves(leaves, [z, z], [zd, zd])
    dense, _ = evaluate_leaves(leaves, [z, z], [zd, zd], structured=False)
    assert [m.shape for m in structured] == [(2, 6), (2, 6, 6)]
    assert [m.shape for m in dense] == [(2, 6, 6), (2, 6, 6)]


def test_a_diagonal_of_the_wrong_shape_is_refused_with_the_leaf_named():
    class Wrong:
        def __call__(self, x, xd):
            return torch.diag_embed(torch.ones_like(x)), x

        def diagonal_rmp(self, x, xd):
            return torch.ones(x.shape[0], x.shape[1] + 1), x

    q, qd = torch.zeros(2, 3), torch.ones(2, 3)
    with pytest.raises(ValueError, match=r"leaf_rmps\[1\] must return the diagonal of M of shape \(2, 3\), got \(2, 4\)"):
        rmp2(lambda q: [q, q], [Damping(), Wrong()], q, qd)


def hide_structure(leaves: list) -> list:
    """The same leaves as plain callables: every backend then sees dense metrics."""
    return [lambda x, xd, leaf=leaf: leaf(x, xd) for leaf in leaves]


@pytest.mark.parametrize("backend", ["reverse", "forward"])
def test_structured_root_rmp_equals_the_dense_one(backend):
    torch.manual_seed(0)
    arm = ArmProblem()
    q, qd = arm_state(5)
    metric, force = root_rmp(arm.task_map, arm.leaf_rmps(), q, qd, backend=backend)
    dense_metric, dense_force = root_rmp(arm.task_map, hide_structure(arm.leaf_rmps()), q, qd, backend=backend)
    torch.testing.assert_close(metric, dense_metric, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(force, dense_force, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("backend", ["reverse", "forward"])
def test_structured_gradients_equal_the_dense_direct_ones(backend):
    """Gradients of the solve to every parameter (the learned RMP's weights, the link lengths)."""
    torch.manual_seed(0)
    arm = ArmProblem()
    q, qd = arm_state(4)
    weights = torch.randn(4, 3, dtype=torch.float64)
    parameters = list(arm.parameters())

    def gradients(leaves, backend):
        loss = (rmp2(arm.task_map, leaves, q, qd, backend=backend) * weights).sum()
        return torch.autograd.grad(loss, parameters)

    structured = gradients(arm.leaf_rmps(), backend)
    dense = gradients(hide_structure(arm.leaf_rmps()), "direct")
    assert len(structured) == len(parameters) >= 5
    for actual, expected in zip(structured, dense, strict=True):
        assert expected.abs().max() > 0
        torch.testing.assert_close(actual, expected, rtol=1e-9, atol=1e-9)
