"""float32 as safe as float64: adversarial states through every backend, norms in forward mode, huge inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import sb3_rmp2
from sb3_rmp2.bench.adversarial import AGREEMENT, graphs, sample_states
from sb3_rmp2.envs.spec import DEFAULT_SPEC
from sb3_rmp2.rmp.rmps import CollisionBarrier, Damping, GoalAttractor
from sb3_rmp2.rmp.taskmaps import distance_to_circles
from sb3_rmp2.robots.point_reach import PointReachGraph

BACKENDS = list(sb3_rmp2.BACKENDS)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", ["inside", "near_centre", "boundary", "coincident", "box"])
@pytest.mark.parametrize("weight_scale", [1.0, 100.0])
def test_float32_and_float64_policies_agree_near_and_inside_obstacles(backend, case, weight_scale):
    observations = sample_states(case, 1000, np.random.default_rng(1))
    graph32, graph64 = graphs(weight_scale, backend, seed=3)
    with torch.no_grad():
        action32 = graph32(torch.as_tensor(observations, dtype=torch.float32))
        action64 = graph64(torch.as_tensor(observations, dtype=torch.float64))
    assert action32.dtype == torch.float32 and torch.isfinite(action32).all() and torch.isfinite(action64).all()
    difference = (action32.double().clamp(-1, 1) - action64.clamp(-1, 1)).abs().max()
    assert difference <= AGREEMENT, f"largest |clip(a32) - clip(a64)| = {difference:.3g}"


def test_without_the_float64_solve_float32_disagrees_which_is_why_it_is_the_default():
    observations = torch.as_tensor(sample_states("boundary", 1000, np.random.default_rng(1)))
    graph32, graph64 = graphs(1.0, "reverse", seed=3, solve_in_float64=False)
    with torch.no_grad():
        difference = (graph32(observations.float()).double().clamp(-1, 1) - graph64(observations).clamp(-1, 1)).abs()
    assert (difference.max(dim=1).values > AGREEMENT).float().mean() > 0.2


@pytest.mark.parametrize("ulps", [0, 1, 3])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_robot_a_few_ulp_from_an_obstacle_centre_gets_a_finite_action(ulps, dtype):
    spec = DEFAULT_SPEC
    observation = torch.zeros(2, spec.size, dtype=dtype)
    centre = torch.tensor([2.5, -1.25], dtype=dtype)
    observation[:, spec.configuration] = centre + ulps * torch.finfo(dtype).eps * 4 * torch.tensor([1.0, 0.0], dtype=dtype)
    observation[:, spec.goal] = torch.tensor([4.0, 4.0], dtype=dtype)
    observation[:, spec.obstacles] = torch.tensor([2.5, -1.25, 1.0, 2.5, -1.25, 1.5, 0.0, 0.0, -1.0], dtype=dtype)
    observation[1, spec.velocity] = torch.tensor([-3.0, 0.5], dtype=dtype)
    for solve_in_float64 in (True, False):
        graph = PointReachGraph(solve_in_float64=solve_in_float64).to(dtype)
        action = graph(observation)
        assert torch.isfinite(action).all(), (solve_in_float64, action)


@pytest.mark.parametrize("backend", BACKENDS)
def test_rmp2_in_float32_never_raises_for_a_metric_singular_to_working_precision(backend):
    centers, radii = torch.tensor([[[2.5, 1.2]]]).expand(64, 1, 2), torch.ones(64, 1)
    goal = torch.tensor([[4.0, 3.0]])
    offsets = torch.logspace(-7, -2, 64).unsqueeze(1) * torch.tensor([[1.0, 0.3]])
    q, qd = centers[:, 0] + offsets, torch.zeros(64, 2)
    task_map = lambda q: [q - goal, distance_to_circles(q, centers, radii), q]  # noqa: E731
    leaves = [GoalAttractor(), CollisionBarrier(), Damping()]
    qdd32 = sb3_rmp2.rmp2(task_map, leaves, q, qd, backend=backend)
    assert qdd32.dtype == torch.float32 and torch.isfinite(qdd32).all()


def test_resolve_changes_nothing_where_the_solve_is_regular():
    torch.manual_seed(0)
    factor = torch.randn(16, 3, 3, dtype=torch.float64)
    metric, force = (
        factor @ factor.transpose(1, 2) + 0.1 * torch.eye(3, dtype=torch.float64),
        torch.randn(16, 3, dtype=torch.float64),
    )
    expected = torch.linalg.solve(metric + sb3_rmp2.rmp.solver.DEFAULT_DAMPING * torch.eye(3, dtype=torch.float64), force)
    torch.testing.assert_close(sb3_rmp2.resolve(metric, force), expected, rtol=0, atol=0)


@pytest.mark.parametrize("norm", ["linalg.norm", "linalg.vector_norm", "Tensor.norm", "torch.norm"])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_forward_backend_takes_torch_norms_with_parameter_gradients(norm, dtype):
    torch.manual_seed(0)
    norms = {
        "linalg.norm": lambda x: torch.linalg.norm(x, dim=-1),
        "linalg.vector_norm": lambda x: torch.linalg.vector_norm(x, dim=-1),
        "Tensor.norm": lambda x: x.norm(dim=-1),
        "torch.norm": lambda x: torch.norm(x, dim=-1),
    }
    scale = torch.nn.Parameter(torch.tensor(1.3, dtype=dtype))
    centers, radii = (3 * torch.randn(5, 2, 2)).to(dtype), torch.ones(5, 2, dtype=dtype)

    def task_map(q):  # the obstacle positions depend on a parameter, through a torch norm
        return [q * scale, norms[norm](q.unsqueeze(1) - scale * centers) - radii, q]

    leaves = [GoalAttractor(), CollisionBarrier(), Damping()]
    q, qd = (3 * torch.randn(5, 2)).to(dtype), torch.randn(5, 2).to(dtype)
    results = {}
    for backend in ("reverse", "forward"):
        qdd = sb3_rmp2.rmp2(task_map, leaves, q, qd, backend=backend)
        (gradient,) = torch.autograd.grad(qdd.square().sum(), [scale])
        results[backend] = (qdd, gradient)
    tolerance = dict(rtol=1e-10, atol=1e-10) if dtype == torch.float64 else dict(rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(results["forward"][0], results["reverse"][0], **tolerance)
    torch.testing.assert_close(results["forward"][1], results["reverse"][1], **tolerance)


def test_composite_norms_equal_torch_norms_and_leave_matrix_norms_alone():
    from sb3_rmp2.rmp.backends.composite_norms import CompositeNorms

    x = torch.randn(4, 3, 5, dtype=torch.float64)
    calls = [
        lambda: torch.linalg.norm(x, dim=-1),
        lambda: torch.linalg.norm(x, ord=1, dim=1, keepdim=True),
        lambda: torch.linalg.norm(x),
        lambda: torch.linalg.norm(x, dim=(1, 2)),
        lambda: torch.linalg.norm(x, ord="nuc", dim=(1, 2)),
        lambda: torch.linalg.vector_norm(x, ord=float("inf"), dim=2),
        lambda: torch.linalg.vector_norm(x, ord=3.0),
        lambda: x.norm(p=1, dim=0),
        lambda: torch.norm(x, dim=2),
        lambda: x.norm(),
    ]
    for call in calls:
        expected = call()
        with CompositeNorms():
            actual = call()
        torch.testing.assert_close(actual, expected)


def test_huge_observations_are_refused_with_a_clear_error_and_below_the_limit_the_action_is_finite():
    graph = PointReachGraph()
    observation = torch.as_tensor(sample_states("box", 3, np.random.default_rng(0)), dtype=torch.float32)
    observation[1, DEFAULT_SPEC.velocity] = 1e19
    with pytest.raises(ValueError, match=r"max_observation=1e\+06; rows \[1\]"):
        graph(observation)
    observation[1, DEFAULT_SPEC.velocity] = 0.99e6
    assert torch.isfinite(graph(observation)).all()
