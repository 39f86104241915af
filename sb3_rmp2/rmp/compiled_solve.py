"""A ``torch.compile``d solve that can still be differentiated twice.

A function compiled by ``torch.compile`` has a compiled backward, and that backward cannot be
differentiated again (AOTAutograd refuses double backward). NPG's exact Fisher-vector products
and sb3-contrib's TRPO (a Hessian-vector product of the KL) need exactly that. :class:`CompiledSolve`
runs the compiled forward and, for an ordinary backward, the compiled backward; a backward with
``create_graph=True`` instead recomputes the solve eagerly and differentiates that, so every
derivative of every order is exact, and only higher-order ones pay eager speed.
"""

from __future__ import annotations

import functools
import os
import shutil
import warnings
from collections.abc import Callable

import torch
from torch import nn

__all__ = ["CompiledSolve", "compiler_available"]

SolveFunction = Callable[[torch.Tensor], torch.Tensor]

INFERENCE_OPTIONS = {"cpp_wrapper": True}
"""Inductor options of the compiled solve without gradients (see :meth:`CompiledSolve.compiled`)."""


@functools.cache  # asked before every eager call of an auto graph; the answer does not change
def compiler_available() -> bool:
    """Whether ``torch.compile`` can generate CPU code here: Inductor needs a C++ compiler."""
    candidates = [os.environ.get("CXX"), "c++", "g++", "clang++"]
    return any(candidate and shutil.which(candidate) for candidate in candidates)


class CompiledSolve:
    """``observation (B, n_obs) -> action (B, d)`` through ``torch.compile(solve)``.

    :param module: the module whose trainable parameters the solve uses (gradients flow to them).
    :param solve: the function to compile, ``observation -> action``.
    :param eager_solve: the same function run eagerly, differentiable twice (for ``create_graph``
        backward passes); may use another backend, equal to round-off.
    """

    def __init__(self, module: nn.Module, solve: SolveFunction, eager_solve: SolveFunction) -> None:
        # No donated buffers: the Fisher-vector products pull back through one mean several times
        # (retain_graph=True), which a compiled backward that donated its buffers refuses. The
        # setting is process-wide (read when a backward is compiled); it costs only the memory
        # donation saves.
        from torch._functorch import config as functorch_config

        functorch_config.donated_buffer = False
        # Listed once: module.parameters() walks the module tree, ~70 us a call, paid on every
        # rollout step otherwise. (Module.to() and load_state_dict keep the Parameter objects.)
        self.parameters = list(module.parameters())
        # Static shapes: forward-mode AD specialises the batch size of its dual tensors anyway
        # (torch 2.13 adds a guard "batch == 32" at the first broadcast), so dynamic=True
        # recompiled every new batch size all the same, in 18 s instead of 11 s (first_call).
        self.solve = solve
        self._compiled: dict[bool, SolveFunction] = {}
        self.eager_solve = eager_solve
        self.backward_failed = False

    def compiled(self, observation: torch.Tensor) -> torch.Tensor:
        """The compiled solve of the current grad mode, compiled at its first call.

        Calls without gradients (rollouts, a control loop) run code whose wrapper is C++
        (Inductor's ``cpp_wrapper``): the Python wrapper of the compiled Panda solve cost more than
        its kernels, 2.5 ms against 0.96 ms a call at B = 1 (docs/benchmarks.md). Calls with
        gradients keep the Python wrapper, whose backward AOTAutograd pairs with it."""
        inference = not torch.is_grad_enabled()
        function = self._compiled.get(inference)
        if function is None:
            options = INFERENCE_OPTIONS if inference else None
            function = self._compiled[inference] = torch.compile(self.solve, dynamic=False, options=options)
        return function(observation)

    def trainable_parameters(self) -> list[nn.Parameter]:
        return [parameter for parameter in self.parameters if parameter.requires_grad]

    def __call__(self, observation: torch.Tensor) -> torch.Tensor:
        parameters = self.trainable_parameters()
        if not torch.is_grad_enabled() or not (parameters or observation.requires_grad):
            return self.compiled(observation)
        return _CompiledForward.apply(self, observation, *parameters)


class _CompiledForward(torch.autograd.Function):
    """The compiled solve as one autograd node whose backward chooses compiled or eager."""

    @staticmethod
    def forward(ctx, runner: CompiledSolve, observation: torch.Tensor, *parameters: torch.Tensor) -> torch.Tensor:
        inner_observation = observation.detach().requires_grad_(observation.requires_grad)
        with torch.enable_grad():  # the compiled graph of this call, kept for an ordinary backward
            action = runner.compiled(inner_observation)
        ctx.runner, ctx.action, ctx.inner_observation = runner, action, inner_observation
        ctx.save_for_backward(observation)
        return action.detach()

    @staticmethod
    def backward(ctx, grad_action: torch.Tensor):
        runner: CompiledSolve = ctx.runner
        (observation,) = ctx.saved_tensors
        parameters = runner.trainable_parameters()
        wants_observation = ctx.needs_input_grad[1]
        if not torch.is_grad_enabled() and not runner.backward_failed:  # an ordinary backward: compiled
            inputs = [ctx.inner_observation, *parameters] if wants_observation else parameters
            try:
                # retain_graph: the outer graph may be pulled back again (Fisher-vector products).
                gradients = torch.autograd.grad(ctx.action, inputs, grad_action, retain_graph=True, allow_unused=True)
            except RuntimeError as error:
                warnings.warn(f"the compiled backward failed ({error}); differentiating eagerly", stacklevel=2)
                runner.backward_failed = True
            else:
                return _gradients(gradients, wants_observation, len(parameters))
        # create_graph=True (a derivative of this derivative follows): recompute eagerly, so the
        # result is itself differentiable, exactly.
        create_graph = torch.is_grad_enabled()
        with torch.enable_grad():
            inner_observation = observation.detach().requires_grad_(wants_observation)
            action = runner.eager_solve(inner_observation)
            inputs = [inner_observation, *parameters] if wants_observation else parameters
            gradients = torch.autograd.grad(action, inputs, grad_action, create_graph=create_graph, allow_unused=True)
        return _gradients(gradients, wants_observation, len(parameters))


def _gradients(gradients, wants_observation: bool, n_parameters: int) -> tuple:
    """``(runner, observation, *parameters)`` gradients for :meth:`_CompiledForward.backward`."""
    gradients = list(gradients)
    observation_gradient = gradients.pop(0) if wants_observation else None
    assert len(gradients) == n_parameters
    return (None, observation_gradient, *gradients)
