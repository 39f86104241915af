"""Which parts of the planar-arm graph keep random policies collision-free: a table of collisions.

    python -m sb3_rmp2.bench.arm_safety [--initialisations 20] [--episodes 100]

For each graph variant (no velocity cap; cap masses 1, 10, 100; no barrier margin), it draws
``--initialisations`` random learned goal RMPs (``torch.manual_seed(i)``), runs ``--episodes``
deterministic episodes of ``sb3_rmp2/PlanarArmReach-v0`` for each (tasks seeded ``1000 + i``, as
in ``tests/test_policy_safety.py``) and prints the collided episodes.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from sb3_rmp2.robots.planar_arm import PlanarArmGraph
from sb3_rmp2.vec_env import PlanarArmVecEnv

VARIANTS = {
    "no velocity cap": dict(velocity_cap=False),
    "cap mass 1": dict(velocity_cap_kwargs=dict(mass=1.0)),
    "cap mass 10": dict(velocity_cap_kwargs=dict(mass=10.0)),
    "cap mass 100 (default)": dict(),
    "default, no barrier margin": dict(barrier_margin=0.0),
}


def collided_episodes(graph: PlanarArmGraph, episodes: int, seed: int) -> int:
    """Deterministic episodes of the graph's clipped mean action; how many had a colliding step."""
    env = PlanarArmVecEnv(episodes)
    env.seed(seed)
    observations = env.reset()
    collided = np.zeros(episodes, dtype=bool)
    for _ in range(env.max_episode_steps):
        with torch.no_grad():
            actions = graph(torch.as_tensor(observations)).clamp(-1, 1).numpy()
        observations, _, _, infos = env.step(actions)
        collided |= np.array([info["collision"] for info in infos])
    return int(collided.sum())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--initialisations", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=100)
    arguments = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(f"| graph | collided episodes of {arguments.initialisations} x {arguments.episodes} |")
    print("|---|---|")
    for name, kwargs in VARIANTS.items():
        total = 0
        for initialisation in range(arguments.initialisations):
            torch.manual_seed(initialisation)
            graph = PlanarArmGraph(**kwargs)
            total += collided_episodes(graph, arguments.episodes, 1000 + initialisation)
        print(f"| {name} | {total} |", flush=True)


if __name__ == "__main__":
    main()
