"""The arm's joint-grid navigation field: free cells, the search, the waypoints, the cache, bad input."""

from __future__ import annotations

import math

import pytest
import torch

from sb3_rmp2.robots.planar_arm_configurations import link_clearances, wrap_angles
from sb3_rmp2.robots.planar_arm_grid import UNREACHABLE, JointGridField
from sb3_rmp2.robots.planar_arm_kinematics import planar_arm_joint_positions
from sb3_rmp2.robots.planar_arm_route import JointRouteAttractor, straight_joint_route

LENGTHS = torch.full((3,), 0.25, dtype=torch.float64)

# A validation task (seeded 50,000, its 124th) with no straight clear route at the start, which the
# route prior with the arm's barrier failed and the grid solved (docs/learning.md, section 8).
START = torch.tensor([[-0.6782, 0.0790, 2.4278]], dtype=torch.float64)
GOAL = torch.tensor([[0.2958, 0.2841]], dtype=torch.float64)
OBSTACLES = torch.tensor([[[-0.3432, -0.02, 0.0664], [0.5215, 0.3343, 0.0967], [0.4304, 0.1926, 0.0591]]], dtype=torch.float64)


def scene(obstacles=OBSTACLES, dtype=torch.float64):
    """centers (B, K, 2), radii (B, K), active (B, K)."""
    obstacles = obstacles.to(dtype)
    return obstacles[..., :2], obstacles[..., 2], obstacles[..., 2] > 0


def test_free_cells_are_those_whose_links_keep_the_margin():
    grid = JointGridField(cells=12, margin=0.05)
    centers, radii, active = scene()
    angles = grid.angles()
    configurations = torch.stack(torch.meshgrid(angles, angles, angles, indexing="ij"), dim=-1).reshape(1, -1, 3)
    fractions = torch.arange(1, 6, dtype=torch.float64) / 5
    reference = link_clearances(configurations, LENGTHS, fractions, centers, radii, active) >= 0.05
    free = grid.free_cells(centers, radii, active, LENGTHS).reshape(1, -1)
    assert 0 < int(free.sum()) < free.numel()
    assert torch.equal(free, reference)


def test_the_search_counts_steps_to_the_sources_around_walls_and_across_the_wrap():
    grid = JointGridField(cells=8)
    free = torch.ones(1, 8, 8, 8, dtype=torch.bool)
    sources = torch.zeros_like(free)
    sources[0, 0, 0, 0] = True
    open_field = grid.search(free, sources).view(8, 8, 8)
    assert open_field[0, 0, 0] == 0 and open_field[3, 2, 1] == 3 and open_field[7, 7, 7] == 1  # 26 neighbours, wrapping
    free[0, 2] = False  # a wall across the first joint at index 2: the way to 3 is round the wrap
    walled = grid.search(free, sources).view(8, 8, 8)
    assert walled[2, 0, 0] == UNREACHABLE and walled[1, 0, 0] == 1 and walled[3, 0, 0] == 5
    free[0, :, :, 4] = False  # and a closed shell: two walls across the third joint, at 4 and 6
    free[0, :, :, 6] = False
    shut = grid.search(free, sources).view(1, 8, 8, 8) < UNREACHABLE
    reachable = free.clone()
    reachable[0, :, :, 5] = False
    assert torch.equal(shut, reachable)


def test_following_the_waypoints_reaches_the_goal_where_no_straight_route_is_clear():
    centers, radii, active = scene()
    assert not straight_joint_route(START, GOAL, centers, radii, active, LENGTHS)[1].any()
    grid = JointGridField()
    q, fractions, nearest = START.clone(), torch.arange(1, 11, dtype=torch.float64) / 10, math.inf
    for _ in range(200):  # kinematic steps of at most 0.05 rad per joint towards the waypoint
        offset, found = grid.waypoint(q, GOAL, centers, radii, active, LENGTHS)
        assert found.all()
        q = wrap_angles(q + offset * (0.05 / offset.abs().max().clamp(min=0.05)))
        nearest = min(nearest, link_clearances(q.unsqueeze(1), LENGTHS, fractions, centers, radii, active).item())
        if offset.abs().max() < 1e-12:
            break
    hand = planar_arm_joint_positions(q, LENGTHS)[:, -1]
    assert (hand - GOAL).norm() < 1e-9  # the last waypoint is a goal configuration itself
    assert nearest > 0.02  # between cells the links may come nearer than the 5 cm margin, never into an obstacle


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_waypoints_are_finite_in_the_configurations_dtype_and_zero_without_a_path(dtype):
    grid = JointGridField()
    walled_in = torch.tensor([[[0.0, 0.0, 0.8]]], dtype=torch.float64)  # one obstacle covering the whole reach
    obstacles = torch.cat((OBSTACLES, torch.cat((walled_in, torch.full((1, 2, 3), -1.0, dtype=torch.float64)), 1)))
    centers, radii, active = scene(obstacles, dtype)
    q, goal = START.repeat(2, 1).to(dtype), GOAL.repeat(2, 1).to(dtype)
    offset, found = grid.waypoint(q, goal, centers, radii, active, LENGTHS)
    assert offset.dtype == dtype and torch.isfinite(offset).all()
    assert found.tolist() == [True, False] and torch.equal(offset[1], torch.zeros(3, dtype=dtype))
    assert (offset[0].abs() <= 3.5 * (2 * math.pi / grid.cells)).all()  # a few cells ahead, not the goal


def test_each_tasks_field_is_computed_once_and_the_oldest_go_first(monkeypatch):
    grid = JointGridField(cells=8, cache_size=2)
    computed = []
    original = grid.compute
    monkeypatch.setattr(grid, "compute", lambda goal, *rest: computed.append(len(goal)) or original(goal, *rest))
    centers, radii, active = scene(OBSTACLES.repeat(3, 1, 1))
    goals = GOAL.repeat(3, 1) + torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.01, 0.0]], dtype=torch.float64)
    first = grid.fields(goals, centers, radii, active, LENGTHS)
    assert computed == [2] and torch.equal(first[0], first[1])  # two distinct tasks in three rows
    assert torch.equal(grid.fields(goals[2:], centers[2:], radii[2:], active[2:], LENGTHS), first[2:])
    assert computed == [2]
    grid.fields(goals[:1] + 0.02, centers[:1], radii[:1], active[:1], LENGTHS)  # a third task evicts the oldest
    grid.fields(goals[2:], centers[2:], radii[2:], active[2:], LENGTHS)
    grid.fields(goals[:1], centers[:1], radii[:1], active[:1], LENGTHS)
    assert computed == [2, 1, 1]


def test_the_route_leaf_follows_the_grid_only_where_no_straight_route_is_clear():
    centers, radii, active = scene(OBSTACLES.repeat(2, 1, 1))
    targets, clear = JointGridField(margin=0.1).goal_configurations(GOAL, *scene(), LENGTHS)
    clear_start = targets[:, int(clear[0].nonzero()[0])] + 0.05  # beside a goal configuration: a straight route
    q, goal = torch.cat((START, clear_start)), GOAL.repeat(2, 1)
    straight, straight_found = straight_joint_route(q, goal, centers, radii, active, LENGTHS)
    assert straight_found.tolist() == [False, True]
    route, found = JointRouteAttractor(grid=True).route(q, goal, centers, radii, active, LENGTHS)
    grid_offset, _ = JointGridField().waypoint(q[:1], goal[:1], centers[:1], radii[:1], active[:1], LENGTHS)
    assert found.tolist() == [True, True]
    assert torch.equal(route[0], grid_offset[0]) and torch.equal(route[1], straight[1])
    assert not JointRouteAttractor().route(q, goal, centers, radii, active, LENGTHS)[1][0]


def test_bad_input_is_refused_with_the_argument_named():
    for arguments, name in (
        (dict(cells=2), "cells"),
        (dict(cells=8.0), "cells"),
        (dict(points_per_link=0), "points_per_link"),
        (dict(orientations=0), "orientations"),
        (dict(lookahead=0), "lookahead"),
        (dict(cache_size=0), "cache_size"),
        (dict(margin=-0.01), "margin"),
        (dict(margin=math.nan), "margin"),
    ):
        with pytest.raises(ValueError, match=name):
            JointGridField(**arguments)
    with pytest.raises(ValueError, match="grid"):
        JointRouteAttractor(grid="yes")
    with pytest.raises(TypeError):
        JointRouteAttractor(grid={"cell": 8})
