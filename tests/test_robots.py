"""The robot registry: spec -> robot -> graph, and its errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sb3_rmp2.envs.observation_box import ReachingObservationBox
from sb3_rmp2.envs.spec import DEFAULT_SPEC, PlanarArmSpec, PointReachSpec
from sb3_rmp2.robots import ROBOTS, PlanarArmGraph, PointReachGraph, Robot, UnknownRobotError, register_robot, robot_for_spec


def test_each_shipped_spec_maps_to_its_graph_and_subclasses_inherit_it():
    assert robot_for_spec(DEFAULT_SPEC).graph_class is PointReachGraph
    assert robot_for_spec(PlanarArmSpec(n_links=5)).graph_class is PlanarArmGraph

    @dataclasses.dataclass(frozen=True)
    class WiderPointSpec(PointReachSpec):
        max_obstacles: int = 5

    graph = robot_for_spec(WiderPointSpec()).make_graph(WiderPointSpec(), "attractor")
    assert graph.observation_size == WiderPointSpec().size == 21


def test_unknown_specs_and_conflicting_registrations_are_refused():
    with pytest.raises(UnknownRobotError, match="expected a ReachingSpec"):
        robot_for_spec(object())
    with pytest.raises(ValueError, match="registered for the robot 'point_reach' already"):
        register_robot(Robot("impostor", PointReachSpec, PlanarArmGraph))
    assert register_robot(ROBOTS[PointReachSpec]) is ROBOTS[PointReachSpec]  # idempotent
    with pytest.raises(ValueError, match="default_graph 'fast' is not one of the graphs"):
        Robot("x", PointReachSpec, PointReachGraph, {"paper": {}}, default_graph="fast")
    with pytest.raises(TypeError, match="graph_class must be an RMPGraph subclass"):
        Robot("x", PointReachSpec, dict)
    with pytest.raises(ValueError, match="graph must be one of"):
        ROBOTS[PointReachSpec].graph_kwargs(DEFAULT_SPEC, "fast")


def test_the_observation_box_carries_a_spec_of_its_shape():
    box = ReachingObservationBox(np.full(15, -1.0, np.float32), np.full(15, 1.0, np.float32), DEFAULT_SPEC)
    assert box.task_spec is DEFAULT_SPEC and box.shape == (15,)
    with pytest.raises(ValueError, match="lays out 15 numbers, the box has shape"):
        ReachingObservationBox(np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32), DEFAULT_SPEC)
    with pytest.raises(TypeError, match="task_spec must be a ReachingSpec"):
        ReachingObservationBox(np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32), "point")
