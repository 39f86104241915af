"""The point-robot graph through rmp2 equals its closed form, written out by hand."""

from __future__ import annotations

import pytest
import torch

from sb3_rmp2 import BACKENDS, CollisionBarrier, Damping, GoalAttractor, LearnedGoalRMP, resolve, rmp2, root_rmp
from sb3_rmp2.rmp.closed_form import point_robot_closed_form_root
from sb3_rmp2.robots.point_reach import point_robot_graph

f64 = torch.float64


def scene(batch: int, seed: int = 0):
    generator = torch.Generator().manual_seed(seed)
    q = torch.rand(batch, 2, generator=generator, dtype=f64) * 0.2 - 0.1
    qd = torch.randn(batch, 2, generator=generator, dtype=f64)
    goal = torch.rand(batch, 2, generator=generator, dtype=f64) * 10 - 5
    angles = torch.rand(batch, 3, generator=generator, dtype=f64) * 6.283
    distance = 1.5 + torch.rand(batch, 3, generator=generator, dtype=f64) * 2  # centres 1.5 to 3.5 away
    centers = q.unsqueeze(1) + distance.unsqueeze(2) * torch.stack((angles.cos(), angles.sin()), dim=2)
    radii = 1.0 + torch.rand(batch, 3, generator=generator, dtype=f64) * 0.4  # the robot stays outside
    active = torch.rand(batch, 3, generator=generator) < 0.7
    active[0] = True
    return q, qd, goal, centers, radii, active


@pytest.mark.parametrize("backend", list(BACKENDS))
@pytest.mark.parametrize("goal_kind", ["learned", "attractor"])
@pytest.mark.parametrize("barrier_layout", ["joint", "per_obstacle"])
def test_point_robot_graph_equals_closed_form(backend, goal_kind, barrier_layout):
    torch.manual_seed(0)
    goal_rmp = LearnedGoalRMP().double() if goal_kind == "learned" else GoalAttractor()
    barrier, damping = CollisionBarrier(), Damping()
    q, qd, goal, centers, radii, active = scene(6)
    task_map, leaves = point_robot_graph(goal_rmp, goal, centers, radii, active, barrier, damping, barrier_layout)
    assert len(leaves) == (3 if barrier_layout == "joint" else 5)
    metric, force = root_rmp(task_map, leaves, q, qd, backend=backend)
    expected_metric, expected_force = point_robot_closed_form_root(
        goal_rmp, goal, centers, radii, active, q, qd, barrier, damping
    )
    scale = expected_force.abs().max()
    assert (metric - expected_metric).abs().max() <= 1e-10 * expected_metric.abs().max()
    assert (force - expected_force).abs().max() <= 1e-10 * scale
    qdd = rmp2(task_map, leaves, q, qd, backend=backend)
    expected_qdd = resolve(expected_metric, expected_force)
    assert (qdd - expected_qdd).abs().max() <= 1e-10 * expected_qdd.abs().max()


def yielding_residual(obstacle_inputs: bool):
    from sb3_rmp2 import ObstacleAwareResidualGoalRMP, ResidualGoalRMP

    kind = ObstacleAwareResidualGoalRMP if obstacle_inputs else ResidualGoalRMP
    return kind(prior_kwargs=dict(gain=10.0), yield_within=3.0, output_scale=1.0).double()


@pytest.mark.parametrize("goal_kind", ["learned", "yielding residual", "obstacle-aware residual"])
def test_placeholder_obstacles_change_nothing(goal_kind):
    torch.manual_seed(0)
    goal_rmp = LearnedGoalRMP().double() if goal_kind == "learned" else yielding_residual(goal_kind != "yielding residual")
    q, qd, goal, centers, radii, active = scene(4)
    active[:, 2] = False
    full = point_robot_graph(goal_rmp, goal, centers, radii, active, CollisionBarrier(), Damping())
    # Placeholder: radius -1 at an arbitrary centre, switched off; the result must not depend on it.
    radii_placeholder, centers_placeholder = radii.clone(), centers.clone()
    radii_placeholder[:, 2] = -1.0
    centers_placeholder[:, 2] = q  # even exactly on the robot
    moved = point_robot_graph(goal_rmp, goal, centers_placeholder, radii_placeholder, active, CollisionBarrier(), Damping())
    qdd_full = rmp2(*full, q, qd)
    qdd_moved = rmp2(*moved, q, qd)
    assert torch.isfinite(qdd_moved).all()
    assert torch.allclose(qdd_full, qdd_moved, rtol=1e-12, atol=0)


@pytest.mark.parametrize("obstacle_inputs", [False, True])
def test_the_graph_binds_a_scene_reading_goal_rmp_to_the_obstacles(obstacle_inputs):
    torch.manual_seed(0)
    goal_rmp = yielding_residual(obstacle_inputs)
    q, qd, goal, centers, radii, active = scene(4)
    task_map, leaves = point_robot_graph(goal_rmp, goal, centers, radii, active, CollisionBarrier(), Damping())
    _, force = leaves[0](q, qd)
    unbound_metric, unbound_force = goal_rmp(q, qd, goal)  # as if there were no obstacle
    assert (force - unbound_force).abs().max() > 1e-3
    far = point_robot_graph(goal_rmp, goal, centers + 100.0, radii, active, CollisionBarrier(), Damping())[1][0]
    if not obstacle_inputs:  # obstacles beyond yield_within: the residual acts fully
        torch.testing.assert_close(far(q, qd), (unbound_metric, unbound_force))
    assert torch.isfinite(rmp2(task_map, leaves, q, qd)).all()


def test_robot_inside_obstacle_gets_finite_acceleration():
    goal_rmp = LearnedGoalRMP()
    q = torch.tensor([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]])
    qd = torch.tensor([[1.0, 0.0], [-3.0, 0.0], [0.0, 0.0]])
    centers = torch.tensor([[[0.0, 0.0], [9.0, 9.0], [9.0, 9.0]]]).expand(3, -1, -1)
    radii = torch.tensor([[1.0, 1.0, 1.0]]).expand(3, -1)
    active = torch.ones(3, 3, dtype=torch.bool)
    for backend in BACKENDS:
        graph = point_robot_graph(goal_rmp, torch.ones(3, 2), centers, radii, active, CollisionBarrier(), Damping())
        qdd = rmp2(*graph, q, qd, backend=backend)
        assert torch.isfinite(qdd).all(), backend
        assert qdd[1, 0] > 0, "a robot inside the obstacle is pushed out"


def test_unknown_barrier_layout_raises():
    with pytest.raises(ValueError, match="barrier_layout must be one of"):
        point_robot_graph(GoalAttractor(), *scene(1)[2:], CollisionBarrier(), Damping(), "tree")


def test_saturation_keeps_the_direction_of_the_action():
    import torch as _torch

    from sb3_rmp2.robots.point_reach import PointReachGraph

    observation = _torch.zeros(1, 15, dtype=_torch.float64)
    observation[0, 4:6] = _torch.tensor([30.0, 10.0])  # a far goal: the attractor asks for more than the box
    observation[0, 8::3] = -1.0
    saturated = PointReachGraph(goal_rmp="attractor", goal_rmp_kwargs=dict(gain=200.0)).double()(observation)
    raw = PointReachGraph(goal_rmp="attractor", goal_rmp_kwargs=dict(gain=200.0), max_action=None).double()(observation)
    assert raw.abs().max() > 1 and saturated.abs().max() == 1.0
    _torch.testing.assert_close(saturated, raw / raw.abs().max())
