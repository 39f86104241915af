"""Steps per second of the native ``PointReachVecEnv`` against ``DummyVecEnv`` of single envs.

``python -m sb3_rmp2.bench.vec_env [--envs 64] [--steps 2000]`` prints a table; both run in the
same process, one after the other, with random actions drawn beforehand.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_rmp2.envs  # noqa: F401  (registers the envs)
from sb3_rmp2.vec_env import PointReachVecEnv


def steps_per_second(vec_env, actions: np.ndarray, repeats: int) -> float:
    """Best of ``repeats`` timed passes over ``actions (T, N, 2)``, in robot-steps per second."""
    vec_env.seed(0)
    vec_env.reset()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for action in actions:
            vec_env.step(action)
        best = min(best, time.perf_counter() - start)
    return actions.shape[0] * actions.shape[1] / best


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    rows = {}
    print(f"{'N':>6} {'DummyVecEnv steps/s':>22} {'PointReachVecEnv steps/s':>26} {'ratio':>8}")
    for n in args.envs:
        actions = np.random.default_rng(0).uniform(-1, 1, size=(args.steps, n, 2)).astype(np.float32)
        dummy = DummyVecEnv([lambda: gym.make("sb3_rmp2/PointReach-v0") for _ in range(n)])
        native = PointReachVecEnv(n)
        dummy_rate = steps_per_second(dummy, actions, args.repeats)
        native_rate = steps_per_second(native, actions, args.repeats)
        rows[n] = native_rate / dummy_rate
        print(f"{n:>6} {dummy_rate:>22,.0f} {native_rate:>26,.0f} {rows[n]:>7.1f}x")
    return rows


if __name__ == "__main__":
    main()
