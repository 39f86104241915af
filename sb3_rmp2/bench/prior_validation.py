"""A robot file's tuned prior (the attractor alone, no learning) on validation tasks.

``python -m sb3_rmp2.bench.prior_validation --env sb3_rmp2/IiwaReach-v0 [--episodes 100]
[--seed 50000] [--prior gain=5 eta=10 ...]`` runs the deterministic ``attractor`` graph of the env's
robot file, with ``--prior`` overriding the file's ``[prior]`` gains, on ``--episodes`` episodes of
each of the env's evaluation tasks (env seeds from ``--seed``, ``--seed`` + 10,000 for the next
task: validation seeds, never the test tasks' 10,000s) and prints success, collisions, joint-limit
violations and the final distance. Tune on these seeds, report on the test tasks.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import torch


def main(argv: list[str] | None = None) -> dict:
    from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS
    from sb3_rmp2.evaluation import evaluate_episodes_on
    from sb3_rmp2.policies import RMP2Policy

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="sb3_rmp2/IiwaReach-v0")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=50_000)
    parser.add_argument("--prior", nargs="*", default=[], metavar="KEY=VALUE", help="attractor gains instead of the file's")
    args = parser.parse_args(argv)
    if args.env not in EPISODE_EVALUATION_TASKS:
        parser.error(f"--env must be a robot file's env, one of {sorted(EPISODE_EVALUATION_TASKS)}, got {args.env!r}")
    torch.set_num_threads(1)
    env = gym.make(args.env)
    spaces = env.observation_space, env.action_space
    prior = {**dict(env.unwrapped.task_spec.robot.prior)}
    env.close()
    for item in args.prior:
        key, _, value = item.partition("=")
        prior[key] = float(value)
    policy = RMP2Policy(*spaces, lambda _: 0.0, graph="attractor", graph_kwargs=dict(goal_rmp_kwargs=prior))
    policy.set_training_mode(False)
    print(f"attractor {prior} on {args.env}'s evaluation tasks, {args.episodes} episodes each\n")
    print("| task | seeds | success | collisions | of which self | joint-limit violations | final distance (m) | s |")
    print("|---|---|---|---|---|---|---|---|")
    rows = {}
    for k, (label, (env_id, arguments)) in enumerate(EPISODE_EVALUATION_TASKS[args.env].items()):
        start = time.perf_counter()
        seed = args.seed + 10_000 * k
        result = evaluate_episodes_on(env_id, policy, episodes=args.episodes, seed=seed, chunk=args.episodes, **arguments)
        rows[label] = result
        print(
            f"| {label} | {seed}+ | {100 * result.success_rate:.1f} % | {100 * result.collision_rate:.1f} % |"
            f" {100 * result.self_collision_rate:.1f} % | {100 * result.joint_limit_violation_rate:.1f} % |"
            f" {result.final_distance:.3f} | {time.perf_counter() - start:.0f} |",
            flush=True,
        )
    return rows


if __name__ == "__main__":
    main()
