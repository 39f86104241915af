"""The planar N-link arm (``sb3_rmp2/PlanarArmReach-v0``): task map, leaf RMPs, graph, named graphs.

The task map is a DAG: the forward kinematics (:func:`planar_arm_joint_positions`, in
:mod:`sb3_rmp2.robots.planar_arm_kinematics` and exported here) are computed once and shared by
the end-effector leaf and every control point on the links.
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from sb3_rmp2.envs.spec import PlanarArmSpec
from sb3_rmp2.rmp.contract import GoalRMP, LeafRMP, TaskMap, bind_goal_rmp
from sb3_rmp2.rmp.rmps import CollisionBarrier, Damping, MaskedRMP, RowBarrier, VelocityCap
from sb3_rmp2.rmp.taskmaps import distance_to_circles
from sb3_rmp2.robots.planar_arm_candidates import candidate_rows
from sb3_rmp2.robots.planar_arm_kinematics import planar_arm_joint_positions, planar_arm_link_points
from sb3_rmp2.robots.planar_arm_rollout import rollout_env_config, simulate_planar_arm
from sb3_rmp2.robots.planar_arm_route import JointRouteAttractor, RouteRows
from sb3_rmp2.robots.reaching import ReachingGraph, goal_features, obstacle_features
from sb3_rmp2.robots.registry import Robot, register_robot
from sb3_rmp2.robots.rollout_selection import RolloutOutcome, RolloutSelector

__all__ = [
    "ARM_BARRIER",
    "ARM_FALLBACK_CANDIDATES",
    "ARM_FINE_ROUTE_CANDIDATES",
    "ARM_ROLLOUT_CANDIDATES",
    "ARM_STRONG_ROUTE_CANDIDATES",
    "ARM_TUNED_ATTRACTOR",
    "PLANAR_ARM_GRAPHS",
    "ROUTE_BARRIER",
    "PlanarArmGraph",
    "control_point_margin",
    "planar_arm_graph",
    "planar_arm_joint_positions",
    "planar_arm_link_points",
    "with_prior_fallback",
]


ARM_TUNED_ATTRACTOR = dict(gain=3.0, alpha=20.0, eta=10.0, w_u=100.0, w_l=100.0)
"""RMPflow's attractor at the planar arm's end effector, tuned on validation tasks (docs/results.md):
a constant metric of 100, so the goal outweighs the joint-space damping and velocity cap
(the default's metric 1–10 leaves the end effector 0.16 m short on average), stiffness
``gain * alpha = 60``, damping ``eta = 10`` and a pull that saturates at ``gain = 3`` m/s², so the
end effector cruises at ``gain / eta = 0.3`` m/s. The first tuning (gain 10, alpha 10: 1 m/s) was
not safe: with random residual weights 10 of 5,000 episodes collided (the arm at its 1 rad/s joint
limit with saturated actions cannot brake within one 0.1 s step), and the attractor alone 1 of
200 validation tasks; with gain 3 none of 5,000 and none of 400, at 84 % success (82 % before)."""

ROUTE_BARRIER = dict(lookahead=0.05)
"""The route graphs' barrier: the paper's, braking half a step (0.05 s) early. The residual trained
beside the route collided in 7 of 8,000 fresh evaluation episodes with the paper's barrier, with
its joints at the 1 rad/s limit, and in none with this one; the route prior alone in 1 of 1,500
validation, test and fresh episodes with it, none without (docs/results.md)."""

ARM_BARRIER = dict(lookahead=0.1, length_scale=0.3)
"""A barrier sized for the arm: the paper's, with distances read in units of 0.3 m and braking one
step (0.1 s) early. The paper's metric ``0.2 / z^4`` was sized for the point robot's 1 m obstacles;
at the arm's 10 cm it is 2,000, twenty times the end effector's 100, and links 10–15 cm from an
obstacle held the arm off its goal (docs/learning.md, section 8). Chosen on validation tasks and
random residual weights (length scales 0.1–0.5, lookaheads 0.05 and 0.1): beside the route,
91.75 % of 400 and 91.7 % of 1,000 validation tasks, none collided (85.2 % of the 1,000 with
:data:`ROUTE_BARRIER`), and none of 400 episodes with random residual weights; at 0.2, 1 of 100
random-weight episodes collided, and with a 0.05 s lookahead 5 of the 1,000 validation ones."""

ARM_ROLLOUT_CANDIDATES: tuple[dict, ...] = (
    {},  # the route prior with the joint grid (route_grid_attractor)
    {"joint_route": False},  # the tuned attractor beside the arm's barrier, no route
    {"joint_route_kwargs": {"grid": True, "gain": 6.0}},  # the route pulling twice as hard at saturation
    {"barrier_kwargs": dict(ARM_BARRIER, length_scale=0.5)},  # a stronger barrier: distances in units of 0.5 m
    {"joint_route_kwargs": {"grid": True, "eta": 1.0}},  # the route damped half as much
    {"joint_route_kwargs": {"grid": True, "weight": 5.0}},  # the route's metric halved
    {"joint_route_kwargs": {"grid": {"margin": 0.04}}},  # the grid's cells 4 cm clear, not 5
    {"barrier_kwargs": dict(ARM_BARRIER, lookahead=0.15)},  # the barrier braking 0.15 s early, not 0.1
)
"""The route graphs' candidates for :class:`~sb3_rmp2.robots.rollout_selection.RolloutSelector`
(``"route_planned"``, ``"route_planned_attractor"``), in the order tried: each the graph's own
configuration with some arguments replaced. Chosen on the 1,000 validation tasks seeded 60,000,
greedily (each the one that adds the most tasks reached to those before it), from 18 variants of
docs/learning.md's tables whose barriers are the arm's or stronger (weaker ones, the barrier's
length scale 0.15 or 0.2, were left out: the issue keeps the barriers as they are), and checked on
the 400 seeded 50,000: the first alone reaches 92.6 % and 94.5 %, the eight 95.5 % and 96.5 %."""

ARM_STRONG_ROUTE_CANDIDATES: tuple[dict, ...] = ARM_ROLLOUT_CANDIDATES + tuple(
    {"joint_route_kwargs": {"grid": {"margin": margin}, "gain": gain, "weight": weight, "eta": eta}}
    for margin, gain, weight, eta in (
        (0.03, 6.0, 40.0, 1.0),
        (0.03, 6.0, 20.0, 1.0),
        (0.05, 6.0, 40.0, 2.0),
        (0.03, 3.0, 10.0, 1.0),
        (0.04, 6.0, 40.0, 1.0),
    )
)
""":data:`ARM_ROLLOUT_CANDIDATES` and 5 routes that pull harder, with more weight, and follow a
grid of cells 3–5 cm clear (``"route_planned_strong_attractor"``). Picked greedily (session 54) from
36 combinations of the grid's margin (3, 4, 5 cm), the route's pull (3, 6 rad/s²), metric (10, 20,
40) and damping (1, 2) on the 45 of the 1,000 validation tasks seeded 60,000 that the 8 fail:
95.5 % -> 97.3 %; on the 400 seeded 50,000, held out, 96.5 % -> 98.0 %. The barrier is the arm's."""

ARM_FINE_ROUTE_CANDIDATES: tuple[dict, ...] = ARM_STRONG_ROUTE_CANDIDATES + tuple(
    {"joint_route_kwargs": {"grid": grid, "gain": gain, "weight": 40.0, "eta": eta}}
    for grid, gain, eta in (
        ({"margin": 0.04, "cells": 48, "lookahead": 1}, 10.0, 2.0),
        ({"margin": 0.03, "cells": 48}, 6.0, 1.0),
        ({"margin": 0.04, "lookahead": 3}, 10.0, 1.0),
        ({"margin": 0.04, "cells": 48, "lookahead": 1}, 6.0, 1.0),
        ({"margin": 0.03, "lookahead": 1}, 10.0, 2.0),
    )
)
""":data:`ARM_STRONG_ROUTE_CANDIDATES` and 5 routes with metric 40 along finer grids (48 angles a
joint, not 32) or nearer waypoints (1 or 3 steps ahead, not 2), pulling at 6 or 10 rad/s²
(``"route_planned_fine_attractor"``). Picked greedily (session 55) from 144 combinations of the
grid's margin (3, 4, 5 cm), cells (32, 48) and lookahead (1, 2, 3) and the route's pull (6, 10),
metric (20, 40) and damping (1, 2), on the 72 of the 2,000 validation tasks seeded 70,000 that the
13 fail, each pick adding at least 2 of them: 96.4 % -> 97.5 %; on the 1,000 seeded 50,000, held
out, 97.2 % -> 98.0 %. The barrier is the arm's."""


def with_prior_fallback(candidates: tuple[dict, ...]) -> tuple[dict, ...]:
    """``candidates`` (with the learned residual), then the same with the residual's prior alone."""
    return candidates + tuple(dict(candidate, learned=False) for candidate in candidates)


ARM_FALLBACK_CANDIDATES: tuple[dict, ...] = with_prior_fallback(ARM_ROLLOUT_CANDIDATES)
"""``"route_planned_fallback"``'s candidates: :data:`ARM_ROLLOUT_CANDIDATES` with the learned
residual, then the same with the residual's prior alone. A task that the prior reaches is then
reached by the learned policy too, with the residual wherever a residual candidate reaches it:
the residual trained on :data:`ARM_ROLLOUT_CANDIDATES` alone reached fewer of 1,000 fresh tasks
than its prior on 7 of 8 seeds (96.35 % against 96.7 %), trained on these more on all 8 (97.05 %;
docs/results.md, the planar arm)."""

_RESIDUAL = dict(goal_rmp="residual", goal_rmp_kwargs=dict(prior_kwargs=ARM_TUNED_ATTRACTOR))
_ATTRACTOR = dict(goal_rmp="attractor", goal_rmp_kwargs=ARM_TUNED_ATTRACTOR)
_PLANNED = dict(
    joint_route=True, joint_route_kwargs=dict(grid=True), barrier_kwargs=ARM_BARRIER, rollout_candidates=ARM_ROLLOUT_CANDIDATES
)

PLANAR_ARM_GRAPHS: dict[str, dict] = {
    "paper": {},
    "residual": _RESIDUAL,
    "attractor": _ATTRACTOR,
    "route": dict(_RESIDUAL, joint_route=True, barrier_kwargs=ROUTE_BARRIER),
    "route_attractor": dict(_ATTRACTOR, joint_route=True, barrier_kwargs=ROUTE_BARRIER),
    "route_scaled": dict(_RESIDUAL, joint_route=True, barrier_kwargs=ARM_BARRIER),
    "route_scaled_attractor": dict(_ATTRACTOR, joint_route=True, barrier_kwargs=ARM_BARRIER),
    "route_grid": dict(_RESIDUAL, joint_route=True, joint_route_kwargs=dict(grid=True), barrier_kwargs=ARM_BARRIER),
    "route_grid_attractor": dict(_ATTRACTOR, joint_route=True, joint_route_kwargs=dict(grid=True), barrier_kwargs=ARM_BARRIER),
    "route_planned": dict(_RESIDUAL, **_PLANNED),
    "route_planned_attractor": dict(_ATTRACTOR, **_PLANNED),
    "route_planned_fallback": dict(_RESIDUAL, **dict(_PLANNED, rollout_candidates=ARM_FALLBACK_CANDIDATES)),
    "route_planned_strong_attractor": dict(_ATTRACTOR, **dict(_PLANNED, rollout_candidates=ARM_STRONG_ROUTE_CANDIDATES)),
    "route_planned_strong_fallback": dict(
        _RESIDUAL, **dict(_PLANNED, rollout_candidates=with_prior_fallback(ARM_STRONG_ROUTE_CANDIDATES))
    ),
    "route_planned_fine_attractor": dict(_ATTRACTOR, **dict(_PLANNED, rollout_candidates=ARM_FINE_ROUTE_CANDIDATES)),
    "route_planned_fine_fallback": dict(
        _RESIDUAL, **dict(_PLANNED, rollout_candidates=with_prior_fallback(ARM_FINE_ROUTE_CANDIDATES))
    ),
}
"""``PlanarArmGraph`` arguments by name: the paper-style learned goal RMP at the end effector, a
learned residual on :data:`ARM_TUNED_ATTRACTOR`, or that attractor alone (barriers, damping and
velocity cap as in :class:`PlanarArmGraph`); ``"route"`` and ``"route_attractor"``: the residual and
the attractor with a :class:`JointRouteAttractor` beside them and :data:`ROUTE_BARRIER` (issue 33);
``"route_scaled"`` and ``"route_scaled_attractor"``: the same with :data:`ARM_BARRIER`;
``"route_grid"`` and ``"route_grid_attractor"``: those, with the route following a
:class:`~sb3_rmp2.robots.planar_arm_grid.JointGridField` where no straight one is clear;
``"route_planned"`` and ``"route_planned_attractor"``: those, each task run by the first of
:data:`ARM_ROLLOUT_CANDIDATES` whose simulated episode reaches the goal; ``"route_planned_fallback"``:
the residual's, trying :data:`ARM_FALLBACK_CANDIDATES` (the prior's after the residual's);
``"route_planned_strong_attractor"``: the prior, trying :data:`ARM_STRONG_ROUTE_CANDIDATES`;
``"route_planned_strong_fallback"``: the residual, trying those, then those with its prior alone;
``"route_planned_fine_attractor"`` and ``"route_planned_fine_fallback"``: the same with
:data:`ARM_FINE_ROUTE_CANDIDATES`."""


def planar_arm_graph(
    goal_rmp: GoalRMP,
    link_lengths: torch.Tensor,
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    barrier: CollisionBarrier | RowBarrier,
    damping: Damping,
    fractions: torch.Tensor,
    velocity_cap: VelocityCap | None = None,
    barrier_margin: float = 0.0,
    joint_route: JointRouteAttractor | None = None,
    route_rows: RouteRows | None = None,
    learned_rows: torch.Tensor | None = None,
) -> tuple[TaskMap, list[LeafRMP]]:
    """Task map and leaf RMPs of a planar N-link arm reaching among circular obstacles.

    The task map is a DAG: the forward kinematics are computed once and shared by the
    end-effector leaf and every control point. Leaves: the goal RMP on the end effector, one
    barrier leaf on the distances of all ``N * P`` control points to all ``K`` obstacles (each
    obstacle grown by ``barrier_margin``), damping in joint space, and optionally a velocity cap
    and a joint-space route (three links only) in joint space.

    :param link_lengths: ``(N,)``. :param goal: ``(B, 2)``. :param centers: ``(B, K, 2)``.
    :param radii: ``(B, K)``. :param active: ``(B, K)`` bool.
    :param fractions: ``(P,)`` control-point positions along each link.
    :param velocity_cap: a joint-space leaf such as :class:`VelocityCap`, or ``None``.
    :param barrier_margin: added to every radius the barriers see, see :func:`control_point_margin`.
    :param joint_route: a :class:`JointRouteAttractor`, or ``None``.
    :param route_rows: the route's settings per row (a planned graph's candidates), or ``None``.
    :param learned_rows: ``(B, 1)``: how much of a residual goal RMP's learned part each row runs
        (0: its prior alone; a planned graph's prior candidates), or ``None`` for all of it.
    """
    joint_leaves = [] if velocity_cap is None else [velocity_cap]
    if joint_route is not None:
        joint_leaves.append(joint_route.bind_scene(goal, centers, radii, active, link_lengths, route_rows))
    point_active = active.unsqueeze(1).expand(-1, len(link_lengths) * len(fractions), -1).reshape(active.shape[0], -1)
    grown = radii + barrier_margin

    def task_map(q: torch.Tensor) -> list[torch.Tensor]:
        joints = planar_arm_joint_positions(q, link_lengths)
        points = planar_arm_link_points(joints, fractions)
        distances = distance_to_circles(points, centers, grown)  # (B, N * P, K)
        return [joints[:, -1], distances.reshape(q.shape[0], -1), q, *[q] * len(joint_leaves)]

    if learned_rows is None:
        goal_leaf = bind_goal_rmp(goal_rmp, goal, centers, radii, active)
    else:
        goal_leaf = goal_rmp.bind_scene(goal, centers, radii, active, row_weight=learned_rows)
    leaves = [goal_leaf, MaskedRMP(barrier, point_active), damping]
    return task_map, [*leaves, *joint_leaves]


def check_rollout_candidates(candidates: Any, own: dict[str, Any]) -> list[dict[str, Any]]:
    """``candidates`` as a list of dicts of :class:`PlanarArmGraph` arguments (names of ``own``) and
    ``learned`` (a bool), refused with a ValueError naming ``rollout_candidates`` otherwise."""
    if isinstance(candidates, (str, dict)) or not isinstance(candidates, Sequence) or len(candidates) == 0:
        raise ValueError(f"rollout_candidates must be a non-empty list of dicts of graph arguments, got {candidates!r}")
    for index, candidate in enumerate(candidates):
        if not isinstance(candidate, dict) or not set(candidate) <= {*own, "learned"}:
            raise ValueError(
                f"rollout_candidates[{index}] must be a dict of some of {sorted({*own, 'learned'})} "
                f"(the goal RMP is shared), got {candidate!r}"
            )
        if not isinstance(candidate.get("learned", True), bool):
            raise ValueError(f"rollout_candidates[{index}]['learned'] must be True or False, got {candidate['learned']!r}")
    return [dict(candidate) for candidate in candidates]


def control_point_margin(fractions: tuple[float, ...], link_length: float) -> float:
    """Half the largest gap between neighbouring control points on a link, in metres.

    Every point of a link lies within this distance of a control point or of the link's start
    joint (the previous link's end point, or the fixed base), so control points kept
    ``margin`` outside an obstacle keep the whole link segment out of it: the barrier sees radii
    grown by this margin. ``fractions`` must include 1 (the joint ending the link).
    """
    stops = sorted({0.0, *fractions})
    if stops[-1] != 1.0 or stops[0] < 0.0:
        raise ValueError(f"fractions must lie in [0, 1] and include 1.0 (the link's end), got {fractions}")
    return 0.5 * link_length * max(b - a for a, b in itertools.pairwise(stops))


class PlanarArmGraph(ReachingGraph):
    """RMP² policy of the planar arm (``sb3_rmp2/PlanarArmReach-v0``): the same policy class, another graph.

    Leaves (:func:`planar_arm_graph`): the goal RMP at the end effector (learned by default), a
    barrier on the distance of every control point to every obstacle (radii grown by
    :func:`control_point_margin`, so the barrier protects the whole link, not only its control
    points), damping and a :class:`VelocityCap` at the env's joint speed limit in joint space, and
    optionally a :class:`JointRouteAttractor` (the ``"route"`` graphs).

    :param spec: the env's :class:`sb3_rmp2.envs.planar_arm.PlanarArmSpec`.
    :param fractions: control points along each link (0 = its joint, 1 = its end; must include 1).
    :param goal_rmp: ``"learned"``, ``"residual"``, ``"attractor"``, a goal RMP class or instance.
    :param goal_rmp_kwargs: arguments of the goal RMP.
    :param barrier_kwargs: arguments of :class:`CollisionBarrier`.
    :param damping_kwargs: arguments of :class:`Damping`.
    :param barrier_margin: added to the radii the barriers see; ``None``: :func:`control_point_margin`.
    :param velocity_cap: include the :class:`VelocityCap` leaf.
    :param velocity_cap_kwargs: its arguments (``max_speed`` defaults to the spec's ``max_joint_speed``).
    :param joint_route: include the :class:`JointRouteAttractor` leaf (a three-link arm only).
    :param joint_route_kwargs: its arguments.
    :param rollout_candidates: run, per task, the first of these configurations whose simulated
        episode reaches the goal (:class:`~sb3_rmp2.robots.rollout_selection.RolloutSelector`,
        :func:`~sb3_rmp2.robots.planar_arm_rollout.simulate_planar_arm`): each a dict of this
        graph's arguments replacing its own (``{}``: this configuration), sharing its goal RMP
        (``"learned": False``: the residual goal RMP's prior alone). ``None``: this configuration
        alone. Candidates that change only the route's pull, metric, damping, grid or presence, the
        barrier's length scale and lookahead and ``learned`` run as per-row settings of this
        graph's leaves, one solve for a mixed batch (:mod:`~sb3_rmp2.robots.planar_arm_candidates`);
        others, each through its own graph.
    :param rollout_config: ``PlanarArmConfig`` fields of the env the rollouts simulate (default:
        the spec's arm with the env's defaults, horizon 100).
    :param solver_options: ``backend``, ``max_action``, ``compile_solve``, ``solve_in_float64``,
        ``compile_after_seconds`` of :class:`RMPGraph`.
    """

    spec_class = PlanarArmSpec

    def __init__(
        self,
        spec: PlanarArmSpec | None = None,
        fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0),
        goal_rmp: str | type | nn.Module = "learned",
        goal_rmp_kwargs: dict | None = None,
        barrier_kwargs: dict | None = None,
        damping_kwargs: dict | None = None,
        barrier_margin: float | None = None,
        velocity_cap: bool = True,
        velocity_cap_kwargs: dict | None = None,
        joint_route: bool = False,
        joint_route_kwargs: dict | None = None,
        rollout_candidates: Sequence[dict] | None = None,
        rollout_config: dict | None = None,
        **solver_options: Any,
    ) -> None:
        spec = PlanarArmSpec() if spec is None else spec
        if rollout_candidates is not None:
            # Eager, the candidates too: the dispatch's row groups change from call to call, which a
            # compiled solve would retrace, and the grid's search is a graph break in each candidate.
            solver_options = {**solver_options, "compile_solve": False}
        super().__init__(spec, goal_rmp, goal_rmp_kwargs, barrier_kwargs, damping_kwargs, **solver_options)
        if barrier_margin is not None and barrier_margin < 0:
            raise ValueError(f"barrier_margin must be >= 0 or None, got {barrier_margin}")
        margin = control_point_margin(tuple(fractions), spec.link_length)
        self.barrier_margin = margin if barrier_margin is None else barrier_margin
        self.velocity_cap = None
        if velocity_cap:
            self.velocity_cap = VelocityCap(**{"max_speed": spec.max_joint_speed, **(velocity_cap_kwargs or {})})
        if joint_route and spec.n_links != 3:
            raise ValueError(f"joint_route needs a three-link arm (n_links=3), got n_links={spec.n_links}")
        self.joint_route = JointRouteAttractor(**(joint_route_kwargs or {})) if joint_route else None
        # Buffers (not saved): they follow the policy's .to(device / dtype), built once, not per call.
        self.register_buffer("link_lengths", torch.full((spec.n_links,), spec.link_length), persistent=False)
        self.register_buffer("fractions", torch.tensor(tuple(fractions)), persistent=False)
        self.rollout_selector, self.rollout_candidates, self.rollout_config = None, None, None
        self.candidate_rows, self._row_choices = None, None
        if rollout_candidates is not None:
            own = dict(
                fractions=fractions,
                barrier_kwargs=barrier_kwargs,
                damping_kwargs=damping_kwargs,
                barrier_margin=barrier_margin,
                velocity_cap=velocity_cap,
                velocity_cap_kwargs=velocity_cap_kwargs,
                joint_route=joint_route,
                joint_route_kwargs=joint_route_kwargs,
            )
            candidates = check_rollout_candidates(rollout_candidates, own)
            self.rollout_candidates = nn.ModuleList(
                PlanarArmGraph(
                    spec, goal_rmp=self._candidate_goal_rmp(index, candidate), **{**own, **candidate}, **solver_options
                )
                for index, candidate in enumerate(candidates)
            )
            self.rollout_config = rollout_env_config(spec, rollout_config)
            self.rollout_selector = RolloutSelector(len(self.rollout_candidates))
            # The candidates as rows of this graph's leaves where they can be (planar_arm_candidates):
            # one solve for a batch of mixed candidates instead of one per candidate.
            self.candidate_rows = candidate_rows(self, self.rollout_candidates)

    def _candidate_goal_rmp(self, index: int, candidate: dict[str, Any]) -> nn.Module:
        """The goal RMP of ``rollout_candidates[index]``: this graph's, or with ``"learned": False``
        (popped from ``candidate``) its residual's prior alone."""
        if candidate.pop("learned", True):
            return self.goal_rmp
        return self.residual_prior(f"rollout_candidates[{index}] has learned=False, which")

    @contextlib.contextmanager
    def evaluating(self):
        """:meth:`RMPGraph.evaluating`; a planned graph's choices inside are made afresh and kept
        apart from training's (:meth:`RolloutSelector.isolated`), so they are made with the weights
        evaluated."""
        isolated = contextlib.nullcontext() if self.rollout_selector is None else self.rollout_selector.isolated()
        with super().evaluating(), isolated:
            yield self

    def solve(self, observation: torch.Tensor, backend: str | None = None) -> torch.Tensor:
        """:meth:`RMPGraph.solve`, ``(B, n_obs) -> (B, n)``; with ``rollout_candidates``, each row
        solved as its task's candidate (rollout_selection)."""
        if self.rollout_selector is None:
            return super().solve(observation, backend)
        spec = self.spec
        scene = torch.cat((observation[:, spec.goal], observation[:, spec.obstacles]), dim=1)
        choices = self.rollout_selector.choose(observation, scene, self._simulate)
        return self.solve_as(choices, observation, backend)

    def solve_as(self, choices: torch.Tensor, observation: torch.Tensor, backend: str | None = None) -> torch.Tensor:
        """``(B, n_obs) -> (B, n)``: each row solved as candidate ``choices (B,)`` (long) of a planned graph:
        in one solve of this graph's leaves with each row's settings where the candidates allow
        (:attr:`candidate_rows`), else each candidate's rows through its own graph (observations
        already checked, so its solve directly)."""
        if self.candidate_rows is not None:
            self._row_choices = choices  # read by build, for this solve only
            try:
                return super().solve(observation, backend)
            finally:
                self._row_choices = None
        rows, parts = [], []
        for candidate in choices.unique().tolist():
            these = (choices == candidate).nonzero().squeeze(1)
            rows.append(these)
            parts.append(self.rollout_candidates[candidate].solve(observation[these], backend))
        return torch.cat(parts)[torch.cat(rows).argsort()]

    def _simulate(self, choices: torch.Tensor, observation: torch.Tensor) -> RolloutOutcome:
        """The episodes from the states ``(B, n_obs)``, each row run as candidate ``choices (B,)``."""
        return simulate_planar_arm(lambda state: self.solve_as(choices, state), self.spec, observation, self.rollout_config)

    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        c = self.context(observation)
        barrier, route_rows, learned_rows = self.barrier, None, None
        if self._row_choices is not None:  # a planned graph's rows, each with its candidate's settings
            barrier = self.candidate_rows.barrier(self.barrier, self._row_choices)
            route_rows = self.candidate_rows.route(self._row_choices)
            learned_rows = self.candidate_rows.learned(self._row_choices)
        task_map, leaves = planar_arm_graph(
            self.goal_rmp,
            self.link_lengths.to(observation.dtype),
            c.goal,
            c.centers,
            c.radii,
            c.active,
            barrier,
            self.damping,
            self.fractions.to(observation.dtype),
            self.velocity_cap,
            self.barrier_margin,
            self.joint_route,
            route_rows,
            learned_rows,
        )
        return c.q, c.qd, task_map, leaves


class ArmRelativeValueFeatures(nn.Module):
    """Workspace features of a planar arm's observation, through its forward kinematics.

    Per sample: :func:`goal_features` of the end effector (its offset to the goal, whose norm is
    the env's per-step cost, its velocity ``J(q) qd``, its speed towards the goal), ``sin q`` and
    ``cos q`` (n each; the observation's angles wrap), ``qd`` (n), and per obstacle slot
    ``o_k - x_ee`` (2), the smallest distance of the arm's control points (``fractions`` along each
    link) to its surface and a presence flag (all zero for an empty slot).

    :param spec: the arm's observation layout.
    :param fractions: control points along each link for the clearance (0: its joint, 1: its end,
        which is the next joint).
    """

    def __init__(self, spec: PlanarArmSpec, fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)) -> None:
        super().__init__()
        if not isinstance(spec, PlanarArmSpec):
            raise ValueError(f"ArmRelativeValueFeatures needs a PlanarArmSpec, got {type(spec).__name__}")
        self.spec = spec
        n, k = spec.n_links, spec.max_obstacles
        self.size = 6 + 3 * n + 4 * k
        # Buffers (not saved): they follow the policy's .to(device / dtype).
        self.register_buffer("link_lengths", torch.full((n,), spec.link_length), persistent=False)
        self.register_buffer("fractions", torch.tensor(tuple(fractions)), persistent=False)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """:param observation: ``(B, spec.size)``. :return: ``(B, self.size)``."""
        spec = self.spec
        q, qd, goal = (observation[:, part] for part in (spec.configuration, spec.velocity, spec.goal))
        lengths = self.link_lengths.to(observation.dtype)
        joints = planar_arm_joint_positions(q, lengths)  # (B, n + 1, 2)
        end_effector = joints[:, -1]
        # d/dt of sum_i l_i (cos phi_i, sin phi_i), phi = cumsum(q): sum_i l_i phid_i (-sin phi_i, cos phi_i).
        angles, angle_rates = torch.cumsum(q, dim=1), torch.cumsum(qd, dim=1)
        link_velocity = (lengths * angle_rates).unsqueeze(-1) * torch.stack((-torch.sin(angles), torch.cos(angles)), dim=-1)
        end_effector_velocity = link_velocity.sum(dim=1)
        # Fraction 1 of each link is its end joint, so these points include the joints.
        points = planar_arm_link_points(joints, self.fractions.to(observation.dtype))  # (B, n * P, 2)
        centers, radii = spec.obstacle_centers(observation), spec.obstacle_radii(observation)
        to_points = points.unsqueeze(1) - centers.unsqueeze(2)  # (B, K, P, 2)
        clearance = to_points.norm(dim=-1).amin(dim=-1, keepdim=True) - radii.unsqueeze(-1)  # (B, K, 1)
        per_obstacle = obstacle_features(centers - end_effector.unsqueeze(1), clearance, radii)
        return torch.cat(
            [goal_features(end_effector, end_effector_velocity, goal), torch.sin(q), torch.cos(q), qd, per_obstacle], dim=1
        )


register_robot(
    Robot(
        "planar_arm",
        PlanarArmSpec,
        PlanarArmGraph,
        PLANAR_ARM_GRAPHS,
        default_graph="residual",
        relative_value_features=ArmRelativeValueFeatures,
    )
)
