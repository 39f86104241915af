"""backend="auto": when the graph compiles (the ski-rental rule), and that the compiled solve
equals the reverse backend to round-off in values, gradients and second derivatives."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch

import sb3_rmp2.rmp.graph as graph_module
from sb3_rmp2.npg.fisher import GaussianFisher
from sb3_rmp2.policies import RMP2Policy
from sb3_rmp2.robots.point_reach import PointReachGraph

ENV_ID = "sb3_rmp2/PointReach-v0"


def observations(count: int, dtype=torch.float32) -> torch.Tensor:
    env = gym.make(ENV_ID)
    return torch.as_tensor(np.array([env.reset(seed=i)[0] for i in range(count)]), dtype=dtype)


@pytest.fixture
def compile_calls(monkeypatch):
    """torch.compile replaced by the identity (instant), recording what it was asked to compile."""
    calls = []

    def fake_compile(function, **kwargs):
        calls.append(function)
        return function

    monkeypatch.setattr(torch, "compile", fake_compile)
    monkeypatch.setattr(graph_module, "compiler_available", lambda: True)
    return calls


def test_auto_compiles_once_the_eager_solves_took_compile_after_seconds(compile_calls):
    graph = PointReachGraph(compile_after_seconds=0.05)
    assert graph.backend == "auto" and graph.compile_solve is None
    obs = observations(4)
    calls, spent = 0, 0.0
    while not graph.uses_compiled_solve():
        if calls % 2 == 0:
            with torch.no_grad():
                graph(obs)
        else:
            graph(obs).sum().backward()
        assert graph.eager_solve_seconds > spent  # both grad modes count towards the threshold
        spent = graph.eager_solve_seconds
        calls += 1
    assert compile_calls == [] and graph.eager_solve_seconds >= 0.05 and calls >= 2
    with torch.no_grad():
        graph(obs)
    assert len(compile_calls) == 1 and compile_calls[0].keywords == dict(backend="forward")
    spent = graph.eager_solve_seconds
    graph(obs).sum().backward()
    assert graph.eager_solve_seconds == spent  # compiled calls are not counted


def test_evaluations_solve_eagerly_and_leave_the_compile_decision_alone(compile_calls):
    from sb3_rmp2.evaluation import evaluate_point_reach

    graph = PointReachGraph(compile_after_seconds=0.05)
    obs = observations(4)
    while not graph.uses_compiled_solve():
        graph(obs)
    spent = graph.eager_solve_seconds
    with graph.evaluating():
        graph(observations(3))  # a new batch size: eager, not compiled, not counted
        assert not graph.uses_compiled_solve()
    assert compile_calls == [] and graph.eager_solve_seconds == spent and graph.uses_compiled_solve()
    # evaluate_* put an RMP2Policy's graph in that mode
    from stable_baselines3 import PPO

    from sb3_rmp2.vec_env import PointReachVecEnv

    model = PPO(
        "RMP2Policy",
        PointReachVecEnv(2),
        n_steps=8,
        batch_size=8,
        policy_kwargs=dict(graph_kwargs=dict(compile_after_seconds=0.0)),
    )
    evaluate_point_reach(model, episodes=2)
    assert model.policy.action_net.eager_solve_seconds == 0.0 and compile_calls == []


def test_auto_means_rmp2s_rule_in_a_graph_too(monkeypatch):
    """One meaning of ``backend="auto"``: the eager backend for the batch size (reverse below
    AUTO_FORWARD_BATCH samples, forward from there), in ``rmp2()`` and in a graph's eager calls."""
    from sb3_rmp2.rmp import solver

    monkeypatch.setattr(solver, "AUTO_FORWARD_BATCH", 8)  # the rule, at a batch a test can afford
    used = []
    for name in ("reverse", "forward"):
        real = solver.BACKENDS[name]
        monkeypatch.setitem(solver.BACKENDS, name, lambda *args, _name=name, _real=real: used.append(_name) or _real(*args))
    graph = PointReachGraph(compile_solve=False)
    graph(observations(2))
    graph(observations(solver.AUTO_FORWARD_BATCH))
    assert used == ["reverse", "forward"]


def test_auto_stays_eager_below_the_threshold_and_without_a_compiler(compile_calls, monkeypatch):
    graph = PointReachGraph(compile_after_seconds=3600.0)
    for _ in range(3):
        graph(observations(2))
    monkeypatch.setattr(graph_module, "compiler_available", lambda: False)
    never = PointReachGraph(compile_after_seconds=0.0)
    never(observations(2))
    assert compile_calls == [] and not never.uses_compiled_solve()
    named = PointReachGraph(backend="forward")
    assert named.compile_solve is False and named.backend == "forward"


def test_a_pickled_graph_leaves_its_compiled_function_behind(compile_calls):
    import pickle

    graph = PointReachGraph(compile_solve=True)
    graph(observations(2))
    assert graph._compiled is not None
    restored = pickle.loads(pickle.dumps(graph))
    assert restored._compiled is None
    torch.testing.assert_close(restored(observations(3)), graph(observations(3)))


def twin_policies():
    """The same float64 RMP2 policy twice: compiled from the first call, and the reverse backend."""
    env = gym.make(ENV_ID)
    policies = []
    for graph_kwargs in (dict(compile_solve=True), dict(backend="reverse")):
        torch.manual_seed(0)
        policy = RMP2Policy(
            env.observation_space,
            env.action_space,
            lambda _: 1e-3,
            graph_kwargs=dict(goal_rmp_kwargs=dict(hidden_sizes=(6,)), **graph_kwargs),
        )
        policies.append(policy.double())
    return policies


# 16 s with a warm inductor cache, 90 s in CI's fresh venv beside the main job's own compile: in the
# slow set; CI keeps test_solver.py's compiled solve against eager, and the main job trains compiled.
@pytest.mark.slow
def test_compiled_solve_equals_reverse_in_values_gradients_and_fisher_vector_products():
    compiled, reverse = twin_policies()
    obs = observations(6, torch.float64)
    with torch.no_grad():
        torch.testing.assert_close(compiled.graph(obs), reverse.graph(obs), rtol=1e-9, atol=1e-12)
    assert compiled.graph.compile_seconds is not None

    gradients = []
    for policy in (compiled, reverse):
        policy.graph(obs).square().sum().backward()
        gradients.append(torch.cat([p.grad.flatten() for p in policy.graph.parameters()]))
    torch.testing.assert_close(gradients[0], gradients[1], rtol=1e-9, atol=1e-12)

    # The exact Fisher-vector products need the mean differentiated twice: the compiled policy no
    # longer falls back to finite differences.
    products = []
    vector = torch.randn(sum(p.numel() for p in reverse.graph.parameters()) + 2, dtype=torch.float64)
    for policy in (compiled, reverse):
        fisher = GaussianFisher(lambda policy=policy: policy.graph(obs), list(policy.graph.parameters()), policy.log_std)
        assert fisher.jvp_mode == "double_backward"
        products.append(fisher(vector))
    torch.testing.assert_close(products[0], products[1], rtol=1e-9, atol=1e-12)
    assert compiled.graph.compile_solve is True  # nothing failed and fell back


@pytest.mark.slow  # 58 s in CI; the point robot's compile test above keeps the compile path in CI
def test_the_planar_arm_compiles_and_equals_reverse():
    """The arm's graph fell back to eager on every compile (a torch.compile trace failure on its
    kinematics' constants, then a guard failure on the velocity cap's floats); both are fixed."""
    from sb3_rmp2.robots.planar_arm import PlanarArmGraph

    env = gym.make("sb3_rmp2/PlanarArmReach-v0")
    obs = torch.as_tensor(np.array([env.reset(seed=i)[0] for i in range(8)]))
    torch.manual_seed(0)
    compiled = PlanarArmGraph(compile_solve=True)
    reverse = PlanarArmGraph(backend="reverse")
    reverse.load_state_dict(compiled.state_dict())
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*torch.compile failed")
        with torch.no_grad():
            torch.testing.assert_close(compiled(obs), reverse(obs), rtol=1e-6, atol=1e-7)
        compiled(obs).square().sum().backward()
    reverse(obs).square().sum().backward()
    for mine, theirs in zip(compiled.parameters(), reverse.parameters(), strict=True):
        torch.testing.assert_close(mine.grad, theirs.grad, rtol=1e-5, atol=1e-7)
    assert compiled.compile_solve is True
