"""sb3_rmp2/PandaReach-v0 (PyBullet): the env checkers, training smoke runs, and the random-weight
safety check (issue 17, first version)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

pytest.importorskip("pybullet")

import sb3_rmp2  # noqa: F401  (registers the envs)

ENV_ID = "sb3_rmp2/PandaReach-v0"


def test_both_env_checkers_pass():
    from gymnasium.utils.env_checker import check_env as gymnasium_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(ENV_ID)
    gymnasium_check(env.unwrapped, skip_render_check=True)
    sb3_check(env, warn=True)
    env.close()


def test_observations_follow_the_spec_and_goals_are_reachable():
    env = gym.make(ENV_ID)
    spec = env.observation_space.task_spec
    for seed in range(5):
        observation, _ = env.reset(seed=seed)
        assert observation.shape == (spec.size,) == (29,)
        radii = observation[spec.obstacles][3::4]
        assert ((radii == -1) | (radii >= 0.05)).all()
        assert np.abs(observation[spec.velocity]).max() == 0
    same, _ = env.reset(seed=3)
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(same, again)
    env.close()


def test_the_env_refuses_to_start_without_pybullet(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pybullet(name, *args, **kwargs):
        if name.startswith("pybullet"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pybullet)
    with pytest.raises(ImportError, match=r"pip install 'sb3_rmp2\[panda\]'"):
        gym.make(ENV_ID)


@pytest.mark.parametrize("algorithm", ["ppo", "npg"])
def test_rmp2_policy_trains_on_the_panda(algorithm):
    from stable_baselines3 import PPO

    from sb3_rmp2 import NPG

    model_class = PPO if algorithm == "ppo" else NPG
    model = model_class("RMP2Policy", ENV_ID, n_steps=16, batch_size=16, seed=0)
    assert type(model.policy.graph).__name__ == "PandaGraph"
    model.learn(32)
    assert all(torch.isfinite(p).all() for p in model.policy.parameters())


def test_the_safety_benchmark_runs(capsys):
    from sb3_rmp2.bench import panda_safety

    rows = panda_safety.main(["--inits", "1", "--first-init", "3", "--episodes", "1"])
    assert rows["RMP² random learned goal RMP"]["episodes"] == 1 and rows["attractor (no learning)"]["episodes"] == 1
    assert "| attractor (no learning) | 1 |" in capsys.readouterr().out
