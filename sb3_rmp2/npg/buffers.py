"""A rollout buffer whose value targets use their own lambda (1 = Monte-Carlo returns), and whose
advantages can take their group-mates' as a baseline."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3.common.buffers import RolloutBuffer

__all__ = ["ValueTargetRolloutBuffer", "leave_one_out"]


class ValueTargetRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer with GAE(``gae_lambda``) advantages and TD(``target_lambda``) returns.

    ``returns`` holds the value-function targets: with ``target_lambda=1`` the discounted sum of
    rewards to the end of each episode (Monte-Carlo), bootstrapped with the value of the last
    state where the rollout or a time limit cut the episode; with ``target_lambda=gae_lambda``
    it is SB3's usual ``advantages + values``.

    With ``sibling_group > 1`` the envs come in groups of that many consecutive ones that run the
    same task in step (:class:`sb3_rmp2.vec_env.ReachingVecEnv`'s ``task_repeats``), and each
    advantage ``A_i`` becomes ``A_i - mean_{j != i} A_j`` over its group at the same step. The
    group-mates' episodes are independent of robot ``i``'s actions given the task, so the policy
    gradient keeps its expectation, while what the value function gets wrong about the task,
    which every episode of the group shares, cancels.

    :param target_lambda: lambda of the value targets, in [0, 1].
    :param sibling_group: envs per task group (1: the plain GAE advantages).
    """

    def __init__(self, *args: Any, target_lambda: float = 1.0, sibling_group: int = 1, **kwargs: Any) -> None:
        if not 0.0 <= target_lambda <= 1.0:
            raise ValueError(f"target_lambda must be in [0, 1], got {target_lambda}")
        super().__init__(*args, **kwargs)
        if not isinstance(sibling_group, int) or sibling_group < 1 or self.n_envs % sibling_group:
            raise ValueError(f"sibling_group must be a positive int that divides n_envs={self.n_envs}, got {sibling_group!r}")
        self.target_lambda = target_lambda
        self.sibling_group = sibling_group

    def compute_returns_and_advantage(self, last_values: torch.Tensor, dones: np.ndarray) -> None:
        # SB3's recursion twice: once with target_lambda for the returns, once with gae_lambda.
        advantage_lambda = self.gae_lambda
        self.gae_lambda = self.target_lambda
        super().compute_returns_and_advantage(last_values, dones)
        targets = self.returns.copy()
        self.gae_lambda = advantage_lambda
        super().compute_returns_and_advantage(last_values, dones)
        self.returns = targets
        if self.sibling_group > 1:
            self.advantages = leave_one_out(self.advantages, self.sibling_group)


def leave_one_out(advantages: np.ndarray, group: int) -> np.ndarray:
    """``(T, N) -> (T, N)``: each column minus the mean of the other columns of its group of
    ``group`` consecutive ones, step by step."""
    steps, n_envs = advantages.shape
    grouped = advantages.reshape(steps, n_envs // group, group)
    others = (grouped.sum(axis=2, keepdims=True) - grouped) / (group - 1)
    return (grouped - others).reshape(steps, n_envs)
