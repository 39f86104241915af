"""The robot registry: which graph reads the observations of an env's :class:`ReachingSpec`.

:class:`sb3_rmp2.RMP2Policy`, train.py, evaluation and plots look a robot up here by the spec its
env publishes (``env.task_spec``, or the observation space's ``task_spec``), never by env id.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from torch import nn

from sb3_rmp2.envs.spec import ReachingSpec
from sb3_rmp2.rmp.graph import RMPGraph

__all__ = ["ROBOTS", "Robot", "UnknownRobotError", "register_robot", "robot_for_spec"]


class UnknownRobotError(LookupError):
    """No registered robot reads this spec."""


@dataclass(frozen=True)
class Robot:
    """A robot as one unit: the spec class its envs publish and the graph that reads it.

    :param name: a short name (``"point_reach"``).
    :param spec_class: the :class:`ReachingSpec` subclass of its envs.
    :param graph_class: the :class:`RMPGraph` subclass; built as ``graph_class(spec=spec, **kwargs)``.
    :param graphs: named graph configurations (``graph_class`` keyword arguments); ``"paper"`` is
        the paper's policy class (the learned goal RMP from scratch).
    :param relative_value_features: the module of the robot's relative value features, or None.
    :param default_graph: the configuration :class:`RMP2Policy` and train.py build when none is
        named (the shipped robots': ``"residual"``, a learned residual on the robot's tuned prior).
    """

    name: str
    spec_class: type[ReachingSpec]
    graph_class: type[RMPGraph]
    graphs: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: {"paper": {}})
    default_graph: str = "paper"
    relative_value_features: type[nn.Module] | None = None
    """``value_features="relative"``'s critic input: a module ``(spec)`` mapping observations
    ``(B, spec.size)`` to ``(B, module.size)`` goal- and obstacle-relative features; None: none."""

    def __post_init__(self) -> None:
        if not (isinstance(self.spec_class, type) and issubclass(self.spec_class, ReachingSpec)):
            raise TypeError(f"spec_class must be a ReachingSpec subclass, got {self.spec_class!r}")
        if not (isinstance(self.graph_class, type) and issubclass(self.graph_class, RMPGraph)):
            raise TypeError(f"graph_class must be an RMPGraph subclass, got {self.graph_class!r}")
        if self.default_graph not in self.graphs:
            raise ValueError(f"default_graph {self.default_graph!r} is not one of the graphs {sorted(self.graphs)}")

    def graph_kwargs(self, spec: ReachingSpec, graph: str | None = None, **overrides: Any) -> dict[str, Any]:
        """Keyword arguments of :attr:`graph_class` for ``spec``: the named configuration
        (``None``: :attr:`default_graph`), then ``overrides``."""
        name = self.default_graph if graph is None else graph
        if name not in self.graphs:
            raise ValueError(f"graph must be one of {sorted(self.graphs)} for the {self.name} robot, got {graph!r}")
        return {**self.graphs[name], "spec": spec, **overrides}

    def make_graph(self, spec: ReachingSpec, graph: str | None = None, **overrides: Any) -> RMPGraph:
        """The graph for ``spec``, see :meth:`graph_kwargs`."""
        return self.graph_class(**self.graph_kwargs(spec, graph, **overrides))


ROBOTS: dict[type[ReachingSpec], Robot] = {}
"""Registered robots by spec class."""


def register_robot(robot: Robot) -> Robot:
    """Register ``robot`` for its spec class (idempotent for an equal robot; another robot for a
    registered spec class is refused)."""
    registered = ROBOTS.get(robot.spec_class)
    if registered is not None and registered != robot:
        raise ValueError(f"{robot.spec_class.__name__} is registered for the robot {registered.name!r} already")
    ROBOTS[robot.spec_class] = robot
    return robot


def robot_for_spec(spec: Any) -> Robot:
    """The robot registered for ``spec``'s class (or its nearest registered base class)."""
    if not isinstance(spec, ReachingSpec):
        raise UnknownRobotError(
            f"expected a ReachingSpec (an env's task_spec), got {type(spec).__name__}: is this a reaching env of sb3_rmp2?"
        )
    for cls in type(spec).__mro__:
        if cls in ROBOTS:
            return ROBOTS[cls]
    raise UnknownRobotError(
        f"no robot is registered for {type(spec).__name__}; register one with sb3_rmp2.robots.register_robot "
        f"(registered: {sorted(cls.__name__ for cls in ROBOTS)})"
    )
