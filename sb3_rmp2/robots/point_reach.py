"""The point robot (``sb3_rmp2/PointReach-v0``, ``PointReachOOD-v0``): its task map, leaf RMPs and graph.

:func:`point_robot_graph` builds the paper's point-robot policy (Appendix D.1.1): a goal RMP on
the position, one barrier per obstacle on its distance, damping on the position.
:class:`PointReachGraph` reads it from a point-reach observation; :data:`POINT_REACH_GRAPHS`
names its configurations. The task map is the identity on the position (plus distances).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from sb3_rmp2.envs.spec import DEFAULT_SPEC, PointReachSpec
from sb3_rmp2.rmp.contract import GoalRMP, LeafRMP, TaskMap, bind_goal_rmp
from sb3_rmp2.rmp.rmps import CollisionBarrier, Damping, MaskedRMP
from sb3_rmp2.rmp.taskmaps import distance_to_circles
from sb3_rmp2.robots.reaching import ReachingGraph, goal_features, obstacle_features
from sb3_rmp2.robots.registry import Robot, register_robot

__all__ = [
    "BARRIER_LAYOUTS",
    "DETOUR_BARRIER",
    "DETOUR_MARGIN",
    "FAST_POLICY_BARRIER",
    "POINT_REACH_GRAPHS",
    "RESIDUAL_YIELD_WITHIN",
    "TUNED_ATTRACTOR",
    "PointReachGraph",
    "point_robot_graph",
]


BARRIER_LAYOUTS = ("joint", "per_obstacle")


def point_robot_graph(
    goal_rmp: GoalRMP,
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    barrier: CollisionBarrier,
    damping: Damping,
    barrier_layout: str = "joint",
) -> tuple[TaskMap, list[LeafRMP]]:
    """Task map and leaf RMPs of the point robot among circular obstacles.

    With ``barrier_layout="joint"`` the task map is ``q (B, 2) -> [q, z (B, K), q]``: the goal
    leaf, the K obstacle distances as one leaf with a diagonal barrier metric, the damping leaf.
    With ``"per_obstacle"`` each distance is its own 1-D leaf, ``[q, z_1, ..., z_K, q]``: the same
    policy (to round-off), memory linear in K instead of quadratic (the joint leaf's K x K metric
    is dense), but more Python work per call, so slower for small K (docs/benchmarks.md).

    :param goal_rmp: a :class:`GoalRMP` (attractor, learned, residual).
    :param goal: ``(B, 2)``.
    :param centers: obstacle centres ``(B, K, 2)``.
    :param radii: obstacle radii ``(B, K)``.
    :param active: ``(B, K)`` bool, False for placeholder obstacles (their barrier is switched off).
    :param barrier_layout: ``"joint"`` or ``"per_obstacle"``.
    """
    if barrier_layout not in BARRIER_LAYOUTS:
        raise ValueError(f"barrier_layout must be one of {BARRIER_LAYOUTS}, got {barrier_layout!r}")
    if barrier_layout == "joint":

        def task_map(q: torch.Tensor) -> list[torch.Tensor]:
            return [q, distance_to_circles(q, centers, radii), q]

        barriers = [MaskedRMP(barrier, active)]
    else:

        def task_map(q: torch.Tensor) -> list[torch.Tensor]:
            distances = distance_to_circles(q, centers, radii)
            return [q, *distances.split(1, dim=1), q]

        barriers = [MaskedRMP(barrier, active[:, k]) for k in range(active.shape[1])]
    return task_map, [bind_goal_rmp(goal_rmp, goal, centers, radii, active), *barriers, damping]


TUNED_ATTRACTOR = dict(gain=100.0, alpha=0.25, eta=10.0, w_u=1.0)
"""RMPflow's attractor tuned for the point-reach env's control period (docs/learning.md): a constant
metric (``w_u = w_l = 1``), stiffness ``gain * alpha = 25`` and damping ``eta = 10`` near the goal,
so ``k dt^2 = 0.25`` and ``d dt = 1`` keep the discrete-time loop well damped; far from the goal the
pull saturates at ``gain`` (the action bound) and the speed at ``gain / eta = 10`` m/s. The default
attractor (``gain=1``) crawls; its stiffer variants (gain 20–40 with ``w_u = 10``) orbit the goal."""

FAST_POLICY_BARRIER = dict(max_acceleration=100.0, lookahead=0.05)
"""The barrier of the point robot's fast graphs (residual, attractor): the paper's, with its
accelerations capped at 100 m/s² against chattering between overlapping obstacles, and a
lookahead of half a control step (0.05 s): an action changes the position only a step later, so a
robot at 10 m/s is 1 m further before it brakes; a whole step (0.1 s) stiffened the chattering in
tight pockets. The paper's metric floor ``epsilon = 0.2`` is kept: the floor of 1 this barrier had
before the lookahead made obstacles sticky (at rest the metric ``epsilon / z^4`` outweighs the
goal's near a surface, and the robot crept away from it too slowly to reach goals 0.4–0.7 m from
an obstacle: 3.4 % of tasks in distribution). docs/learning.md, section 4."""

RESIDUAL_YIELD_WITHIN = 1.0
"""Clearance (m) within which the residual graph's learned part yields to its prior
(:class:`ResidualGoalRMP`'s ``yield_within``): trained without it, the residual pressed the robot
onto the out-of-distribution obstacles' surfaces, where the prior slides around them. 1 m against
0.5 m (obstacles touched) and 2 m (no better), on validation tasks (docs/learning.md, section 4)."""

DETOUR_MARGIN = 0.15
"""Clearance (m) by which the detouring prior's edge direction passes an obstacle
(:class:`DetourAttractor`'s ``margin``): chosen among 0–0.8 m on validation tasks (docs/learning.md,
section 7); 0.5 m and more led robots wide of goals near obstacles."""

DETOUR_BARRIER = FAST_POLICY_BARRIER | dict(lookahead=0.1, coast_when_leaving=True)
"""The barrier of the detour graphs: :data:`FAST_POLICY_BARRIER` braking a whole control step
early and coasting while the robot leaves an obstacle. Both are against the exploration noise of
training, not the mean: an untrained detour residual's stochastic policy (sampled check, 51,200
training-distribution episodes, ``python -m sb3_rmp2.bench.point_training_collisions``) collided
in 8 episodes with :data:`FAST_POLICY_BARRIER`, in 0 with this one. 5 of the 8 were launches (the
paper's barrier pushing a robot that leaves a surface to 9-12 m/s, into the next obstacle;
coasting removes them), 3 were noise kicks on a robot creeping within 3 cm of a surface at
0.1-0.3 m/s (an action moves the robot a step later; the whole-step lookahead removes them). On
the validation tasks the prior alone keeps 100 % success, no collision (docs/learning.md, section 7)."""

POINT_REACH_GRAPHS: dict[str, dict] = {
    "paper": {},
    "learned": dict(
        goal_rmp_kwargs=dict(inputs="offset", metric_offset=1.0, zero_at_goal=True),
        barrier_kwargs=dict(coast_when_leaving=True, lookahead=FAST_POLICY_BARRIER["lookahead"]),
    ),
    "residual": dict(
        goal_rmp="residual",
        goal_rmp_kwargs=dict(max_acceleration=50.0, prior_kwargs=TUNED_ATTRACTOR, yield_within=RESIDUAL_YIELD_WITHIN),
        barrier_kwargs=FAST_POLICY_BARRIER,
        damping_kwargs=dict(mass=1.0),
    ),
    "attractor": dict(
        goal_rmp="attractor",
        goal_rmp_kwargs=TUNED_ATTRACTOR,
        barrier_kwargs=FAST_POLICY_BARRIER,
        damping_kwargs=dict(mass=1.0),
    ),
    "detour": dict(
        goal_rmp="residual",
        goal_rmp_kwargs=dict(
            max_acceleration=50.0,
            prior_kwargs=TUNED_ATTRACTOR,
            yield_within=RESIDUAL_YIELD_WITHIN,
            detour_margin=DETOUR_MARGIN,
        ),
        barrier_kwargs=DETOUR_BARRIER,
        damping_kwargs=dict(mass=1.0),
    ),
    "detour_attractor": dict(
        goal_rmp="detour_attractor",
        goal_rmp_kwargs=dict(TUNED_ATTRACTOR, margin=DETOUR_MARGIN),
        barrier_kwargs=DETOUR_BARRIER,
        damping_kwargs=dict(mass=1.0),
    ),
}
"""``PointReachGraph`` arguments by name. ``"paper"``: the paper's policy class (learned goal RMP on
``[x, xd, g]``, barriers with epsilon 0.2, damping 0.1; the class defaults). ``"learned"``: the
same class re-parameterised to learn (docs/learning.md): the goal RMP reads ``[x - g, xd]``, its
metric starts near ``I`` (``metric_offset=1``) and the goal at rest is an equilibrium
(``zero_at_goal``); the paper's damping and barriers, except that a robot leaving an obstacle
coasts instead of being launched (``coast_when_leaving``) and an approaching one is braked for the
clearance left half a control step later (``lookahead=0.05``; at rest the paper's barrier). ``"residual"``: a
learned residual on :data:`TUNED_ATTRACTOR` (:class:`ResidualGoalRMP`, residual accelerations up to
the action bound) that yields to the prior within :data:`RESIDUAL_YIELD_WITHIN` of an obstacle,
with :data:`FAST_POLICY_BARRIER` and damping of mass 1: a fast prior collided
in 6 of 400 out-of-distribution episodes with the paper's barrier and damping (chattering between
overlapping obstacles at 0.1 s steps), none with these (docs/learning.md). ``"attractor"``: the
same graph without learning. ``"detour"`` (the robot's default graph): the residual on a
:class:`DetourAttractor` prior, which pulls past the obstacles that hide the goal instead of into
the pocket between them (:data:`DETOUR_MARGIN`; on the out-of-distribution test tasks 91.5 % of
goals reached by the tuned attractor, 100 % by this prior alone, docs/learning.md, section 7) and
:data:`DETOUR_BARRIER`; ``"detour_attractor"``: that prior without learning."""


class PointReachGraph(ReachingGraph):
    """The paper's point-robot RMP² policy on a point-reach observation (Appendix D.1.1).

    A barrier RMP per obstacle slot (placeholders, radius <= 0, switched off), a goal RMP on the
    position (the learned one by default; ``goal_rmp="attractor"`` for the hand-specified RMPflow
    attractor, the no-learning baseline) and damping. Offsets come from the env's published
    :class:`sb3_rmp2.envs.spec.PointReachSpec`.

    :param spec: the env's observation layout and action scale.
    :param goal_rmp: ``"learned"``, ``"residual"``, ``"attractor"``, ``"detour_attractor"``, a goal RMP class or
        instance (:func:`make_goal_rmp`).
    :param goal_rmp_kwargs: arguments of :class:`LearnedGoalRMP` or :class:`GoalAttractor`.
    :param barrier_kwargs: arguments of :class:`CollisionBarrier`.
    :param damping_kwargs: arguments of :class:`Damping`.
    :param barrier_layout: one leaf for all obstacles or one each, see :func:`point_robot_graph`.
    :param solver_options: ``backend``, ``max_action``, ``compile_solve``, ``solve_in_float64``,
        ``compile_after_seconds`` of :class:`RMPGraph`.
    """

    spec_class = PointReachSpec

    def __init__(
        self,
        spec: PointReachSpec = DEFAULT_SPEC,
        goal_rmp: str | type | nn.Module = "learned",
        goal_rmp_kwargs: dict | None = None,
        barrier_kwargs: dict | None = None,
        damping_kwargs: dict | None = None,
        barrier_layout: str = "joint",
        **solver_options: Any,
    ) -> None:
        if barrier_layout not in BARRIER_LAYOUTS:
            raise ValueError(f"barrier_layout must be one of {BARRIER_LAYOUTS}, got {barrier_layout!r}")
        super().__init__(spec, goal_rmp, goal_rmp_kwargs, barrier_kwargs, damping_kwargs, **solver_options)
        self.barrier_layout = barrier_layout

    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        c = self.context(observation)
        task_map, leaves = point_robot_graph(
            self.goal_rmp, c.goal, c.centers, c.radii, c.active, self.barrier, self.damping, self.barrier_layout
        )
        return c.q, c.qd, task_map, leaves


class RelativeValueFeatures(nn.Module):
    """Goal- and obstacle-relative features of a point robot's observation.

    Per sample: ``e = x - g`` (w), ``|e|``, ``xd`` (w), the speed towards the goal
    ``-xd . e / |e|``, and per obstacle slot ``o_k - x`` (w), the distance to its surface
    ``|o_k - x| - r_k`` and a presence flag (all zero for an empty slot).

    :param spec: the point robot's observation layout.
    """

    def __init__(self, spec: PointReachSpec) -> None:
        super().__init__()
        if not isinstance(spec, PointReachSpec):
            raise ValueError(
                f"value_features='relative' needs a point robot (PointReachSpec), got {type(spec).__name__}: "
                "an arm's goal is in the workspace, its configuration in joint space"
            )
        self.spec = spec
        w, k = spec.workspace_dim, spec.max_obstacles
        self.size = 2 * w + 2 + k * (w + 2)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """:param observation: ``(B, spec.size)``. :return: ``(B, self.size)``."""
        spec = self.spec
        position, velocity, goal = (observation[:, part] for part in (spec.configuration, spec.velocity, spec.goal))
        radii = spec.obstacle_radii(observation)
        to_obstacle = spec.obstacle_centers(observation) - position.unsqueeze(1)  # (B, K, w)
        clearance = to_obstacle.norm(dim=-1, keepdim=True) - radii.unsqueeze(-1)
        return torch.cat([goal_features(position, velocity, goal), obstacle_features(to_obstacle, clearance, radii)], dim=1)


register_robot(
    Robot(
        "point_reach",
        PointReachSpec,
        PointReachGraph,
        POINT_REACH_GRAPHS,
        default_graph="detour",
        relative_value_features=RelativeValueFeatures,
    )
)
