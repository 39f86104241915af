"""rmp2() against the Direct algorithm and message-passing RMPflow, on DAG task maps."""

from __future__ import annotations

import pytest
import torch

from sb3_rmp2 import BACKENDS, Damping, LearnedGoalRMP, resolve, rmp2, rmpflow, root_rmp
from sb3_rmp2.rmp.rmpflow import rmpflow_root_rmp
from tests.arm_fixtures import ArmProblem, arm_state

FAST_BACKENDS = ["reverse", "forward"]


def assert_relative_close(actual: torch.Tensor, expected: torch.Tensor, rtol: float) -> None:
    scale = expected.abs().max().clamp(min=1.0)
    error = (actual - expected).abs().max() / scale
    assert error <= rtol, f"relative error {error:.3e} > {rtol:.1e}"


@pytest.fixture
def arm() -> ArmProblem:
    torch.manual_seed(0)
    return ArmProblem()


@pytest.mark.parametrize("backend", list(BACKENDS))
@pytest.mark.parametrize("batch", [1, 7])
def test_backends_equal_direct_and_rmpflow(arm, backend, batch):
    q, qd = arm_state(batch)
    metric, force = root_rmp(arm.task_map, arm.leaf_rmps(), q, qd, backend=backend)
    direct_metric, direct_force = root_rmp(arm.task_map, arm.leaf_rmps(), q, qd, backend="direct")
    tree_metric, tree_force = rmpflow_root_rmp(arm.tree(batch), q, qd)
    for expected_metric, expected_force in ((direct_metric, direct_force), (tree_metric, tree_force)):
        assert_relative_close(metric, expected_metric, 1e-9)
        assert_relative_close(force, expected_force, 1e-9)
    qdd = rmp2(arm.task_map, arm.leaf_rmps(), q, qd, backend=backend)
    assert_relative_close(qdd, rmpflow(arm.tree(batch), q, qd), 1e-9)
    assert qdd.shape == (batch, 3)


def test_leaf_rmps_depend_on_state(arm):
    """Guard the comparison above: the metrics it compares change with the state."""
    q, qd = arm_state(2)
    metric_a, _ = root_rmp(arm.task_map, arm.leaf_rmps(), q, qd)
    metric_b, _ = root_rmp(arm.task_map, arm.leaf_rmps(), q, 2 * qd)
    metric_c, _ = root_rmp(arm.task_map, arm.leaf_rmps(), q + 0.1, qd)
    assert (metric_a - metric_b).abs().max() > 1e-6
    assert (metric_a - metric_c).abs().max() > 1e-6


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_batched_equals_per_sample(arm, backend):
    q, qd = arm_state(5)
    batched = rmp2(arm.task_map, arm.leaf_rmps(), q, qd, backend=backend)
    single = torch.cat([rmp2(arm.task_map, arm.leaf_rmps(), q[i : i + 1], qd[i : i + 1], backend=backend) for i in range(5)])
    assert_relative_close(batched, single, 1e-12)


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_float32_keeps_dtype_and_matches_float64(backend):
    torch.manual_seed(0)
    arm64 = ArmProblem(torch.float64)
    arm32 = ArmProblem(torch.float32)
    arm32.load_state_dict({k: v.float() for k, v in arm64.state_dict().items()})
    q, qd = arm_state(4)
    qdd64 = rmp2(arm64.task_map, arm64.leaf_rmps(), q, qd, backend=backend)
    qdd32 = rmp2(arm32.task_map, arm32.leaf_rmps(), q.float(), qd.float(), backend=backend)
    assert qdd32.dtype == torch.float32
    # Round-off of a solve is bounded by the condition number times the unit round-off; these
    # states' root metrics have condition numbers up to ~6,000 (float32's eps 1.2e-7: bound ~7e-4).
    # A fixed 1e-4 failed on another CPU (1.13e-4, an AMD EPYC), inside this bound.
    metric, _ = root_rmp(arm64.task_map, arm64.leaf_rmps(), q, qd, backend=backend)
    bound = float(torch.linalg.cond(metric.detach()).max()) * torch.finfo(torch.float32).eps
    assert bound < 1e-3  # the check stays a check: these states are not ill-conditioned
    assert_relative_close(qdd32.double(), qdd64, bound)


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_no_grad_builds_no_graph_and_gives_same_values(arm, backend):
    q, qd = arm_state(3)
    with_grad = rmp2(arm.task_map, arm.leaf_rmps(), q, qd, backend=backend)
    assert with_grad.requires_grad
    with torch.no_grad():
        without_grad = rmp2(arm.task_map, arm.leaf_rmps(), q, qd, backend=backend)
    assert not without_grad.requires_grad
    assert_relative_close(without_grad, with_grad.detach(), 1e-12)


def _central_difference(function, parameter: torch.Tensor, index: tuple, step: float = 1e-6) -> float:
    with torch.no_grad():
        original = parameter[index].item()
        parameter[index] = original + step
        plus = function().item()
        parameter[index] = original - step
        minus = function().item()
        parameter[index] = original
    return (plus - minus) / (2 * step)


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_gradients_match_central_differences(arm, backend):
    q, qd = arm_state(3)
    weights = torch.randn(3, 3, dtype=torch.float64)

    def objective():
        return (rmp2(arm.task_map, arm.leaf_rmps(), q, qd, backend=backend) * weights).sum()

    value = objective()
    learned_weight = arm.learned.metric_net[0].weight
    acceleration_weight = arm.learned.acceleration_net[2].weight
    gradients = torch.autograd.grad(value, [learned_weight, acceleration_weight, arm.link_lengths])
    checks = [(learned_weight, gradients[0], (3, 1)), (acceleration_weight, gradients[1], (1, 5))]
    checks += [(arm.link_lengths, gradients[2], (i,)) for i in range(3)]
    for parameter, gradient, index in checks:
        numeric = _central_difference(objective, parameter, index)
        assert abs(gradient[index].item() - numeric) <= 1e-6 * max(1.0, abs(numeric)), (index, gradient[index], numeric)
    assert gradients[2].abs().max() > 0, "the task-map parameter must receive a gradient"


def test_reverse_supports_second_derivatives(arm):
    """Hessian-vector products w.r.t. parameters (what a Fisher-vector product needs) are finite and non-zero."""
    q, qd = arm_state(2)
    params = list(arm.learned.parameters())
    qdd = rmp2(arm.task_map, arm.leaf_rmps(), q, qd, backend="reverse")
    gradients = torch.autograd.grad((qdd**2).sum(), params, create_graph=True)
    direction = [torch.randn_like(p) for p in params]
    hvp = torch.autograd.grad(sum((g * v).sum() for g, v in zip(gradients, direction, strict=True)), params)
    flat = torch.cat([h.flatten() for h in hvp])
    assert torch.isfinite(flat).all() and flat.abs().max() > 0


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_leaves_linear_or_constant_in_q(backend):
    """A linear leaf (curvature independent of q) and a constant leaf (no Jacobian at all)."""
    matrix = torch.tensor([[1.0, 2.0], [0.5, -1.0], [0.0, 3.0]], dtype=torch.float64)
    constant = torch.ones(4, 2, dtype=torch.float64)

    def task_map(q):
        return [q @ matrix.T, constant, q]

    leaves = [Damping(mass=2.0, gain=3.0), Damping(mass=1.0), Damping(mass=0.1)]
    q = torch.randn(4, 2, dtype=torch.float64)
    qd = torch.randn(4, 2, dtype=torch.float64)
    metric, force = root_rmp(task_map, leaves, q, qd, backend=backend)
    expected_metric = 2.0 * matrix.T @ matrix + 0.1 * torch.eye(2, dtype=torch.float64)
    expected_force = -(2.0 * 3.0) * qd @ matrix.T @ matrix - 0.1 * qd
    assert_relative_close(metric, expected_metric.expand(4, 2, 2), 1e-12)
    assert_relative_close(force, expected_force, 1e-12)


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_singular_root_metric_gives_finite_pinv_solution(backend):
    """One 1-D leaf on a 2-D configuration: M_r has rank 1; the resolve is the minimum-norm solution."""
    direction = torch.tensor([3.0, 4.0], dtype=torch.float64) / 5.0

    def task_map(q):
        return [(q @ direction).unsqueeze(1)]

    q = torch.randn(3, 2, dtype=torch.float64)
    qd = torch.randn(3, 2, dtype=torch.float64)
    qdd = rmp2(task_map, [Damping(mass=1.0)], q, qd, backend=backend)
    assert torch.isfinite(qdd).all()
    expected = -(qd @ direction).unsqueeze(1) * direction  # M^+ f: the component along the leaf
    assert_relative_close(qdd, expected, 1e-6)


def test_resolve_of_zero_metric_is_zero():
    acceleration = resolve(torch.zeros(2, 3, 3), torch.zeros(2, 3))
    assert torch.equal(acceleration, torch.zeros(2, 3))


def test_forward_backend_compiles():
    torch.manual_seed(0)
    learned = LearnedGoalRMP(dim=2, context_dim=0)
    damping = Damping()

    def policy(q, qd):
        return rmp2(lambda x: [torch.sin(x), x], [learned, damping], q, qd, backend="forward")

    q, qd = torch.randn(8, 2), torch.randn(8, 2)
    compiled = torch.compile(policy, fullgraph=True)
    assert_relative_close(compiled(q, qd), policy(q, qd), 1e-5)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (dict(backend="sideways"), ValueError, "backend must be 'auto' or one of"),
        (dict(q=torch.zeros(3)), ValueError, "q must have shape"),
        (dict(qd=torch.zeros(2, 3, dtype=torch.float64)), ValueError, "same shape"),
        (dict(q=torch.zeros(2, 2, dtype=torch.int64)), TypeError, "floating-point"),
        (dict(leaf_rmps=[]), ValueError, "at least one"),
        (dict(leaf_rmps=[Damping(), Damping()]), ValueError, "task_map returned 1 leaves"),
        (dict(leaf_rmps=[lambda x, xd: (x, xd)]), ValueError, r"leaf_rmps\[0\] must return M"),
        (dict(task_map=lambda q: q), TypeError, "sequence of tensors"),
    ],
)
def test_bad_input_raises_clear_error(kwargs, error, message):
    arguments = dict(
        task_map=lambda q: [q],
        leaf_rmps=[Damping()],
        q=torch.zeros(2, 2, dtype=torch.float64),
        qd=torch.zeros(2, 2, dtype=torch.float64),
    )
    backend = kwargs.pop("backend", "reverse")
    arguments.update(kwargs)
    with pytest.raises(error, match=message):
        rmp2(arguments["task_map"], arguments["leaf_rmps"], arguments["q"], arguments["qd"], backend=backend)
