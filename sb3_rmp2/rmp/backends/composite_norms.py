"""Vector norms as sums of squares while the forward backend runs a task map.

Why: torch's fused norm kernels (``torch.linalg.norm``, ``torch.linalg.vector_norm``,
``Tensor.norm``, ``torch.norm``) break when differentiated by ``torch.func.jvp`` inside another
``jvp`` and then by ordinary backward with respect to a parameter ("one of the variables needed
for gradient computation has been modified by an inplace operation", torch 2.13). The forward
backend does exactly that, so under :class:`CompositeNorms` these calls are computed from
elementary ops instead, which every AD mode composes. Matrix norms other than Frobenius pass
through unchanged.

The 2-norm is ``sqrt(max(sum x^2, tiny))``, like :func:`sb3_rmp2.rmp.taskmaps.safe_norm`: equal to
the norm wherever ``|x|^2`` exceeds the dtype's smallest normal number, with a zero (not NaN)
gradient at ``x = 0``, as torch's own norm has.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch.overrides import TorchFunctionMode

__all__ = ["CompositeNorms", "composite_vector_norm"]


def _dims(x: torch.Tensor, dim: Any) -> tuple[int, ...]:
    if dim is None:
        return tuple(range(x.dim()))
    return (dim,) if isinstance(dim, int) else tuple(dim)


def composite_vector_norm(
    x: torch.Tensor, ord: float = 2, dim: Any = None, keepdim: bool = False, dtype: torch.dtype | None = None
) -> torch.Tensor:
    """``torch.linalg.vector_norm`` from elementary ops (``ord``: a number, ``inf`` or ``-inf``)."""
    if dtype is not None:
        x = x.to(dtype)
    dims = _dims(x, dim)
    if ord == 2:
        squared = (x * x).sum(dim=dims, keepdim=keepdim)
        return squared.clamp(min=torch.finfo(x.dtype).tiny).sqrt()
    magnitude = x.abs()
    if ord == math.inf:
        return magnitude.amax(dim=dims, keepdim=keepdim)
    if ord == -math.inf:
        return magnitude.amin(dim=dims, keepdim=keepdim)
    if ord == 0:
        return (magnitude != 0).to(x.dtype).sum(dim=dims, keepdim=keepdim)
    if ord == 1:
        return magnitude.sum(dim=dims, keepdim=keepdim)
    return magnitude.pow(ord).sum(dim=dims, keepdim=keepdim).pow(1.0 / ord)


def _linalg_norm(x, ord=None, dim=None, keepdim=False, *, out=None, dtype=None):
    """``torch.linalg.norm``: vector norms and the Frobenius norm composite, other matrix norms native."""
    vector_case = (dim is None and (ord is None or x.dim() == 1)) or isinstance(dim, int) or len(tuple(dim)) == 1
    if out is None and vector_case:
        return composite_vector_norm(x, 2 if ord is None else ord, dim, keepdim, dtype)
    if out is None and ord in (None, "fro"):
        return composite_vector_norm(x, 2, dim, keepdim, dtype)
    return NotImplemented


def _tensor_norm(x, p="fro", dim=None, keepdim=False, dtype=None, out=None):
    """``Tensor.norm`` / ``torch.norm``: numeric ``p`` and ``"fro"`` composite, ``"nuc"`` native."""
    if out is not None or p == "nuc":
        return NotImplemented
    return composite_vector_norm(x, 2 if p in (None, "fro") else p, dim, keepdim, dtype)


def _vector_norm(x, ord=2, dim=None, keepdim=False, *, dtype=None, out=None):
    if out is not None:
        return NotImplemented
    return composite_vector_norm(x, ord, dim, keepdim, dtype)


_REPLACEMENTS = {
    torch.linalg.norm: _linalg_norm,
    torch.linalg.vector_norm: _vector_norm,
    torch.Tensor.norm: _tensor_norm,
    torch.norm: _tensor_norm,
}


class CompositeNorms(TorchFunctionMode):
    """While active, the norm functions above are computed by :func:`composite_vector_norm`."""

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        replacement = _REPLACEMENTS.get(func)
        if replacement is not None:
            result = replacement(*args, **kwargs)
            if result is not NotImplemented:
                return result
        return func(*args, **kwargs)
