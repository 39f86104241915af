"""A navigation field on a grid of the three-link arm's joint angles: a route where no straight one is clear.

:func:`~sb3_rmp2.robots.planar_arm_route.straight_joint_route` finds a route for most tasks, but
where the links must wind between obstacles no straight line in joint space is clear, and the
route leaf switches off (docs/learning.md, section 8: 25 of the 33 failures of the route prior with
the arm's barrier had no clear route at the start; 24 of the 33 start in the same clear region of
joint space as a clear goal configuration). :class:`JointGridField` searches that region:

1. **Grid.** ``cells`` angles per joint, evenly spaced over the circle, so the grid is a torus of
   ``cells^3`` configurations (angles wrap). A cell is free when its links keep ``margin`` from
   every obstacle (``points_per_link`` points per link checked).
2. **Field.** Breadth-first search from the cells nearest the clear goal configurations
   (:func:`three_link_goal_configurations`, ``orientations`` last-link directions, elbow up and
   down), each step to any of the 26 neighbouring cells: a cell's value is the number of steps to
   a goal cell through free cells (:data:`UNREACHABLE` where there is none).
3. **Waypoint.** From the cell nearest ``q`` (or, where that one is not free, the best cell within
   two of it), ``lookahead`` steps down the field; at a goal cell the waypoint is the clear goal
   configuration nearest it. The route leaf pulls towards the waypoint, so it follows the path a
   few cells ahead as the arm moves.

The field depends on the task only (goal and obstacles), not on the state or on any weight: it is
computed once per task and kept (:meth:`JointGridField.fields`), so a rollout or an NPG update that
evaluates the policy on the same tasks again reuses it.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import torch

from sb3_rmp2.envs.checks import at_least, check_fields, integer
from sb3_rmp2.robots.planar_arm_configurations import link_clearances, three_link_goal_configurations, wrap_angles
from sb3_rmp2.robots.planar_arm_kinematics import planar_arm_joint_positions, planar_arm_link_points

__all__ = ["UNREACHABLE", "JointGridField"]

# A field value: no path from this cell to a goal cell (uint8; paths are capped one step below).
UNREACHABLE = 255


_ARGUMENT_RULES = {
    "cells": integer(4),
    "margin": at_least(0.0),
    "points_per_link": integer(1),
    "orientations": integer(1),
    "lookahead": integer(1),
    "cache_size": integer(1),
}


def _offsets(radius: int) -> torch.Tensor:
    """Integer cell offsets within ``radius`` along every joint, ``((2 r + 1)^3, 3)``."""
    steps = torch.arange(-radius, radius + 1)
    return torch.stack(torch.meshgrid(steps, steps, steps, indexing="ij"), dim=-1).reshape(-1, 3)


_WITHIN_TWO = _offsets(2)  # (125, 3): where the arm's own cell is not free
_NEIGHBOURS = _offsets(1)  # (27, 3): a step down the field (the cell itself included)


class JointGridField:
    """Breadth-first cost-to-go over a ``cells^3`` grid of a three-link arm's joint angles.

    :param cells: angles per joint (the grid's spacing is ``2 pi / cells``).
    :param margin: clearance in metres a free cell's links keep from every obstacle.
    :param points_per_link: points checked on each link, evenly spaced, its end included.
    :param orientations: last-link directions of the goal configurations (the search's sources).
    :param lookahead: steps down the field from the arm's cell to its waypoint (>= 1).
    :param cache_size: tasks whose fields are kept (``cells^3`` bytes each; the oldest go first).
    """

    def __init__(
        self,
        cells: int = 32,
        margin: float = 0.05,
        points_per_link: int = 5,
        orientations: int = 72,
        lookahead: int = 2,
        cache_size: int = 4096,
    ) -> None:
        self.cells, self.margin, self.points_per_link = cells, margin, points_per_link
        self.orientations, self.lookahead, self.cache_size = orientations, lookahead, cache_size
        check_fields(self, _ARGUMENT_RULES)
        self.margin = float(margin)
        self._cache: OrderedDict[bytes, torch.Tensor] = OrderedDict()
        self._link_points: tuple[tuple, list[torch.Tensor]] | None = None

    # -- the grid -------------------------------------------------------------------------------

    def angles(self, dtype=torch.float64, device=None) -> torch.Tensor:
        """The grid's angles per joint, ``(cells,)``, from ``-pi``."""
        return -math.pi + (2 * math.pi / self.cells) * torch.arange(self.cells, dtype=dtype, device=device)

    def cell_of(self, q: torch.Tensor) -> torch.Tensor:
        """Integer cell coordinates ``(..., 3)`` of the grid cell nearest each configuration ``(..., 3)``."""
        return torch.round((q + math.pi) * (self.cells / (2 * math.pi))).long() % self.cells

    def index(self, cell: torch.Tensor) -> torch.Tensor:
        """Flat index ``(...)`` of integer cell coordinates ``(..., 3)`` (wrapped onto the torus)."""
        n = self.cells
        cell = cell % n
        return (cell[..., 0] * n + cell[..., 1]) * n + cell[..., 2]

    def configuration(self, cell: torch.Tensor, dtype=torch.float64) -> torch.Tensor:
        """Joint angles ``(..., 3)`` of integer cell coordinates ``(..., 3)``."""
        return -math.pi + (2 * math.pi / self.cells) * (cell % self.cells).to(dtype)

    def _points_per_link(self, link_lengths: torch.Tensor) -> list[torch.Tensor]:
        """Link points of the grid: link ``i`` depends on the first ``i + 1`` joints only, so it is
        kept on ``cells^(i+1)`` configurations, ``(cells^(i+1), P, 2)``, not on all ``cells^3``."""
        key = (tuple(link_lengths.tolist()), link_lengths.device)
        if self._link_points is None or self._link_points[0] != key:
            n, lengths = self.cells, link_lengths.to(torch.float32)
            angles = self.angles(torch.float32, link_lengths.device)
            grid = torch.stack(torch.meshgrid(angles, angles, angles, indexing="ij"), dim=-1).reshape(-1, 3)
            fractions = torch.arange(1, self.points_per_link + 1, dtype=torch.float32) / self.points_per_link
            points = planar_arm_link_points(planar_arm_joint_positions(grid, lengths), fractions.to(grid.device))
            points = points.view(n, n, n, 3, self.points_per_link, 2)
            per_link = [points[:, :1, :1, 0], points[:, :, :1, 1], points[:, :, :, 2]]
            self._link_points = (key, [p.reshape(-1, self.points_per_link, 2) for p in per_link])
        return self._link_points[1]

    def free_cells(self, centers, radii, active, link_lengths) -> torch.Tensor:
        """``(B, cells, cells, cells)`` bool: the links keep ``margin`` from every active obstacle.

        :param centers: ``(B, K, 2)``. :param radii: ``(B, K)``. :param active: ``(B, K)`` bool.
        :param link_lengths: ``(3,)``.
        """
        n, batch = self.cells, centers.shape[0]
        centers, radii = centers.to(torch.float32), radii.to(torch.float32)
        free = torch.ones(batch, n, n, n, dtype=torch.bool, device=centers.device)
        for link, points in enumerate(self._points_per_link(link_lengths)):  # (cells^(link+1), P, 2)
            # (|p - o| - r >= margin) <=> (|p - o|^2 >= (r + margin)^2): no square root on every point.
            squared = (points.view(1, 1, *points.shape) - centers.view(batch, -1, 1, 1, 2)).square().sum(-1)
            near = squared.amin(-1) < (radii + self.margin).clamp(min=0).square().unsqueeze(-1)  # (B, K, cells^(l+1))
            blocked = (near & active.unsqueeze(-1)).any(1).view(batch, *([n] * (link + 1)), *([1] * (2 - link)))
            free &= ~blocked
        return free

    # -- the field ------------------------------------------------------------------------------

    def search(self, free: torch.Tensor, sources: torch.Tensor) -> torch.Tensor:
        """Steps from every cell to the nearest source through free cells, ``(B, cells^3)`` uint8.

        :param free: ``(B, cells, cells, cells)`` bool. :param sources: same shape, bool.
        """
        reached = sources & free
        field = torch.where(reached, 0, UNREACHABLE).to(torch.uint8)
        for step in range(1, UNREACHABLE):
            grown = reached
            for dim in (1, 2, 3):  # the 26-neighbourhood: a dilation along each joint in turn (wraps)
                grown = grown | grown.roll(1, dim) | grown.roll(-1, dim)
            new = grown & free & ~reached
            if not bool(new.any()):
                break
            field[new] = step
            reached = reached | new
        return field.reshape(field.shape[0], -1)

    def compute(self, goal, centers, radii, active, link_lengths, chunk: int = 32) -> torch.Tensor:
        """The field of each task, ``(B, cells^3)`` uint8 (no cache), ``chunk`` tasks at a time
        (the free-cell check holds ``chunk * K * cells^3 * points_per_link`` floats)."""
        parts = []
        for start in range(0, goal.shape[0], chunk):
            rows = slice(start, start + chunk)
            targets, clear = self.goal_configurations(goal[rows], centers[rows], radii[rows], active[rows], link_lengths)
            sources = torch.zeros(clear.shape[0], self.cells**3, dtype=torch.bool, device=goal.device)
            task = torch.arange(clear.shape[0], device=goal.device).unsqueeze(1).expand_as(clear)
            sources[task[clear], self.index(self.cell_of(targets))[clear]] = True
            free = self.free_cells(centers[rows], radii[rows], active[rows], link_lengths)
            parts.append(self.search(free, sources.view_as(free)))
        return torch.cat(parts)

    def goal_configurations(self, goal, centers, radii, active, link_lengths) -> tuple[torch.Tensor, torch.Tensor]:
        """Goal configurations ``(B, C, 3)`` (:func:`three_link_goal_configurations`) and ``(B, C)``
        bool, True where reachable and ``margin`` clear."""
        lengths = link_lengths.to(goal.dtype)
        fractions = torch.arange(1, self.points_per_link + 1, dtype=goal.dtype, device=goal.device) / self.points_per_link
        targets, reachable = three_link_goal_configurations(goal, lengths, self.orientations)
        clear = reachable & (link_clearances(targets, lengths, fractions, centers, radii, active) >= self.margin)
        return targets, clear

    def fields(self, goal, centers, radii, active, link_lengths) -> torch.Tensor:
        """:meth:`compute`, each task's field computed once and kept: ``(B, cells^3)`` uint8.

        Tasks are told apart by the bytes of their goal, obstacles and active slots; the batch's
        distinct tasks not kept yet are computed together.
        """
        scene = torch.cat((goal, centers.flatten(1), radii, active.to(goal.dtype)), dim=1).detach().cpu()
        keys = [row.numpy().tobytes() for row in scene]
        missing = list(dict.fromkeys(key for key in keys if key not in self._cache))
        if missing:
            first = {key: row for row, key in reversed(list(enumerate(keys)))}
            rows = torch.tensor([first[key] for key in missing], device=goal.device)
            computed = self.compute(goal[rows], centers[rows], radii[rows], active[rows], link_lengths)
            for key, field in zip(missing, computed, strict=True):
                self._cache[key] = field
        for key in keys:
            self._cache.move_to_end(key)
        result = torch.stack([self._cache[key] for key in keys])
        while len(self._cache) > max(self.cache_size, len(set(keys))):
            self._cache.popitem(last=False)
        return result

    # -- the waypoint ---------------------------------------------------------------------------

    def waypoint(self, q, goal, centers, radii, active, link_lengths) -> tuple[torch.Tensor, torch.Tensor]:
        """The joint offset from ``q`` to its waypoint down the field.

        :param q: ``(B, 3)``. :param goal: ``(B, 2)``. :param centers: ``(B, K, 2)``.
        :param radii: ``(B, K)``. :param active: ``(B, K)`` bool. :param link_lengths: ``(3,)``.
        :return: the offset ``(B, 3)`` (wrapped; zero where no path) and ``(B,)`` bool, True where
            the arm's cell, or one within two of it, has a path to a goal cell.
        """
        field = self.fields(goal, centers, radii, active, link_lengths).long()  # (B, cells^3)
        rows = torch.arange(q.shape[0], device=q.device)
        start = self.cell_of(q.detach())
        # The arm may sit in a cell nearer than the margin: the best cell within two of it.
        candidates = start.unsqueeze(1) + _WITHIN_TWO.to(q.device)
        values = field.gather(1, self.index(candidates))
        best = values.argmin(dim=1)
        cell, value = candidates[rows, best] % self.cells, values[rows, best]
        neighbours = _NEIGHBOURS.to(q.device)
        for _ in range(self.lookahead - 1):
            candidates = cell.unsqueeze(1) + neighbours
            values = field.gather(1, self.index(candidates))
            best = values.argmin(dim=1)
            down = values[rows, best] < value
            cell = torch.where(down.unsqueeze(1), candidates[rows, best] % self.cells, cell)
            value = torch.where(down, values[rows, best], value)
        target = self.configuration(cell, q.dtype)
        # At a goal cell, the clear goal configuration nearest it (not the cell's centre); the goal
        # configurations are computed for those rows only, not on every step along the path.
        at_goal = (value == 0).nonzero().squeeze(1)
        if len(at_goal):
            scene = (goal[at_goal].to(q.dtype), centers[at_goal].to(q.dtype), radii[at_goal].to(q.dtype), active[at_goal])
            targets, clear = self.goal_configurations(*scene, link_lengths)
            gap = wrap_angles(targets - target[at_goal].unsqueeze(1)).abs().sum(-1) + torch.where(clear, 0.0, math.inf)
            nearest = targets[torch.arange(len(at_goal), device=q.device), gap.argmin(dim=1)]
            target = target.clone()
            target[at_goal] = torch.where(clear.any(1, keepdim=True), nearest, target[at_goal])
        found = value < UNREACHABLE
        offset = wrap_angles(target - q.detach())
        return torch.where(found.unsqueeze(1), offset, torch.zeros_like(offset)), found
