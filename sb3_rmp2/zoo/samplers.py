"""Optuna samplers for RL Zoo's ``--optimize`` that fit RMP2Policy, and NPG's.

The zoo calls a sampler as ``sampler(trial, n_actions, n_envs, additional_args)`` and replaces the
hyperparameter file's ``policy_kwargs`` with the sampler's. :func:`policy_aware_sampler` wraps a
zoo sampler so that the file's policy settings stay (an RMP² graph, its initial std) under the
sampled ones and, for RMP2Policy, the sampled network sizes go to the value net only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["convert_npg_params", "policy_aware_sampler", "sample_npg_params"]

Sampler = Callable[..., dict[str, Any]]


def sample_npg_params(trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """NPG's step size (the trust region), the initial log std of the policy, and the value fit."""
    params = dict(
        step_size=trial.suggest_float("step_size", 0.01, 0.3, log=True),
        log_std_init=trial.suggest_float("log_std_init", -1.0, 1.0),
        learning_rate=trial.suggest_float("learning_rate", 1e-4, 1e-2, log=True),
        n_critic_updates=trial.suggest_categorical("n_critic_updates", [5, 10, 20]),
        batch_size=trial.suggest_categorical("batch_size", [64, 128, 256]),
    )
    return convert_npg_params(params)


def convert_npg_params(params: dict[str, Any]) -> dict[str, Any]:
    """A trial's parameters (``study.trials[k].params``) as NPG's keyword arguments."""
    params = dict(params)
    return {"policy_kwargs": {"log_std_init": params.pop("log_std_init")}, **params}


def policy_aware_sampler(sampler: Sampler, hyperparams: dict[str, Any]) -> Sampler:
    """``sampler`` with the file's ``policy_kwargs`` kept under the sampled ones; for RMP2Policy
    the sampled ``net_arch`` becomes ``dict(pi=[], vf=<its value-net sizes>)``.

    :param hyperparams: the file's processed hyperparameters (``policy``, ``policy_kwargs`` as a dict).
    """
    base_kwargs = dict(hyperparams.get("policy_kwargs") or {})
    is_rmp2 = "RMP2Policy" in str(hyperparams.get("policy", ""))

    def sample(trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
        sampled = dict(sampler(trial, n_actions, n_envs, additional_args))
        policy_kwargs = {**base_kwargs, **sampled.get("policy_kwargs", {})}
        net_arch = policy_kwargs.get("net_arch")
        if is_rmp2 and net_arch is not None:
            value_net = net_arch.get("vf", []) if isinstance(net_arch, dict) else list(net_arch)
            policy_kwargs["net_arch"] = dict(pi=[], vf=list(value_net))
        sampled["policy_kwargs"] = policy_kwargs
        return sampled

    return sample
