"""sb3_rmp2: RMP² (Li, Cheng et al. 2020) as a differentiable policy class for Stable-Baselines3.

The top level is lazy (PEP 562): a name is imported when first used, so the math core costs
torch only (``from sb3_rmp2 import rmp2`` loads neither Stable-Baselines3 nor Gymnasium).
``import sb3_rmp2`` registers the Gymnasium envs once Gymnasium is imported and the
``"RMP2Policy"`` alias once Stable-Baselines3 (and sb3-contrib) are, in any import order.

Layers (imports point downwards only; docs/architecture.md):
``sb3_rmp2.rmp`` (math core, torch) <- ``sb3_rmp2.robots`` (one module per robot, registry)
<- ``sb3_rmp2.policies``, ``sb3_rmp2.npg``, vec envs, evaluation (SB3 glue) <- CLI;
``sb3_rmp2.envs`` (numpy + Gymnasium) beside them.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

from sb3_rmp2._envs_folder import find_envs_where_the_link_is_missing
from sb3_rmp2._import_hooks import when_imported

__version__ = "0.3.0"

_LAZY = {
    # the math core (torch only)
    "BACKENDS": "sb3_rmp2.rmp.solver",
    "resolve": "sb3_rmp2.rmp.solver",
    "rmp2": "sb3_rmp2.rmp.solver",
    "root_rmp": "sb3_rmp2.rmp.solver",
    "RMPNode": "sb3_rmp2.rmp.rmpflow",
    "rmpflow": "sb3_rmp2.rmp.rmpflow",
    "RMPGraph": "sb3_rmp2.rmp.graph",
    "CollisionBarrier": "sb3_rmp2.rmp.rmps",
    "Damping": "sb3_rmp2.rmp.rmps",
    "GoalAttractor": "sb3_rmp2.rmp.rmps",
    "LearnedGoalRMP": "sb3_rmp2.rmp.rmps",
    "MaskedRMP": "sb3_rmp2.rmp.rmps",
    "ObstacleAwareResidualGoalRMP": "sb3_rmp2.rmp.rmps",
    "ResidualGoalRMP": "sb3_rmp2.rmp.rmps",
    "VelocityCap": "sb3_rmp2.rmp.rmps",
    # robots (torch + the envs' specs)
    "PlanarArmGraph": "sb3_rmp2.robots",
    "PointReachGraph": "sb3_rmp2.robots",
    "Robot": "sb3_rmp2.robots",
    "register_robot": "sb3_rmp2.robots",
    # SB3 glue
    "MLP_BASELINE_KWARGS": "sb3_rmp2.policies",
    "RMP2Policy": "sb3_rmp2.policies",
    "mlp_baseline_kwargs": "sb3_rmp2.policies",
    "register_policy_aliases": "sb3_rmp2.policies",
    "NPG": "sb3_rmp2.npg",
    "NPG_PRESETS": "sb3_rmp2.npg",
}

__all__ = [*sorted(_LAZY), "__version__"]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'sb3_rmp2' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


def _register_envs() -> None:
    importlib.import_module("sb3_rmp2.envs.registration")  # registers the ids on import


def _register_policy_aliases() -> None:
    policies = sys.modules.get("sb3_rmp2.policies")
    if policies is not None and not hasattr(policies, "register_policy_aliases"):
        # sb3_rmp2.policies is being imported (it imports stable_baselines3, which runs this hook
        # before the module is complete): it registers the aliases itself when it is.
        return
    importlib.import_module("sb3_rmp2.policies").register_policy_aliases()


find_envs_where_the_link_is_missing()
when_imported("gymnasium", _register_envs)
when_imported("stable_baselines3", _register_policy_aliases)
when_imported("sb3_contrib", _register_policy_aliases)
