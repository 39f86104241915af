"""RMPGraph: an ``nn.Module`` from observations to actions through an RMP² solve.

A robot's graph (``sb3_rmp2.robots``) implements :meth:`RMPGraph.build`, which reads the root
state and the per-sample context (goal, obstacles) from an observation and returns the task map
and leaf RMPs; this class checks the input, solves with :func:`sb3_rmp2.rmp.solver.rmp2` (in
float64 by default), scales and saturates the action, and optionally compiles the solve.
"""

from __future__ import annotations

import abc
import contextlib
import functools
import logging
import os
import sys
import time
import traceback
import warnings

import torch
from torch import nn

from sb3_rmp2.rmp.compiled_solve import CompiledSolve, compiler_available
from sb3_rmp2.rmp.contract import LeafRMP, TaskMap
from sb3_rmp2.rmp.saved_settings import module_settings, restore_module_settings
from sb3_rmp2.rmp.solver import BACKENDS, rmp2

__all__ = ["COMPILED_BACKEND", "COMPILE_TRACE_VARIABLE", "RMPGraph", "compile_failure_message"]

LOGGER = logging.getLogger(__name__)
COMPILE_TRACE_VARIABLE = "SB3_RMP2_COMPILE_TRACE"
"""Set (to anything) to print the full traceback of a failed compile to stderr; it is also logged
at DEBUG level to the ``sb3_rmp2.rmp.graph`` logger."""


def compile_failure_message(graph_name: str, error: BaseException) -> str:
    """The one line a failed compile warns with: which graph, why in a few words, what happens
    now, and where the full trace goes. (torch.compile's own messages run to dozens of lines.)"""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    reason = lines[0] if lines else "no message"
    if len(reason) > 160:
        reason = reason[:157] + "..."
    return (
        f"{graph_name}: torch.compile failed ({type(error).__name__}: {reason}); running eagerly from now on "
        f"(full trace: set {COMPILE_TRACE_VARIABLE}=1, or log 'sb3_rmp2' at DEBUG)"
    )


COMPILED_BACKEND = "forward"
"""The backend that is compiled: reverse mode differentiates inside the forward pass and cannot be."""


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

    **Speed: ``backend="auto"`` and ``compile_solve=None`` (the defaults).** ``"auto"`` means what
    it means for :func:`sb3_rmp2.rmp2`: each eager call solves with the faster eager backend for
    its batch size (:func:`sb3_rmp2.rmp.solver.auto_backend`: ``"reverse"`` below 4,096 samples, so
    every rollout, ``"forward"`` from there). Whether the graph compiles is ``compile_solve``'s
    choice: with ``None``, once the eager solves have taken ``compile_after_seconds`` in all, the
    graph switches to the ``"forward"`` backend under ``torch.compile`` (each grad mode compiles on
    its next call). This is the ski-rental rule: a run pays at most about the compile time in
    eager solves before compiling, so a short run pays no compile and a long one pays it once and
    then runs at compiled speed; in hindsight it costs at most about twice the better of "never
    compile" and "compile at once". (At 20 s the 30-iteration main job compiled on a slower CPU
    and took 96 s instead of 45 s eagerly; 60 s covers the compiles a run makes, both grad modes
    and each batch size, docs/policies.md.) Only forward passes are timed, in this process's
    CPU time, so backward passes make the switch come later, not earlier. Where no C++ compiler
    is found (Inductor needs one on CPU) it never compiles. ``compile_solve=True`` compiles from
    the first call, ``False`` never. The compiled
    and eager paths agree to round-off (tests/test_compiled_solve.py); derivatives of any order
    stay exact: a backward pass that will be differentiated again (``create_graph=True``, NPG's
    Fisher-vector products, TRPO) recomputes the solve eagerly
    (:class:`~sb3_rmp2.rmp.compiled_solve.CompiledSolve`). If compiling fails, the graph warns
    once and runs eagerly from then on. ``compile_seconds`` records the first compiled call.

    **Precision.** With ``solve_in_float64=True`` (the default) the task map, the leaf RMPs'
    outputs, the pullback and the resolve run in float64 whatever the policy's dtype, and the
    action is returned in the observation's dtype; learned RMPs keep their own (float32) weights
    and run their networks in that dtype. Why: next to an obstacle the barrier metric reaches
    ``max_metric`` (1e10) while the goal and damping metrics are ~0.1–10, so in float32 the round-off
    of the pulled-back barrier (~1e10 × 6e-8) swamps every tangential term: float32 and float64
    actions disagreed in half of such states, and a robot within ~1e-5 of an obstacle's centre
    made the float32 solve singular (``python -m sb3_rmp2.bench.adversarial``, docs/policies.md).
    Observations larger than :attr:`max_observation` in magnitude are refused with a ValueError.

    :param backend: ``"auto"`` or a solver backend of :data:`sb3_rmp2.BACKENDS` (then eager unless
        ``compile_solve=True``, which needs ``"forward"``).
    :param max_action: largest action component after the saturation, in action units, ``>= 1``;
        ``None``: no saturation.
    :param compile_solve: ``None`` (the default): compile once it pays (see Speed) if ``backend`` is
        ``"auto"``, never for a named backend; ``True``: compile from the first call; ``False``: never. (Not
        ``compile``: that name is ``nn.Module.compile``, which an attribute would shadow.)
    :param solve_in_float64: solve in float64 (see Precision); ``False``: in the observation's dtype.
    :param compile_after_seconds: with ``compile_solve=None``, the eager solve time after which the
        graph compiles: about what compiling costs, all of a run's compiles (docs/policies.md).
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
        backend: str = "auto",
        max_action: float | None = 1.0,
        compile_solve: bool | None = None,
        solve_in_float64: bool = True,
        compile_after_seconds: float = 60.0,
    ) -> None:
        super().__init__()
        if backend != "auto" and backend not in BACKENDS:
            raise ValueError(f"backend must be 'auto' or one of {sorted(BACKENDS)}, got {backend!r}")
        if compile_solve and backend not in ("auto", COMPILED_BACKEND):
            raise ValueError(
                f"compile_solve=True needs backend='auto' or 'forward' (reverse mode cannot be compiled), got {backend!r}"
            )
        if compile_solve not in (None, True, False):
            raise ValueError(f"compile_solve must be None, True or False, got {compile_solve!r}")
        if not compile_after_seconds >= 0:
            raise ValueError(f"compile_after_seconds must be >= 0, got {compile_after_seconds}")
        if max_action is not None and max_action < 1:
            raise ValueError(f"max_action must be >= 1 (the action box) or None, got {max_action}")
        if action_scale <= 0:
            raise ValueError(f"action_scale must be > 0, got {action_scale}")
        self.solve_in_float64 = solve_in_float64
        self.backend = backend
        if compile_solve is None:
            compile_solve = None if backend == "auto" else False
        self.compile_solve = compile_solve
        self.compile_after_seconds = compile_after_seconds
        self.eager_solve_seconds = 0.0
        """CPU time spent in the forward passes of eager solves (``time.process_time``)."""
        self.compile_seconds: float | None = None
        self._compiled: CompiledSolve | None = None
        self.max_action = max_action
        self.configuration: str | None = None
        """The robot's named configuration this graph was built as (set by RMP2Policy; saved)."""
        self.observation_size = observation_size
        self.action_size = action_size
        self.action_scale = action_scale

    def __getstate__(self) -> dict:
        state = super().__getstate__()  # the compiled function is rebuilt on demand, never pickled
        return {**state, "_compiled": None}

    HOW_TO_SOLVE = (
        "backend",
        "compile_solve",
        "compile_after_seconds",
        "eager_solve_seconds",
        "compile_seconds",
    )
    """Attributes that choose how the actions are computed (every backend, compiled or not, gives
    the same actions to round-off) or record what happened in this process: not saved settings."""

    def get_extra_state(self) -> dict:
        """The settings of this graph and its modules (:mod:`sb3_rmp2.rmp.saved_settings`), saved in
        its ``state_dict`` so that loading a model rebuilds the saved policy, not today's defaults."""
        from sb3_rmp2 import __version__

        return module_settings(self, __version__, runtime=self.HOW_TO_SOLVE)

    def set_extra_state(self, state: dict) -> None:
        from sb3_rmp2 import __version__

        restore_module_settings(self, state, __version__, runtime=self.HOW_TO_SOLVE)

    def _load_from_state_dict(self, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys, error_msgs):
        super()._load_from_state_dict(state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys, error_msgs)
        key = prefix + "_extra_state"
        if key not in state_dict:  # a state_dict from before graphs saved their settings
            if key in missing_keys:
                missing_keys.remove(key)
            warnings.warn(
                f"{type(self).__name__}: the loaded parameters carry no saved settings (saved before sb3_rmp2 0.2.0); "
                "the graph keeps today's defaults, which may differ from the ones it was trained with",
                stacklevel=2,
            )

    def uses_compiled_solve(self) -> bool:
        """Whether the next call runs the compiled solve (see the class docstring)."""
        if self.compile_solve is not None:
            return self.compile_solve
        return self.eager_solve_seconds >= self.compile_after_seconds and compiler_available()

    @contextlib.contextmanager
    def evaluating(self):
        """Inside, with ``compile_solve=None``: solve eagerly and leave the compile decision as it was.
        Evaluations run other batch sizes than training, and with static shapes each would be a
        compile of its own; nor are they the repeated solves compiling pays off on (without this,
        a 30-iteration run's evaluations tipped it over the threshold and it compiled, in CI).
        ``compile_solve=True`` or ``False`` are kept as asked."""
        if self.compile_solve is not None:
            yield self
            return
        seconds = self.eager_solve_seconds
        self.compile_solve = False
        try:
            yield self
        finally:
            self.compile_solve = None
            self.eager_solve_seconds = seconds

    def check_observation(self, observation: torch.Tensor) -> None:
        """Refuse observations the graph cannot read (a robot's graph checks its domain here,
        e.g. obstacle radii); called before every solve. The default accepts every finite one."""

    @abc.abstractmethod
    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        """``observation (B, n_obs) -> (q (B, d), qd (B, d), task_map, leaf_rmps)``."""

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        self.check_input(observation)
        return self.act_checked(observation)

    def act_checked(self, observation: torch.Tensor) -> torch.Tensor:
        """``(B, n_obs) -> (B, d)``: :meth:`forward` on an observation :meth:`check_input` already
        accepted (compiled or eager, as :meth:`uses_compiled_solve` says); a graph that solves one
        checked batch several ways calls it to check once."""
        if self.uses_compiled_solve():
            return self._compiled_solve(observation)
        # CPU time of this process, not wall time: on a machine busy with other work the eager
        # solves would otherwise look slow and a short run would compile (a CI run did).
        start = time.process_time()
        action = self.solve(observation)
        self.eager_solve_seconds += time.process_time() - start
        return action

    def check_input(self, observation: torch.Tensor) -> None:
        """Refuse, with a ValueError naming the rows, an observation batch that is not ``(B, n_obs)``,
        holds NaN, inf or magnitudes over :attr:`max_observation`, or fails :meth:`check_observation`."""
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

    def solve(self, observation: torch.Tensor, backend: str | None = None) -> torch.Tensor:
        """The action of checked observations, ``(B, n_obs) -> (B, d)``, in the observation's dtype,
        solved eagerly with ``backend`` (default: the graph's; ``"auto"`` is :func:`sb3_rmp2.rmp2`'s rule)."""
        dtype = observation.dtype
        if self.solve_in_float64:
            observation = observation.to(torch.float64)
        q, qd, task_map, leaf_rmps = self.build(observation)
        action = rmp2(task_map, leaf_rmps, q, qd, backend=backend or self.backend) / self.action_scale
        if self.max_action is not None:  # direction-preserving saturation, see the class docstring
            action = action / (action.abs().amax(dim=1, keepdim=True) / self.max_action).clamp(min=1.0)
        return action.to(dtype)

    def _compiled_solve(self, observation: torch.Tensor) -> torch.Tensor:
        # Every call may compile (the first of each grad mode, a new shape, a recompile after a
        # guard fails), so every call is guarded: a failure warns once and runs eagerly from then on.
        if self._compiled is None:
            self._compiled = CompiledSolve(self, functools.partial(self.solve, backend=COMPILED_BACKEND), self.solve)
        start = time.perf_counter()
        try:
            action = self._compiled(observation)
        except Exception as error:  # torch.compile can fail for want of a compiler toolchain, or on a new graph
            warnings.warn(compile_failure_message(type(self).__name__, error), stacklevel=3)
            LOGGER.debug("torch.compile of %s failed", type(self).__name__, exc_info=error)
            if os.environ.get(COMPILE_TRACE_VARIABLE):
                traceback.print_exception(error, file=sys.stderr)
            self.compile_solve = False
            self._compiled = None
            return self.solve(observation)
        if self.compile_seconds is None:
            self.compile_seconds = time.perf_counter() - start
        return action
