"""Robots that share a task (ReachingVecEnv's task_repeats) and NPG's sibling baseline on them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_rmp2 import NPG
from sb3_rmp2.npg.buffers import ValueTargetRolloutBuffer, leave_one_out
from sb3_rmp2.run_config import TrainConfig
from sb3_rmp2.vec_env import PointReachVecEnv


def test_a_group_runs_one_task_and_groups_draw_their_own():
    env = PointReachVecEnv(6, task_repeats=3)
    env.seed(4)
    first = env.reset()
    for start in range(0, 6, 3):
        np.testing.assert_array_equal(first[start], first[start + 1])
        np.testing.assert_array_equal(first[start], first[start + 2])
    assert not np.allclose(first[0], first[3])
    rng = np.random.default_rng(0)
    for _ in range(env.max_episode_steps):
        observations, _, dones, infos = env.step(rng.uniform(-1, 1, (6, 2)))
    assert dones.all()
    # The next tasks are shared again, and new: the same step of the same task, by group.
    np.testing.assert_array_equal(observations[0], observations[2])
    assert not np.allclose(observations[0], first[0])
    # Different actions gave the group's robots different episodes.
    assert not np.allclose(infos[0]["terminal_observation"], infos[1]["terminal_observation"])


def test_a_terminated_robot_truncates_its_group_only():
    env = PointReachVecEnv(4, task_repeats=2, terminate_on_collision=True)
    env.seed(0)
    env.reset()
    # Drive robot 0 into its nearest obstacle; the others stand still.
    for _ in range(env.max_episode_steps):
        toward = env.tasks.centers[0, 0] - env.tasks.position[0]
        actions = np.zeros((4, 2))
        actions[0] = toward / np.linalg.norm(toward)
        _, _, dones, infos = env.step(actions)
        if dones[0]:
            break
    assert dones[0] and not infos[0]["TimeLimit.truncated"]  # robot 0 terminated
    assert dones[1] and infos[1]["TimeLimit.truncated"]  # its group-mate was cut with it
    assert not dones[2:].any()
    assert env.episode_steps[0] == env.episode_steps[1] == 0 and env.episode_steps[2] > 0


def test_task_repeats_must_divide_the_robots():
    with pytest.raises(ValueError, match="task_repeats must be a positive int that divides num_envs=5"):
        PointReachVecEnv(5, task_repeats=2)
    with pytest.raises(ValueError, match="--task-repeats must divide --n-envs=32"):
        TrainConfig(task_repeats=3)


def test_leave_one_out_subtracts_the_mean_of_the_group_mates():
    advantages = np.array([[1.0, 3.0, 10.0, 20.0, 60.0, 0.0]])
    np.testing.assert_allclose(leave_one_out(advantages, 2), [[-2.0, 2.0, -10.0, 10.0, 60.0, -60.0]])
    np.testing.assert_allclose(leave_one_out(advantages, 3)[0, :3], [1 - 6.5, 3 - 5.5, 10 - 2.0])


def test_a_value_error_shared_by_the_group_cancels():
    """A critic that is off by the same amount for every episode of a task shifts the GAE
    advantages, the sibling baseline removes the shift."""

    def advantages(value_error: float) -> np.ndarray:
        env = PointReachVecEnv(1)
        space = env.observation_space
        buffer = ValueTargetRolloutBuffer(3, space, env.action_space, gamma=0.9, gae_lambda=0.95, n_envs=2, sibling_group=2)
        rewards = np.array([[-1.0, -2.0], [-1.0, -1.5], [-0.5, -1.0]])
        for step, reward in enumerate(rewards):
            starts = np.full(2, float(step == 0))
            values = torch.full((2,), value_error)
            buffer.add(np.zeros((2, space.shape[0])), np.zeros((2, 2)), reward, starts, values, torch.zeros(2))
        buffer.compute_returns_and_advantage(last_values=torch.full((2,), value_error), dones=np.zeros(2))
        return buffer.advantages

    np.testing.assert_allclose(advantages(0.0), advantages(-40.0), rtol=0, atol=1e-5)
    assert not np.allclose(advantages(0.0)[:, 0], 0.0)


def test_npg_with_the_sibling_baseline_learns_saves_and_reloads(tmp_path):
    env = PointReachVecEnv(4, task_repeats=2)
    model = NPG("RMP2Policy", env, n_steps=16, batch_size=32, seed=0, sibling_baseline=True)
    assert model.rollout_buffer.sibling_group == 2
    model.learn(128)
    model.save(tmp_path / "npg.zip")
    loaded = NPG.load(tmp_path / "npg.zip", env=model.get_env())
    assert loaded.sibling_baseline and loaded.rollout_buffer.sibling_group == 2
    loaded.learn(64, reset_num_timesteps=False)


def test_the_sibling_baseline_needs_task_groups():
    with pytest.raises(ValueError, match=r"sibling_baseline=True needs .*task_repeats >= 2.*got task_repeats=1"):
        NPG("RMP2Policy", PointReachVecEnv(4), n_steps=16, sibling_baseline=True)
    with pytest.raises(ValueError, match="got task_repeats=None"):
        NPG("MlpPolicy", "Pendulum-v1", n_steps=16, sibling_baseline=True)


def test_dummy_vec_env_groups_share_a_task_and_end_together():
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from sb3_rmp2.task_group_vec_env import TaskGroupVecEnv

    env = VecMonitor(TaskGroupVecEnv([lambda: gym.make("CartPole-v1")] * 4, task_repeats=2))
    env.seed(0)
    observations = env.reset()
    np.testing.assert_array_equal(observations[0], observations[1])
    assert not np.allclose(observations[0], observations[2])
    rng = np.random.default_rng(0)
    cut = 0
    for _ in range(200):
        observations, _, dones, infos = env.step(rng.integers(0, 2, 4))
        for leader in (0, 2):
            assert dones[leader] == dones[leader + 1]
            if dones[leader]:
                np.testing.assert_array_equal(observations[leader], observations[leader + 1])  # the next task, shared
                cut += sum(infos[i]["TimeLimit.truncated"] for i in (leader, leader + 1))
                assert all("terminal_observation" in infos[i] for i in (leader, leader + 1))
    assert cut > 0  # a pole fell in one env first, and its group-mate was cut
    assert len(env.get_attr("task_repeats")) == 4 and env.get_attr("task_repeats")[0] == 2
    with pytest.raises(ValueError, match="task_repeats must be a positive int that divides num_envs=3"):
        TaskGroupVecEnv([lambda: gym.make("CartPole-v1")] * 3, task_repeats=2)
