"""sb3_rmp2: RMP² (Li, Cheng et al. 2020) as a differentiable policy class for Stable-Baselines3."""

import envs  # noqa: F401  (registers the Gymnasium environments)
from sb3_rmp2.graphs import PlanarArmGraph, PointReachGraph, RMPGraph
from sb3_rmp2.npg import NPG, NPG_PRESETS
from sb3_rmp2.policies import MLP_BASELINE_KWARGS, RMP2Policy, mlp_baseline_kwargs, register_policy_aliases
from sb3_rmp2.rmpflow import RMPNode, rmpflow
from sb3_rmp2.rmps import (
    CollisionBarrier,
    Damping,
    GoalAttractor,
    LearnedGoalRMP,
    MaskedRMP,
    ResidualGoalRMP,
    VelocityCap,
)
from sb3_rmp2.solver import BACKENDS, resolve, rmp2, root_rmp

__version__ = "0.1.0"

register_policy_aliases()

__all__ = [
    "BACKENDS",
    "MLP_BASELINE_KWARGS",
    "NPG",
    "NPG_PRESETS",
    "CollisionBarrier",
    "Damping",
    "GoalAttractor",
    "LearnedGoalRMP",
    "MaskedRMP",
    "PlanarArmGraph",
    "PointReachGraph",
    "RMP2Policy",
    "RMPGraph",
    "RMPNode",
    "ResidualGoalRMP",
    "VelocityCap",
    "__version__",
    "mlp_baseline_kwargs",
    "register_policy_aliases",
    "resolve",
    "rmp2",
    "rmpflow",
    "root_rmp",
]
