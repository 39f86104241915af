"""What every reaching robot's graph shares: :class:`ReachingGraph` (the spec, the goal RMP,
barrier and damping from arguments, the observation check, the context read from an observation).

A goal RMP is given as a name (``"learned"``, ``"residual"``, ``"attractor"``), a class (built with
``goal_rmp_kwargs``) or an instance (used as it is); whatever it is, it must follow
:class:`sb3_rmp2.rmp.contract.GoalRMP` (``bind(goal)`` gives its leaf RMP).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import torch
from torch import nn

from sb3_rmp2.envs.spec import PLACEHOLDER_RADIUS, ReachingSpec
from sb3_rmp2.rmp.contract import GoalRMP
from sb3_rmp2.rmp.graph import RMPGraph
from sb3_rmp2.rmp.rmps import (
    CollisionBarrier,
    Damping,
    DetourAttractor,
    GoalAttractor,
    LearnedGoalRMP,
    ObstacleAwareResidualGoalRMP,
    ResidualGoalRMP,
)

__all__ = [
    "GOAL_RMPS",
    "ReachingContext",
    "ReachingGraph",
    "check_reaching_observation",
    "make_goal_rmp",
    "make_leaf_rmps",
]

GOAL_RMPS: dict[str, type[nn.Module]] = {
    "learned": LearnedGoalRMP,
    "attractor": GoalAttractor,
    "residual": ResidualGoalRMP,
    "obstacle_residual": ObstacleAwareResidualGoalRMP,
    "detour_attractor": DetourAttractor,
}
"""The goal RMPs a graph accepts by name."""


def make_goal_rmp(goal_rmp: Any, goal_rmp_kwargs: dict | None, goal_dim: int, max_obstacles: int | None = None) -> nn.Module:
    """The goal RMP of a reaching graph from a name of :data:`GOAL_RMPS`, a class or an instance.

    A learned RMP class gets ``dim`` and ``context_dim`` = ``goal_dim`` unless given, an
    obstacle-aware one ``max_obstacles`` (the env's obstacle slots) too.
    """
    kwargs = dict(goal_rmp_kwargs or {})
    if isinstance(goal_rmp, str):
        if goal_rmp not in GOAL_RMPS:
            raise ValueError(f"goal_rmp must be one of {sorted(GOAL_RMPS)}, a class or an instance, got {goal_rmp!r}")
        goal_rmp = GOAL_RMPS[goal_rmp]
    if isinstance(goal_rmp, type):
        if issubclass(goal_rmp, LearnedGoalRMP):
            kwargs.setdefault("dim", goal_dim)
            kwargs.setdefault("context_dim", goal_dim)
        if issubclass(goal_rmp, ObstacleAwareResidualGoalRMP) and max_obstacles is not None:
            kwargs.setdefault("max_obstacles", max_obstacles)
        goal_rmp = goal_rmp(**kwargs)
    elif kwargs:
        raise ValueError("goal_rmp_kwargs apply to a goal_rmp name or class, not to an instance")
    if not isinstance(goal_rmp, GoalRMP):
        raise TypeError(f"goal_rmp must follow the GoalRMP protocol (a bind(goal) method), got {type(goal_rmp).__name__}")
    return goal_rmp


def make_leaf_rmps(
    goal_rmp: Any,
    goal_rmp_kwargs: dict | None,
    barrier_kwargs: dict | None,
    damping_kwargs: dict | None,
    goal_dim: int,
    max_obstacles: int | None = None,
) -> tuple[nn.Module, CollisionBarrier, Damping]:
    """The goal RMP (:func:`make_goal_rmp`), the barrier and the damping RMP of a reaching graph."""
    return (
        make_goal_rmp(goal_rmp, goal_rmp_kwargs, goal_dim, max_obstacles),
        CollisionBarrier(**(barrier_kwargs or {})),
        Damping(**(damping_kwargs or {})),
    )


def check_reaching_observation(spec: ReachingSpec, observation: torch.Tensor) -> None:
    """Refuse observations that are not in the env's units: every obstacle radius must be
    ``PLACEHOLDER_RADIUS`` (an empty slot) or positive.

    Normalised observations (SB3's ``VecNormalize(norm_obs=True)``, RL Zoo's ``normalize: true``)
    break this at the first call: radii become ~N(0, 1) and placeholders leave -1. The graph
    would read them as metres, and out of distribution 54 of 200 episodes collided that way.
    """
    radii = spec.obstacle_radii(observation)
    valid = (radii == PLACEHOLDER_RADIUS) | (radii > 0)
    if not bool(valid.all()):
        rows = (~valid).any(dim=1).nonzero().flatten().tolist()
        raise ValueError(
            f"observation rows {rows[:10]} hold obstacle radii that are neither {PLACEHOLDER_RADIUS:g} (an empty slot) nor "
            "positive: the observations are not in the env's units. RMP2Policy reads positions and radii as the env "
            "publishes them; do not normalise them: VecNormalize(env, norm_obs=False) (RL Zoo: "
            "normalize: \"{'norm_obs': False, 'norm_reward': True}\") or no observation wrapper that rescales"
        )


class ReachingContext(NamedTuple):
    """What a reaching graph reads from an observation batch ``(B, n_obs)``."""

    q: torch.Tensor  # (B, d) configuration
    qd: torch.Tensor  # (B, d) velocity
    goal: torch.Tensor  # (B, w)
    centers: torch.Tensor  # (B, K, w)
    radii: torch.Tensor  # (B, K), PLACEHOLDER_RADIUS for empty slots
    active: torch.Tensor  # (B, K) bool, False for empty slots


class ReachingGraph(RMPGraph):
    """The part every reaching robot's graph shares: its spec (of class :attr:`spec_class`), the goal
    RMP, barrier and damping built from arguments, the refusal of observations not in the env's
    units, and :meth:`context`. Subclasses implement :meth:`RMPGraph.build` with :meth:`context`.
    """

    spec_class: type[ReachingSpec] = ReachingSpec

    def __init__(
        self,
        spec: ReachingSpec,
        goal_rmp: Any,
        goal_rmp_kwargs: dict | None,
        barrier_kwargs: dict | None,
        damping_kwargs: dict | None,
        **solver_options: Any,
    ) -> None:
        if not isinstance(spec, self.spec_class):
            raise TypeError(f"spec must be a {self.spec_class.__name__}, got {type(spec).__name__}")
        super().__init__(spec.size, spec.configuration_dim, spec.action_scale, **solver_options)
        self.spec = spec
        self.goal_rmp, self.barrier, self.damping = make_leaf_rmps(
            goal_rmp, goal_rmp_kwargs, barrier_kwargs, damping_kwargs, spec.workspace_dim, spec.max_obstacles
        )

    def check_observation(self, observation: torch.Tensor) -> None:
        check_reaching_observation(self.spec, observation)

    def residual_prior(self, needed_by: str) -> nn.Module:
        """The hand-specified prior of this graph's residual goal RMP: the goal RMP a candidate run
        "without learning" uses. A ValueError starting with ``needed_by`` where the goal RMP is no
        :class:`ResidualGoalRMP`."""
        if not isinstance(self.goal_rmp, ResidualGoalRMP):
            raise ValueError(
                f"{needed_by} needs a residual goal RMP (goal_rmp='residual'), got {type(self.goal_rmp).__name__}"
            )
        return self.goal_rmp.prior

    def context(self, observation: torch.Tensor) -> ReachingContext:
        spec = self.spec
        radii = spec.obstacle_radii(observation)
        return ReachingContext(
            observation[:, spec.configuration],
            observation[:, spec.velocity],
            observation[:, spec.goal],
            spec.obstacle_centers(observation),
            radii,
            radii > 0,
        )


# --- value features (the critic's inputs, sb3_rmp2.value_features) ---------------------------------
def goal_features(position: torch.Tensor, velocity: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """``e = x - g`` (w), ``|e|``, ``xd`` (w) and the speed towards the goal ``-xd . e / |e|``.

    :param position: ``(B, w)``. :param velocity: ``(B, w)``. :param goal: ``(B, w)``.
    :return: ``(B, 2 w + 2)``.
    """
    offset = position - goal
    distance = offset.norm(dim=1, keepdim=True)
    approach = -(velocity * offset).sum(dim=1, keepdim=True) / distance.clamp(min=1e-3)
    return torch.cat([offset, distance, velocity, approach], dim=1)


def obstacle_features(to_obstacle: torch.Tensor, clearance: torch.Tensor, radii: torch.Tensor) -> torch.Tensor:
    """Per obstacle slot the vector to it, a clearance and a presence flag, zero for empty slots.

    :param to_obstacle: ``(B, K, w)``. :param clearance: ``(B, K, 1)``. :param radii: ``(B, K)``
        (empty slots: not positive). :return: ``(B, K * (w + 2))``.
    """
    present = (radii > 0).to(to_obstacle.dtype).unsqueeze(-1)  # (B, K, 1)
    return torch.cat([to_obstacle * present, clearance * present, present], dim=-1).flatten(1)
