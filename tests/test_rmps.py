"""Leaf RMPs: hand-computed values, symmetric PSD metrics, finite at the edge cases."""

from __future__ import annotations

import math

import pytest
import torch

from sb3_rmp2 import CollisionBarrier, Damping, GoalAttractor, LearnedGoalRMP, MaskedRMP, VelocityCap

f64 = torch.float64


def assert_symmetric_psd(metric: torch.Tensor) -> None:
    assert torch.allclose(metric, metric.transpose(1, 2))
    assert torch.linalg.eigvalsh(metric).min() >= -1e-12 * metric.abs().max().clamp(min=1)


@pytest.mark.parametrize(
    ("z", "zd", "metric", "acceleration"),
    [
        # approaching: m = 0.2 + 2 zd^2 = 2.2, M = 2.2 / 0.5^4, a = 4e-5/(0.25*2.2) + 2*1.2*1/(2.2*0.5)
        (0.5, -1.0, 2.2 / 0.0625, 4e-5 / (0.25 * 2.2) + 2 * 1.2 / 1.1),
        # leaving: m = 0.2, M = 0.2 / 16, a = 4e-5 / (4 * 0.2) + 2 * 0.2 * 1 / (0.2 * 2)
        (2.0, 1.0, 0.2 / 16, 4e-5 / 0.8 + 1.0),
        # at rest: a = 4e-5 / (1 * 0.2)
        (1.0, 0.0, 0.2, 2e-4),
    ],
)
def test_barrier_matches_paper_formula(z, zd, metric, acceleration):
    M, f = CollisionBarrier()(torch.tensor([[z]], dtype=f64), torch.tensor([[zd]], dtype=f64))
    assert M.shape == (1, 1, 1) and f.shape == (1, 1)
    assert M.item() == pytest.approx(metric, rel=1e-12)
    assert (f / M[:, 0]).item() == pytest.approx(acceleration, rel=1e-12)


def test_barrier_is_diagonal_over_independent_distances():
    z = torch.tensor([[0.5, 2.0, 1.0]], dtype=f64)
    zd = torch.tensor([[-1.0, 1.0, 0.0]], dtype=f64)
    M, f = CollisionBarrier()(z, zd)
    assert torch.equal(M, torch.diag_embed(torch.diagonal(M, dim1=1, dim2=2)))
    single = [CollisionBarrier()(z[:, i : i + 1], zd[:, i : i + 1]) for i in range(3)]
    assert torch.allclose(f, torch.cat([s[1] for s in single], dim=1))
    assert_symmetric_psd(M)


@pytest.mark.parametrize(
    "lookahead, coast, length_scale",
    [(0.0, False, 1.0), (0.1, False, 1.0), (0.0, True, 1.0), (0.05, True, 1.0), (0.05, False, 0.1)],
)
@pytest.mark.parametrize("dtype", [torch.float32, f64])
def test_barrier_finite_at_edge_cases(dtype, lookahead, coast, length_scale):
    z = torch.tensor([[0.0], [-0.5], [-5.0], [1e-30], [0.3], [0.3], [0.3]], dtype=dtype)
    zd = torch.tensor([[-1.0], [0.0], [2.0], [-1.0], [1e30], [-1e30], [-math.inf]], dtype=dtype)
    barrier = CollisionBarrier(lookahead=lookahead, coast_when_leaving=coast, length_scale=length_scale)
    M, f = barrier(z, zd)
    assert torch.isfinite(M).all() and torch.isfinite(f).all()
    assert (M <= barrier.max_metric / length_scale**2).all() and (M > 0).all()
    assert (f[:3] > 0).all(), "inside or on the obstacle the barrier pushes outwards"


def test_barrier_clips_metric_near_contact():
    barrier = CollisionBarrier(max_metric=1e6)
    M, _ = barrier(torch.tensor([[1e-3]], dtype=f64), torch.tensor([[-1.0]], dtype=f64))
    assert M.item() == 1e6


def test_barrier_rejects_bad_constants():
    with pytest.raises(ValueError, match="epsilon"):
        CollisionBarrier(epsilon=0.0)
    with pytest.raises(ValueError, match=r"lookahead=-0\.1"):
        CollisionBarrier(lookahead=-0.1)


def test_barrier_with_a_length_scale_is_the_papers_on_scaled_distances_pulled_back():
    s = 0.1
    scaled, paper = CollisionBarrier(length_scale=s, lookahead=0.05), CollisionBarrier(lookahead=0.05)
    z = torch.tensor([[0.1, 0.03, 0.5]], dtype=f64)
    zd = torch.tensor([[-0.2, 0.1, 0.0]], dtype=f64)
    M, f = scaled(z, zd)
    M_unit, f_unit = paper(z / s, zd / s)
    # the pullback through u = z / s: metric J^T M J = M / s^2, force J^T f = f / s
    torch.testing.assert_close(M, M_unit / s**2, rtol=1e-12, atol=0)
    torch.testing.assert_close(f, f_unit / s, rtol=1e-12, atol=0)
    # 10 cm away, at rest: 0.2 / 1^4 / 0.01 = 20 instead of the paper's 0.2 / 0.1^4 = 2,000
    at_rest = scaled(torch.tensor([[0.1]], dtype=f64), torch.tensor([[0.0]], dtype=f64))[0]
    torch.testing.assert_close(at_rest, torch.tensor([[[20.0]]], dtype=f64), rtol=1e-12, atol=0)
    unit = CollisionBarrier(length_scale=1.0)
    for got, want in zip(unit(z, zd), CollisionBarrier()(z, zd), strict=True):
        assert torch.equal(got, want)


@pytest.mark.parametrize("length_scale", [0.0, -0.1, math.inf, math.nan, "0.1"])
def test_barrier_rejects_a_length_scale_that_is_not_a_positive_number(length_scale):
    with pytest.raises(ValueError, match="length_scale > 0"):
        CollisionBarrier(length_scale=length_scale)


def test_barrier_with_lookahead_reads_the_clearance_left_after_it_when_approaching():
    paper, ahead = CollisionBarrier(), CollisionBarrier(lookahead=0.1)
    approaching = torch.tensor([[-2.0]], dtype=f64)
    # 0.5 m away at 2 m/s towards the obstacle: as the paper's barrier 0.3 m away.
    got_ahead, got_paper = (
        ahead(torch.tensor([[0.5]], dtype=f64), approaching),
        paper(torch.tensor([[0.3]], dtype=f64), approaching),
    )
    for got, want in zip(got_ahead, got_paper, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-12, atol=0)
    # Leaving or at rest: the paper's barrier.
    for zd in (0.0, 1.5):
        z, rate = torch.tensor([[0.5]], dtype=f64), torch.tensor([[zd]], dtype=f64)
        for got, want in zip(ahead(z, rate), paper(z, rate), strict=True):
            assert torch.equal(got, want)
    # Approaching faster than the clearance allows in one lookahead: the strongest push it has.
    M, f = ahead(torch.tensor([[0.5]], dtype=f64), torch.tensor([[-11.0]], dtype=f64))
    assert M.item() == ahead.max_metric and f.item() > 0


def test_barrier_coasting_when_leaving_keeps_the_approach_and_drops_the_leaving_push():
    paper, coast = CollisionBarrier(), CollisionBarrier(coast_when_leaving=True)
    z = torch.tensor([[0.3], [0.3], [0.1]], dtype=f64)
    approaching = torch.tensor([[-2.0], [0.0], [-0.5]], dtype=f64)
    for got, want in zip(coast(z, approaching), paper(z, approaching), strict=True):
        assert torch.equal(got, want)
    # Leaving at 2 m/s, 0.1 m away: the paper pushes with 2 zd^2 / z = 80 m/s^2 on top of the
    # potential's 4 alpha / (z^2 epsilon); coasting leaves only the potential.
    z, leaving = torch.tensor([[0.1]], dtype=f64), torch.tensor([[2.0]], dtype=f64)
    (M_paper, f_paper), (M_coast, f_coast) = paper(z, leaving), coast(z, leaving)
    assert torch.equal(M_coast, M_paper)
    potential = 4 * 1e-5 / (0.1**2 * 0.2)
    torch.testing.assert_close(f_coast / M_coast[:, 0], torch.tensor([[potential]], dtype=f64), rtol=1e-12, atol=0)
    torch.testing.assert_close(f_paper / M_paper[:, 0], torch.tensor([[potential + 80.0]], dtype=f64), rtol=1e-12, atol=0)


@pytest.mark.parametrize("coast, fastest_above, fastest_below", [(False, 5.0, math.inf), (True, 0.0, 0.5)])
def test_paper_barrier_launches_a_robot_that_leaves_slowly_and_coasting_does_not(coast, fastest_above, fastest_below):
    """One distance coordinate, the paper's barrier and damping resolved together (qdd = sum f /
    sum M), explicit Euler at the env's 0.1 s: leaving at 0.3 m/s from 0.07 m off the surface."""
    barrier, damping = CollisionBarrier(coast_when_leaving=coast), Damping()
    z, zd = torch.tensor([[0.07]], dtype=f64), torch.tensor([[0.3]], dtype=f64)
    fastest = 0.0
    for _ in range(20):
        (M_b, f_b), (M_d, f_d) = barrier(z, zd), damping(z, zd)
        zdd = (f_b + f_d) / (M_b[:, 0] + M_d[:, 0])
        z, zd = z + zd * 0.1, zd + zdd * 0.1
        fastest = max(fastest, zd.item())
    assert fastest_above < fastest < fastest_below, f"fastest leaving speed {fastest:.2f} m/s"


def test_damping_values():
    M, f = Damping(mass=0.1, gain=1.0)(torch.zeros(2, 3, dtype=f64), torch.tensor([[1.0, -2.0, 0.5]] * 2, dtype=f64))
    assert torch.equal(M, 0.1 * torch.eye(3, dtype=f64).expand(2, 3, 3))
    assert torch.allclose(f / 0.1, -torch.tensor([[1.0, -2.0, 0.5]] * 2, dtype=f64))


def test_velocity_cap_values():
    """max 1, soft 0.6, mass 2, gain 5: at xd = 0.8 the excess is 0.2, s = 0.5, M = 0.5, a = -1."""
    cap = VelocityCap(max_speed=1.0, soft_speed=0.6, mass=2.0, gain=5.0)
    xd = torch.tensor([[0.8, -0.8, 0.3, 0.0, 1.0]], dtype=f64)
    metric, force = cap(torch.zeros_like(xd), xd)
    torch.testing.assert_close(torch.diagonal(metric, dim1=1, dim2=2), torch.tensor([[0.5, 0.5, 0.0, 0.0, 2.0]], dtype=f64))
    # f = M a with a = -gain sign(xd) excess: brakes both directions, nothing below the soft speed.
    torch.testing.assert_close(force, torch.tensor([[-0.5, 0.5, 0.0, 0.0, -4.0]], dtype=f64))
    assert_symmetric_psd(metric)


def test_velocity_cap_finite_and_rejects_bad_constants():
    metric, force = VelocityCap()(torch.zeros(3, 2), torch.tensor([[1e30, -1e30], [0.0, 0.7], [-0.7, 2.0]]))
    assert torch.isfinite(force).all() and torch.isfinite(metric).all()
    for bad in (dict(soft_speed=1.0), dict(soft_speed=-0.1), dict(mass=-1.0), dict(gain=-1.0)):
        with pytest.raises(ValueError, match="VelocityCap needs"):
            VelocityCap(**bad)


def test_goal_attractor_values():
    attractor = GoalAttractor(w_u=10.0, w_l=1.0, sigma=1.0, alpha=1.0, eta=2.0, gain=1.0)
    at_goal_metric, at_goal_force = attractor(torch.zeros(1, 2, dtype=f64), torch.zeros(1, 2, dtype=f64))
    assert torch.allclose(at_goal_metric, 10 * torch.eye(2, dtype=f64).unsqueeze(0))
    assert torch.equal(at_goal_force, torch.zeros(1, 2, dtype=f64))
    x = torch.tensor([[3.0, 4.0]], dtype=f64)
    metric, force = attractor(x, torch.zeros(1, 2, dtype=f64))
    weight = 9 * math.exp(-12.5) + 1
    assert metric[0, 0, 0].item() == pytest.approx(weight, rel=1e-12)
    expected = -weight * math.tanh(5.0) / 5.0 * x
    assert torch.allclose(force, expected, rtol=1e-12)
    # with velocity: damping -eta w xd and the curvature term of the metric
    xd = torch.tensor([[1.0, 0.0]], dtype=f64)
    beta = math.exp(-12.5)
    grad_w = -beta * 9 * x
    xi = (xd * grad_w).sum() * xd - 0.5 * grad_w
    _, force_moving = attractor(x, xd)
    assert torch.allclose(force_moving, expected - 2 * weight * xd - xi, rtol=1e-12)


def test_goal_attractor_finite_through_goal():
    x = torch.zeros(1, 2, dtype=f64, requires_grad=True)
    _, force = GoalAttractor()(x, torch.ones(1, 2, dtype=f64))
    (gradient,) = torch.autograd.grad(force.sum(), x)
    assert torch.isfinite(force).all() and torch.isfinite(gradient).all()


@pytest.mark.parametrize("max_acceleration", [10.0, None])
def test_learned_goal_rmp_bounded_psd(max_acceleration):
    torch.manual_seed(0)
    rmp = LearnedGoalRMP(max_acceleration=max_acceleration).double()
    with torch.no_grad():
        for parameter in rmp.parameters():
            parameter.mul_(30.0)  # extreme weights
    x, xd, goal = (torch.randn(64, 2, dtype=f64) * 5 for _ in range(3))
    metric, force = rmp(x, xd, goal)
    assert_symmetric_psd(metric)
    assert torch.linalg.eigvalsh(metric).max() <= 4.0 + 1e-12  # sigma_max(A)^2 <= ||A||_F^2 <= 4 for 2x2 A in [-1, 1]
    acceleration = torch.linalg.lstsq(metric, force.unsqueeze(-1)).solution.squeeze(-1)
    assert torch.isfinite(force).all()
    if max_acceleration is not None:
        assert force.norm(dim=1).max() <= 4.0 * 10.0 * math.sqrt(2)
    assert acceleration.shape == (64, 2)


def test_learned_goal_rmp_rejects_wrong_width():
    with pytest.raises(ValueError, match="LearnedGoalRMP expects"):
        LearnedGoalRMP()(torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1, 3))


def test_masked_rmp_switches_off_samples_without_nan():
    def exploding(x, xd):
        return torch.full((x.shape[0], 1, 1), math.inf), torch.full_like(x, math.nan)

    active = torch.tensor([True, False])
    metric, force = MaskedRMP(exploding, active)(torch.zeros(2, 1), torch.zeros(2, 1))
    assert torch.equal(metric[1], torch.zeros(1, 1)) and torch.equal(force[1], torch.zeros(1))
    assert torch.isinf(metric[0]).all()


def test_masked_rmp_per_coordinate():
    active = torch.tensor([[True, False, True]])
    metric, force = MaskedRMP(CollisionBarrier(), active)(torch.ones(1, 3, dtype=f64), torch.zeros(1, 3, dtype=f64))
    assert metric[0, 1, 1] == 0 and force[0, 1] == 0
    assert metric[0, 0, 0] > 0 and metric[0, 2, 2] > 0


def test_learned_goal_rmp_offset_inputs_depend_on_the_offset_only():
    torch.manual_seed(0)
    rmp = LearnedGoalRMP(inputs="offset", metric_offset=1.0)
    x, xd, goal = torch.randn(4, 2), torch.randn(4, 2), torch.randn(4, 2)
    shift = torch.tensor([[3.0, -2.0]])
    for computed, shifted in zip(rmp(x, xd, goal), rmp(x + shift, xd, goal + shift), strict=True):
        torch.testing.assert_close(computed, shifted)


def test_metric_offset_and_output_scale_shape_the_initial_metric():
    torch.manual_seed(0)
    x, xd, goal = torch.randn(64, 2), torch.randn(64, 2), torch.randn(64, 2)
    paper_metric, _ = LearnedGoalRMP()(x, xd, goal)
    torch.manual_seed(0)
    offset_metric, offset_force = LearnedGoalRMP(metric_offset=1.0, output_scale=0.0)(x, xd, goal)
    assert torch.linalg.eigvalsh(paper_metric).max() < 2.0
    torch.testing.assert_close(offset_metric, torch.eye(2).expand(64, 2, 2))  # (0 + I)(0 + I)^T
    torch.testing.assert_close(offset_force, torch.zeros(64, 2))  # zero output layers: a = 0
    assert torch.linalg.eigvalsh(LearnedGoalRMP(metric_offset=1.0)(x, xd, goal)[0]).min() >= 0


def test_zero_at_goal_makes_the_goal_at_rest_an_equilibrium_whatever_the_weights():
    torch.manual_seed(0)
    rmp = LearnedGoalRMP(inputs="offset", metric_offset=1.0, zero_at_goal=True).double()
    with torch.no_grad():
        for parameter in rmp.parameters():
            parameter.add_(torch.randn_like(parameter))  # weights far from their initialisation
    goal = torch.randn(5, 2, dtype=f64) * 3
    _, force = rmp(goal.clone(), torch.zeros(5, 2, dtype=f64), goal)
    torch.testing.assert_close(force, torch.zeros(5, 2, dtype=f64))
    _, away = rmp(goal + 1.0, torch.zeros(5, 2, dtype=f64), goal)
    assert away.norm(dim=1).min() > 1e-6  # elsewhere the learned acceleration is not switched off
    with pytest.raises(ValueError, match="zero_at_goal"):
        LearnedGoalRMP(zero_at_goal=True)  # the paper's [x, xd, g] inputs have no single rest input


def test_glorot_init_is_tensorflows_default_and_init_is_checked():
    torch.manual_seed(0)
    rmp = LearnedGoalRMP(init="glorot")
    for net in (rmp.metric_net, rmp.acceleration_net):
        for layer in (module for module in net if isinstance(module, torch.nn.Linear)):
            bound = math.sqrt(6.0 / (layer.in_features + layer.out_features))
            assert layer.weight.abs().max() <= bound and layer.weight.abs().max() > 0.9 * bound
            assert torch.equal(layer.bias, torch.zeros_like(layer.bias))
    with pytest.raises(ValueError, match="init must be one of"):
        LearnedGoalRMP(init="he")


def test_residual_goal_rmp_starts_at_its_prior_and_its_residual_gets_gradients():
    from sb3_rmp2.rmp.rmps import ResidualGoalRMP

    torch.manual_seed(0)
    x, xd, goal = torch.randn(8, 2, dtype=torch.float64), torch.randn(8, 2, dtype=torch.float64), torch.randn(8, 2)
    residual = ResidualGoalRMP(prior_kwargs=dict(gain=10.0), output_scale=0.0).double()
    prior_metric, prior_force = GoalAttractor(gain=10.0)(x - goal.double(), xd)
    metric, force = residual(x, xd, goal.double())
    torch.testing.assert_close(metric, prior_metric)
    torch.testing.assert_close(force, prior_force)
    residual = ResidualGoalRMP(prior_kwargs=dict(gain=10.0)).double()
    _, force = residual(x, xd, goal.double())
    (gradient,) = torch.autograd.grad(force.square().sum(), [residual.acceleration_net[-1].weight])
    assert gradient.abs().max() > 1e-3  # the residual acts with the prior's weight, not a tiny learned metric


def _scene(dtype=torch.float64):
    """Two robots at the origin among three slots: sample 0 has obstacles 2 m and 0.5 m away (surface
    clearance) and an empty slot; sample 1 one obstacle 0.5 m away and two empty slots."""
    x = torch.zeros(2, 2, dtype=dtype)
    centers = torch.tensor([[[3.0, 0.0], [0.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [0.0, 2.0], [9.0, 9.0]]], dtype=dtype)
    radii = torch.tensor([[1.0, -1.0, 0.5], [-1.0, 1.5, -1.0]], dtype=dtype)
    return x, centers, radii, radii > 0


def test_obstacle_aware_residual_reads_obstacles_nearest_first_and_empty_slots_as_zeros():
    from sb3_rmp2 import ObstacleAwareResidualGoalRMP

    rmp = ObstacleAwareResidualGoalRMP().double()
    x, centers, radii, active = _scene()
    features = rmp.obstacle_features(x, centers, radii, active).view(2, 3, 4)
    # sample 0: the obstacle at (0, 1) r 0.5 (clearance 0.5) before the one at (3, 0) r 1 (clearance 2)
    torch.testing.assert_close(features[0], torch.tensor([[0, 1, 0.5, 1], [3, 0, 2, 1], [0, 0, 0, 0]], dtype=f64))
    torch.testing.assert_close(features[1], torch.tensor([[0, 2, 0.5, 1], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=f64))
    shuffled = rmp.obstacle_features(x, centers.flip(1), radii.flip(1), active.flip(1))
    torch.testing.assert_close(shuffled.view(2, 3, 4), features)  # the slots' order does not matter


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_obstacle_aware_residual_starts_at_its_prior_and_steers_with_the_obstacles(dtype):
    from sb3_rmp2 import ObstacleAwareResidualGoalRMP

    torch.manual_seed(0)
    x, centers, radii, active = _scene(dtype)
    xd, goal = torch.randn(2, 2, dtype=dtype), torch.tensor([[5.0, 0.0], [0.0, 5.0]], dtype=dtype)
    silent = ObstacleAwareResidualGoalRMP(prior_kwargs=dict(gain=10.0), output_scale=0.0).to(dtype)
    prior_metric, prior_force = GoalAttractor(gain=10.0)(x - goal, xd)
    metric, force = silent.bind_scene(goal, centers, radii, active)(x, xd)
    torch.testing.assert_close(metric, prior_metric)
    torch.testing.assert_close(force, prior_force)
    rmp = ObstacleAwareResidualGoalRMP(prior_kwargs=dict(gain=10.0)).to(dtype)
    _, here = rmp.bind_scene(goal, centers, radii, active)(x, xd)
    _, moved = rmp.bind_scene(goal, centers + 0.5, radii, active)(x, xd)
    _, without = rmp.bind(goal)(x, xd)  # bind(goal): no obstacles
    assert (here - moved).abs().max() > 1e-4 and (here - without).abs().max() > 1e-4
    # a robot at an obstacle's centre (offset 0): finite features and gradients
    at_center = centers[:, 1].clone().requires_grad_(True)  # sample 1 sits at its obstacle's centre
    _, force = rmp.bind_scene(goal, centers, radii, active)(at_center, xd)
    (gradient,) = torch.autograd.grad(force.sum(), [at_center])
    assert torch.isfinite(force).all() and torch.isfinite(gradient).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_residual_yields_to_its_prior_at_an_obstacle_surface_and_acts_fully_from_yield_within(dtype):
    from sb3_rmp2.rmp.rmps import ResidualGoalRMP

    torch.manual_seed(0)
    rmp = ResidualGoalRMP(prior_kwargs=dict(gain=10.0), yield_within=1.0, output_scale=1.0).to(dtype)
    # clearances 0 (on the surface), 0.5 (s = 0.5), 1.5 (beyond yield_within), inside (-0.5), no obstacle
    x = torch.tensor([[1.0, 0.0], [1.5, 0.0], [2.5, 0.0], [0.5, 0.0], [0.0, 0.0]], dtype=dtype)
    centers = torch.zeros(5, 1, 2, dtype=dtype)
    radii = torch.tensor([[1.0], [1.0], [1.0], [1.0], [-1.0]], dtype=dtype)
    xd, goal = torch.randn(5, 2, dtype=dtype), torch.full((5, 2), 4.0, dtype=dtype)
    weight = rmp.learned_weight(x, centers, radii, radii > 0)
    torch.testing.assert_close(weight, torch.tensor([[0.0], [0.5], [1.0], [0.0], [1.0]], dtype=dtype))
    metric, force = rmp.bind_scene(goal, centers, radii, radii > 0)(x, xd)
    full_metric, full_force = rmp(x, xd, goal)
    prior_metric, prior_force = rmp.prior(x - goal, xd)
    expected = {(0, 3): (prior_metric, prior_force), (2, 4): (full_metric, full_force)}
    for rows, (expected_metric, expected_force) in expected.items():
        rows = list(rows)
        torch.testing.assert_close(metric[rows], expected_metric[rows])
        torch.testing.assert_close(force[rows], expected_force[rows])
    assert (force[1] - prior_force[1]).abs().max() > 1e-3 and (force[1] - full_force[1]).abs().max() > 1e-3
    assert torch.isfinite(force).all() and torch.isfinite(metric).all()
    no_slots = torch.zeros(5, 0, 2, dtype=dtype), torch.zeros(5, 0, dtype=dtype), torch.zeros(5, 0, dtype=torch.bool)
    torch.testing.assert_close(rmp.bind_scene(goal, *no_slots)(x, xd), (full_metric, full_force))  # an env with K = 0
    no_yield = ResidualGoalRMP()
    assert no_yield.learned_weight(x.float(), centers.float(), radii.float(), radii > 0) is None
    with pytest.raises(ValueError, match="yield_within must be a clearance > 0"):
        ResidualGoalRMP(yield_within=0.0)


def test_obstacle_aware_residual_rejects_bad_arguments():
    from sb3_rmp2 import ObstacleAwareResidualGoalRMP

    with pytest.raises(ValueError, match="max_obstacles must be an integer >= 1"):
        ObstacleAwareResidualGoalRMP(max_obstacles=0)
    rmp = ObstacleAwareResidualGoalRMP(max_obstacles=2).double()
    x, centers, radii, active = _scene()
    with pytest.raises(ValueError, match="centers must have 2 obstacle slots"):
        rmp.obstacle_features(x, centers, radii, active)
    with pytest.raises(ValueError, match=r"extra must have shape \(2, 8\)"):
        rmp(x, x, x, torch.zeros(2, 3, dtype=f64))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(inputs="absolute"), "inputs must be one of"),
        (dict(inputs="offset", context_dim=3), "inputs='offset' needs a goal"),
        (dict(metric_offset=-1.0), "metric_offset and output_scale must be >= 0"),
        (dict(output_scale=-0.1), "metric_offset and output_scale must be >= 0"),
        (dict(extra_features=-1), "extra_features must be >= 0"),
    ],
)
def test_learned_goal_rmp_rejects_bad_parameterisations(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LearnedGoalRMP(**kwargs)
