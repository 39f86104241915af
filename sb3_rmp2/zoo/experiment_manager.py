"""RL Zoo's ExperimentManager with sb3_rmp2's samplers in ``--optimize``."""

from __future__ import annotations

from rl_zoo3 import hyperparams_opt
from rl_zoo3.exp_manager import ExperimentManager

from sb3_rmp2.zoo.samplers import policy_aware_sampler

__all__ = ["RMP2ExperimentManager"]


class RMP2ExperimentManager(ExperimentManager):
    """Each Optuna trial samples through :func:`policy_aware_sampler` around the zoo's (or NPG's)
    sampler, which then sees the hyperparameter file's policy and its settings."""

    def objective(self, trial) -> float:
        samplers = hyperparams_opt.HYPERPARAMS_SAMPLER
        original = samplers[self.algo]
        samplers[self.algo] = policy_aware_sampler(original, self._hyperparams)
        try:
            return super().objective(trial)
        finally:
            samplers[self.algo] = original
