"""Comparing a native batched VecEnv with a DummyVecEnv of single envs, step by step."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

INFO_KEYS = ("collision", "distance_to_goal", "is_success", "TimeLimit.truncated")


def assert_steps_equal(expected_env: VecEnv, actual_env: VecEnv, actions: np.ndarray, seed: int) -> tuple[bool, bool]:
    """Seed both, reset, step both with ``actions (T, N, d)``; assert equal observations, rewards,
    dones and infos (``terminal_observation`` included). :return: whether any episode ended and
    whether any step collided, so a test can check that its actions exercised both."""
    for vec_env in (expected_env, actual_env):
        vec_env.seed(seed)
    np.testing.assert_array_equal(actual_env.reset(), expected_env.reset())
    saw_done = saw_collision = False
    for action in actions:
        expected = expected_env.step(action)
        actual = actual_env.step(action)
        for actual_part, expected_part in zip(actual[:3], expected[:3], strict=True):
            np.testing.assert_array_equal(actual_part, expected_part)
        for info_actual, info_expected in zip(actual[3], expected[3], strict=True):
            for key in INFO_KEYS:
                assert info_actual[key] == info_expected[key], key
            if "terminal_observation" in info_expected:
                np.testing.assert_array_equal(info_actual["terminal_observation"], info_expected["terminal_observation"])
            else:
                assert "terminal_observation" not in info_actual
        saw_done |= bool(expected[2].any())
        saw_collision |= any(info["collision"] for info in expected[3])
    return saw_done, saw_collision
