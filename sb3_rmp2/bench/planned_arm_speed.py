"""How fast the planned arm graph runs with its candidates as rows of one solve, against each
candidate's rows through its own graph, on the same tasks, one after the other in one process.

``python -m sb3_rmp2.bench.planned_arm_speed [--graph route_planned_attractor] [--episodes 100]
[--seed 50000]`` evaluates the graph as ``train.py evaluate`` does (validation tasks by default,
never the test tasks' 10,000s), once per way of solving, each with a fresh policy (so each plans
every task itself), and prints the wall time, the success, the return and the tasks whose outcome
differs between the two (none expected: the two ways agree to round-off). Both ways roll the
later candidates out together (:class:`~sb3_rmp2.robots.rollout_selection.RolloutSelector`); the
difference is one solve a step for a batch of mixed candidates against one per candidate.
One torch thread: the machines we report on have 2 cores and run two jobs at once.
"""

from __future__ import annotations

import argparse
import time

import torch

ARM_ENV = "sb3_rmp2/PlanarArmReach-v0"
WAYS = ("rows of one solve", "each candidate's own graph")


def measure(graph: str, episodes: int, seed: int, way: str) -> tuple[float, object]:
    """Wall seconds and the :class:`~sb3_rmp2.evaluation.Evaluation` of ``graph`` solved ``way``."""
    import gymnasium as gym

    import sb3_rmp2  # noqa: F401  (registers the envs)
    from sb3_rmp2.evaluation import evaluate_planar_arm
    from sb3_rmp2.policies import RMP2Policy

    env = gym.make(ARM_ENV)
    policy = RMP2Policy(
        env.observation_space, env.action_space, lambda _: 0.0, graph=graph, graph_kwargs={"compile_solve": False}
    )
    policy.set_training_mode(False)
    if policy.graph.candidate_rows is None:
        raise SystemExit(f"--graph {graph} has no candidates that run as rows (graph.candidate_rows is None)")
    if way == WAYS[1]:
        policy.graph.candidate_rows = None  # the fallback: each candidate's rows through its own graph
    start = time.perf_counter()
    evaluation = evaluate_planar_arm(policy, episodes, seed=seed)
    return time.perf_counter() - start, evaluation


def main(argv: list[str] | None = None) -> tuple[float, list[int]]:
    """Print the table; return the ratio of the wall times and the tasks whose success differs."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--graph", default="route_planned_attractor", help="a planned arm graph")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=50_000, help="env seed of the tasks (not the test tasks')")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    torch.set_num_threads(1)
    results = {way: measure(args.graph, args.episodes, args.seed, way) for way in WAYS}
    print(f"{args.graph}, {args.episodes} tasks seeded {args.seed}, one torch thread")
    print("| way | wall time | success | mean return | collided |\n|---|---|---|---|---|")
    for way, (seconds, evaluation) in results.items():
        summary = evaluation.summary()
        print(
            f"| {way} | {seconds:.1f} s | {summary['success_rate']:.1%} | {summary['mean_return']:.3f} "
            f"| {summary['collision_rate']:.1%} |"
        )
    (fast, rows), (slow, own) = results.values()
    differ = [i for i, (a, b) in enumerate(zip(rows.episode_successes, own.episode_successes, strict=True)) if a != b]
    print(f"ratio {slow / fast:.2f}x; tasks whose success differs: {differ or 'none'}")
    return slow / fast, differ


if __name__ == "__main__":
    main()
