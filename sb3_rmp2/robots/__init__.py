"""Robots as units: one module per robot (kinematics, task map, leaf RMPs, graph) and a registry
from an env's spec to its graph. Importing this package registers the shipped robots."""

from sb3_rmp2.robots.panda import PANDA_GRAPHS, PandaGraph
from sb3_rmp2.robots.planar_arm import PLANAR_ARM_GRAPHS, PlanarArmGraph
from sb3_rmp2.robots.point_reach import POINT_REACH_GRAPHS, PointReachGraph
from sb3_rmp2.robots.registry import ROBOTS, Robot, UnknownRobotError, register_robot, robot_for_spec

__all__ = [
    "PANDA_GRAPHS",
    "PLANAR_ARM_GRAPHS",
    "POINT_REACH_GRAPHS",
    "ROBOTS",
    "PandaGraph",
    "PlanarArmGraph",
    "PointReachGraph",
    "Robot",
    "UnknownRobotError",
    "register_robot",
    "robot_for_spec",
]
