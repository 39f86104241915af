"""Per-task choice among graph configurations by simulated rollouts: the selector, the arm's
simulator against the env, the planned graph, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_rmp2.envs.spec import PlanarArmSpec
from sb3_rmp2.evaluation import evaluate_planar_arm
from sb3_rmp2.policies import RMP2Policy
from sb3_rmp2.robots.planar_arm import (
    ARM_BARRIER,
    ARM_FALLBACK_CANDIDATES,
    ARM_ROLLOUT_CANDIDATES,
    PLANAR_ARM_GRAPHS,
    PlanarArmGraph,
)
from sb3_rmp2.robots.planar_arm_rollout import rollout_env_config, simulate_planar_arm
from sb3_rmp2.robots.rollout_selection import RolloutOutcome, RolloutSelector
from sb3_rmp2.vec_env import ReachingVecEnv

ARM = "sb3_rmp2/PlanarArmReach-v0"


class ScriptedRollouts:
    """``simulate`` for the selector: per candidate, each task's (success, collided, return), read
    off the observation's first column (the task's index); counts the rows it was asked about."""

    def __init__(self, outcomes: dict[int, list[tuple[bool, bool, float]]]) -> None:
        self.outcomes, self.asked, self.calls = outcomes, {candidate: [] for candidate in outcomes}, 0

    def __call__(self, candidates: torch.Tensor, observation: torch.Tensor) -> RolloutOutcome:
        tasks = observation[:, 0].long().tolist()
        self.calls += 1
        for candidate, task in zip(candidates.tolist(), tasks, strict=True):
            self.asked[candidate].append(task)
        rows = [self.outcomes[candidate][task] for candidate, task in zip(candidates.tolist(), tasks, strict=True)]
        success, collided, returns = (torch.tensor(column) for column in zip(*rows, strict=True))
        return RolloutOutcome(success, collided, returns.to(torch.float64))


def test_the_selector_takes_the_first_candidate_that_reaches_without_colliding_else_the_best_return():
    # Task 0: candidate 0 reaches. 1: 0 collides on its way to the goal, 1 reaches. 2: none reaches,
    # 2 has the best return. 3: 0 fails, 1 and 2 reach: the first of them.
    simulate = ScriptedRollouts(
        {
            0: [(True, False, -5.0), (True, True, -105.0), (False, False, -30.0), (False, False, -20.0)],
            1: [(False, False, -9.0), (True, False, -8.0), (False, False, -40.0), (True, False, -7.0)],
            2: [(False, False, -9.0), (False, False, -9.0), (False, False, -25.0), (True, False, -6.0)],
        }
    )
    selector = RolloutSelector(3)
    observation = torch.arange(4, dtype=torch.float64).unsqueeze(1)
    choices = selector.choose(observation, scene=observation, simulate=simulate)
    assert choices.tolist() == [0, 1, 2, 1]
    # The later candidates are rolled out only where the first did not reach, together in one call.
    assert simulate.asked == {0: [0, 1, 2, 3], 1: [1, 2, 3], 2: [1, 2, 3]}
    assert simulate.calls == 2


def test_the_selector_chooses_once_per_task_and_keeps_its_choice():
    simulate = ScriptedRollouts({0: [(False, False, -1.0)] * 3, 1: [(True, False, -1.0)] * 3})
    selector = RolloutSelector(2, cache_size=2)
    observation = torch.tensor([[0.0], [1.0], [1.0]])  # rows 1 and 2 run the same task
    assert selector.choose(observation, observation, simulate).tolist() == [1, 1, 1]
    assert simulate.asked == {0: [0, 1], 1: [0, 1]}  # each task once
    # A later state of the same task (another first column would be another task; the scene decides).
    assert selector.choose(observation * 0 + 2.0, observation, simulate).tolist() == [1, 1, 1]
    assert simulate.asked[0] == [0, 1]
    selector.choose(torch.tensor([[2.0]]), torch.tensor([[2.0]]), simulate)  # a third task: the oldest goes
    assert len(selector._choices) == 2
    selector.clear()
    assert not selector._choices


@pytest.mark.parametrize(
    "arguments, name",
    [
        (dict(candidates=0), "candidates"),
        (dict(candidates=2, cache_size=0), "cache_size"),
        (dict(candidates=1.5), "candidates"),
    ],
)
def test_the_selector_refuses_bad_sizes(arguments, name):
    with pytest.raises(ValueError, match=name):
        RolloutSelector(**arguments)


def test_the_arm_simulator_plays_the_env_s_episodes():
    """The same start states, the same deterministic policy: the env's returns and successes."""
    env = gym.make(ARM)
    policy = RMP2Policy(env.observation_space, env.action_space, lambda _: 0.0, graph="attractor")
    policy.set_training_mode(False)
    evaluation = evaluate_planar_arm(policy, 6, seed=123)
    starts = ReachingVecEnv.from_id(ARM, 6)
    starts.seed(123)
    spec = policy.graph.spec
    outcome = simulate_planar_arm(policy.graph, spec, torch.as_tensor(starts.reset()), rollout_env_config(spec))
    assert outcome.success.tolist() == evaluation.episode_successes
    np.testing.assert_allclose(outcome.returns.numpy(), evaluation.episode_returns, rtol=1e-6)
    assert not outcome.collided.any()


def test_the_planned_graph_reaches_every_task_one_of_its_candidates_reaches():
    """Two candidates (the tuned attractor, then the route with the grid) on tasks where each wins
    somewhere: the planned graph's episodes succeed exactly where one of theirs does, and it
    collides nowhere."""
    env = gym.make(ARM)
    candidates = [{"joint_route": False}, {}]
    kwargs = dict(compile_solve=False, rollout_candidates=candidates)
    policy = RMP2Policy(
        env.observation_space, env.action_space, lambda _: 0.0, graph="route_grid_attractor", graph_kwargs=kwargs
    )
    policy.set_training_mode(False)
    tasks, seed = 8, 900_002  # tasks where the attractor alone fails 3 and the route reaches one of them
    evaluation = evaluate_planar_arm(policy, tasks, seed=seed)
    starts = ReachingVecEnv.from_id(ARM, tasks)
    starts.seed(seed)
    observation = torch.as_tensor(starts.reset())
    graphs, config = policy.graph.rollout_candidates, policy.graph.rollout_config
    alone = [simulate_planar_arm(graph, graph.spec, observation, config) for graph in graphs]
    reached = [(outcome.success & ~outcome.collided).numpy() for outcome in alone]
    assert not reached[0].all() and reached[1][~reached[0]].any()  # the second candidate is needed
    assert evaluation.episode_successes == (reached[0] | reached[1]).tolist()
    assert evaluation.collision_rate == 0


def test_the_planned_graphs_share_one_goal_rmp_and_keep_the_arms_barrier_or_a_stronger_one():
    spec = PlanarArmSpec()
    graph = PlanarArmGraph(spec, **PLANAR_ARM_GRAPHS["route_planned"])
    assert len(graph.rollout_candidates) == len(ARM_ROLLOUT_CANDIDATES)
    assert PLANAR_ARM_GRAPHS["route_planned_attractor"]["rollout_candidates"] == ARM_ROLLOUT_CANDIDATES
    assert all(candidate.goal_rmp is graph.goal_rmp for candidate in graph.rollout_candidates)
    assert len(list(graph.parameters())) == len(list(graph.goal_rmp.parameters()))  # shared, counted once
    planned = [name for name, arguments in PLANAR_ARM_GRAPHS.items() if "rollout_candidates" in arguments]
    assert "route_planned_strong_attractor" in planned
    for name in planned:
        graph = PlanarArmGraph(spec, **PLANAR_ARM_GRAPHS[name])
        assert graph.candidate_rows is not None, name  # one solve for a mixed batch
        for candidate in graph.rollout_candidates:
            assert candidate.barrier.length_scale >= ARM_BARRIER["length_scale"], name
            assert candidate.barrier.lookahead >= ARM_BARRIER["lookahead"], name
        assert not graph.compile_solve and not any(candidate.compile_solve for candidate in graph.rollout_candidates)
    strong = PLANAR_ARM_GRAPHS["route_planned_strong_attractor"]["rollout_candidates"]
    assert strong[: len(ARM_ROLLOUT_CANDIDATES)] == ARM_ROLLOUT_CANDIDATES  # the 8 first: their tasks keep their choice
    fine = PLANAR_ARM_GRAPHS["route_planned_fine_attractor"]["rollout_candidates"]
    assert fine[: len(strong)] == strong and len(fine) == len(strong) + 5  # the 13 first, then the 5 finer grids


@pytest.mark.parametrize(
    "graph_name", ["route_planned", "route_planned_fallback", "route_planned_strong_fallback", "route_planned_fine_fallback"]
)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_candidates_as_rows_of_one_solve_give_what_their_own_graphs_give(dtype, graph_name):
    """The shipped candidates run as per-row settings of the planned graph's leaves: each row's
    action, and the gradient of the residual's weights, as that candidate's own graph gives them
    (a prior candidate's own graph is the residual's prior alone: no gradient)."""
    torch.manual_seed(0)
    graph = PlanarArmGraph(PlanarArmSpec(), **PLANAR_ARM_GRAPHS[graph_name]).to(dtype)
    assert graph.candidate_rows is not None
    with torch.no_grad():  # a residual that acts (it starts at zero)
        for parameter in graph.goal_rmp.parameters():
            parameter.normal_(0.0, 0.3)
    starts = ReachingVecEnv.from_id(ARM, 12)
    starts.seed(31)
    observation = torch.as_tensor(starts.reset(), dtype=dtype)
    observation[:, graph.spec.velocity] = torch.randn(12, 3, dtype=dtype) * 0.5  # moving, not at rest
    # Each task as each candidate (a wrong route switch, pull, barrier or grid shows on these rows).
    candidates = len(graph.rollout_candidates)
    observation, choices = observation.repeat(candidates, 1), torch.arange(candidates).repeat_interleave(12)
    as_rows = graph.solve_as(choices, observation)
    (as_rows**2).sum().backward()
    rows_gradient = [parameter.grad.clone() for parameter in graph.goal_rmp.parameters()]
    graph.zero_grad(set_to_none=False)
    own = torch.cat([graph.rollout_candidates[c].solve(observation[choices == c]) for c in range(candidates)])
    (own**2).sum().backward()
    tolerance = dict(rtol=1e-4, atol=1e-5) if dtype == torch.float32 else dict(rtol=1e-9, atol=1e-11)
    torch.testing.assert_close(as_rows, own, **tolerance)
    for from_rows, from_own in zip(rows_gradient, (p.grad for p in graph.goal_rmp.parameters()), strict=True):
        torch.testing.assert_close(from_rows, from_own, **tolerance)
    assert torch.isfinite(as_rows).all()


def test_the_fallback_graph_tries_the_residuals_candidates_then_its_priors():
    graph = PlanarArmGraph(PlanarArmSpec(), **PLANAR_ARM_GRAPHS["route_planned_fallback"])
    shipped = len(ARM_ROLLOUT_CANDIDATES)
    assert PLANAR_ARM_GRAPHS["route_planned_fallback"]["rollout_candidates"] == ARM_FALLBACK_CANDIDATES
    assert all(candidate.goal_rmp is graph.goal_rmp for candidate in graph.rollout_candidates[:shipped])
    assert all(candidate.goal_rmp is graph.goal_rmp.prior for candidate in graph.rollout_candidates[shipped:])
    assert len(list(graph.parameters())) == len(list(graph.goal_rmp.parameters()))
    assert graph.candidate_rows.learned_on.tolist() == [1.0] * shipped + [0.0] * shipped


def test_a_task_its_prior_reaches_the_fallback_graph_reaches_whatever_the_residual():
    """A residual with large random weights, which alone loses tasks its prior reaches: with the
    prior as the fallback candidate the planned graph reaches every task the prior reaches."""
    env = gym.make(ARM)
    tasks, seed = 8, 900_002

    def evaluated(graph, kwargs):
        torch.manual_seed(3)
        policy = RMP2Policy(env.observation_space, env.action_space, lambda _: 0.0, graph=graph, graph_kwargs=kwargs)
        with torch.no_grad():
            for parameter in policy.graph.goal_rmp.parameters():
                parameter.normal_(0.0, 1.0)
        policy.set_training_mode(False)
        return np.array(evaluate_planar_arm(policy, tasks, seed=seed).episode_successes)

    plain = {"compile_solve": False}
    prior = evaluated("route_grid_attractor", plain)
    residual = evaluated("route_grid", plain)
    assert (prior & ~residual).any()  # the residual alone loses a task the prior reaches
    fallback = evaluated("route_grid", dict(plain, rollout_candidates=[{}, {"learned": False}]))
    assert (fallback >= prior).all() and (fallback >= residual).all()


def test_an_evaluation_chooses_with_the_weights_it_evaluates_and_keeps_the_training_choices():
    """train.py evaluates the same 20 test tasks every 10 iterations: each evaluation must choose
    with the weights of the time, not keep the choices of the last one, and must leave the
    choices of the episodes being trained alone."""
    env = gym.make(ARM)
    tasks, seed = 8, 900_002
    kwargs = {"compile_solve": False, "rollout_candidates": [{}, {"learned": False}]}

    def policy_with(scale: float) -> RMP2Policy:
        torch.manual_seed(3)
        policy = RMP2Policy(env.observation_space, env.action_space, lambda _: 0.0, graph="route_grid", graph_kwargs=kwargs)
        with torch.no_grad():
            for parameter in policy.graph.goal_rmp.parameters():
                parameter.normal_(0.0, scale)
        policy.set_training_mode(False)
        return policy

    # Weights of scale 1 lose every task to the prior candidate; of scale 0.1 they reach some of
    # them, with other returns than the prior's.
    policy, fresh = policy_with(1.0), policy_with(0.1)
    training = ReachingVecEnv.from_id(ARM, 3)
    training.seed(5)
    training_choices = policy.graph.rollout_selector.choose(
        *_start_and_scene(policy.graph, training.reset()), policy.graph._simulate
    )
    first = evaluate_planar_arm(policy, tasks, seed=seed)
    policy.graph.goal_rmp.load_state_dict(fresh.graph.goal_rmp.state_dict())  # the weights change
    again = evaluate_planar_arm(policy, tasks, seed=seed)
    expected = evaluate_planar_arm(fresh, tasks, seed=seed)
    assert again.episode_returns == expected.episode_returns
    assert again.episode_returns != first.episode_returns  # the choices of the first would not do
    kept = policy.graph.rollout_selector._choices
    assert len(kept) == 3 and list(kept.values()) == training_choices.tolist()


def _start_and_scene(graph: PlanarArmGraph, observation: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    observation = torch.as_tensor(observation, dtype=torch.float32)
    spec = graph.spec
    return observation, torch.cat((observation[:, spec.goal], observation[:, spec.obstacles]), dim=1)


def test_candidates_that_differ_in_more_than_row_settings_run_through_their_own_graphs():
    graph = PlanarArmGraph(
        PlanarArmSpec(),
        **dict(PLANAR_ARM_GRAPHS["route_planned_attractor"], rollout_candidates=[{}, {"damping_kwargs": {"mass": 0.2}}]),
    )
    assert graph.candidate_rows is None
    starts = ReachingVecEnv.from_id(ARM, 4)
    starts.seed(5)
    observation = torch.as_tensor(starts.reset())
    choices = torch.tensor([1, 0, 1, 0])
    expected = torch.cat([graph.rollout_candidates[c].solve(observation[i : i + 1]) for i, c in enumerate(choices.tolist())])
    torch.testing.assert_close(graph.solve_as(choices, observation), expected)


@pytest.mark.parametrize(
    "arguments, message",
    [
        (dict(rollout_candidates=[]), "rollout_candidates must be a non-empty list"),
        (dict(rollout_candidates={"joint_route": False}), "rollout_candidates must be a non-empty list"),
        (dict(rollout_candidates=[{}, {"goal_rmp": "learned"}]), r"rollout_candidates\[1\] must be a dict of some of"),
        (dict(rollout_candidates=[{}, 3]), r"rollout_candidates\[1\]"),
        (
            dict(rollout_candidates=[{}, {"learned": False}]),
            r"rollout_candidates\[1\] has learned=False, which needs a residual",
        ),
        (dict(rollout_candidates=[{"learned": 0}]), r"rollout_candidates\[0\]\['learned'\] must be True or False"),
        (dict(rollout_candidates=[{}], rollout_config={"link_length": 0.3}), "rollout_config must be a dict of"),
        (dict(rollout_candidates=[{}], rollout_config={"horizon": 0}), "horizon"),
    ],
)
def test_bad_rollout_arguments_are_refused_by_name(arguments, message):
    with pytest.raises(ValueError, match=message):
        PlanarArmGraph(PlanarArmSpec(), goal_rmp="attractor", **arguments)


def test_a_saved_planned_model_reloads_with_its_candidates_and_acts_the_same(tmp_path):
    from stable_baselines3 import PPO

    candidates = [{"joint_route": False}, {"joint_route_kwargs": {"grid": True, "gain": 6.0}}]
    kwargs = dict(compile_solve=False, rollout_candidates=candidates, rollout_config={"horizon": 10})  # short rollouts
    model = PPO(
        "RMP2Policy", ARM, n_steps=8, batch_size=8, seed=0, policy_kwargs=dict(graph="route_planned", graph_kwargs=kwargs)
    )
    starts = ReachingVecEnv.from_id(ARM, 4)
    starts.seed(7)
    observation = starts.reset()
    before, _ = model.predict(observation, deterministic=True)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip")
    assert [dict(c) for c in loaded.policy.graph_kwargs["rollout_candidates"]] == candidates
    assert loaded.policy.graph.rollout_config.horizon == 10
    after, _ = loaded.predict(observation, deterministic=True)
    np.testing.assert_array_equal(after, before)
