"""Safety of RMP² on the Franka Panda with random learned weights, counted by PyBullet.

``python -m sb3_rmp2.bench.panda_safety [--inits 5] [--first-init 0] [--episodes 20]
[--env sb3_rmp2/PandaReach-v0]`` runs the deterministic RMP2Policy (``PandaGraph``) of
``--inits`` random initialisations of the learned goal RMP (seeds ``--first-init``,
``--first-init`` + 1, ...) for ``--episodes`` episodes each (env seeds 10000, 10001, ...) and
prints the episodes with a collision (PyBullet contacts: arm vs obstacles or floor), with a
joint-limit violation, and that reached the goal, with the hand-specified attractor as reference.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch


def run(env_id: str, graph: str, inits: range, episodes: int) -> dict:
    from sb3_rmp2.policies import RMP2Policy

    env = gym.make(env_id)
    counts = dict(episodes=0, collided=0, limit_violations=0, reached=0, final_distance=[])
    for init in inits:
        torch.manual_seed(init)
        policy = RMP2Policy(env.observation_space, env.action_space, lambda _: 0.0, graph=graph)
        policy.set_training_mode(False)
        for episode in range(episodes):
            observation, _ = env.reset(seed=10_000 + episode)
            collided = violated = False
            info = {}
            for _ in range(env.spec.max_episode_steps):
                action, _ = policy.predict(observation, deterministic=True)
                observation, _, terminated, truncated, info = env.step(action)
                collided |= info["collision"]
                violated |= info["joint_limit_violation"]
                if terminated or truncated:
                    break
            counts["episodes"] += 1
            counts["collided"] += collided
            counts["limit_violations"] += violated
            counts["reached"] += info["is_success"]
            counts["final_distance"].append(info["distance_to_goal"])
    env.close()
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
    print("| policy | episodes | collided | joint-limit violations | reached the goal | median final distance (m) | s |")
    print("|---|---|---|---|---|---|---|")
    learned_inits = range(args.first_init, args.first_init + args.inits)
    for label, graph, inits in (
        ("RMP² random learned goal RMP", "paper", learned_inits),
        ("attractor (no learning)", "attractor", range(1)),
    ):
        start = time.perf_counter()
        counts = run(args.env, graph, inits, args.episodes)
        rows[label] = counts
        print(
            f"| {label} | {counts['episodes']} | {counts['collided']} | {counts['limit_violations']} | {counts['reached']} | "
            f"{np.median(counts['final_distance']):.3f} | {time.perf_counter() - start:.0f} |"
        )
    return rows


if __name__ == "__main__":
    main()
