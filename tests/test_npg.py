"""NPG: conjugate gradient, Fisher-vector products, step sizes, learning, save/load, determinism."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_rmp2 import NPG, NPG_PRESETS
from sb3_rmp2.npg.buffers import ValueTargetRolloutBuffer
from sb3_rmp2.npg.fisher import GaussianFisher, conjugate_gradient, flatten
from sb3_rmp2.policies import RMP2Policy

POINT_REACH = "sb3_rmp2/PointReach-v0"


def test_conjugate_gradient_solves_spd_system():
    generator = torch.Generator().manual_seed(0)
    factor = torch.randn(12, 12, generator=generator, dtype=torch.float64)
    matrix = factor @ factor.T + 0.5 * torch.eye(12, dtype=torch.float64)
    b = torch.randn(12, generator=generator, dtype=torch.float64)
    x, residual = conjugate_gradient(lambda v: matrix @ v, b, max_steps=40, residual_tol=1e-24)
    torch.testing.assert_close(x, torch.linalg.solve(matrix, b), rtol=1e-8, atol=1e-10)
    assert residual < 1e-9


def small_policy(kind: str, backend: str = "reverse"):
    """A float64 policy with its observations and mean function."""
    torch.manual_seed(0)
    if kind == "mlp":
        env = gym.make("Pendulum-v1")
        policy = ActorCriticPolicy(env.observation_space, env.action_space, lambda _: 1e-3, net_arch=dict(pi=[8], vf=[8]))
    else:
        env = gym.make(POINT_REACH)
        policy = RMP2Policy(
            env.observation_space,
            env.action_space,
            lambda _: 1e-3,
            graph_kwargs=dict(backend=backend, goal_rmp_kwargs=dict(hidden_sizes=(6,))),
        )
    policy = policy.double()
    with torch.no_grad():
        policy.log_std.copy_(torch.linspace(-0.5, 0.3, policy.log_std.numel()))
    observations = torch.as_tensor(np.array([env.reset(seed=i)[0] for i in range(5)]), dtype=torch.float64)
    mean_parameters = [p for n, p in policy.named_parameters() if "value" not in n and n != "log_std"]

    def mean():
        # The policy's own mean path, minus SB3's float32 cast of observations.
        return policy.action_net(policy.mlp_extractor.forward_actor(observations))

    return policy, mean, mean_parameters


def explicit_fisher(policy, mean, mean_parameters) -> torch.Tensor:
    """E_s J_s^T Sigma^{-1} J_s (block) and 2 I for log_std, from per-sample Jacobian rows."""
    mu = mean()
    rows = []
    for b in range(mu.shape[0]):
        sample_rows = []
        for i in range(mu.shape[1]):
            grads = torch.autograd.grad(mu[b, i], mean_parameters, retain_graph=True, allow_unused=True)
            sample_rows.append(
                flatten([torch.zeros_like(p) if g is None else g for g, p in zip(grads, mean_parameters, strict=True)])
            )
        rows.append(torch.stack(sample_rows))
    jacobians = torch.stack(rows)  # (B, d, n)
    inverse_variance = torch.exp(-2 * policy.log_std.detach())
    mean_block = torch.einsum("bdn,d,bdm->nm", jacobians, inverse_variance, jacobians) / mu.shape[0]
    d = policy.log_std.numel()
    n = mean_block.shape[0]
    fisher = torch.zeros(n + d, n + d, dtype=torch.float64)
    fisher[:n, :n] = mean_block
    fisher[n:, n:] = 2 * torch.eye(d, dtype=torch.float64)
    return fisher


def kl_hessian(policy, mean, mean_parameters) -> torch.Tensor:
    """The Hessian of E_s KL(pi_old || pi_theta) at theta_old: the Fisher matrix by its definition."""
    parameters = [*mean_parameters, policy.log_std]
    old_mean, old_std = mean().detach(), torch.exp(policy.log_std.detach())
    gradients = torch.autograd.grad(
        torch.distributions.kl_divergence(
            torch.distributions.Normal(old_mean, old_std), torch.distributions.Normal(mean(), torch.exp(policy.log_std))
        )
        .sum(-1)
        .mean(),
        parameters,
        create_graph=True,
    )
    flat = flatten(gradients)
    rows = [flatten(torch.autograd.grad(flat[i], parameters, retain_graph=True, allow_unused=True)) for i in range(len(flat))]
    return torch.stack(rows)


@pytest.mark.parametrize("kind", ["mlp", "rmp2"])
@pytest.mark.parametrize("jvp", ["double_backward", "finite_difference"])
def test_fisher_vector_product_equals_explicit_fisher(kind, jvp):
    policy, mean, mean_parameters = small_policy(kind)
    fisher = explicit_fisher(policy, mean, mean_parameters)
    operator = GaussianFisher(mean, mean_parameters, policy.log_std, jvp=jvp, finite_difference_step=1e-5)
    assert operator.jvp_mode == jvp
    vector = torch.randn(fisher.shape[0], dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    tolerance = 1e-10 if jvp == "double_backward" else 1e-6
    torch.testing.assert_close(operator(vector), fisher @ vector, rtol=tolerance, atol=tolerance * fisher.abs().max())


def test_explicit_fisher_is_the_kl_hessian():
    policy, mean, mean_parameters = small_policy("mlp")
    torch.testing.assert_close(explicit_fisher(policy, mean, mean_parameters), kl_hessian(policy, mean, mean_parameters))


@pytest.mark.slow
def test_fisher_of_compiled_forward_backend_falls_back_to_finite_differences():
    """A module the user compiled themselves (not RMPGraph's compiled solve) cannot be
    differentiated twice: the products fall back to finite differences."""
    policy, mean, mean_parameters = small_policy("rmp2", backend="forward")
    reference = explicit_fisher(policy, mean, mean_parameters)
    policy.action_net = torch.compile(policy.action_net)
    with pytest.warns(UserWarning, match="fall back to finite differences"):
        operator = GaussianFisher(mean, mean_parameters, policy.log_std, jvp="auto", finite_difference_step=1e-5)
    assert operator.jvp_mode == "finite_difference"
    vector = torch.randn(reference.shape[0], dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    torch.testing.assert_close(operator(vector), reference @ vector, rtol=1e-5, atol=1e-5 * reference.abs().max())


def test_trust_region_step_has_target_kl():
    model = NPG("MlpPolicy", "Pendulum-v1", n_steps=512, step_size_mode="kl", target_kl=1e-3, cg_max_steps=20, seed=0)
    model.learn(512)
    kl = model.logger.name_to_value["train/kl"]
    assert 0.6e-3 < kl < 1.4e-3, kl
    assert model.logger.name_to_value["train/quadratic_kl"] == pytest.approx(1e-3, rel=1e-6)


def test_adaptive_step_normalises_by_the_natural_gradient_moment():
    model = NPG("MlpPolicy", "Pendulum-v1", n_steps=256, step_size=0.1, seed=0)
    model.learn(256)
    values = model.logger.name_to_value
    # First iteration: v_1 = s_1 after bias correction, so the quadratic KL is eta^2 / 2.
    assert values["train/quadratic_kl"] == pytest.approx(0.5 * 0.1**2, rel=0.1)  # exact up to float32 CG round-off


@pytest.mark.parametrize("preset", ["rmp2", "nn"])
def test_learn_smoke_with_presets_progress_bar_and_callback(preset):
    calls = []

    def callback(local_vars, global_vars):
        calls.append(1)
        return True

    settings = dict(NPG_PRESETS[preset])
    model = NPG(settings.pop("policy"), POINT_REACH, n_steps=64, batch_size=32, seed=0, **settings)
    model.learn(128, callback=callback, progress_bar=True)
    assert model.num_timesteps == 128 and calls
    assert model.logger.name_to_value["train/fisher_jvp"] == "double_backward"


def test_save_load_round_trip_keeps_actions_and_adaptive_state(tmp_path):
    model = NPG("RMP2Policy", POINT_REACH, n_steps=64, batch_size=32, seed=0)
    model.learn(128)
    env = gym.make(POINT_REACH)
    obs = np.array([env.reset(seed=i)[0] for i in range(4)])
    expected = model.predict(obs, deterministic=True)[0]
    model.save(tmp_path / "npg.zip")
    loaded = NPG.load(tmp_path / "npg.zip", env=model.get_env())
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)
    assert loaded.natural_moment == model.natural_moment and loaded.policy_updates == 2
    assert {id(p) for p in loaded.policy.optimizer.param_groups[0]["params"]} == {id(p) for p in loaded.critic_parameters}
    loaded.learn(64, reset_num_timesteps=False)
    assert loaded.policy_updates == 3


def test_two_seeded_runs_are_equal():
    def run():
        model = NPG("MlpPolicy", "Pendulum-v1", n_steps=128, seed=7)
        model.learn(256)
        return torch.cat([p.detach().flatten() for p in model.policy.parameters()])

    torch.testing.assert_close(run(), run(), rtol=0, atol=0)


def test_value_targets_are_monte_carlo_returns():
    observation_space = gym.spaces.Box(-1, 1, (1,))
    action_space = gym.spaces.Box(-1, 1, (1,))
    buffer = ValueTargetRolloutBuffer(4, observation_space, action_space, gamma=0.5, gae_lambda=0.9, target_lambda=1.0)
    rewards = [1.0, 2.0, 3.0, 4.0]
    starts = [1.0, 0.0, 1.0, 0.0]  # episodes [0, 1] and [2, 3], the second cut off by the rollout
    for reward, start in zip(rewards, starts, strict=True):
        buffer.add(np.zeros(1), np.zeros(1), np.array([reward]), np.array([start]), torch.zeros(1), torch.zeros(1))
    buffer.compute_returns_and_advantage(last_values=torch.tensor([10.0]), dones=np.array([False]))
    expected = [1 + 0.5 * 2, 2, 3 + 0.5 * 4 + 0.25 * 10, 4 + 0.5 * 10]
    np.testing.assert_allclose(buffer.returns.flatten(), expected)
    assert not np.allclose(buffer.advantages.flatten(), expected)  # advantages keep gae_lambda = 0.9


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(step_size_mode="fast"), "step_size_mode must be one of"),
        (dict(fisher_jvp="magic"), "fisher_jvp must be one of"),
        (dict(step_size=0.0), "step_size must be > 0"),
        (dict(moment_decay=1.0), "moment_decay must be in"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NPG("MlpPolicy", "Pendulum-v1", **kwargs)


def test_no_warnings_in_a_plain_run():
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        NPG("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=32, seed=0).learn(64)


def test_gradient_snr_is_logged_when_asked_for_and_bad_chunk_counts_are_refused(tmp_path):
    from stable_baselines3.common.logger import configure

    from sb3_rmp2.plots import read_progress

    model = NPG("MlpPolicy", "Pendulum-v1", n_steps=64, gradient_snr_chunks=4, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(192)
    snr = read_progress(tmp_path)["train/gradient_snr"]
    assert len(snr) == 3 and (snr[1:] > 0).all()  # the first row is logged before any update
    with pytest.raises(ValueError, match="gradient_snr_chunks must be 0"):
        NPG("MlpPolicy", "Pendulum-v1", n_steps=64, gradient_snr_chunks=1)


@pytest.mark.slow
def test_npg_and_trpo_train_with_the_compiled_policy():
    """torch.compile's donated buffers refused the Fisher products' retain_graph backward (a crash),
    and a compiled backward cannot be differentiated again; the compiled solve now differentiates
    eagerly when a graph is created, so NPG's products are exact and TRPO's KL Hessian works."""
    from sb3_contrib import TRPO

    from sb3_rmp2.vec_env import PointReachVecEnv

    policy_kwargs = dict(graph_kwargs=dict(compile_solve=True))
    model = NPG("RMP2Policy", PointReachVecEnv(4), n_steps=16, batch_size=32, seed=0, policy_kwargs=policy_kwargs)
    model.learn(2 * 4 * 16)
    assert model.policy.graph.compile_solve and model.policy_updates == 2
    assert model.logger.name_to_value["train/fisher_jvp"] == "double_backward"
    trpo = TRPO("RMP2Policy", PointReachVecEnv(4), n_steps=16, batch_size=32, seed=0, policy_kwargs=policy_kwargs)
    trpo.learn(2 * 4 * 16)
    assert trpo.policy.graph.compile_solve and np.isfinite(trpo.logger.name_to_value["train/kl_divergence_loss"])
