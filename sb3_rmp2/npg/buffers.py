"""A rollout buffer whose value targets use their own lambda (1 = Monte-Carlo returns)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3.common.buffers import RolloutBuffer

__all__ = ["ValueTargetRolloutBuffer"]


class ValueTargetRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer with GAE(``gae_lambda``) advantages and TD(``target_lambda``) returns.

    ``returns`` holds the value-function targets: with ``target_lambda=1`` the discounted sum of
    rewards to the end of each episode (Monte-Carlo), bootstrapped with the value of the last
    state where the rollout or a time limit cut the episode; with ``target_lambda=gae_lambda``
    it is SB3's usual ``advantages + values``.

    :param target_lambda: lambda of the value targets, in [0, 1].
    """

    def __init__(self, *args: Any, target_lambda: float = 1.0, **kwargs: Any) -> None:
        if not 0.0 <= target_lambda <= 1.0:
            raise ValueError(f"target_lambda must be in [0, 1], got {target_lambda}")
        super().__init__(*args, **kwargs)
        self.target_lambda = target_lambda

    def compute_returns_and_advantage(self, last_values: torch.Tensor, dones: np.ndarray) -> None:
        # SB3's recursion twice: once with target_lambda for the returns, once with gae_lambda.
        advantage_lambda = self.gae_lambda
        self.gae_lambda = self.target_lambda
        super().compute_returns_and_advantage(last_values, dones)
        targets = self.returns.copy()
        self.gae_lambda = advantage_lambda
        super().compute_returns_and_advantage(last_values, dones)
        self.returns = targets
