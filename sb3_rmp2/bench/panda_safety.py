"""Safety of RMP² on the Franka Panda with random learned weights, counted by PyBullet.

``python -m sb3_rmp2.bench.panda_safety [--inits 5] [--first-init 0] [--episodes 20]
[--env sb3_rmp2/PandaReach-v0]`` runs the deterministic RMP2Policy (``URDFArmGraph``) of
``--inits`` random initialisations of the learned goal RMP (seeds ``--first-init``,
``--first-init`` + 1, ...) for ``--episodes`` episodes each (env seeds 10000, 10001, ...) and
prints the episodes with a collision (PyBullet contacts: arm vs obstacles or floor, or two links
no joint connects, checked once a step), of which self-collisions, with a joint-limit violation,
and that reached the goal, with the hand-specified attractor as reference.
The episodes of an initialisation run together (one batched policy call per step); the final
distance column is the median over initialisations of their mean.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch


def run(env_id: str, graph: str, inits: range, episodes: int) -> dict:
    """Deterministic episodes of the policy of each initialisation, ``episodes`` at a time (one
    batched policy call per step), counted as ``evaluate_episodes_on`` counts them."""
    from sb3_rmp2.evaluation import evaluate_episodes_on
    from sb3_rmp2.policies import RMP2Policy

    env = gym.make(env_id)
    spaces = env.observation_space, env.action_space
    env.close()
    counts = dict(episodes=0, collided=0, limit_violations=0, self_collisions=0, reached=0, final_distance=[])
    for init in inits:
        torch.manual_seed(init)
        policy = RMP2Policy(*spaces, lambda _: 0.0, graph=graph)
        policy.set_training_mode(False)
        result = evaluate_episodes_on(
            env_id, policy, episodes=episodes, seed=10_000, chunk=episodes, count_self_collisions=True
        )
        counts["episodes"] += episodes
        counts["collided"] += round(result.collision_rate * episodes)
        counts["limit_violations"] += round(result.joint_limit_violation_rate * episodes)
        counts["self_collisions"] += round(result.self_collision_rate * episodes)
        counts["reached"] += round(result.success_rate * episodes)
        counts["final_distance"].append(result.final_distance)
    return counts


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="sb3_rmp2/PandaReach-v0")
    parser.add_argument("--inits", type=int, default=5, help="random initialisations of the learned goal RMP")
    parser.add_argument("--first-init", type=int, default=0, help="seed of the first initialisation (to split a run)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per initialisation")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = {}
    columns = "episodes | collided | of which self-collisions | joint-limit violations | reached | final distance (m) | s"
    print(f"| policy | {columns} |")
    print("|---|---|---|---|---|---|---|---|")
    learned_inits = range(args.first_init, args.first_init + args.inits)
    for label, graph, inits in (
        ("RMP² random learned goal RMP", "paper", learned_inits),
        ("attractor (no learning)", "attractor", range(1)),
    ):
        start = time.perf_counter()
        counts = run(args.env, graph, inits, args.episodes)
        rows[label] = counts
        print(
            f"| {label} | {counts['episodes']} | {counts['collided']} | {counts['self_collisions']} |"
            f" {counts['limit_violations']} | {counts['reached']} | "
            f"{np.median(counts['final_distance']):.3f} | {time.perf_counter() - start:.0f} |",
            flush=True,
        )
    return rows


if __name__ == "__main__":
    main()
