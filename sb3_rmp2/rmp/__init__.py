"""The math core of sb3_rmp2: RMP² in torch, and nothing else.

Imports torch only (never stable_baselines3, gymnasium or the envs), so a controller or another
RL library can use it alone: the contract (:mod:`.contract`), the solver and its backends
(:mod:`.solver`, :mod:`.backends`), leaf RMPs (:mod:`.rmps`), task maps (:mod:`.taskmaps`),
RMPflow's tree (:mod:`.rmpflow`), a closed form for checks (:mod:`.closed_form`) and
:class:`.graph.RMPGraph`, the observation -> action module that policies plug in.
"""

from sb3_rmp2.rmp.graph import RMPGraph
from sb3_rmp2.rmp.rmpflow import RMPNode, rmpflow
from sb3_rmp2.rmp.rmps import (
    CollisionBarrier,
    Damping,
    DetourAttractor,
    GoalAttractor,
    LearnedGoalRMP,
    MaskedRMP,
    ObstacleAwareResidualGoalRMP,
    ResidualGoalRMP,
    VelocityCap,
)
from sb3_rmp2.rmp.solver import BACKENDS, resolve, rmp2, root_rmp

__all__ = [
    "BACKENDS",
    "CollisionBarrier",
    "Damping",
    "DetourAttractor",
    "GoalAttractor",
    "LearnedGoalRMP",
    "MaskedRMP",
    "ObstacleAwareResidualGoalRMP",
    "RMPGraph",
    "RMPNode",
    "ResidualGoalRMP",
    "VelocityCap",
    "resolve",
    "rmp2",
    "rmpflow",
    "root_rmp",
]
