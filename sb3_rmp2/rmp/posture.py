"""A configuration-space posture RMP: a weak pull of every joint towards a rest configuration.

RMPflow's ``cspace_target_rmp`` (the paper's Franka graph has one). On a redundant arm the end
effector's attractor fixes only 3 of the joints' degrees of freedom, and nothing else says where
the others go: the Panda's tuned prior stops 5–52 cm short of goals where its self-collision and
wrist barriers hold it (docs/results.md). A leaf on ``q`` itself with a small metric leaves the end
effector's task to the heavier leaves and keeps the spare freedom near a rest posture; on the
Panda it reaches more goals (docs/learning.md, section 9). It is a
:class:`~sb3_rmp2.rmp.rmps.GoalAttractor` on ``q - target``: metric ``weight * I`` (positive
definite and bounded), no learned part, so RMPflow's guarantees and the barriers are unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from sb3_rmp2.rmp.contract import LeafRMP
from sb3_rmp2.rmp.rmps import GoalAttractor

__all__ = ["PostureRMP"]


class PostureRMP(nn.Module):
    """A joint-space attractor towards ``target``, the same for every sample.

    :param target: the rest configuration ``(d,)``, radians (metres for a prismatic joint).
    :param weight: the metric ``weight * I``, ``> 0``.
    :param gain: the pull's gain (``GoalAttractor``: ``gain * weight * tanh(alpha |x|) x / |x|``), ``>= 0``.
    :param alpha: how soon the pull saturates, ``> 0``.
    :param eta: its damping, ``>= 0``.
    """

    def __init__(
        self, target: Sequence[float], weight: float = 1.0, gain: float = 1.0, alpha: float = 1.0, eta: float = 2.0
    ) -> None:
        super().__init__()
        target = [float(angle) for angle in target]
        if not target or not all(math.isfinite(angle) for angle in target):
            raise ValueError(f"target must be a non-empty sequence of finite joint positions, got {target!r}")
        for name, value, low in (("gain", gain, 0.0), ("eta", eta, 0.0)):
            if not (math.isfinite(value) and value >= low):
                raise ValueError(f"{name} must be a finite number >= {low}, got {value!r}")
        if not (math.isfinite(weight) and weight > 0):
            raise ValueError(f"weight must be a finite number > 0, got {weight!r}")
        self.target = tuple(target)
        self.attractor = GoalAttractor(w_u=weight, w_l=weight, alpha=alpha, eta=eta, gain=gain)

    @property
    def dim(self) -> int:
        return len(self.target)

    def bind_batch(self, q: torch.Tensor) -> LeafRMP:
        """The leaf on ``q`` ``(B, d)``: the attractor on ``q - target``."""
        if q.shape[-1] != self.dim:
            raise ValueError(f"q must have shape (B, {self.dim}) for a {self.dim}-joint posture, got {tuple(q.shape)}")
        target = torch.tensor(self.target, dtype=q.dtype, device=q.device).expand(q.shape[0], -1)
        return self.attractor.bind(target)
