"""Field checks of the task configs: each field finite, in range and of its type, or a ValueError
that names the field and what is allowed."""

from __future__ import annotations

import math
from collections.abc import Callable
from numbers import Integral, Real
from typing import Any

__all__ = ["Rule", "at_least", "boolean", "check_fields", "integer", "number", "one_of", "pair"]

Rule = tuple[Callable[[Any], bool], str]
"""``(predicate, what is allowed)`` of one field."""


def _real(value: Any) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)


def number(low: float = -math.inf, high: float = math.inf, *, low_open: bool = False) -> Rule:
    """A finite real number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    bracket = "(" if low_open else "["
    return (
        lambda v: _real(v) and (v > low if low_open else v >= low) and v <= high,
        f"a finite number in {bracket}{low:g}, {high:g}]",
    )


def at_least(low: float, *, open: bool = False) -> Rule:
    """A finite real number ``>= low`` (``> low`` with ``open``)."""
    return (lambda v: _real(v) and (v > low if open else v >= low), f"a finite number {'>' if open else '>='} {low:g}")


def integer(low: int, high: float = math.inf) -> Rule:
    """An int in ``[low, high]`` (not a bool)."""
    upper = "" if high == math.inf else f" and <= {high:g}"
    return (lambda v: isinstance(v, Integral) and not isinstance(v, bool) and low <= v <= high, f"an int >= {low}{upper}")


def boolean() -> Rule:
    return (lambda v: isinstance(v, bool), "True or False")


def one_of(*allowed: Any) -> Rule:
    return (lambda v: v in allowed, f"one of {allowed}")


def pair(low: float, *, low_open: bool = False) -> Rule:
    """Two finite numbers ``(a, b)`` with ``low <= a <= b`` (``low < a`` with ``low_open``)."""
    return (
        lambda v: (
            isinstance(v, tuple | list)
            and len(v) == 2
            and all(_real(x) for x in v)
            and (v[0] > low if low_open else v[0] >= low)
            and v[0] <= v[1]
        ),
        f"two finite numbers (low, high) with {low:g} {'<' if low_open else '<='} low <= high",
    )


def check_fields(config: Any, rules: dict[str, Rule]) -> None:
    """Raise a ValueError for the first field of ``config`` that breaks its rule."""
    for name, (allowed, expected) in rules.items():
        value = getattr(config, name)
        if not allowed(value):
            raise ValueError(f"{type(config).__name__}.{name} must be {expected}, got {value!r}")
