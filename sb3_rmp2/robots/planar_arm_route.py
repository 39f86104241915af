"""A joint-space route for the planar three-link arm: where its links must pass an obstacle on the other side.

Most of the arm's failures are not about speed (docs/learning.md, section 8): the end effector's
straight line to the goal is clear, but the links between here and the goal configuration are not,
and the attractor at the end effector plus the barriers on the links slide the arm along an
obstacle for the whole episode. :class:`JointRouteAttractor` is a joint-space leaf that pulls
towards a goal configuration the arm can reach on a straight, collision-free line in joint space:

1. **Goal configurations.** For ``orientations`` directions ``phi`` of the last link, the wrist
   lies at ``g - l_3 (cos phi, sin phi)``; the first two links reach it elbow-up and elbow-down
   (closed-form two-link inverse kinematics). Those out of reach, or whose links come nearer than
   ``margin`` to an obstacle, are dropped.
2. **Routes.** From the current configuration to each, the straight line in joint space with every
   joint turning the short way round (angles wrap), and again with the base joint turning the long
   way round. A route is clear when its goal configuration and ``samples`` configurations along it
   keep the links ``margin`` from every obstacle; the shortest ``candidates`` routes to clear goal
   configurations are checked along their way (the cost of the check is in its batch size).
3. **Pull.** The shortest clear route (in summed joint angle) sets the attractor's offset; where no
   route is clear the leaf is switched off (metric and force zero), which leaves the prior as it was.
4. **Grid** (``grid=True``, off by default). Where no straight route is clear, the offset to the
   waypoint of a :class:`~sb3_rmp2.robots.planar_arm_grid.JointGridField`: a breadth-first search
   over a grid of joint angles, from the arm's cell to a clear goal configuration's, a few cells
   ahead; the leaf is switched off only where the grid has no path either.

The route is chosen again at every call from the current state, under ``no_grad`` (the choice
itself is not differentiated, as the detour's target, :mod:`sb3_rmp2.rmp.detour`); the offset's
derivative with respect to ``q`` is the identity. The choice depends on the state and the task
only, not on any weight, so the leaf keeps the last batch's route and reuses it when called again
on exactly the same tensors' values (an NPG update evaluates the policy on one batch many times).

The leaf's metric is ``weight * I`` or 0: positive semi-definite and bounded, so the barriers keep
the arm out of the obstacles as before.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn

from sb3_rmp2.envs.checks import at_least, check_fields, integer
from sb3_rmp2.rmp.rmps import GoalAttractor, goal_attractor_rmp
from sb3_rmp2.robots.planar_arm_configurations import link_clearances, three_link_goal_configurations, wrap_angles
from sb3_rmp2.robots.planar_arm_grid import JointGridField

__all__ = [
    "JointRouteAttractor",
    "RouteRows",
    "RowGrids",
    "clear_goal_configurations",
    "straight_joint_route",
    "three_link_goal_configurations",
    "wrap_angles",
]

# Cost that marks a route as blocked: far above any route's length (3 joints, at most 2 pi + pi + pi).
_BLOCKED = 1e6

_ARGUMENT_RULES = {
    "margin": at_least(0.0),
    "orientations": integer(1),
    "samples": integer(1),
    "points_per_link": integer(1),
    "candidates": integer(1),
}


def straight_joint_route(
    q: torch.Tensor,
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    link_lengths: torch.Tensor,
    margin: float = 0.07,
    orientations: int = 36,
    samples: int = 8,
    points_per_link: int = 3,
    candidates: int = 12,
    goal_configurations: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The shortest straight joint-space route to a goal configuration whose links stay ``margin`` clear.

    :param q: ``(B, 3)`` joint angles. :param goal: ``(B, 2)``. :param centers: ``(B, K, 2)``.
    :param radii: ``(B, K)``. :param active: ``(B, K)`` bool. :param link_lengths: ``(3,)``.
    :param margin: clearance in metres the links keep along the route and at its end.
    :param orientations: last-link directions tried (see :func:`three_link_goal_configurations`).
    :param samples: configurations checked along each route (its start excluded, its end included).
    :param points_per_link: points checked on each link, evenly spaced, its end included.
    :param candidates: routes checked along their way, the shortest to clear goal configurations
        (of ``4 * orientations``: two goal configurations per direction, each base turn both ways).
    :param goal_configurations: :func:`clear_goal_configurations` of these tasks with these
        settings, if already computed (they depend on the task only, not on ``q``).
    :return: the route's joint offset ``(B, 3)`` (zero where none is clear) and ``(B,)`` bool, True
        where a route is clear.
    """
    dtype, device = q.dtype, q.device
    lengths = link_lengths.to(dtype)
    fractions = torch.arange(1, points_per_link + 1, dtype=dtype, device=device) / points_per_link
    scene = (lengths, fractions, centers, radii, active)
    if goal_configurations is None:
        goal_configurations = clear_goal_configurations(
            goal, centers, radii, active, link_lengths, margin, orientations, points_per_link
        )
    targets, end_clear = goal_configurations  # (B, C, 3), (B, C)
    short_way = wrap_angles(targets - q.unsqueeze(1))  # (B, C, 3)
    long_way = short_way.clone()
    long_way[..., 0] -= torch.sign(short_way[..., 0]) * 2 * math.pi
    offsets = torch.cat((short_way, long_way), dim=1)  # (B, 2C, 3)
    cost = offsets.abs().sum(dim=-1) + torch.where(torch.cat((end_clear, end_clear), dim=1), 0.0, _BLOCKED)
    # Only the shortest few routes to clear goal configurations are checked along their way.
    cost, order = cost.topk(min(candidates, cost.shape[1]), dim=1, largest=False)  # (B, k), shortest first
    batch, k = order.shape
    offsets = offsets.gather(1, order.unsqueeze(-1).expand(-1, -1, 3))  # (B, k, 3)
    steps = torch.arange(1, samples + 1, dtype=dtype, device=device) / samples
    along = q[:, None, None] + steps.view(1, 1, -1, 1) * offsets.unsqueeze(2)  # (B, k, S, 3)
    path_clear = link_clearances(along.reshape(batch, k * samples, 3), *scene).reshape(batch, k, samples)
    clear = (cost < _BLOCKED) & (path_clear.amin(dim=-1) >= margin)
    best = (cost + torch.where(clear, 0.0, _BLOCKED)).argmin(dim=1)
    found = clear.any(dim=1)
    offset = offsets[torch.arange(batch, device=device), best]
    return torch.where(found.unsqueeze(1), offset, torch.zeros_like(offset)), found


def clear_goal_configurations(
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    link_lengths: torch.Tensor,
    margin: float = 0.07,
    orientations: int = 36,
    points_per_link: int = 3,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`straight_joint_route`'s goal configurations ``(B, C, 3)`` and ``(B, C)`` bool, True
    where one is within reach and its links keep ``margin`` from every obstacle (arguments as there)."""
    lengths = link_lengths.to(goal.dtype)
    fractions = torch.arange(1, points_per_link + 1, dtype=goal.dtype, device=goal.device) / points_per_link
    targets, reachable = three_link_goal_configurations(goal, lengths, orientations)
    return targets, reachable & (link_clearances(targets, lengths, fractions, centers, radii, active) >= margin)


class JointRouteAttractor(nn.Module):
    """A joint-space attractor along :func:`straight_joint_route` (a leaf on ``q``; no weights).

    :class:`GoalAttractor` ``(w_u = w_l = weight, alpha, eta, gain)`` on the offset ``q - (q + route)``;
    zero where no route is clear. Defaults chosen on validation tasks (docs/learning.md, section 8).

    :param weight: its metric, ``weight * I`` (the end-effector attractor's 100 weighs about
        ``100 * 0.25^2`` per joint).
    :param gain: pull at saturation (rad/s²). :param alpha: saturation rate. :param eta: damping
        (the pull alone would cruise at ``gain / eta`` = 1.5 rad/s; the :class:`VelocityCap` holds
        the joints below the env's 1 rad/s; η = 5, a 0.6 rad/s cruise, reached 86.8 % instead of
        89.3 % on the validation tasks, with no collision in either).
    :param margin: clearance the route keeps (metres). :param orientations: last-link directions
        tried. :param samples: configurations checked along a route. :param points_per_link:
        points checked on each link. :param candidates: routes checked along their way.
    :param grid: where no straight route is clear, follow a :class:`JointGridField` (``True``: its
        defaults; a dict: its arguments; ``False``: switch the leaf off there).
    """

    def __init__(
        self,
        weight: float = 10.0,
        gain: float = 3.0,
        alpha: float = 5.0,
        eta: float = 2.0,
        margin: float = 0.07,
        orientations: int = 36,
        samples: int = 8,
        points_per_link: int = 3,
        candidates: int = 12,
        grid: bool | dict = False,
    ) -> None:
        super().__init__()
        if not isinstance(grid, (bool, dict)):
            raise ValueError(
                f"JointRouteAttractor needs grid to be a bool or a dict of JointGridField's arguments, got {grid!r}"
            )
        self.grid = JointGridField(**grid) if isinstance(grid, dict) else (JointGridField() if grid else None)
        self.margin, self.orientations, self.samples = margin, orientations, samples
        self.points_per_link, self.candidates = points_per_link, candidates
        check_fields(self, _ARGUMENT_RULES)
        self.attractor = GoalAttractor(w_u=weight, w_l=weight, alpha=alpha, eta=eta, gain=gain)
        self._last: tuple[tuple[torch.Tensor, ...], tuple[torch.Tensor, torch.Tensor]] | None = None
        self._last_scene: tuple[tuple[torch.Tensor, ...], tuple[torch.Tensor, torch.Tensor]] | None = None

    def route(
        self, q, goal, centers, radii, active, link_lengths, grids: RowGrids | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:func:`straight_joint_route` with this leaf's settings, reused for the same inputs' values;
        where no straight route is clear, the offset down this leaf's grid (``grids``: each row's)."""
        inputs = tuple(t.detach() for t in (q, goal, centers, radii, active))
        key = inputs if grids is None else (*inputs, grids.index)
        if (
            self._last is not None
            and len(key) == len(self._last[0])
            and all(
                a.shape == b.shape and a.dtype == b.dtype and a.device == b.device and torch.equal(a, b)
                for a, b in zip(key, self._last[0], strict=True)
            )
        ):
            return self._last[1]
        with torch.no_grad():
            result = straight_joint_route(
                *inputs,
                link_lengths,
                self.margin,
                self.orientations,
                self.samples,
                self.points_per_link,
                self.candidates,
                self._goal_configurations(inputs[1:], link_lengths),
            )
            if grids is None:
                grids = RowGrids((self.grid,), torch.zeros(len(q), dtype=torch.long, device=q.device))
            for number, grid in enumerate(grids.fields):
                if grid is not None and not bool(result[1][grids.index == number].all()):
                    result = self._grid_where_blocked(result, inputs, link_lengths, grid, grids.index == number)
        self._last = (tuple(t.clone() for t in key), result)
        return result

    def _goal_configurations(self, scene: tuple[torch.Tensor, ...], link_lengths: torch.Tensor):
        """:func:`clear_goal_configurations` of the batch's tasks (goal, centers, radii, active),
        kept for the next call on the same tasks: a rollout's steps and an update's passes see
        the same tasks again, with the arm elsewhere."""
        last = self._last_scene
        if last is not None and all(
            a.shape == b.shape and a.dtype == b.dtype and a.device == b.device and torch.equal(a, b)
            for a, b in zip(scene, last[0], strict=True)
        ):
            return last[1]
        computed = clear_goal_configurations(*scene, link_lengths, self.margin, self.orientations, self.points_per_link)
        self._last_scene = (tuple(t.clone() for t in scene), computed)
        return computed

    # Run eagerly inside a compiled solve: the search's loop length depends on the data, and its
    # cache is keyed on tensor bytes, both graph breaks that a compile would retrace.
    @torch.compiler.disable
    def _grid_where_blocked(
        self, straight, inputs, link_lengths, grid: JointGridField, rows: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``grid``'s waypoint offsets in the ``rows`` (``(B,)`` bool) where no straight route is clear."""
        offset, found = straight
        blocked = (~found & rows).nonzero().squeeze(1)
        grid_offset, grid_found = grid.waypoint(*(t[blocked] for t in inputs), link_lengths)
        offset, found = offset.clone(), found.clone()
        offset[blocked] = grid_offset.to(offset.dtype)
        found[blocked] = grid_found
        return offset, found

    def bind_scene(
        self,
        goal: torch.Tensor,
        centers: torch.Tensor,
        radii: torch.Tensor,
        active: torch.Tensor,
        link_lengths: torch.Tensor,
        rows: RouteRows | None = None,
    ):
        """The leaf for one batch of tasks: a callable ``(q (B, 3), qd (B, 3)) -> (M (B, 3, 3), f (B, 3))``;
        with ``rows``, each row's pull, metric and grid, and the leaf off where a row's ``on`` is 0."""
        if link_lengths.shape != (3,):
            shape = tuple(link_lengths.shape)
            raise ValueError(f"JointRouteAttractor is for three-link arms, got link_lengths of shape {shape}")

        def leaf(q: torch.Tensor, qd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            anchor = q.detach()
            route, found = self.route(anchor, goal, centers, radii, active, link_lengths, None if rows is None else rows.grids)
            offset = (q - anchor) - route
            on = found.to(q.dtype)
            if rows is None:
                metric, force = self.attractor(offset, qd)
            else:
                a, (weight, gain, alpha, eta) = self.attractor, (t.to(q.dtype) for t in rows.settings)
                metric, force = goal_attractor_rmp(offset, qd, weight, weight, a.sigma, alpha, eta, gain)
                on = on * rows.on.to(q.dtype)
            return metric * on[:, None, None], force * on[:, None]

        return leaf


class RowGrids(NamedTuple):
    """Which grid each row follows where no straight route is clear: ``fields[index[b]]``
    (``index (B,)`` long; a ``None`` field: the leaf switches off there, as without a grid)."""

    fields: tuple[JointGridField | None, ...]
    index: torch.Tensor


class RouteRows(NamedTuple):
    """:class:`JointRouteAttractor`'s settings per row, for a batch whose rows are tuned differently
    (:mod:`sb3_rmp2.robots.planar_arm_candidates`)."""

    on: torch.Tensor  # (B,): 1 where the row has the route, 0 where it runs without one
    settings: tuple[torch.Tensor, ...]  # weight, gain, alpha, eta: (B, 1) each
    grids: RowGrids
