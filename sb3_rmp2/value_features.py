"""Inputs of the value function (critic) that make the return easy to fit.

The return of a reaching episode is mostly a function of where the robot is relative to its goal
and to its obstacles; the raw observation gives absolute positions (an arm's: joint angles, from
which the end effector's position is a trigonometric sum), from which a tanh MLP has to learn
differences, norms and forward kinematics. A robot's relative features hand it those directly:
a module of the robot's own, named in its registry entry (``Robot.relative_value_features``; the
point robot's and the planar arm's are in their modules). The actor (the RMP² graph) is
untouched: these features only change the value fit and through it the advantage estimates
(docs/learning.md, section 3: the fit and the return improved, the measured gradient
signal-to-noise did not change; docs/results.md for the arm).
"""

from __future__ import annotations

from torch import nn

from sb3_rmp2.envs.spec import ReachingSpec

__all__ = ["VALUE_FEATURES", "value_features_module"]

VALUE_FEATURES = ("observation", "relative")
"""What the critic reads: the raw observation, or the robot's relative features."""


def value_features_module(kind: str, spec: ReachingSpec | None) -> nn.Module | None:
    """The critic's input module for ``kind`` (one of :data:`VALUE_FEATURES`); None: the raw observation."""
    if kind not in VALUE_FEATURES:
        raise ValueError(f"value_features must be one of {VALUE_FEATURES}, got {kind!r}")
    if kind == "observation":
        return None
    from sb3_rmp2.robots.registry import ROBOTS, UnknownRobotError, robot_for_spec

    try:
        module = robot_for_spec(spec).relative_value_features
    except UnknownRobotError:
        module = None
    if module is None:
        having = sorted(robot.name for robot in ROBOTS.values() if robot.relative_value_features is not None)
        raise ValueError(
            f"value_features='relative' is built for the robots {having}, got {type(spec).__name__}: "
            "use value_features='observation'"
        )
    return module(spec)
