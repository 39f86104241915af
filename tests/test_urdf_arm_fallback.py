"""The URDF arm's residual with its prior as the fallback (``graph="residual_fallback"``): the env
started on a task read off an observation, the PyBullet rollouts that choose, the per-row dispatch,
evaluations choosing apart, and a saved model reloading as it was."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

pytest.importorskip("pybullet")

import sb3_rmp2.robots.urdf_arm as urdf_arm
from sb3_rmp2.robots.rollout_selection import RolloutOutcome
from sb3_rmp2.robots.urdf_arm_rollout import simulate_urdf_arm

ENV_ID = "sb3_rmp2/PandaReach-v0"


def panda_env():
    return gym.make(ENV_ID).unwrapped


def graph_of(name: str, **kwargs):
    env = panda_env()
    return urdf_arm.URDFArmGraph(env.task_spec, **{**urdf_arm.URDF_ARM_GRAPHS[name], **kwargs})


def task_arguments(env, observation: np.ndarray) -> tuple[np.ndarray, ...]:
    spec = env.task_spec
    return (
        observation[spec.configuration],
        observation[spec.velocity],
        observation[spec.goal],
        np.asarray(spec.obstacle_centers(observation[None]))[0],
        np.asarray(spec.obstacle_radii(observation[None]))[0],
    )


def test_start_task_plays_the_task_of_an_observation_as_reset_set_it_up():
    env, copy = panda_env(), panda_env()
    observation, _ = env.reset(seed=10_003)
    started = copy.start_task(*task_arguments(env, observation))
    np.testing.assert_array_equal(started, observation)
    action = np.linspace(-1.0, 1.0, env.action_space.shape[0])
    for _ in range(3):
        expected, reward, *_ = env.step(action)
        actual, copy_reward, *_ = copy.step(action)
        np.testing.assert_allclose(actual, expected, atol=1e-5)
        assert copy_reward == pytest.approx(reward, abs=1e-5)


def test_start_task_refuses_obstacles_of_the_wrong_shape():
    env = panda_env()
    q, qd, goal, centers, radii = task_arguments(env, env.reset(seed=0)[0])
    with pytest.raises(ValueError, match="centers and radii must have shapes"):
        env.start_task(q, qd, goal, centers[:2], radii[:2])


def test_a_simulated_episode_is_the_envs_episode():
    """The prior alone on two test tasks: the rollout's outcome and return are the real episode's."""
    env, graph = panda_env(), graph_of("attractor")
    starts = [env.reset(seed=seed)[0] for seed in (10_000, 10_001)]
    with graph.evaluating():
        outcome = simulate_urdf_arm(graph, env.task_spec, torch.as_tensor(np.stack(starts)))
        for row, seed in enumerate((10_000, 10_001)):
            observation, _ = env.reset(seed=seed)
            total, done = 0.0, False
            while not done:
                with torch.no_grad():
                    action = graph(torch.as_tensor(observation[None]))[0].numpy()
                observation, reward, terminated, truncated, info = env.step(action)
                total, done = total + reward, terminated or truncated
            assert bool(outcome.success[row]) == info["is_success"]
            assert bool(outcome.collided[row]) == info["collision"]
            assert float(outcome.returns[row]) == pytest.approx(total, abs=1e-4)


def test_prior_fallback_is_refused_without_a_residual_and_when_not_a_bool():
    with pytest.raises(ValueError, match="prior_fallback=True needs a residual goal RMP"):
        graph_of("attractor", prior_fallback=True)
    with pytest.raises(ValueError, match="prior_fallback must be True or False"):
        graph_of("residual", prior_fallback="yes")


def scripted_outcomes(monkeypatch, graph, residual_reaches: list[bool]) -> list[list[int]]:
    """Replace the graph's PyBullet rollouts: the residual (candidate 0) reaches the task of row ``i``
    iff ``residual_reaches[i]``, the prior (1) always does. Returns each call's candidates."""
    calls = []

    def simulate(choices, observation):
        calls.append(choices.tolist())
        rows = len(observation)
        reached = torch.ones(rows, dtype=torch.bool)
        if choices.eq(0).all():
            reached = torch.tensor(residual_reaches[:rows])
        return RolloutOutcome(reached, torch.zeros(rows, dtype=torch.bool), torch.zeros(rows, dtype=torch.float64))

    monkeypatch.setattr(graph, "_simulate", simulate)
    return calls


def test_each_task_runs_the_residual_where_its_rollout_reaches_the_goal_else_the_prior(monkeypatch):
    env, graph = panda_env(), graph_of("residual_fallback", compile_solve=False)
    torch.manual_seed(0)
    for parameter in graph.goal_rmp.acceleration_net.parameters():  # a residual far from zero
        parameter.data.normal_()
    observation = torch.as_tensor(np.stack([env.reset(seed=seed)[0] for seed in (1, 2, 3)]))
    calls = scripted_outcomes(monkeypatch, graph, [True, False, True])
    with torch.no_grad():
        action = graph(observation)
        residual = graph.act_as(torch.zeros(3, dtype=torch.long), observation)
        prior = graph.prior_graph(observation)
    assert calls == [[0, 0, 0], [1]]  # the prior rolled out on the one open task only
    torch.testing.assert_close(action[[0, 2]], residual[[0, 2]])
    torch.testing.assert_close(action[1], prior[1])
    assert not torch.allclose(residual[1], prior[1])  # the check above can tell them apart
    with torch.no_grad():  # a later step of the same tasks keeps their choices: no new rollout
        graph(observation)
    assert len(calls) == 2


def test_gradients_reach_the_residual_through_its_rows_only(monkeypatch):
    env, graph = panda_env(), graph_of("residual_fallback", compile_solve=False)
    observation = torch.as_tensor(np.stack([env.reset(seed=seed)[0] for seed in (1, 2)]))
    scripted_outcomes(monkeypatch, graph, [True, False])
    with torch.no_grad():
        graph(observation)  # the choices: residual, prior
    weights = graph.goal_rmp.acceleration_net[-1].weight
    on_prior = torch.autograd.grad(graph(observation)[1].sum(), weights, allow_unused=True)[0]
    on_residual = torch.autograd.grad(graph(observation)[0].sum(), weights)[0]
    assert on_prior is None or not on_prior.any()
    assert on_residual.abs().sum() > 0


def test_an_evaluation_chooses_apart_from_training(monkeypatch):
    env, graph = panda_env(), graph_of("residual_fallback", compile_solve=False)
    observation = torch.as_tensor(env.reset(seed=1)[0][None])
    calls = scripted_outcomes(monkeypatch, graph, [False])
    with torch.no_grad():
        graph(observation)
        assert calls == [[0], [1]]
        with graph.evaluating():
            graph(observation)  # chosen afresh inside
            assert calls == [[0], [1], [0], [1]]
        graph(observation)  # training's choice kept, the evaluation's forgotten
    assert len(calls) == 4


def test_rollouts_of_a_few_open_rows_are_padded_to_the_batch_and_give_their_own_outcome():
    """The open rows are solved padded to the first batch's size (one compiled solve for both); the
    outcome is the rows' own."""
    env, graph = panda_env(), graph_of("residual_fallback", compile_solve=False)
    observation = torch.as_tensor(env.reset(seed=10_001)[0][None])
    graph._rollout_rows = 3
    solved = []
    solve = graph.prior_graph.act_checked
    graph.prior_graph.act_checked = lambda x: solved.append(len(x)) or solve(x)
    with torch.no_grad():
        padded = graph._simulate(torch.ones(1, dtype=torch.long), observation)
    graph.prior_graph.act_checked = solve
    alone = simulate_urdf_arm(graph.prior_graph, env.task_spec, observation)
    assert set(solved) == {3}
    for padded_part, alone_part in zip(padded, alone, strict=True):
        torch.testing.assert_close(padded_part, alone_part)


def test_a_saved_fallback_model_reloads_with_identical_actions(tmp_path):
    from stable_baselines3 import PPO

    model = PPO("RMP2Policy", ENV_ID, n_steps=8, batch_size=8, seed=0, policy_kwargs=dict(graph="residual_fallback"))
    observation = gym.make(ENV_ID).reset(seed=5)[0][None]
    before, _ = model.predict(observation, deterministic=True)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip")
    assert loaded.policy.graph.prior_fallback and loaded.policy.graph.prior_graph is not None
    after, _ = loaded.predict(observation, deterministic=True)
    np.testing.assert_array_equal(after, before)
