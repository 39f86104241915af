"""The planar arm's joint-space route: goal configurations, clear routes, the leaf, bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_rmp2.envs.planar_arm import joint_positions, segment_distances
from sb3_rmp2.envs.spec import PlanarArmSpec
from sb3_rmp2.rmp.rmps import CollisionBarrier
from sb3_rmp2.robots.planar_arm import PlanarArmGraph
from sb3_rmp2.robots.planar_arm_kinematics import planar_arm_joint_positions
from sb3_rmp2.robots.planar_arm_route import JointRouteAttractor, straight_joint_route, three_link_goal_configurations

LENGTHS = torch.full((3,), 0.25, dtype=torch.float64)


def scene(obstacles: list[tuple[float, float, float]]):
    """Batch of one: centers (1, K, 2), radii (1, K), active (1, K)."""
    rows = torch.tensor(obstacles, dtype=torch.float64).reshape(1, -1, 3)
    return rows[..., :2], rows[..., 2], rows[..., 2] > 0


def test_goal_configurations_reach_the_goal_and_only_where_the_wrist_is_in_reach():
    goals = torch.tensor([[0.15, -0.2], [0.0, 0.74], [0.9, 0.0]], dtype=torch.float64)
    configurations, reachable = three_link_goal_configurations(goals, LENGTHS, 36)
    assert configurations.shape == (3, 72, 3) and reachable.shape == (3, 72)
    end_effector = planar_arm_joint_positions(configurations.reshape(-1, 3), LENGTHS)[:, -1].reshape(3, 72, 2)
    error = (end_effector - goals.unsqueeze(1)).norm(dim=-1)
    assert error[reachable].max() < 1e-12
    assert reachable[0].all()  # 0.25 from the base: every last-link direction works
    assert 0 < reachable[1].sum() < 72  # near full reach: only directions pointing outwards
    assert not reachable[2].any()  # beyond the reach of 0.75


def test_without_obstacles_the_route_is_the_shortest_to_any_goal_configuration():
    q = torch.tensor([[0.3, -1.0, 2.0]], dtype=torch.float64)
    goal = torch.tensor([[0.2, 0.5]], dtype=torch.float64)
    centers, radii, active = scene([(0.0, 0.0, 0.0)])  # an empty slot
    route, found = straight_joint_route(q, goal, centers, radii, active, LENGTHS)
    assert found.item()
    configurations, reachable = three_link_goal_configurations(goal, LENGTHS, 36)
    shortest = torch.remainder(configurations[reachable] - q + math.pi, 2 * math.pi) - math.pi
    assert route.abs().sum().item() == pytest.approx(shortest.abs().sum(-1).min().item())
    end = planar_arm_joint_positions(q + route, LENGTHS)[0, -1]
    torch.testing.assert_close(end, goal[0], atol=1e-12, rtol=0)


def test_the_route_keeps_its_margin_from_an_obstacle_in_the_way():
    # The straight arm along +x must swing to +y; an obstacle on the diagonal blocks the short sweep.
    q = torch.zeros(1, 3, dtype=torch.float64)
    goal = torch.tensor([[0.0, 0.7]], dtype=torch.float64)
    centers, radii, active = scene([(0.35, 0.35, 0.08)])
    margin = 0.07
    # Every route checked along its way (the default checks the 12 shortest, all blocked here).
    route, found = straight_joint_route(q, goal, centers, radii, active, LENGTHS, margin=margin, candidates=4 * 36)
    assert found.item()
    assert not straight_joint_route(q, goal, centers, radii, active, LENGTHS, margin=margin)[1].item()
    # Checked independently and densely (the env's segment distances, 200 configurations along it):
    # the route passes at least margin minus what can happen between its 8 checked configurations.
    path = q.numpy() + np.linspace(0.0, 1.0, 201)[:, None] * route.numpy()
    clearance = segment_distances(joint_positions(path, 0.25), centers[0].numpy()).min() - radii[0].item()
    assert clearance > margin - 0.05
    unchecked, _ = straight_joint_route(q, goal, *scene([(0.0, 0.0, 0.0)]), LENGTHS)
    assert route.abs().sum() > unchecked.abs().sum()  # the clear route is a detour


def test_the_leaf_keeps_a_tasks_goal_configurations_only_while_the_tasks_stay_the_same():
    """The route leaf reuses the last batch's goal configurations on the same tasks (a rollout's
    next step) and computes them again for others: its routes are straight_joint_route's each time."""
    leaf = JointRouteAttractor()
    q = torch.tensor([[0.3, -1.0, 2.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    first = (torch.tensor([[0.0, 0.7], [0.2, 0.5]], dtype=torch.float64), *scene([(0.35, 0.35, 0.08)]))
    second = (torch.tensor([[0.0, 0.7], [-0.4, 0.1]], dtype=torch.float64), *scene([(0.3, 0.4, 0.08)]))
    first = (first[0], *(t.expand(2, *t.shape[1:]) for t in first[1:]))
    second = (second[0], *(t.expand(2, *t.shape[1:]) for t in second[1:]))
    for tasks, arm in ((first, q), (first, q + 0.2), (second, q), (first, q)):
        route = leaf.route(arm, *tasks, LENGTHS)
        expected = straight_joint_route(arm, *tasks, LENGTHS)
        torch.testing.assert_close(route, expected, rtol=0, atol=0)


def test_no_clear_route_switches_the_leaf_off():
    q = torch.zeros(1, 3, dtype=torch.float64)
    goal = torch.tensor([[0.0, 0.7]], dtype=torch.float64)
    ring = [(0.7 * math.cos(a), 0.7 * math.sin(a), 0.1) for a in np.linspace(0.0, math.pi, 3)]  # around the goal's side
    centers, radii, active = scene([(0.0, 0.55, 0.1), *ring])
    route, found = straight_joint_route(q, goal, centers, radii, active, LENGTHS, margin=0.2)
    assert not found.item() and (route == 0).all()
    leaf = JointRouteAttractor(margin=0.2).bind_scene(goal, centers, radii, active, LENGTHS)
    metric, force = leaf(q, torch.ones_like(q))
    assert (metric == 0).all() and (force == 0).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_leaf_is_finite_positive_semi_definite_and_pulls_along_the_route(dtype):
    rng = torch.Generator().manual_seed(0)
    q = (torch.rand(64, 3, generator=rng, dtype=torch.float64) * 2 - 1) * math.pi
    goal = (torch.rand(64, 2, generator=rng, dtype=torch.float64) - 0.5) * 1.0
    centers = (torch.rand(64, 3, 2, generator=rng, dtype=torch.float64) - 0.5) * 1.2
    radii = torch.full((64, 3), 0.06, dtype=torch.float64)
    inputs = [t.to(dtype) for t in (q, goal, centers, radii)]
    leaf = JointRouteAttractor(weight=10.0).bind_scene(inputs[1], inputs[2], inputs[3], radii > 0, LENGTHS.to(dtype))
    metric, force = leaf(inputs[0], torch.zeros_like(inputs[0]))
    assert torch.isfinite(metric).all() and torch.isfinite(force).all()
    eigenvalues = torch.linalg.eigvalsh(metric.double())
    assert ((eigenvalues.abs() < 1e-6) | ((eigenvalues - 10.0).abs() < 1e-4)).all()  # weight I or 0
    route, found = straight_joint_route(*inputs, radii > 0, LENGTHS.to(dtype))
    assert 0 < found.sum() < 64
    pulling = found & (route.norm(dim=1) > 1e-3)
    assert ((force * route).sum(dim=1)[pulling] > 0).all()  # at rest it pulls towards the route's end


def test_its_derivative_in_q_is_the_attractors_the_route_choice_is_not_differentiated():
    q = torch.tensor([[0.3, -1.0, 2.0]], dtype=torch.float64, requires_grad=True)
    goal = torch.tensor([[0.2, 0.5]], dtype=torch.float64)
    centers, radii, active = scene([(0.0, 0.0, 0.0)])
    rmp = JointRouteAttractor()
    _, force = rmp.bind_scene(goal, centers, radii, active, LENGTHS)(q, torch.zeros_like(q))
    route, _ = straight_joint_route(q.detach(), goal, centers, radii, active, LENGTHS)
    offset = (-route).requires_grad_(True)
    _, expected = rmp.attractor(offset, torch.zeros_like(q))
    for i in range(3):
        (gradient,) = torch.autograd.grad(force[0, i], q, retain_graph=True)
        (reference,) = torch.autograd.grad(expected[0, i], offset, retain_graph=True)
        torch.testing.assert_close(gradient, reference)


def test_bad_input_is_refused_with_the_argument_named():
    with pytest.raises(ValueError, match="orientations"):
        JointRouteAttractor(orientations=0)
    with pytest.raises(ValueError, match="margin"):
        JointRouteAttractor(margin=-0.1)
    with pytest.raises(ValueError, match="three-link"):
        JointRouteAttractor().bind_scene(torch.zeros(1, 2), *scene([(0, 0, 0)]), torch.full((4,), 0.2))
    with pytest.raises(ValueError, match="n_links"):
        PlanarArmGraph(PlanarArmSpec(n_links=4), joint_route=True)


def test_the_route_graphs_are_the_arms_and_the_prior_alone_has_no_weights():
    from sb3_rmp2.robots.registry import robot_for_spec

    spec = gym.make("sb3_rmp2/PlanarArmReach-v0").unwrapped.task_spec
    robot = robot_for_spec(spec)
    routes = ("route", "route_scaled", "route_grid", "route_planned")
    assert {name + suffix for name in routes for suffix in ("", "_attractor")} <= set(robot.graphs)
    for graph in routes:
        assert not list(robot.make_graph(spec, graph + "_attractor").parameters())
        assert isinstance(robot.make_graph(spec, graph).joint_route, JointRouteAttractor)
        assert (robot.make_graph(spec, graph).joint_route.grid is not None) == (graph in ("route_grid", "route_planned"))
    for graph in ("route_scaled", "route_grid"):
        barriers = [module for module in robot.make_graph(spec, graph).modules() if isinstance(module, CollisionBarrier)]
        assert barriers and all((b.length_scale, b.lookahead) == (0.3, 0.1) for b in barriers)


@pytest.mark.parametrize(
    "graph, initialisation",
    [  # 9 s each: one initialisation per barrier in CI
        ("route", 0),
        ("route_scaled", 0),
        ("route_grid", 0),
        pytest.param("route", 1, marks=pytest.mark.slow),
        pytest.param("route_scaled", 1, marks=pytest.mark.slow),
        pytest.param("route_grid", 1, marks=pytest.mark.slow),
        pytest.param("route_planned", 0, marks=pytest.mark.slow),
    ],
)
def test_random_residual_weights_beside_the_route_never_collide(graph, initialisation):
    """The conformance suite's safety check for the route graphs, eager (its 10 x 100 are slow)."""
    from stable_baselines3 import PPO

    from tests.test_robot_conformance import EPISODES, count_collisions

    torch.manual_seed(initialisation)
    policy_kwargs = dict(graph=graph, graph_kwargs=dict(compile_solve=False))
    model = PPO("RMP2Policy", "sb3_rmp2/PlanarArmReach-v0", seed=initialisation, policy_kwargs=policy_kwargs)
    collided, finished = count_collisions(model, "sb3_rmp2/PlanarArmReach-v0", {}, seed=1000 + initialisation)
    assert finished == EPISODES
    assert collided == 0, f"{collided} of {EPISODES} episodes collided"
