"""The detouring attractor: where it pulls (``detour_goal``) and what it is as an RMP."""

from __future__ import annotations

import itertools
import math

import pytest
import torch

from sb3_rmp2.rmp.detour import detour_goal
from sb3_rmp2.rmp.rmps import DetourAttractor, GoalAttractor, ResidualGoalRMP


def scene(*obstacles: tuple[float, float, float], dtype=torch.float64):
    """``centers (1, K, 2)``, ``radii (1, K)``, ``active (1, K)`` from ``(x, y, radius)`` rows."""
    rows = torch.tensor(obstacles, dtype=dtype).reshape(1, -1, 3)
    return rows[..., :2], rows[..., 2], torch.ones(rows.shape[:2], dtype=torch.bool)


def target(x, goal, obstacles, margin=0.0, dtype=torch.float64):
    centers, radii, active = scene(*obstacles, dtype=dtype)
    as_tensor = lambda v: torch.tensor([v], dtype=dtype)  # noqa: E731
    return detour_goal(as_tensor(x), as_tensor(goal), centers, radii, active, margin)[0]


def bearing_of(point, x=(0.0, 0.0)):
    return math.atan2(point[1] - x[1], point[0] - x[0])


def test_a_clear_line_keeps_the_goal():
    assert torch.equal(target((0.0, 0.0), (4.0, 0.0), [(2.0, 3.0, 1.0)]), torch.tensor([4.0, 0.0], dtype=torch.float64))


def test_an_obstacle_beyond_the_goal_hides_nothing():
    assert torch.allclose(target((0.0, 0.0), (2.0, 0.0), [(5.0, 0.0, 1.0)]), torch.tensor([2.0, 0.0], dtype=torch.float64))


def test_an_obstacle_across_the_line_turns_the_target_to_its_nearer_edge_at_the_goal_distance():
    # Obstacle centred slightly left of the line: the right edge (clockwise) is nearer.
    centre, radius, margin = (3.0, 0.4), 1.0, 0.2
    aim = target((0.0, 0.0), (6.0, 0.0), [(*centre, radius)], margin)
    edge = bearing_of(centre) - math.asin((radius + margin) / math.hypot(*centre))
    assert math.isclose(bearing_of(aim), edge, abs_tol=1e-12)
    assert math.isclose(float(aim.norm()), 6.0, rel_tol=1e-12)


def test_two_overlapping_obstacles_are_passed_as_one():
    # A pocket: the line to the goal runs between two overlapping obstacles.
    obstacles = [(3.0, 0.9, 1.0), (3.0, -1.1, 1.0)]
    aim = target((0.0, 0.0), (6.0, 0.0), obstacles)
    upper = bearing_of((3.0, 0.9)) + math.asin(1.0 / math.hypot(3.0, 0.9))
    lower = bearing_of((3.0, -1.1)) - math.asin(1.0 / math.hypot(3.0, -1.1))
    nearer = upper if abs(upper) < abs(lower) else lower
    assert math.isclose(bearing_of(aim), nearer, abs_tol=1e-12)
    # Neither obstacle's shadow contains the new direction.
    for cx, cy, r in obstacles:
        assert abs(bearing_of(aim) - bearing_of((cx, cy))) >= math.asin(r / math.hypot(cx, cy)) - 1e-12


def test_the_edge_on_the_side_of_motion_is_kept():
    """An obstacle a little left of the line: at rest the right edge is nearer the goal's direction;
    moving to the left the robot keeps the left edge (choosing by the goal's direction alone made a
    robot heading at the centre zigzag between the edges into the obstacle)."""
    centers, radii, active = scene((3.0, 0.1, 1.0))
    x, goal = torch.zeros(1, 2, dtype=torch.float64), torch.tensor([[6.0, 0.0]], dtype=torch.float64)
    for velocity, side in (((0.0, 0.0), -1.0), ((2.0, 0.5), 1.0), ((2.0, -0.5), -1.0), ((0.0, 0.05), -1.0)):
        aim = detour_goal(x, goal, centers, radii, active, 0.1, torch.tensor([velocity], dtype=torch.float64))[0]
        assert math.copysign(1.0, bearing_of(aim)) == side, velocity  # (0, 0.05): below MOVING_SPEED, at rest


def test_the_target_moves_continuously_as_the_line_clears():
    # The obstacle slides off the line: the target's bearing goes to 0 without a jump.
    radius, margin = 1.0, 0.1
    offsets = torch.linspace(0.0, 1.5, 301).tolist()
    bearings = [bearing_of(target((0.0, 0.0), (6.0, 0.0), [(3.0, y, radius)], margin)) for y in offsets]
    assert max(abs(b - a) for a, b in itertools.pairwise(bearings)) < 0.02
    assert bearings[-1] == 0.0


def test_placeholder_slots_hide_nothing():
    centers, radii, _ = scene((3.0, 0.0, 1.0))
    aim = detour_goal(
        torch.zeros(1, 2, dtype=torch.float64),
        torch.tensor([[6.0, 0.0]], dtype=torch.float64),
        centers,
        radii,
        torch.zeros(1, 1, dtype=torch.bool),
    )
    assert torch.equal(aim, torch.tensor([[6.0, 0.0]], dtype=torch.float64))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize(
    ("x", "goal"),
    [((6.0, 0.0), (6.0, 0.0)), ((3.0, 0.0), (6.0, 0.0)), ((2.0, 0.0), (6.0, 0.0)), ((0.0, 0.0), (6.0, 0.0))],
    ids=["at-the-goal", "at-a-centre", "on-a-surface", "in-front"],
)
def test_finite_at_the_edge_cases(dtype, x, goal):
    aim = target(x, goal, [(3.0, 0.0, 1.0), (3.0, 0.0, 1.0)], margin=0.15, dtype=dtype)
    assert aim.dtype == dtype and torch.isfinite(aim).all()


def test_the_detour_attractor_is_the_attractor_bound_to_a_goal_alone_and_detours_bound_to_a_scene():
    kwargs = dict(gain=100.0, alpha=0.25, eta=10.0, w_u=1.0)
    x, xd, goal = torch.zeros(1, 2, dtype=torch.float64), torch.zeros(1, 2, dtype=torch.float64), torch.tensor([[6.0, 0.0]])
    goal = goal.double()
    plain, detour = GoalAttractor(**kwargs).bind(goal)(x, xd), DetourAttractor(margin=0.15, **kwargs).bind(goal)(x, xd)
    assert all(torch.equal(a, b) for a, b in zip(plain, detour, strict=True))
    centers, radii, active = scene((3.0, 0.3, 1.0))
    metric, force = DetourAttractor(margin=0.15, **kwargs).bind_scene(goal, centers, radii, active)(x, xd)
    assert torch.equal(metric, plain[0])  # the attractor's metric
    assert force[0, 1] < 0 < force[0, 0]  # pulled forwards and off to the nearer (right) edge


def test_the_residual_on_the_detour_prior_starts_at_that_prior():
    kwargs = dict(gain=100.0, alpha=0.25, eta=10.0, w_u=1.0)
    torch.manual_seed(0)
    residual = ResidualGoalRMP(prior_kwargs=kwargs, detour_margin=0.15, output_scale=0.0).double()
    goal = torch.tensor([[6.0, 0.0]], dtype=torch.float64)
    centers, radii, active = scene((3.0, 0.3, 1.0))
    x, xd = torch.zeros(1, 2, dtype=torch.float64), torch.tensor([[0.5, 0.0]], dtype=torch.float64)
    _, force = residual.bind_scene(goal, centers, radii, active)(x, xd)
    _, prior_force = DetourAttractor(margin=0.15, **kwargs).bind_scene(goal, centers, radii, active)(x, xd)
    assert torch.allclose(force, prior_force, atol=1e-9)


def test_a_negative_margin_is_refused():
    with pytest.raises(ValueError, match="margin must be a clearance >= 0"):
        DetourAttractor(margin=-0.1)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_gradients_are_finite_on_a_grown_surface_and_at_the_goal(dtype):
    # x exactly on the grown circle (distance = radius + margin) and x at the goal.
    for x0, goal in (((1.85, 0.0), (6.0, 0.0)), ((6.0, 0.0), (6.0, 0.0))):
        x = torch.tensor([x0], dtype=dtype, requires_grad=True)
        xd = torch.zeros(1, 2, dtype=dtype, requires_grad=True)  # at rest
        centers, radii, active = scene((3.0, 0.0, 1.0), dtype=dtype)
        detour_goal(x, torch.tensor([goal], dtype=dtype), centers, radii, active, 0.15, xd).sum().backward()
        assert torch.isfinite(x.grad).all()
        assert xd.grad is None  # the velocity only picks the edge


@pytest.mark.parametrize("goal", [(6.0, 0.0), (4.0, 3.0), (1.5, 3.0)])
def test_the_detour_graphs_barrier_lets_a_robot_leave_a_surface_below_the_attractors_cruise(goal):
    """A robot 3 cm from an obstacle, leaving it at 0.3 m/s towards a goal on that side: the paper's
    leaving term (``FAST_POLICY_BARRIER``) launches it past the attractor's cruise speed
    ``gain / eta = 10 m/s`` (11.6-13.8 m/s), which is how most stochastic training episodes
    collided; the detour graphs' barrier coasts."""
    import gymnasium as gym
    import numpy as np

    import sb3_rmp2  # noqa: F401  (registers the env)
    from sb3_rmp2.robots.point_reach import DETOUR_BARRIER, FAST_POLICY_BARRIER, POINT_REACH_GRAPHS, PointReachGraph

    env = gym.make("sb3_rmp2/PointReach-v0")
    prior = POINT_REACH_GRAPHS["detour_attractor"]
    cruise = prior["goal_rmp_kwargs"]["gain"] / prior["goal_rmp_kwargs"]["eta"]
    top_speeds = {}
    for name, barrier in (("paper's leaving term", FAST_POLICY_BARRIER), ("detour", DETOUR_BARRIER)):
        graph = PointReachGraph(**(prior | dict(barrier_kwargs=barrier)), compile_solve=False)
        options = dict(position=(1.03, 0.0), velocity=(0.3, 0.0), goal=goal, obstacles=[(0.0, 0.0, 1.0)])
        observation, _ = env.reset(seed=0, options=options)
        speeds = []
        for _ in range(40):
            with torch.no_grad():
                action = graph(torch.as_tensor(observation[None]))[0].numpy()
            observation, *_ = env.step(action)
            speeds.append(float(np.linalg.norm(observation[env.unwrapped.task_spec.velocity])))
        top_speeds[name] = max(speeds)
    assert top_speeds["paper's leaving term"] > cruise > top_speeds["detour"], top_speeds
