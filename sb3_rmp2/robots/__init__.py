"""Robots as units: a module per hand-written robot (the point robot, the planar arm), one generic
graph for every URDF arm of a robot file (the Panda, the iiwa, yours), and a registry from an env's
spec to its graph. Importing this package registers them."""

from sb3_rmp2.robots.planar_arm import PLANAR_ARM_GRAPHS, PlanarArmGraph
from sb3_rmp2.robots.point_reach import POINT_REACH_GRAPHS, PointReachGraph
from sb3_rmp2.robots.registry import ROBOTS, Robot, UnknownRobotError, register_robot, robot_for_spec
from sb3_rmp2.robots.urdf_arm import URDF_ARM_GRAPHS, URDFArmGraph

__all__ = [
    "PLANAR_ARM_GRAPHS",
    "POINT_REACH_GRAPHS",
    "ROBOTS",
    "URDF_ARM_GRAPHS",
    "PlanarArmGraph",
    "PointReachGraph",
    "Robot",
    "URDFArmGraph",
    "UnknownRobotError",
    "register_robot",
    "robot_for_spec",
]
