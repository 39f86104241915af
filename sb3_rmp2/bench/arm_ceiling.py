"""How far a planar-arm policy is from the ceiling that clearance sets: its success on the tasks
whose start a clear path joins to the goal, and on the others.

``python -m sb3_rmp2.bench.arm_ceiling [MODEL.zip | --graph route_grid_attractor [--graph-kwargs JSON]]
[--episodes 1000] [--seed 60000] [--margins 0.05 0.03] [--cells 32]`` draws the arm's tasks as
``train.py evaluate`` does (env seeds from ``--seed``: validation tasks by default, never the test
tasks' 10,000s) and, per margin, asks a :class:`~sb3_rmp2.robots.planar_arm_grid.JointGridField`
of that margin whether the start's cell (or one within two of it) has a path through cells whose
links keep the margin from every obstacle to a clear goal configuration. Then it runs the policy
deterministically on the same tasks and prints, per margin: how many starts are joined, the
policy's success on those and on the rest, and its success if it also reached every joined task
it fails: what following clear paths better could add. The rest need the arm nearer the obstacles
than the margin (or a goal configuration within the 5 cm tolerance, which the grid's goal
configurations, at the goal itself, do not use). Measure this before tuning a heuristic: it says
how much of a target tuning can reach.
docs/learning.md (section 8) reads it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
import torch

from sb3_rmp2.bench.policy_arguments import add_policy_arguments, policy_or_model
from sb3_rmp2.evaluation import Evaluation, evaluate_planar_arm

ARM_ENV = "sb3_rmp2/PlanarArmReach-v0"


@dataclass(frozen=True)
class CeilingRow:
    """One margin's line of the table: counts of tasks."""

    margin: float
    episodes: int
    joined: int  # starts a clear path joins to a clear goal configuration
    succeeded_joined: int  # the policy's successes among those
    succeeded_other: int  # and among the rest

    @property
    def with_every_joined(self) -> float:
        """The policy's success had it also reached every joined task it fails."""
        return (self.joined + self.succeeded_other) / self.episodes


def arm_tasks(episodes: int, seed: int) -> tuple[torch.Tensor, ...]:
    """The start and scene of the arm's tasks as :func:`sb3_rmp2.evaluation.evaluate_planar_arm`
    draws them from ``seed``, float64: ``q (N, 3)``, ``goal (N, 2)``, ``centers (N, K, 2)``,
    ``radii (N, K)``, ``active (N, K)`` bool and ``link_lengths (3,)``."""
    from sb3_rmp2.vec_env import ReachingVecEnv

    env = ReachingVecEnv.from_id(ARM_ENV, episodes)
    env.seed(seed)
    observation = env.reset().astype(np.float64)
    spec = env.task_spec
    radii = torch.as_tensor(spec.obstacle_radii(observation))
    return (
        torch.as_tensor(observation[:, spec.configuration]),
        torch.as_tensor(observation[:, spec.goal]),
        torch.as_tensor(spec.obstacle_centers(observation)),
        radii,
        radii > 0,
        torch.full((spec.n_links,), spec.link_length, dtype=torch.float64),
    )


def joined_starts(tasks: tuple[torch.Tensor, ...], margin: float, cells: int = 32) -> np.ndarray:
    """``(N,)`` bool: whose start (of :func:`arm_tasks`' ``tasks``) a path of cells keeping ``margin``
    joins to a clear goal configuration."""
    from sb3_rmp2.robots.planar_arm_grid import JointGridField

    *scene, link_lengths = tasks
    field = JointGridField(cells=cells, margin=margin, cache_size=64)
    joined = []
    for rows in torch.arange(len(scene[0])).split(64):  # the fields of 64 tasks at a time: 2 MB at 32 cells
        joined.append(field.waypoint(*(part[rows] for part in scene), link_lengths)[1])
    return torch.cat(joined).numpy()


def ceiling_rows(
    model, episodes: int, seed: int, margins: list[float], cells: int = 32
) -> tuple[Evaluation, list[CeilingRow]]:
    """The policy's evaluation on the tasks, and one :class:`CeilingRow` per margin."""
    evaluation = evaluate_planar_arm(model, episodes, seed=seed)
    succeeded = np.array(evaluation.episode_successes, dtype=bool)
    tasks = arm_tasks(episodes, seed)  # drawn once for every margin
    rows = []
    for margin in margins:
        joined = joined_starts(tasks, margin, cells)
        on_joined, on_others = int(succeeded[joined].sum()), int(succeeded[~joined].sum())
        rows.append(CeilingRow(margin, episodes, int(joined.sum()), on_joined, on_others))
    return evaluation, rows


def format_rows(evaluation: Evaluation, rows: list[CeilingRow]) -> str:
    """The table :func:`main` prints."""
    lines = [
        f"policy: success {100 * evaluation.success_rate:.2f} %, return {evaluation.mean_return:.2f}, "
        f"collided {round(evaluation.collision_rate * evaluation.episodes)} of {evaluation.episodes}",
        "| margin (m) | starts joined | policy's success on them | on the others | with every joined one reached |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        others = row.episodes - row.joined
        on_joined = f"{row.succeeded_joined} ({100 * row.succeeded_joined / row.joined:.1f} %)" if row.joined else "—"
        lines.append(
            f"| {row.margin:g} | {row.joined} of {row.episodes} | {on_joined} | {row.succeeded_other} of {others} |"
            f" {100 * row.with_every_joined:.1f} % |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[CeilingRow]:
    parser = argparse.ArgumentParser(prog="python -m sb3_rmp2.bench.arm_ceiling", description=__doc__.split("\n")[0])
    add_policy_arguments(parser)
    parser.add_argument("--episodes", type=int, default=1000, help="tasks (default: 1000)")
    parser.add_argument("--seed", type=int, default=60000, help="the first task's seed (default: 60000, validation tasks)")
    parser.add_argument(
        "--margins", type=float, nargs="+", default=[0.05, 0.03], help="clearances (m) of the grid's free cells"
    )
    parser.add_argument("--cells", type=int, default=32, help="grid angles per joint (default: 32)")
    arguments = parser.parse_args(argv)
    if arguments.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {arguments.episodes}")
    if any(margin < 0 for margin in arguments.margins):
        parser.error(f"--margins must be >= 0, got {arguments.margins}")
    torch.set_num_threads(1)
    model = policy_or_model(parser, arguments, env_id=ARM_ENV)
    evaluation, rows = ceiling_rows(model, arguments.episodes, arguments.seed, arguments.margins, arguments.cells)
    print(format_rows(evaluation, rows))
    return rows


if __name__ == "__main__":
    main()
