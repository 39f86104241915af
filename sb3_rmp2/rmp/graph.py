"""RMPGraph: an ``nn.Module`` from observations to actions through an RMP² solve.

A robot's graph (``sb3_rmp2.robots``) implements :meth:`RMPGraph.build`, which reads the root
state and the per-sample context (goal, obstacles) from an observation and returns the task map
and leaf RMPs; this class checks the input, solves with :func:`sb3_rmp2.rmp.solver.rmp2` (in
float64 by default), scales and saturates the action, and optionally compiles the solve.
"""

from __future__ import annotations

import abc
import time
import warnings

import torch
from torch import nn

from sb3_rmp2.rmp.contract import LeafRMP, TaskMap
from sb3_rmp2.rmp.solver import BACKENDS, rmp2

__all__ = ["RMPGraph"]


class RMPGraph(nn.Module, metaclass=abc.ABCMeta):
    """Observation ``(B, n_obs)`` -> normalised action ``(B, d)``, through an RMP² graph.

    Subclasses implement :meth:`build`, which turns a batch of observations into the root state
    and the per-sample task map and leaf RMPs; this class solves with :func:`sb3_rmp2.rmp2` and
    divides by ``action_scale`` (the env's acceleration per unit of action). Everything trainable
    (a learned RMP, a task-map parameter) is a submodule or parameter of the graph.

    The action is saturated with its direction kept: divided by ``max(1, |a|_inf / max_action)``,
    so with the default ``max_action = 1`` it lies in the action box ``[-1, 1]^d`` and SB3's and
    the env's per-axis clip change nothing. Why the direction: a barrier's push out of an obstacle
    is mostly along the obstacle's normal; clipped per axis, (100, -48) m/s² became (50, -48), a
    44° turn towards a neighbouring obstacle. With the hand-tuned attractor (gain 10) the per-axis
    clip let 3 of 500 out-of-distribution episodes collide, the saturation none (docs/policies.md).
    The saturation also keeps the enormous accelerations a barrier asks for close to or inside an
    obstacle (up to ~1e10) out of the Gaussian's mean, where in float32 they would swamp
    log-probability gradients and Fisher-vector products with round-off.

    :param observation_size: ``n_obs``, checked against the policy's observation space.
    :param action_size: ``d``, checked against the action space.
    :param action_scale: acceleration per unit of action.
    With ``compile_solve=True`` the solve (everything after the input checks) runs through
    ``torch.compile`` with the ``"forward"`` backend (reverse mode cannot be compiled: it
    differentiates inside the forward pass). The first call of each grad mode compiles, which
    takes seconds (``compile_seconds`` records the first); if compiling fails, the graph warns
    once and runs eagerly from then on.

    **Precision.** With ``solve_in_float64=True`` (the default) the task map, the leaf RMPs'
    outputs, the pullback and the resolve run in float64 whatever the policy's dtype, and the
    action is returned in the observation's dtype; learned RMPs keep their own (float32) weights
    and run their networks in that dtype. Why: next to an obstacle the barrier metric reaches
    ``max_metric`` (1e10) while the goal and damping metrics are ~0.1–10, so in float32 the round-off
    of the pulled-back barrier (~1e10 × 6e-8) swamps every tangential term: float32 and float64
    actions disagreed in half of such states, and a robot within ~1e-5 of an obstacle's centre
    made the float32 solve singular (``python -m sb3_rmp2.bench.adversarial``, docs/policies.md).
    Observations larger than :attr:`max_observation` in magnitude are refused with a ValueError.

    :param backend: solver backend, see :data:`sb3_rmp2.BACKENDS`.
    :param max_action: largest action component after the saturation, in action units, ``>= 1``;
        ``None``: no saturation.
    :param compile_solve: compile the solve (requires ``backend="forward"``). (Not ``compile``:
        that name is ``nn.Module.compile``, which an attribute would shadow.)
    :param solve_in_float64: solve in float64 (see Precision); ``False``: in the observation's dtype.
    """

    max_observation: float = 1e6
    """Largest observation magnitude accepted: far beyond any workspace in metres or speed in m/s
    (the envs produce at most 50), and small enough that every intermediate of the graph (``z^4``,
    the learned RMP's float32 layers) stays finite."""

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        action_scale: float,
        backend: str = "reverse",
        max_action: float | None = 1.0,
        compile_solve: bool = False,
        solve_in_float64: bool = True,
    ) -> None:
        super().__init__()
        self.solve_in_float64 = solve_in_float64
        if compile_solve and backend != "forward":
            raise ValueError(f"compile_solve=True needs backend='forward' (reverse mode cannot be compiled), got {backend!r}")
        self.compile_solve = compile_solve
        self.compile_seconds: float | None = None
        self._compiled = None
        if max_action is not None and max_action < 1:
            raise ValueError(f"max_action must be >= 1 (the action box) or None, got {max_action}")
        self.max_action = max_action
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {sorted(BACKENDS)}, got {backend!r}")
        if action_scale <= 0:
            raise ValueError(f"action_scale must be > 0, got {action_scale}")
        self.observation_size = observation_size
        self.action_size = action_size
        self.action_scale = action_scale
        self.backend = backend

    def check_observation(self, observation: torch.Tensor) -> None:
        """Refuse observations the graph cannot read (a robot's graph checks its domain here,
        e.g. obstacle radii); called before every solve. The default accepts every finite one."""

    @abc.abstractmethod
    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        """``observation (B, n_obs) -> (q (B, d), qd (B, d), task_map, leaf_rmps)``."""

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        if observation.dim() != 2 or observation.shape[1] != self.observation_size:
            raise ValueError(f"observation must have shape (B, {self.observation_size}), got {tuple(observation.shape)}")
        too_large = ~(observation.abs() <= self.max_observation)  # NaN compares False: caught here too
        if too_large.any():  # one reduction on the hot path; the rows are found only for the error
            non_finite = ~torch.isfinite(observation)
            if non_finite.any():
                rows = non_finite.any(dim=1).nonzero().flatten().tolist()
                raise ValueError(f"observation must be finite; rows {rows[:10]} hold NaN or inf")
            rows = too_large.any(dim=1).nonzero().flatten().tolist()
            raise ValueError(
                f"observation magnitudes must be <= max_observation={self.max_observation:g}; rows {rows[:10]} exceed it"
            )
        self.check_observation(observation)
        if self.compile_solve:
            return self._compiled_solve(observation)
        return self.solve(observation)

    def solve(self, observation: torch.Tensor) -> torch.Tensor:
        """The action of checked observations, ``(B, n_obs) -> (B, d)``, in the observation's dtype."""
        dtype = observation.dtype
        if self.solve_in_float64:
            observation = observation.to(torch.float64)
        q, qd, task_map, leaf_rmps = self.build(observation)
        action = rmp2(task_map, leaf_rmps, q, qd, backend=self.backend) / self.action_scale
        if self.max_action is not None:  # direction-preserving saturation, see the class docstring
            action = action / (action.abs().amax(dim=1, keepdim=True) / self.max_action).clamp(min=1.0)
        return action.to(dtype)

    def _compiled_solve(self, observation: torch.Tensor) -> torch.Tensor:
        # Every call may compile (the first of each grad mode, a new shape, a recompile after a
        # guard fails), so every call is guarded: a failure warns once and runs eagerly from then on.
        if self._compiled is None:
            # No donated buffers: NPG's and TRPO's Fisher-vector products pull back through one mean
            # several times (backward with retain_graph=True), which a compiled backward with donated
            # buffers refuses. The setting is process-wide (read when a backward is compiled); it
            # costs only the memory donation saves.
            from torch._functorch import config as functorch_config

            functorch_config.donated_buffer = False
            self._compiled = torch.compile(self.solve, dynamic=True)
        start = time.perf_counter()
        try:
            action = self._compiled(observation)
        except Exception as error:  # torch.compile can fail for want of a compiler toolchain, or on a new graph
            warnings.warn(f"torch.compile failed ({type(error).__name__}: {error}); running eagerly", stacklevel=3)
            self.compile_solve = False
            self._compiled = None
            return self.solve(observation)
        if self.compile_seconds is None:
            self.compile_seconds = time.perf_counter() - start
        return action
