"""A planned arm graph's candidates as per-row settings of one graph, so a batch of mixed candidates takes one solve.

A planned graph (:class:`~sb3_rmp2.robots.planar_arm.PlanarArmGraph` with ``rollout_candidates``)
runs each task with one of its candidates. Solving each candidate's rows apart costs a solve per
candidate in the batch, and an eager solve's cost is mostly per call (about 20 ms at 1 row, 40 ms
at 32, 170 ms at 256 on the 2-core machine), so a rollout over 8 candidates cost up to 8 solves a
step. The shipped candidates differ only in numbers that the leaves can read per row: the route's
pull, metric, damping and grid, whether it is on, the barrier's length scale and lookahead, and
whether the residual goal RMP's learned part acts (a prior candidate, ``"learned": False``, runs
its prior alone: the learned part's weight 0 on its rows).
:class:`CandidateRows` holds those numbers per candidate; a batch's rows index them, and the
planned graph's own leaves read each row's values (:class:`~sb3_rmp2.rmp.rmps.RowBarrier`,
:class:`~sb3_rmp2.robots.planar_arm_route.RouteRows`), which gives each row what its candidate's
graph gives, to round-off (tests/test_rollout_selection.py).

:func:`candidate_rows` returns ``None`` where a candidate differs from the graph in anything else
(its control points, damping, velocity cap, barrier margin, the route's search, the barrier's other
constants, or a route the graph itself lacks); the planned graph then solves each candidate's rows
through the candidate's own graph, as before.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from sb3_rmp2.rmp.rmps import CollisionBarrier, RowBarrier
from sb3_rmp2.robots.planar_arm_grid import JointGridField
from sb3_rmp2.robots.planar_arm_route import JointRouteAttractor, RouteRows, RowGrids

__all__ = ["CandidateRows", "candidate_rows"]

# What a candidate may change and still run as rows of the graph's own leaves.
_BARRIER_PER_ROW = ("length_scale", "lookahead")
_ROUTE_SEARCH = ("margin", "orientations", "samples", "points_per_link", "candidates")


def _settings(thing) -> dict:
    """An RMP's or grid's constructor settings: its public attributes (not its caches or submodules)."""
    if thing is None:
        return {}
    return {key: value for key, value in vars(thing).items() if not key.startswith("_") and key != "training"}


class CandidateRows(NamedTuple):
    """Per candidate (``k`` of them), the settings its rows run with."""

    route_on: torch.Tensor  # (k,): 1 where the candidate has the route
    route_settings: torch.Tensor  # (k, 4): the route attractor's weight, gain, alpha, eta
    barrier_settings: torch.Tensor  # (k, 2): the barrier's length scale and lookahead
    grids: tuple[JointGridField | None, ...]  # the distinct grids (None: no grid)
    grid_of: torch.Tensor  # (k,) long: each candidate's grid, an index into ``grids``
    learned_on: torch.Tensor  # (k,): 1 where the goal RMP's learned part acts, 0 for its prior alone

    def barrier(self, barrier: CollisionBarrier, choices: torch.Tensor) -> RowBarrier:
        """``barrier`` with each row's candidate's length scale and lookahead; ``choices (B,)`` long."""
        settings = self.barrier_settings.to(choices.device)[choices]
        return barrier.per_row(settings[:, :1], settings[:, 1:])

    def learned(self, choices: torch.Tensor) -> torch.Tensor | None:
        """``(B, 1)``: the learned part's weight on rows running ``choices (B,)`` long; ``None``
        where every candidate runs it whole (the plain goal leaf, no per-row product)."""
        if bool(self.learned_on.all()):
            return None
        return self.learned_on.to(choices.device)[choices].unsqueeze(1)

    def route(self, choices: torch.Tensor) -> RouteRows:
        """The route leaf's settings for rows running the candidates ``choices (B,)`` long."""
        settings = self.route_settings.to(choices.device)[choices]
        return RouteRows(
            on=self.route_on.to(choices.device)[choices],
            settings=tuple(settings[:, i : i + 1] for i in range(settings.shape[1])),
            grids=RowGrids(self.grids, self.grid_of.to(choices.device)[choices]),
        )


def candidate_rows(graph, candidates) -> CandidateRows | None:
    """The candidates' settings as rows of ``graph``'s leaves, or ``None`` where one of them differs
    from ``graph`` in more than those settings (module docstring).

    :param graph: the planned :class:`~sb3_rmp2.robots.planar_arm.PlanarArmGraph` (its own leaves).
    :param candidates: the candidates' graphs, in order.
    """
    route: JointRouteAttractor | None = graph.joint_route
    if route is None or route.attractor.w_u != route.attractor.w_l:
        return None
    barrier_rest = {k: v for k, v in _settings(graph.barrier).items() if k not in _BARRIER_PER_ROW}
    grids: list[JointGridField | None] = [route.grid]
    route_on, route_settings, barrier_settings, grid_of, learned_on = [], [], [], [], []
    prior = getattr(graph.goal_rmp, "prior", None)
    for candidate in candidates:
        if candidate.goal_rmp is not graph.goal_rmp and (prior is None or candidate.goal_rmp is not prior):
            return None
        learned_on.append(float(candidate.goal_rmp is graph.goal_rmp))
        same = (
            torch.equal(candidate.fractions, graph.fractions)
            and candidate.barrier_margin == graph.barrier_margin
            and type(candidate.barrier) is type(graph.barrier)
            and {k: v for k, v in _settings(candidate.barrier).items() if k not in _BARRIER_PER_ROW} == barrier_rest
            and _settings(candidate.damping) == _settings(graph.damping)
            and type(candidate.velocity_cap) is type(graph.velocity_cap)
            and _settings(candidate.velocity_cap) == _settings(graph.velocity_cap)
        )
        own = candidate.joint_route
        if own is not None:
            same = same and all(getattr(own, name) == getattr(route, name) for name in _ROUTE_SEARCH)
            same = same and own.attractor.w_u == own.attractor.w_l and own.attractor.sigma == route.attractor.sigma
        if not same:
            return None
        attractor = (own or route).attractor
        route_on.append(float(own is not None))
        route_settings.append((attractor.w_u, attractor.gain, attractor.alpha, attractor.eta))
        barrier_settings.append((candidate.barrier.length_scale, candidate.barrier.lookahead))
        grid = None if own is None else own.grid
        known = [index for index, kept in enumerate(grids) if type(kept) is type(grid) and _settings(kept) == _settings(grid)]
        if not known:
            grids.append(grid)
        grid_of.append(known[0] if known else len(grids) - 1)
    return CandidateRows(
        route_on=torch.tensor(route_on),
        route_settings=torch.tensor(route_settings, dtype=torch.float64),
        barrier_settings=torch.tensor(barrier_settings, dtype=torch.float64),
        grids=tuple(grids),
        grid_of=torch.tensor(grid_of, dtype=torch.long),
        learned_on=torch.tensor(learned_on, dtype=torch.float64),
    )
