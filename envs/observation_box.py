"""The observation space of a reaching env: a Gymnasium ``Box`` that carries the env's spec."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .spec import ReachingSpec

__all__ = ["ReachingObservationBox"]


class ReachingObservationBox(spaces.Box):
    """A ``Box`` that carries its env's :class:`ReachingSpec` as ``task_spec``.

    SB3 builds a policy from the spaces alone; the spec on the observation space lets
    :class:`sb3_rmp2.RMP2Policy` pick the robot's graph with no ``policy_kwargs``. It survives
    what keeps the space (``TimeLimit``, ``Monitor``, ``DummyVecEnv``, pickling in a saved
    model); a wrapper that replaces the space drops it, and the policy then says so. Equality
    is ``Box``'s (shape, dtype, bounds).
    """

    def __init__(self, low, high, task_spec: ReachingSpec, dtype=np.float32, seed=None) -> None:
        if not isinstance(task_spec, ReachingSpec):
            raise TypeError(f"task_spec must be a ReachingSpec, got {task_spec!r}")
        super().__init__(low, high, dtype=dtype, seed=seed)
        if self.shape != (task_spec.size,):
            raise ValueError(f"a {type(task_spec).__name__} lays out {task_spec.size} numbers, the box has shape {self.shape}")
        self.task_spec = task_spec

    def __repr__(self) -> str:
        return f"ReachingObservationBox({type(self.task_spec).__name__}, shape={self.shape})"
