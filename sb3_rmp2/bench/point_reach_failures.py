"""Where a point-reach policy fails: the failed episodes of its deterministic evaluation, by kind.

``python -m sb3_rmp2.bench.point_reach_failures MODEL.zip [--variant ood] [--episodes 200] [--seed 50000]``
evaluates the model as ``train.py evaluate`` does (the full collision check); instead of a model,
``--graph attractor [--graph-kwargs JSON]`` evaluates an untrained RMP² policy of that named graph
(train.py's ``--graph``; the JSON's entries replace the named graph's, e.g. its ``barrier_kwargs``).
It prints the return, success and collisions, and sorts each episode that did not end within the
goal tolerance by where it ended:

- ``blocked``: an obstacle crosses the straight line from the final position to the goal (the
  robot is behind an obstacle: a local minimum of the goal and barrier RMPs, which a goal RMP that
  reads only ``x - g`` and ``xd`` cannot see);
- ``short``: the line is clear and the robot ended within ``near`` metres of the goal (stopped
  or still creeping towards it);
- ``other``: the line is clear and the robot ended further away.

Printed per kind: the count, medians of the final distance to the goal, of the goal's clearance
from the nearest obstacle surface and of the robot's final clearance, and how many ended in a
*pocket*: within ``--pocket`` metres (0.5) of two obstacle surfaces at once, where the goal and
barrier RMPs have a local minimum that a reactive policy does not leave. docs/learning.md
(sections 4 and 6) reads it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from sb3_rmp2.bench.policy_arguments import add_policy_arguments, policy_or_model
from sb3_rmp2.evaluation import Evaluation, Trajectory

FAILURE_KINDS = ("blocked", "short", "other")


@dataclass(frozen=True)
class Failure:
    """One failed episode: its kind and where it ended (metres)."""

    kind: str
    final_distance: float  # to the goal
    goal_clearance: float  # goal to the nearest obstacle surface (inf without obstacles)
    robot_clearance: float  # final position to the nearest obstacle surface
    second_clearance: float  # final position to the second-nearest surface (inf with fewer than two obstacles)


def _clearances(point: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Distances from ``point (2,)`` to the surfaces of the real obstacles (radius > 0), nearest first."""
    real = radii > 0
    return np.sort(np.linalg.norm(centers[real] - point, axis=1) - radii[real])


def _clearance(point: np.ndarray, centers: np.ndarray, radii: np.ndarray, rank: int = 0) -> float:
    """Distance from ``point (2,)`` to the ``rank``-th nearest real obstacle surface (inf if there is none)."""
    clearances = _clearances(point, centers, radii)
    return float(clearances[rank]) if len(clearances) > rank else float("inf")


LINE_SAMPLES = np.linspace(0.0, 1.0, 201)[1:]
"""Fractions of the line to the goal checked for obstacles (every 0.5 % of its length)."""


def line_is_blocked(start: np.ndarray, end: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> bool:
    """Whether a real obstacle covers a point of the segment ``start (2,)`` → ``end (2,)`` (sampled at
    :data:`LINE_SAMPLES`, by the env's own sub-frame test); ``centers (K, 2)``, ``radii (K,)``."""
    from sb3_rmp2.envs.point_reach_core import collides

    return bool(collides(start[None], (end - start)[None], LINE_SAMPLES, centers[None], radii[None])[0])


def classify_failure(trajectory: Trajectory, tolerance: float, near: float = 1.0) -> Failure | None:
    """The :class:`Failure` of an episode, or ``None`` if it ended within ``tolerance`` of the goal."""
    final = trajectory.positions[-1]
    distance = float(np.linalg.norm(final - trajectory.goal))
    if distance <= tolerance:
        return None
    if line_is_blocked(final, trajectory.goal, trajectory.centers, trajectory.radii):
        kind = "blocked"
    else:
        kind = "short" if distance <= near else "other"
    return Failure(
        kind,
        distance,
        _clearance(trajectory.goal, trajectory.centers, trajectory.radii),
        _clearance(final, trajectory.centers, trajectory.radii),
        _clearance(final, trajectory.centers, trajectory.radii, rank=1),
    )


def failures_of(model, variant: str, episodes: int, seed: int, near: float = 1.0) -> tuple[Evaluation, list[Failure]]:
    """Evaluate ``model`` (or a policy) on ``episodes`` point-reach tasks ``variant``: the evaluation and its failures."""
    from sb3_rmp2.envs.point_reach_core import PointReachConfig
    from sb3_rmp2.evaluation import evaluate_point_reach

    evaluation = evaluate_point_reach(model, variant, episodes, seed, keep_trajectories=episodes)
    tolerance = PointReachConfig().goal_tolerance
    failures = [classify_failure(trajectory, tolerance, near) for trajectory in evaluation.trajectories]
    return evaluation, [failure for failure in failures if failure is not None]


def format_failures(evaluation: Evaluation, failures: list[Failure], pocket: float = 0.5) -> str:
    """The table printed by :func:`main`; ``pocket``: see the module docstring."""
    episodes = evaluation.episodes
    lines = [
        f"{evaluation.variant}: return {evaluation.mean_return:.1f}, success {100 * evaluation.success_rate:.2f} %, "
        f"collided {round(evaluation.collision_rate * episodes)} of {episodes}",
        f"{len(failures)} of {episodes} episodes failed",
        f"kind     count  final distance  goal clearance  robot clearance (medians, m)  in a pocket ({pocket:g} m)",
    ]
    for kind in FAILURE_KINDS:
        mine = [failure for failure in failures if failure.kind == kind]
        if not mine:
            lines.append(f"{kind:<8} {0:>5}")
            continue
        medians = [
            float(np.median([getattr(f, name) for f in mine]))
            for name in ("final_distance", "goal_clearance", "robot_clearance")
        ]
        pockets = sum(failure.second_clearance <= pocket for failure in mine)
        lines.append(f"{kind:<8} {len(mine):>5}  {medians[0]:>14.2f}  {medians[1]:>14.2f}  {medians[2]:>15.2f}  {pockets:>22}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[Failure]:
    parser = argparse.ArgumentParser(prog="python -m sb3_rmp2.bench.point_reach_failures", description=__doc__.split("\n")[0])
    add_policy_arguments(parser)
    parser.add_argument("--variant", default="ood", choices=("train", "ood"), help="evaluation tasks (default: ood)")
    parser.add_argument("--episodes", type=int, default=200, help="tasks to evaluate (default: 200)")
    parser.add_argument("--seed", type=int, default=50000, help="the first task's seed (default: 50000, validation tasks)")
    parser.add_argument(
        "--near", type=float, default=1.0, help="a clear-line failure within this many metres is 'short' (default: 1)"
    )
    parser.add_argument(
        "--pocket", type=float, default=0.5, help="a failure within this many metres of two obstacle surfaces is in a pocket"
    )
    arguments = parser.parse_args(argv)

    if arguments.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {arguments.episodes}")
    model = policy_or_model(parser, arguments)
    evaluation, failures = failures_of(model, arguments.variant, arguments.episodes, arguments.seed, arguments.near)
    print(format_failures(evaluation, failures, arguments.pocket))
    return failures


if __name__ == "__main__":
    main()
