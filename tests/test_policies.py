"""RMP2Policy with SB3: aliases, algorithms, vector envs, save/load, gradients, bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from sb3_contrib import TRPO
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sb3_rmp2 import MLP_BASELINE_KWARGS, register_policy_aliases
from sb3_rmp2.envs import DEFAULT_SPEC
from sb3_rmp2.policies import RMP2Policy
from sb3_rmp2.robots.point_reach import PointReachGraph
from sb3_rmp2.vec_env import PointReachVecEnv

ENV_ID = "sb3_rmp2/PointReach-v0"
SMALL = {
    PPO: dict(n_steps=32, batch_size=16, n_epochs=1),
    A2C: dict(n_steps=8),
    TRPO: dict(n_steps=32, batch_size=16, n_critic_updates=1, cg_max_steps=3),
}


@pytest.mark.parametrize("algorithm", [PPO, A2C, TRPO])
def test_policy_string_trains_with_algorithm(algorithm):
    model = algorithm("RMP2Policy", ENV_ID, seed=0, **SMALL[algorithm])
    assert isinstance(model.policy, RMP2Policy)
    before = [p.detach().clone() for p in model.policy.graph.parameters()]
    model.learn(64)
    after = list(model.policy.graph.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(after, before, strict=True)), "the learned goal RMP must train"


def test_policy_class_and_dotted_path_work():
    model = PPO(RMP2Policy, ENV_ID, **SMALL[PPO])
    assert type(model.policy).__module__ + "." + type(model.policy).__qualname__ == "sb3_rmp2.policies.RMP2Policy"


def test_alias_registration_is_idempotent_and_keeps_existing_aliases(monkeypatch):
    aliases = dict(PPO.policy_aliases)
    register_policy_aliases()
    register_policy_aliases()
    assert PPO.policy_aliases == aliases and PPO.policy_aliases["RMP2Policy"] is RMP2Policy
    sentinel = object()
    monkeypatch.setattr(A2C, "policy_aliases", {**A2C.policy_aliases, "RMP2Policy": sentinel})
    register_policy_aliases()
    assert A2C.policy_aliases["RMP2Policy"] is sentinel
    assert "MlpPolicy" in PPO.policy_aliases


@pytest.mark.parametrize("kind", ["dummy", "subproc", "native"])
def test_works_with_vector_envs(kind):
    if kind == "dummy":
        vec_env = make_vec_env(ENV_ID, n_envs=2, vec_env_cls=DummyVecEnv)
    elif kind == "subproc":
        vec_env = make_vec_env("sb3_rmp2:" + ENV_ID, n_envs=2, vec_env_cls=SubprocVecEnv)
    else:
        vec_env = PointReachVecEnv(4)
    try:
        model = PPO("RMP2Policy", vec_env, n_steps=16, batch_size=16, n_epochs=1, seed=0)
        model.learn(32)
    finally:
        vec_env.close()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_runs_on_cuda():
    model = PPO("RMP2Policy", ENV_ID, device="cuda", **SMALL[PPO])
    model.learn(64)
    assert next(model.policy.graph.parameters()).is_cuda


def observations(count: int = 8, seed: int = 0) -> np.ndarray:
    env = gym.make(ENV_ID)
    return np.array([env.reset(seed=seed + i)[0] for i in range(count)])


def test_deterministic_predict_is_the_clipped_graph_mean():
    model = PPO("RMP2Policy", ENV_ID, seed=0, **SMALL[PPO])
    obs = observations()
    actions, _ = model.predict(obs, deterministic=True)
    with torch.no_grad():
        mean = model.policy.graph(torch.as_tensor(obs)).numpy()
    np.testing.assert_allclose(actions, np.clip(mean, -1, 1), rtol=1e-6)


def test_model_and_policy_save_load_restore_identical_actions(tmp_path):
    model = PPO("RMP2Policy", ENV_ID, seed=0, policy_kwargs=dict(log_std_init=-0.5), **SMALL[PPO])
    model.learn(64)
    obs = observations()
    expected, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)
    assert torch.equal(loaded.policy.log_std, model.policy.log_std)
    model.policy.save(tmp_path / "policy.pth")
    policy = RMP2Policy.load(tmp_path / "policy.pth")
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], expected)


def test_evaluate_actions_gives_gradients_to_the_learned_rmp():
    model = PPO("RMP2Policy", ENV_ID, seed=0, **SMALL[PPO])
    obs = torch.as_tensor(observations())
    actions = torch.zeros(len(obs), 2)
    _, log_prob, entropy = model.policy.evaluate_actions(obs, actions)
    (log_prob.sum() + entropy.sum()).backward()
    goal_rmp = model.policy.graph.goal_rmp
    for net in (goal_rmp.metric_net, goal_rmp.acceleration_net):
        assert net[0].weight.grad is not None and net[0].weight.grad.abs().max() > 0
    assert model.policy.log_std.grad.abs().max() > 0


def test_ortho_init_leaves_the_rmp_networks_alone_and_log_std_is_in_acceleration_units():
    from sb3_rmp2.robots import robot_for_spec

    torch.manual_seed(5)
    reference = robot_for_spec(DEFAULT_SPEC).make_graph(DEFAULT_SPEC)  # the default graph: residual
    torch.manual_seed(5)
    model = PPO("RMP2Policy", ENV_ID, **SMALL[PPO], policy_kwargs=dict(ortho_init=True, log_std_init=0.0))
    assert type(model.policy.graph.goal_rmp).__name__ == "ResidualGoalRMP"
    for expected, actual in zip(reference.parameters(), model.policy.graph.parameters(), strict=True):
        assert torch.equal(expected, actual)
    physical_std = model.policy.log_std.exp() * DEFAULT_SPEC.action_scale
    assert torch.allclose(physical_std, torch.ones(2))


def test_nan_observations_raise_and_inside_obstacle_is_finite():
    model = PPO("RMP2Policy", ENV_ID, seed=0, **SMALL[PPO])
    obs = observations(2)
    bad = obs.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"observation must be finite; rows \[1\]"):
        model.predict(bad, deterministic=True)
    inside = obs.copy()
    inside[:, DEFAULT_SPEC.obstacles] = [0.0, 0.0, 1.5, 0.3, 0.0, 1.0, 0.0, 0.0, -1.0]
    inside[:, DEFAULT_SPEC.configuration] = [0.05, 0.0]
    inside[:, DEFAULT_SPEC.velocity] = [-5.0, 0.0]
    with torch.no_grad():
        mean = model.policy.graph(torch.as_tensor(inside))
    assert torch.isfinite(mean).all()


@pytest.mark.parametrize(
    ("policy_kwargs", "message"),
    [
        (dict(net_arch=dict(pi=[64], vf=[64])), "net_arch must be dict"),
        (dict(graph_kwargs=dict(goal_rmp="magic")), "goal_rmp must be one of"),
        (dict(graph_kwargs=dict(backend="sideways")), "backend must be 'auto' or one of"),
        (dict(value_features="absolute"), "value_features must be one of"),
    ],
)
def test_bad_policy_kwargs_raise(policy_kwargs, message):
    with pytest.raises(ValueError, match=message):
        PPO("RMP2Policy", ENV_ID, policy_kwargs=policy_kwargs, **SMALL[PPO])


def test_state_dependent_exploration_is_refused():
    with pytest.raises(ValueError, match="use_sde must be False"):
        PPO("RMP2Policy", ENV_ID, use_sde=True, **SMALL[PPO])


def test_an_env_without_a_spec_raises_and_says_what_to_pass():
    with pytest.raises(ValueError, match=r"carries none.*policy_kwargs=dict\(graph_class="):
        PPO("RMP2Policy", "Pendulum-v1", **SMALL[PPO])


def test_a_graph_class_that_does_not_fit_the_spaces_raises():
    with pytest.raises(ValueError, match="reads observations of size 15"):
        PPO("RMP2Policy", "Pendulum-v1", policy_kwargs=dict(graph_class=PointReachGraph), **SMALL[PPO])


def test_the_registry_picks_each_robots_graph_and_named_configuration():
    from sb3_rmp2.robots import PlanarArmGraph

    arm = PPO("RMP2Policy", "sb3_rmp2/PlanarArmReach-v0", n_steps=8, batch_size=8)
    assert type(arm.policy.graph) is PlanarArmGraph and arm.policy.graph.spec.n_links == 3
    two_links = gym.make("sb3_rmp2/PlanarArmReach-v0", n_links=2)
    assert PPO("RMP2Policy", two_links, n_steps=8, batch_size=8).policy.graph.spec.n_links == 2
    residual = PPO("RMP2Policy", ENV_ID, policy_kwargs=dict(graph="residual"), **SMALL[PPO])
    assert type(residual.policy.graph.goal_rmp).__name__ == "ResidualGoalRMP"
    names = r"\['attractor', 'detour', 'detour_attractor', 'learned', 'paper', 'residual'\]"
    with pytest.raises(ValueError, match=rf"graph must be one of {names}"):
        PPO("RMP2Policy", ENV_ID, policy_kwargs=dict(graph="fast"), **SMALL[PPO])


def test_neural_net_baseline_configuration():
    model = PPO("MlpPolicy", ENV_ID, policy_kwargs=MLP_BASELINE_KWARGS, seed=0, **SMALL[PPO])
    assert [m.out_features for m in model.policy.mlp_extractor.policy_net if hasattr(m, "out_features")] == [64, 64]
    assert math.isclose(model.policy.log_std.exp()[0].item() * DEFAULT_SPEC.action_scale, math.e, rel_tol=1e-6)
    model.learn(64)


def test_compile_needs_the_auto_or_forward_backend():
    with pytest.raises(ValueError, match="compile_solve=True needs backend='auto' or 'forward'"):
        PointReachGraph(backend="reverse", compile_solve=True)
    with pytest.raises(ValueError, match="compile_after_seconds must be >= 0"):
        PointReachGraph(compile_after_seconds=-1)
    with pytest.raises(ValueError, match="compile_solve must be None, True or False"):
        PointReachGraph(compile_solve="yes")


def test_compile_failure_falls_back_to_eager_with_a_warning(monkeypatch):
    def broken_compile(function, **kwargs):
        def fail(*args):
            raise RuntimeError("no compiler toolchain")

        return fail

    monkeypatch.setattr(torch, "compile", broken_compile)
    torch.manual_seed(0)
    graph = PointReachGraph(backend="forward", compile_solve=True)
    obs = torch.as_tensor(observations(3))
    with pytest.warns(UserWarning, match="torch.compile failed"):
        action = graph(obs)
    torch.testing.assert_close(action, graph.solve(obs))
    assert graph.compile_solve is False and graph(obs).shape == (3, 2)


def test_a_failed_compile_says_one_line_and_where_the_full_trace_goes(monkeypatch, capsys):
    from sb3_rmp2.rmp.graph import COMPILE_TRACE_VARIABLE

    def broken_compile(function, **kwargs):
        def fail(*args):
            raise RuntimeError("Dynamo failed to run FX node with fake tensors\n" + "  internal detail\n" * 40)

        return fail

    monkeypatch.setattr(torch, "compile", broken_compile)
    obs = torch.as_tensor(observations(2))
    for trace in (False, True):
        if trace:
            monkeypatch.setenv(COMPILE_TRACE_VARIABLE, "1")
        with pytest.warns(UserWarning) as record:
            PointReachGraph(compile_solve=True)(obs)
        (message,) = [str(warning.message) for warning in record if "torch.compile failed" in str(warning.message)]
        assert "\n" not in message and len(message) < 400
        assert message.startswith("PointReachGraph: torch.compile failed (RuntimeError: Dynamo failed to run FX node")
        assert "running eagerly" in message and COMPILE_TRACE_VARIABLE in message
        printed = capsys.readouterr().err
        assert ("internal detail" in printed) == trace


@pytest.mark.parametrize("failing_call", [2, 3])
def test_a_compile_failure_on_a_later_call_warns_and_falls_back(monkeypatch, failing_call):
    calls = []

    def compile_that_fails_later(function, **kwargs):
        def compiled(*args):  # the first call "compiles" fine; a later one (another grad mode, shape) fails
            calls.append(len(args))
            if len(calls) == failing_call:
                raise RuntimeError("donated buffers")
            return function(*args)

        return compiled

    monkeypatch.setattr(torch, "compile", compile_that_fails_later)
    torch.manual_seed(0)
    graph = PointReachGraph(backend="forward", compile_solve=True)
    obs = torch.as_tensor(observations(4))
    with torch.no_grad():
        graph(obs)
    for call in range(2, 4):
        if call == failing_call:
            with pytest.warns(UserWarning, match="torch.compile failed.*donated buffers"):
                action = graph(obs[:call])
        else:
            action = graph(obs[:call])
        torch.testing.assert_close(action, graph.solve(obs[:call]))
    assert graph.compile_solve is False and len(calls) == failing_call


@pytest.mark.slow
def test_compiled_graph_equals_eager_and_reports_compile_time():
    torch.manual_seed(0)
    graph = PointReachGraph(backend="forward", compile_solve=True)
    obs = torch.as_tensor(observations(5))
    with torch.no_grad():
        compiled = graph(obs)
    assert graph.compile_seconds is not None and graph.compile_seconds > 0
    torch.testing.assert_close(compiled, graph.solve(obs), rtol=1e-5, atol=1e-6)


def test_mlp_baseline_kwargs_scale_the_initial_std_and_reject_bad_scales():
    from sb3_rmp2 import mlp_baseline_kwargs

    assert mlp_baseline_kwargs(10.0)["log_std_init"] == pytest.approx(1.0 - math.log(10.0))
    assert mlp_baseline_kwargs()["log_std_init"] == MLP_BASELINE_KWARGS["log_std_init"]
    with pytest.raises(ValueError, match="action_scale must be > 0"):
        mlp_baseline_kwargs(0.0)


def test_normalised_observations_are_refused_and_unnormalised_ones_train():
    """VecNormalize(norm_obs=True) (RL Zoo's normalize: true) would feed the graph normalised
    positions and radii; the graph refuses them at the first call. norm_obs=False trains."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    normalised = VecNormalize(make_vec_env(ENV_ID, n_envs=4, seed=0), norm_obs=True)
    with pytest.raises(ValueError, match=r"not in the env's units.*VecNormalize\(env, norm_obs=False\)"):
        PPO("RMP2Policy", normalised, **SMALL[PPO]).learn(64)
    rewards_only = VecNormalize(make_vec_env(ENV_ID, n_envs=4, seed=0), norm_obs=False, norm_reward=True)
    PPO("RMP2Policy", rewards_only, **SMALL[PPO]).learn(64)


def test_a_goal_rmp_can_be_a_class_or_an_instance():
    from sb3_rmp2 import GoalAttractor, LearnedGoalRMP

    by_class = PointReachGraph(goal_rmp=LearnedGoalRMP, goal_rmp_kwargs=dict(hidden_sizes=(8,)))
    assert isinstance(by_class.goal_rmp, LearnedGoalRMP) and by_class.goal_rmp.dim == 2
    attractor = GoalAttractor(gain=3.0)
    assert PointReachGraph(goal_rmp=attractor).goal_rmp is attractor
    with pytest.raises(ValueError, match="goal_rmp_kwargs apply to a goal_rmp name or class"):
        PointReachGraph(goal_rmp=attractor, goal_rmp_kwargs=dict(gain=1.0))
    with pytest.raises(TypeError, match="GoalRMP protocol"):
        PointReachGraph(goal_rmp=torch.nn.Linear(2, 2))


def test_rmp_graph_build_is_abstract_and_nn_module_compile_is_not_shadowed():
    from sb3_rmp2 import RMPGraph

    with pytest.raises(TypeError, match="abstract"):
        RMPGraph(15, 2, 50.0)
    assert callable(PointReachGraph().compile)  # nn.Module.compile, not a bool


def test_relative_value_features_feed_the_critic_and_survive_save_load(tmp_path):
    from sb3_rmp2.envs.spec import URDFReachSpec
    from sb3_rmp2.robots.planar_arm import ArmRelativeValueFeatures
    from sb3_rmp2.robots.point_reach import RelativeValueFeatures
    from sb3_rmp2.value_features import value_features_module

    model = PPO("RMP2Policy", ENV_ID, seed=0, policy_kwargs=dict(value_features="relative"), **SMALL[PPO])
    assert isinstance(model.policy.mlp_extractor.value_net[0], RelativeValueFeatures)
    model.learn(64)
    obs = torch.as_tensor(observations())
    values = model.policy.predict_values(obs)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip")
    assert loaded.policy.value_features == "relative"
    torch.testing.assert_close(loaded.policy.predict_values(obs), values)
    arm = PPO("RMP2Policy", "sb3_rmp2/PlanarArmReach-v0", policy_kwargs=dict(value_features="relative"), **SMALL[PPO])
    assert isinstance(arm.policy.mlp_extractor.value_net[0], ArmRelativeValueFeatures)
    with pytest.raises(ValueError, match="value_features='relative' is built for"):
        value_features_module("relative", URDFReachSpec.shipped("panda"))


def test_relative_value_features_are_the_offsets_and_clearances():
    from sb3_rmp2.robots.point_reach import RelativeValueFeatures

    # x = (1, 2), xd = (0, -1), g = (4, 6); one obstacle at (1, 5) of radius 1, two empty slots.
    observation = torch.tensor([[1.0, 2.0, 0.0, -1.0, 4.0, 6.0, 1.0, 5.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, -1.0]])
    features = RelativeValueFeatures(DEFAULT_SPEC)(observation)[0]
    assert features.shape == (RelativeValueFeatures(DEFAULT_SPEC).size,) == (18,)
    torch.testing.assert_close(features[:6], torch.tensor([-3.0, -4.0, 5.0, 0.0, -1.0, -0.8]))  # e, |e|, xd, -xd.e/|e|
    torch.testing.assert_close(features[6:10], torch.tensor([0.0, 3.0, 2.0, 1.0]))  # o - x, |o - x| - r, present
    assert torch.equal(features[10:], torch.zeros(8))  # empty slots


def test_arm_relative_value_features_follow_the_forward_kinematics():
    from sb3_rmp2.envs.spec import PlanarArmSpec
    from sb3_rmp2.robots.planar_arm import ArmRelativeValueFeatures

    spec = PlanarArmSpec()  # 3 links of 0.25 m
    # q = (0, pi/2, 0): joints (0.25, 0), (0.25, 0.25), end effector (0.25, 0.5); qd = (1, 0, 0) turns
    # the whole arm about the base at 1 rad/s: the end effector moves at (-0.5, 0.25). Goal (0.25, 1.0);
    # one obstacle at (1.0, 0.0) of radius 0.5, nearest arm point (0.25, 0): clearance 0.25.
    q, qd, goal = [0.0, math.pi / 2, 0.0], [1.0, 0.0, 0.0], [0.25, 1.0]
    obstacles = [1.0, 0.0, 0.5, 0.0, 0.0, -1.0, 0.0, 0.0, -1.0]
    observation = torch.tensor([q + qd + goal + obstacles], dtype=torch.float64)
    module = ArmRelativeValueFeatures(spec).to(torch.float64)
    features = module(observation)[0]
    assert features.shape == (module.size,) == (27,)
    expected_goal = [0.0, -0.5, 0.5, -0.5, 0.25, 0.25]  # e, |e|, ee velocity, -v.e/|e|
    torch.testing.assert_close(features[:6], torch.tensor(expected_goal, dtype=torch.float64))
    torch.testing.assert_close(features[6:9], torch.sin(torch.tensor(q, dtype=torch.float64)))
    torch.testing.assert_close(features[9:12], torch.cos(torch.tensor(q, dtype=torch.float64)))
    torch.testing.assert_close(features[12:15], torch.tensor(qd, dtype=torch.float64))
    torch.testing.assert_close(features[15:19], torch.tensor([0.75, -0.5, 0.25, 1.0], dtype=torch.float64))
    assert torch.equal(features[19:], torch.zeros(8, dtype=torch.float64))  # empty slots
    # The velocity is the forward kinematics' derivative along qd.
    step = 1e-6
    moved = observation.clone()
    moved[0, :3] += step * torch.tensor(qd, dtype=torch.float64)
    finite_difference = (module(moved)[0, :2] - features[:2]) / step
    torch.testing.assert_close(finite_difference, features[3:5], atol=1e-5, rtol=0)
