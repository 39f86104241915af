"""Fisher-vector products of a diagonal Gaussian policy, and the conjugate-gradient solver.

For ``pi(a | s) = N(mu_theta(s), diag(sigma^2))`` with a state-independent ``log sigma``, the
Fisher matrix is block diagonal (the Gauss-Newton form of the Gaussian):

    F = [ E_s J_s^T Sigma^{-1} J_s      0  ]      J_s = d mu_theta(s) / d theta
        [            0                 2 I ]      (one 2 for each log sigma_i)

so ``F v`` needs one Jacobian-vector product ``J v`` and one vector-Jacobian product
``J^T w`` of the mean. ``J^T w`` is an ordinary backward pass. ``J v`` is taken either
exactly, by the double-backward trick (a backward pass of a backward pass, Algorithm 3 of the
RMP² paper applied to the parameters), or, for a mean that cannot be differentiated twice (a
``torch.compile``d forward backend), by central finite differences of two forward passes.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import torch

__all__ = ["JVP_MODES", "GaussianFisher", "conjugate_gradient", "flatten", "unflatten_like"]

JVP_MODES = ("auto", "double_backward", "finite_difference")


def flatten(tensors: Sequence[torch.Tensor]) -> torch.Tensor:
    return torch.cat([tensor.reshape(-1) for tensor in tensors])


def unflatten_like(flat: torch.Tensor, like: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    pieces, start = [], 0
    for tensor in like:
        pieces.append(flat[start : start + tensor.numel()].view_as(tensor))
        start += tensor.numel()
    return pieces


def conjugate_gradient(
    matvec: Callable[[torch.Tensor], torch.Tensor], b: torch.Tensor, max_steps: int = 10, residual_tol: float = 1e-10
) -> tuple[torch.Tensor, float]:
    """Approximately solve ``A x = b`` for symmetric positive-definite ``A`` given as ``matvec``.

    Stops early when the residual is below ``residual_tol`` or when round-off makes a curvature
    ``p^T A p`` non-positive (the iterate so far is kept: a descent direction, never a blow-up).

    :return: ``x`` and the final residual norm ``|b - A x|``.
    """
    x = torch.zeros_like(b)
    residual = b.clone()
    direction = b.clone()
    squared = residual @ residual
    for _ in range(max_steps):
        if squared <= residual_tol:
            break
        product = matvec(direction)
        curvature = direction @ product
        if not curvature > 0:  # also catches NaN
            break
        alpha = squared / curvature
        x = x + alpha * direction
        residual = residual - alpha * product
        new_squared = residual @ residual
        direction = residual + (new_squared / squared) * direction
        squared = new_squared
    return x, float(squared.sqrt())


class GaussianFisher:
    """``v -> F v + damping v`` on the flat vector ``[mean parameters..., log_std]``.

    :param mean_function: recomputes the policy mean ``(B, d)`` at the current parameters.
    :param mean_parameters: the parameters the mean depends on.
    :param log_std: the state-independent log standard deviation ``(d,)``.
    :param jvp: ``"double_backward"``, ``"finite_difference"`` or ``"auto"`` (double backward,
        falling back to finite differences with a warning if the mean cannot be differentiated twice).
    :param damping: added multiple of the identity (conditions the CG solve).
    :param finite_difference_step: parameter-space step of the central difference.
    """

    def __init__(
        self,
        mean_function: Callable[[], torch.Tensor],
        mean_parameters: Sequence[torch.nn.Parameter],
        log_std: torch.nn.Parameter,
        jvp: str = "auto",
        damping: float = 0.0,
        finite_difference_step: float = 1e-3,
    ) -> None:
        if jvp not in JVP_MODES:
            raise ValueError(f"jvp must be one of {JVP_MODES}, got {jvp!r}")
        self.mean_function = mean_function
        self.mean_parameters = list(mean_parameters)
        self.log_std = log_std
        self.damping = damping
        self.finite_difference_step = finite_difference_step
        self.mean = mean_function()  # keeps its graph for the J^T w products
        self.inverse_variance = torch.exp(-2.0 * log_std.detach()).expand_as(self.mean) / self.mean.shape[0]
        self.jvp_mode = jvp
        self._transposed = None
        if jvp in ("auto", "double_backward"):
            try:
                self._prepare_double_backward()
            except RuntimeError as error:
                if jvp == "double_backward":
                    raise
                warnings.warn(
                    f"the policy mean cannot be differentiated twice ({error}); Fisher-vector products fall back "
                    "to finite differences",
                    stacklevel=2,
                )
                self.jvp_mode = "finite_difference"
            else:
                self.jvp_mode = "double_backward"

    def _prepare_double_backward(self) -> None:
        # J^T u with u a free variable: differentiating it w.r.t. u gives J v (Algorithm 3).
        self._dummy = torch.zeros_like(self.mean, requires_grad=True)
        transposed = torch.autograd.grad(
            self.mean, self.mean_parameters, grad_outputs=self._dummy, create_graph=True, allow_unused=True
        )
        self._transposed = [
            torch.zeros_like(p) if g is None else g for g, p in zip(transposed, self.mean_parameters, strict=True)
        ]
        if not flatten(self._transposed).requires_grad:
            raise RuntimeError("J^T u does not depend on u")
        # A compiled mean fails only when J^T u itself is differentiated: probe that once here.
        self.jvp_mode = "double_backward"
        size = sum(p.numel() for p in self.mean_parameters)
        self.mean_jvp(torch.ones(size, dtype=self.mean.dtype, device=self.mean.device))

    def mean_jvp(self, vector: torch.Tensor) -> torch.Tensor:
        """``J v`` ``(B, d)`` for a flat mean-parameter vector ``v``."""
        if self.jvp_mode == "double_backward":
            pieces = unflatten_like(vector, self.mean_parameters)
            inner = sum((g * v).sum() for g, v in zip(self._transposed, pieces, strict=True))
            (product,) = torch.autograd.grad(inner, self._dummy, retain_graph=True)
            return product
        return self._finite_difference_jvp(vector)

    def _finite_difference_jvp(self, vector: torch.Tensor) -> torch.Tensor:
        norm = vector.norm()
        if norm == 0:
            return torch.zeros_like(self.mean)
        step = self.finite_difference_step
        direction = unflatten_like(vector / norm, self.mean_parameters)
        originals = [parameter.detach().clone() for parameter in self.mean_parameters]
        # Perturb through .data: the version counters stay put, so the graph of self.mean (which
        # saved these parameters) is still valid once the exact original values are copied back.
        with torch.no_grad():
            for parameter, original, delta in zip(self.mean_parameters, originals, direction, strict=True):
                parameter.data.copy_(original + step * delta)
            plus = self.mean_function()
            for parameter, original, delta in zip(self.mean_parameters, originals, direction, strict=True):
                parameter.data.copy_(original - step * delta)
            minus = self.mean_function()
            for parameter, original in zip(self.mean_parameters, originals, strict=True):
                parameter.data.copy_(original)
        return (plus - minus) * (norm / (2 * step))

    def __call__(self, vector: torch.Tensor) -> torch.Tensor:
        n_mean = vector.numel() - self.log_std.numel()
        mean_part, log_std_part = vector[:n_mean], vector[n_mean:]
        weighted = self.mean_jvp(mean_part) * self.inverse_variance  # Sigma^{-1} J v / B
        pulled = torch.autograd.grad(
            self.mean, self.mean_parameters, grad_outputs=weighted, retain_graph=True, allow_unused=True
        )
        pulled = [torch.zeros_like(p) if g is None else g for g, p in zip(pulled, self.mean_parameters, strict=True)]
        product = torch.cat((flatten(pulled), 2.0 * log_std_part))
        return product + self.damping * vector
