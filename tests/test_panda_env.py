"""sb3_rmp2/PandaReach-v0 (PyBullet): the env checkers, training smoke runs, and the random-weight
safety check (issue 17)."""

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
    assert type(model.policy.graph).__name__ == "URDFArmGraph"
    model.learn(32)
    assert all(torch.isfinite(p).all() for p in model.policy.parameters())


def test_the_safety_benchmark_runs(capsys):
    from sb3_rmp2.bench import panda_safety

    rows = panda_safety.main(["--inits", "1", "--first-init", "3", "--episodes", "1"])
    assert rows["RMP² random learned goal RMP"]["episodes"] == 1 and rows["attractor (no learning)"]["episodes"] == 1
    assert "| attractor (no learning) | 1 |" in capsys.readouterr().out


class _Push:
    """A policy that pushes every joint at ``action`` (a stand-in for a model's ``predict``)."""

    def __init__(self, action: float) -> None:
        self.action = action

    def predict(self, observations, deterministic=True):
        return np.full((len(observations), 7), self.action, dtype=np.float32), None


def test_episode_evaluation_counts_each_episode_once_and_stops_it_at_a_collision():
    from sb3_rmp2.evaluation import evaluate_episodes_on

    still = evaluate_episodes_on(ENV_ID, _Push(0.0), episodes=3, seed=10_000, keep_trajectories=2, chunk=2)
    assert still.episodes == 3 and still.collision_rate == 0.0
    assert len(still.trajectories) == 2 and still.trajectories[0].positions.shape == (101, 2)
    # A motionless arm's return is -horizon * its distance to the goal.
    env = gym.make(ENV_ID)
    env.reset(seed=10_000)
    distance = np.linalg.norm(env.unwrapped.end_effector_position() - env.unwrapped.goal)
    env.close()
    assert still.trajectories[0].positions[0] == pytest.approx(still.trajectories[0].positions[-1], abs=1e-3)
    assert still.final_distance > 0 and np.isfinite(still.mean_return)
    single = evaluate_episodes_on(ENV_ID, _Push(0.0), episodes=1, seed=10_000)
    assert single.mean_return == pytest.approx(-100 * distance, rel=1e-2)
    # Full joint acceleration drives the arm of the first two tasks into the floor or an obstacle
    # within a second: the collision ends those episodes (11 and 8 positions of path).
    flailing = evaluate_episodes_on(ENV_ID, _Push(1.0), episodes=2, seed=10_000, keep_trajectories=2)
    assert flailing.collision_rate == 1.0 and flailing.collision_steps == 1.0
    assert max(len(t.positions) for t in flailing.trajectories) < 20
    assert flailing.mean_return < -100


def test_train_py_trains_and_evaluates_the_panda_in_and_out_of_distribution(tmp_path):
    import json

    from sb3_rmp2.cli import main

    main(["--env", ENV_ID, "--iterations", "1", "--n-envs", "2", "--n-steps", "20", "--eval-episodes", "2",
          "--out", str(tmp_path), "--no-progress-bar"])  # fmt: skip
    run = tmp_path / "npg-rmp2-seed0"
    evaluation = json.loads((run / "evaluation.json").read_text())
    assert set(evaluation) == {"train", "ood"} and evaluation["ood"]["episodes"] == 2
    assert (run / "trajectories.png").exists() and (run / "learning_curve.png").exists()


def test_the_vec_env_benchmark_runs(capsys):
    from sb3_rmp2.bench import panda_vec_env

    rows = panda_vec_env.main(["--envs", "2", "--steps", "2"])
    assert len(rows) == 2 and all(seconds > 0 for seconds in rows.values())
    assert "| DummyVecEnv of URDFReachEnv |" in capsys.readouterr().out


def test_self_collisions_are_collisions_between_links_no_joint_connects():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    # The env's own client: another env open in this process may be PyBullet's default client.
    p, body, client = env._p, env.robot, env.client
    joints = range(p.getNumJoints(body, physicsClientId=client))
    links = {p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j for j in joints}
    hand, link5, link6, link7 = (links[name] for name in ("panda_hand", "panda_link5", "panda_link6", "panda_link7"))
    assert (link5, hand) in env.self_collision_pairs
    assert (link5, link6) not in env.self_collision_pairs and (link6, link7) not in env.self_collision_pairs
    assert (link7, hand) not in env.self_collision_pairs  # joined through the fixed link 8
    env._set_configuration((env.lower + env.upper) / 2)
    assert not env._in_self_contact()  # mid-range: only joined links touch
    # One of the 2 of 500 random configurations with a self-contact: the hand 1.3 mm into link 5.
    env._set_configuration(np.array([-0.802, 0.506, 0.21, -2.467, -0.539, 0.715, -0.68]))
    assert env._in_self_contact()
    _, reward, terminated, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert info["self_collision"] and info["collision"] and terminated and reward < -env.config.collision_penalty + 1e-9
    unchecked = gym.make(ENV_ID, count_self_collisions=False).unwrapped
    unchecked.reset(seed=0)
    unchecked._set_configuration(np.array([-0.802, 0.506, 0.21, -2.467, -0.539, 0.715, -0.68]))
    _, _, terminated, _, info = unchecked.step(np.zeros(7, dtype=np.float32))
    assert not info["self_collision"] and not info["collision"] and not terminated
    unchecked.close()
    env.close()
