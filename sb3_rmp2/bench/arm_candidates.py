"""Which more route settings a planned arm graph should try: combinations rolled out on the tasks its
candidates fail, picked greedily on one set of validation tasks and checked on another.

``python -m sb3_rmp2.bench.arm_candidates [--base rollout|strong] [--pick-seed 60000] [--pick-episodes 1000]
[--check-seed 50000] [--check-episodes 400] [--margins 0.03 0.04 0.05] [--cells 32] [--lookaheads 2]
[--gains 3 6] [--weights 10 20 40] [--etas 1 2]`` rolls the base candidates
(:data:`~sb3_rmp2.robots.planar_arm.ARM_ROLLOUT_CANDIDATES`, or with ``--base strong``
:data:`~sb3_rmp2.robots.planar_arm.ARM_STRONG_ROUTE_CANDIDATES`) out on both sets (the env's own
step, :func:`~sb3_rmp2.robots.planar_arm_rollout.simulate_planar_arm`), keeps the tasks none of them
reaches, and rolls each combination of the route grid's margin, cells and lookahead and the route's
pull, metric and damping (the rest as in ``route_grid_attractor``: the arm's barrier) out on
those. It prints, per combination, how many of each set's failures it reaches, then picks greedily
on the first set (each time the one adding the most) and prints both sets' success after each pick:
the second set did not take part in the pick. Both default sets are validation tasks, never the
test tasks' 10,000s. Session 54's run (the defaults) chose
:data:`~sb3_rmp2.robots.planar_arm.ARM_STRONG_ROUTE_CANDIDATES` (docs/results.md).
"""

from __future__ import annotations

import argparse
import inspect
import itertools
import json
import time

import numpy as np
import torch

from sb3_rmp2.envs.spec import PlanarArmSpec
from sb3_rmp2.robots.planar_arm import (
    ARM_ROLLOUT_CANDIDATES,
    ARM_STRONG_ROUTE_CANDIDATES,
    PLANAR_ARM_GRAPHS,
    PlanarArmGraph,
)
from sb3_rmp2.robots.planar_arm_grid import JointGridField
from sb3_rmp2.robots.planar_arm_rollout import rollout_env_config, simulate_planar_arm
from sb3_rmp2.vec_env import ReachingVecEnv

ARM_ENV = "sb3_rmp2/PlanarArmReach-v0"
BASES = {"rollout": ARM_ROLLOUT_CANDIDATES, "strong": ARM_STRONG_ROUTE_CANDIDATES}
# JointGridField's own defaults, read off its signature; a candidate that keeps one leaves it out.
_GRID_DEFAULTS = {name: inspect.signature(JointGridField).parameters[name].default for name in ("cells", "lookahead")}


def task_starts(episodes: int, seed: int) -> torch.Tensor:
    """``(episodes, n_obs)`` float32: the tasks ``train.py evaluate`` draws (robot ``i``: ``seed + i``)."""
    env = ReachingVecEnv.from_id(ARM_ENV, episodes)
    env.seed(seed)
    return torch.as_tensor(env.reset(), dtype=torch.float32)


def reached(candidate: dict, starts: torch.Tensor) -> np.ndarray:
    """``(B,)`` bool: which tasks ``route_grid_attractor`` with ``candidate``'s arguments reaches
    without a collision, simulated from ``starts (B, n_obs)``."""
    spec = PlanarArmSpec()
    graph = PlanarArmGraph(spec, **{**PLANAR_ARM_GRAPHS["route_grid_attractor"], "compile_solve": False, **candidate})
    with torch.no_grad():
        outcome = simulate_planar_arm(graph, spec, starts, rollout_env_config(spec))
    return (outcome.success & ~outcome.collided).numpy()


def base_union(starts: torch.Tensor, base: tuple[dict, ...] = ARM_ROLLOUT_CANDIDATES) -> np.ndarray:
    """``(B,)`` bool: the tasks one of the ``base`` candidates reaches (each tried on the rest)."""
    union = np.zeros(len(starts), dtype=bool)
    for candidate in base:
        rest = np.flatnonzero(~union)
        if len(rest):
            union[rest] |= reached(candidate, starts[rest])
    return union


def greedy_picks(table: np.ndarray) -> list[int]:
    """Rows of ``table (candidates, tasks)`` bool, each the one adding the most tasks to those before
    (the first on ties), until none adds one."""
    picks, covered = [], np.zeros(table.shape[1], dtype=bool)
    while table.size:
        gains = (table & ~covered).sum(axis=1)
        best = int(gains.argmax())
        if gains[best] == 0:
            break
        picks.append(best)
        covered |= table[best]
    return picks


def route_combinations(
    margins, gains, weights, etas, cells=(_GRID_DEFAULTS["cells"],), lookaheads=(_GRID_DEFAULTS["lookahead"],)
) -> list[dict]:
    """Candidates (``PlanarArmGraph`` arguments): the route with the grid, per combination (a grid
    setting at its default left out, so the candidate reads as session 54's)."""
    combinations = []
    for margin, cell, lookahead, gain, weight, eta in itertools.product(margins, cells, lookaheads, gains, weights, etas):
        grid = {"margin": margin, "cells": cell, "lookahead": lookahead}
        grid = {key: value for key, value in grid.items() if _GRID_DEFAULTS.get(key) != value}
        combinations.append({"joint_route_kwargs": {"grid": grid, "gain": gain, "weight": weight, "eta": eta}})
    return combinations


def _positive(name: str, values: list[float]) -> list[float]:
    if not values or any(not value > 0 for value in values):
        raise argparse.ArgumentTypeError(f"--{name} must be numbers > 0, got {values}")
    return values


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(prog="python -m sb3_rmp2.bench.arm_candidates", description=__doc__.split("\n")[0])
    parser.add_argument("--base", choices=sorted(BASES), default="rollout", help="the candidates added to (default: rollout)")
    parser.add_argument("--pick-seed", type=int, default=60000, help="the picking set's first seed (default: 60000)")
    parser.add_argument("--pick-episodes", type=int, default=1000, help="its tasks (default: 1000)")
    parser.add_argument("--check-seed", type=int, default=50000, help="the held-out set's first seed (default: 50000)")
    parser.add_argument("--check-episodes", type=int, default=400, help="its tasks (default: 400)")
    parser.add_argument("--margins", type=float, nargs="+", default=[0.03, 0.04, 0.05], help="grid margins (m)")
    cells, lookahead = _GRID_DEFAULTS["cells"], _GRID_DEFAULTS["lookahead"]
    parser.add_argument("--cells", type=int, nargs="+", default=[cells], help=f"grid angles per joint (default: {cells})")
    parser.add_argument(
        "--lookaheads", type=int, nargs="+", default=[lookahead], help=f"grid steps to the waypoint (default: {lookahead})"
    )
    parser.add_argument("--gains", type=float, nargs="+", default=[3.0, 6.0], help="route pulls (rad/s^2)")
    parser.add_argument("--weights", type=float, nargs="+", default=[10.0, 20.0, 40.0], help="route metrics")
    parser.add_argument("--etas", type=float, nargs="+", default=[1.0, 2.0], help="route damping")
    arguments = parser.parse_args(argv)
    for name in ("pick_episodes", "check_episodes"):
        if getattr(arguments, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(arguments, name)}")
    for name, least in (("cells", 4), ("lookaheads", 1)):
        if any(value < least for value in getattr(arguments, name)):
            parser.error(f"--{name} must be integers >= {least}, got {getattr(arguments, name)}")
    try:
        settings = [_positive(name, getattr(arguments, name)) for name in ("margins", "gains", "weights", "etas")]
    except argparse.ArgumentTypeError as error:
        parser.error(str(error))
    base = BASES[arguments.base]
    torch.set_num_threads(1)
    sets = {}
    for label, seed, episodes in (
        ("pick", arguments.pick_seed, arguments.pick_episodes),
        ("check", arguments.check_seed, arguments.check_episodes),
    ):
        start = time.perf_counter()
        starts = task_starts(episodes, seed)
        union = base_union(starts, base)
        sets[label] = (starts, union)
        print(
            f"{label} set ({episodes} tasks seeded {seed}): the {len(base)} base candidates reach {union.mean():.1%} "
            f"({time.perf_counter() - start:.0f} s)"
        )
    candidates = route_combinations(*settings, cells=arguments.cells, lookaheads=arguments.lookaheads)
    tables = {}  # per set, (candidates, its failed tasks) bool
    for label, (starts, union) in sets.items():
        failed = np.flatnonzero(~union)
        tables[label] = np.zeros((len(candidates), len(failed)), dtype=bool)
        if len(failed):
            tables[label] = np.array([reached(candidate, starts[failed]) for candidate in candidates])
    print("| route (grid, pull, metric, damping) | pick set's failures reached | held-out set's |")
    print("|---|---|---|")
    for candidate, pick, check in zip(candidates, tables["pick"].sum(1), tables["check"].sum(1), strict=True):
        print(f"| {json.dumps(candidate['joint_route_kwargs'])} | {pick} | {check} |")
    picks, rows = greedy_picks(tables["pick"]), []
    for count in range(1, len(picks) + 1):
        chosen = picks[:count]
        row = {"candidate": candidates[chosen[-1]]}
        for label, (_, union) in sets.items():
            row[label] = (union.sum() + tables[label][chosen].any(0).sum()) / len(union)
        rows.append(row)
        print(f"pick {count}: {json.dumps(row['candidate'])}: pick set {row['pick']:.1%}, held out {row['check']:.1%}")
    return rows


if __name__ == "__main__":
    main()
