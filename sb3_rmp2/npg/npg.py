"""NPG: the natural policy gradient the RMP² paper trains with (paper Appendix D.2)."""

from __future__ import annotations

import math
import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from sb3_rmp2.npg.buffers import ValueTargetRolloutBuffer
from sb3_rmp2.npg.fisher import JVP_MODES, GaussianFisher, conjugate_gradient, flatten, unflatten_like
from sb3_rmp2.policies import MLP_BASELINE_KWARGS, RMP2Policy

__all__ = ["NPG", "NPG_PRESETS", "STEP_SIZE_MODES"]

SelfNPG = TypeVar("SelfNPG", bound="NPG")

STEP_SIZE_MODES = ("adaptive", "kl")


class NPG(OnPolicyAlgorithm):
    """Natural policy gradient with GAE advantages and a separately trained value function.

    Paper: Li, Cheng et al., RMP²: A Structured Composable Policy Class for Robot Learning (2021),
    Appendix D.2; the adaptive rule follows Cheng et al., Predictor-Corrector Policy Optimization
    (ICML 2019), Appendix E.

    Each iteration: roll out, compute GAE advantages, take the policy-gradient ``g`` of the
    surrogate ``E[ratio * A]``, solve ``F x = g`` by conjugate gradient with Fisher-vector
    products of the Gaussian policy (:class:`sb3_rmp2.npg.fisher.GaussianFisher`; mean and log-std
    both move), step, then fit the value function on the value targets.

    Step sizes (``step_size_mode``):

    - ``"adaptive"`` (default): ``theta += eta_t / sqrt(v_t) * x`` where ``v_t`` is the
      bias-corrected moving average (rate ``moment_decay``) of ``s_t = g^T F^{-1} g`` and
      ``eta_t = step_size / sqrt(1 + t / step_size_decay)``. The quadratic KL of a step is
      ``eta_t^2 s_t / (2 v_t)``, about ``eta_t^2 / 2`` per iteration, with the moving average
      smoothing out noisy ``s_t``.
    - ``"kl"``: the step is scaled so that the quadratic KL model ``x^T F x / 2`` equals ``target_kl``.

    :param policy: ``"MlpPolicy"``, ``"RMP2Policy"`` or an ``ActorCriticPolicy`` subclass.
    :param env: the environment or its id.
    :param learning_rate: Adam learning rate of the value function.
    :param n_steps: steps per environment per iteration.
    :param batch_size: minibatch size of the value-function fit.
    :param gamma: discount factor.
    :param gae_lambda: GAE lambda of the advantages.
    :param value_target_lambda: lambda of the value targets; 1.0 = Monte-Carlo returns (paper).
    :param step_size_mode: ``"adaptive"`` or ``"kl"``.
    :param step_size: ``eta`` of the adaptive rule (paper: 0.1 for RMP², 0.05 for the neural net).
    :param step_size_decay: iterations over which ``eta_t`` falls to ``eta / sqrt(2)``; ``None``: no decay.
    :param moment_decay: moving-average rate of ``g^T F^{-1} g`` for the adaptive rule.
    :param target_kl: KL per step of the ``"kl"`` mode.
    :param cg_max_steps: conjugate-gradient iterations.
    :param cg_damping: multiple of the identity added to F.
    :param gradient_snr_chunks: if >= 2, log ``train/gradient_snr``, the policy gradient's
        signal-to-noise ratio estimated from this many chunks of the batch (costs as many extra
        backward passes); 0: off.
    :param fisher_jvp: how ``J v`` is taken, one of :data:`sb3_rmp2.npg.fisher.JVP_MODES`.
    :param fisher_batch_size: observations used for Fisher-vector products (``None``: all).
    :param n_critic_updates: epochs of the value-function fit per iteration.
    :param normalize_advantage: normalise advantages per batch.
    :param sibling_baseline: take each advantage relative to its task group's (the env must run
        its tasks in groups: :class:`sb3_rmp2.vec_env.ReachingVecEnv` or
        :class:`sb3_rmp2.task_group_vec_env.TaskGroupVecEnv` with ``task_repeats > 1``; see
        :class:`sb3_rmp2.npg.buffers.ValueTargetRolloutBuffer`'s ``sibling_group``).
    :param rollout_buffer_kwargs: extra arguments of the rollout buffer.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": ActorCriticPolicy,
        "RMP2Policy": RMP2Policy,
    }

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        n_steps: int = 2048,
        batch_size: int = 128,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        value_target_lambda: float = 1.0,
        step_size_mode: str = "adaptive",
        step_size: float = 0.1,
        step_size_decay: float | None = None,
        moment_decay: float = 0.99,
        target_kl: float = 0.01,
        cg_max_steps: int = 10,
        cg_damping: float = 1e-3,
        fisher_jvp: str = "auto",
        fisher_batch_size: int | None = None,
        n_critic_updates: int = 5,
        normalize_advantage: bool = True,
        sibling_baseline: bool = False,
        gradient_snr_chunks: int = 0,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: torch.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if step_size_mode not in STEP_SIZE_MODES:
            raise ValueError(f"step_size_mode must be one of {STEP_SIZE_MODES}, got {step_size_mode!r}")
        if fisher_jvp not in JVP_MODES:
            raise ValueError(f"fisher_jvp must be one of {JVP_MODES}, got {fisher_jvp!r}")
        for name, value in (("step_size", step_size), ("target_kl", target_kl), ("n_steps", n_steps)):
            if value <= 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if not 0.0 <= moment_decay < 1.0:
            raise ValueError(f"moment_decay must be in [0, 1), got {moment_decay}")
        buffer_kwargs = {"target_lambda": value_target_lambda, **(rollout_buffer_kwargs or {})}
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=0.0,
            vf_coef=0.0,
            max_grad_norm=0.0,
            use_sde=False,
            sde_sample_freq=-1,
            rollout_buffer_class=ValueTargetRolloutBuffer,
            rollout_buffer_kwargs=buffer_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            device=device,
            seed=seed,
            _init_setup_model=False,
            supported_action_spaces=(spaces.Box,),
        )
        if gradient_snr_chunks == 1 or gradient_snr_chunks < 0:
            raise ValueError(f"gradient_snr_chunks must be 0 (off) or >= 2, got {gradient_snr_chunks}")
        self.gradient_snr_chunks = gradient_snr_chunks
        self.batch_size = batch_size
        self.value_target_lambda = value_target_lambda
        self.step_size_mode = step_size_mode
        self.step_size = step_size
        self.step_size_decay = step_size_decay
        self.moment_decay = moment_decay
        self.target_kl = target_kl
        self.cg_max_steps = cg_max_steps
        self.cg_damping = cg_damping
        self.fisher_jvp = fisher_jvp
        self.fisher_batch_size = fisher_batch_size
        self.n_critic_updates = n_critic_updates
        self.normalize_advantage = normalize_advantage
        self.sibling_baseline = sibling_baseline
        if sibling_baseline:
            self.rollout_buffer_kwargs["sibling_group"] = self._task_repeats()
        # State of the adaptive rule, saved with the model.
        self.policy_updates = 0
        self.natural_moment = 0.0
        if _init_setup_model:
            self._setup_model()

    def _task_repeats(self) -> int:
        """Robots per task of the training env, for ``sibling_baseline``."""
        try:
            repeats = None if self.env is None else self.env.get_attr("task_repeats")[0]
        except AttributeError:  # the envs have no groups
            repeats = None
        if not isinstance(repeats, int) or repeats < 2:
            raise ValueError(
                "sibling_baseline=True needs an env whose robots share tasks in groups (ReachingVecEnv(task_repeats >= 2), "
                f"train.py --task-repeats), got task_repeats={repeats!r}"
            )
        return repeats

    def _setup_model(self) -> None:
        super()._setup_model()
        if not hasattr(self.policy, "log_std"):
            raise ValueError("NPG needs a Gaussian policy with a state-independent log_std (a Box action space)")
        critic = [self.policy.mlp_extractor.value_net, self.policy.value_net]
        if not self.policy.share_features_extractor:
            critic.append(self.policy.vf_features_extractor)
        critic_ids = {id(p) for module in critic for p in module.parameters()}
        self.critic_parameters = [p for p in self.policy.parameters() if id(p) in critic_ids]
        self.mean_parameters = [
            p for p in self.policy.parameters() if id(p) not in critic_ids and p is not self.policy.log_std and p.requires_grad
        ]
        # The policy's optimizer fits the value function only; the actor moves by natural gradient.
        self.policy.optimizer = self.policy.optimizer_class(
            self.critic_parameters, lr=self.lr_schedule(1), **self.policy.optimizer_kwargs
        )

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "critic_parameters", "mean_parameters"]

    def _actor_parameters(self) -> list[torch.nn.Parameter]:
        return [*self.mean_parameters, self.policy.log_std]

    def train(self) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        rollout = next(self.rollout_buffer.get(batch_size=None))
        observations, actions = rollout.observations, rollout.actions
        advantages = rollout.advantages
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

        distribution = self.policy.get_distribution(observations)
        old_mean = distribution.distribution.mean.detach()
        old_std = distribution.distribution.stddev.detach()
        log_prob = distribution.log_prob(actions)
        ratio = torch.exp(log_prob - rollout.old_log_prob)
        surrogate = (ratio * advantages).mean()
        actor = self._actor_parameters()
        gradient = flatten(torch.autograd.grad(surrogate, actor, retain_graph=self.gradient_snr_chunks > 0))
        if self.gradient_snr_chunks:
            self.logger.record("train/gradient_snr", self._gradient_snr(ratio * advantages, actor))

        fisher_observations = observations
        if self.fisher_batch_size is not None and self.fisher_batch_size < len(observations):
            fisher_observations = observations[torch.randperm(len(observations), device=self.device)[: self.fisher_batch_size]]
        fisher = GaussianFisher(
            lambda: self.policy.get_distribution(fisher_observations).distribution.mean,
            self.mean_parameters,
            self.policy.log_std,
            jvp=self.fisher_jvp,
            damping=self.cg_damping,
        )
        direction, residual = conjugate_gradient(fisher, gradient.detach(), self.cg_max_steps)
        natural_norm = float(gradient @ direction)  # g^T F^{-1} g
        quadratic_kl = 0.5 * float(direction @ fisher(direction))
        if not (np.isfinite(natural_norm) and np.isfinite(quadratic_kl) and torch.isfinite(direction).all()):
            warnings.warn("NPG: non-finite natural gradient, this iteration's policy update is skipped", stacklevel=2)
            self.logger.record("train/skipped_updates", 1)
            self._fit_value_function()
            return
        scale = self._step_scale(natural_norm, quadratic_kl)
        with torch.no_grad():
            for parameter, delta in zip(actor, unflatten_like(scale * direction, actor), strict=True):
                parameter.add_(delta)
            new_distribution = self.policy.get_distribution(observations).distribution
            old_distribution = torch.distributions.Normal(old_mean, old_std)
            kl = torch.distributions.kl_divergence(old_distribution, new_distribution).sum(dim=-1).mean()
            new_log_prob = new_distribution.log_prob(actions).sum(dim=-1)
            new_surrogate = (torch.exp(new_log_prob - rollout.old_log_prob) * advantages).mean()
        self.policy_updates += 1

        value_losses = self._fit_value_function()
        self._n_updates += 1
        values = self.rollout_buffer.values.flatten()
        self.logger.record("train/kl", float(kl))
        self.logger.record("train/quadratic_kl", quadratic_kl * scale**2)
        self.logger.record("train/step_scale", scale)
        self.logger.record("train/natural_gradient_norm", natural_norm)
        self.logger.record("train/cg_residual", residual)
        self.logger.record("train/surrogate_improvement", float(new_surrogate - surrogate.detach()))
        self.logger.record("train/value_loss", float(np.mean(value_losses)))
        self.logger.record("train/explained_variance", explained_variance(values, self.rollout_buffer.returns.flatten()))
        self.logger.record("train/std", float(torch.exp(self.policy.log_std.detach()).mean()))
        self.logger.record("train/fisher_jvp", fisher.jvp_mode)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")

    def _gradient_snr(self, weighted: torch.Tensor, actor: list[torch.nn.Parameter]) -> float:
        """Signal-to-noise ratio of the policy gradient: ``|g| / sqrt(tr Cov(g))``, with the
        covariance of the batch mean estimated from ``gradient_snr_chunks`` contiguous chunks of the
        batch (of whole env steps, so of a few envs' episodes each). Below 1, the gradient is
        mostly noise. ``weighted``: the per-sample surrogate terms ``ratio * advantage``."""
        chunks = torch.stack(
            [
                flatten(torch.autograd.grad(chunk.mean(), actor, retain_graph=True))
                for chunk in weighted.chunk(self.gradient_snr_chunks)
            ]
        )
        mean = chunks.mean(dim=0)
        k = len(chunks)
        variance_of_mean = ((chunks - mean) ** 2).sum() / (k * (k - 1))
        return float(mean.norm() / variance_of_mean.sqrt().clamp(min=1e-12))

    def _step_scale(self, natural_norm: float, quadratic_kl: float) -> float:
        """The factor on the natural direction ``x = F^{-1} g``."""
        tiny = 1e-12
        if self.step_size_mode == "kl":
            return math.sqrt(self.target_kl / max(quadratic_kl, tiny))
        step = self.policy_updates + 1
        self.natural_moment = self.moment_decay * self.natural_moment + (1 - self.moment_decay) * max(natural_norm, 0.0)
        corrected = self.natural_moment / (1 - self.moment_decay**step)
        eta = self.step_size
        if self.step_size_decay is not None:
            eta /= math.sqrt(1 + self.policy_updates / self.step_size_decay)
        return eta / math.sqrt(max(corrected, tiny))

    def _fit_value_function(self) -> list[float]:
        losses = []
        for _ in range(self.n_critic_updates):
            for batch in self.rollout_buffer.get(self.batch_size):
                predicted = self.policy.predict_values(batch.observations).flatten()
                loss = F.mse_loss(batch.returns, predicted)
                self.policy.optimizer.zero_grad()
                loss.backward()
                self.policy.optimizer.step()
                losses.append(loss.item())
        return losses

    def learn(
        self: SelfNPG,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "NPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfNPG:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )


NPG_PRESETS: dict[str, dict[str, Any]] = {
    "rmp2": dict(policy="RMP2Policy", step_size_mode="adaptive", step_size=0.1, policy_kwargs=dict(log_std_init=0.0)),
    "nn": dict(policy="MlpPolicy", step_size_mode="adaptive", step_size=0.05, policy_kwargs=dict(MLP_BASELINE_KWARGS)),
}
"""The paper's two runs (Appendix D.2): ``NPG(env=..., **NPG_PRESETS["rmp2"])``. RMP²: step size
0.1, initial log-std 0.0 of the acceleration; neural net: step size 0.05, initial std e."""
