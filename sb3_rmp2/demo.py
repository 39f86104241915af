"""``python -m sb3_rmp2.demo``: the hand-specified RMP² point-robot policy on random cluttered scenes.

Runs B scenes at once (goal ~ U(-5, 5)^2, 3 obstacles of radius U(1, 2) that keep the start and
goal clear), integrates the paper's double integrator for 20 s, and prints the success rate, the
smallest clearance seen and the solver's time per call.
"""

from __future__ import annotations

import argparse
import time

import torch

from sb3_rmp2.rmp.rmps import CollisionBarrier, Damping, GoalAttractor
from sb3_rmp2.rmp.solver import BACKENDS, rmp2
from sb3_rmp2.rmp.taskmaps import distance_to_circles
from sb3_rmp2.robots.point_reach import point_robot_graph


def random_scenes(batch: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Goals ``(B, 2)``, centres ``(B, 3, 2)`` and radii ``(B, 3)``, start and goal outside every obstacle."""
    goals = torch.rand(batch, 2, generator=generator) * 10 - 5
    centers = torch.rand(batch, 3, 2, generator=generator) * 10 - 5
    radii = torch.rand(batch, 3, generator=generator) + 1
    for _ in range(100):  # resample obstacles that cover the start or the goal
        start_distance = distance_to_circles(torch.zeros(batch, 2), centers, radii)
        goal_distance = distance_to_circles(goals, centers, radii)
        bad = (start_distance < 0.2) | (goal_distance < 0.2)
        if not bad.any():
            break
        centers[bad] = torch.rand(int(bad.sum()), 2, generator=generator) * 10 - 5
    return goals, centers, radii


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=256, help="number of scenes run as one batch")
    parser.add_argument("--steps", type=int, default=200, help="control steps of dt = 0.1 s")
    parser.add_argument("--backend", choices=["auto", *sorted(BACKENDS)], default="auto")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    generator = torch.Generator().manual_seed(args.seed)
    goals, centers, radii = random_scenes(args.scenes, generator)
    active = torch.ones_like(radii, dtype=torch.bool)
    task_map, leaves = point_robot_graph(GoalAttractor(), goals, centers, radii, active, CollisionBarrier(), Damping())
    q = torch.zeros(args.scenes, 2)
    qd = torch.zeros(args.scenes, 2)
    clearance = distance_to_circles(q, centers, radii).min(dim=1).values
    start = time.perf_counter()
    with torch.no_grad():
        for _ in range(args.steps):
            qdd = rmp2(task_map, leaves, q, qd, backend=args.backend)
            q, qd = q + 0.1 * qd, qd + 0.1 * qdd
            clearance = torch.minimum(clearance, distance_to_circles(q, centers, radii).min(dim=1).values)
    seconds = time.perf_counter() - start
    reached = (q - goals).norm(dim=1) < 0.1
    print(f"scenes: {args.scenes}, steps: {args.steps}, backend: {args.backend}")
    print(f"goal reached (within 0.1): {reached.float().mean().item():.1%}")
    print(f"collisions (clearance <= 0 at a control step): {int((clearance <= 0).sum())}")
    print(f"smallest clearance: {clearance.min().item():.4f}")
    print(f"solver time per batched call: {seconds / args.steps * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
