"""Pieces shared by the batched reaching tasks (point reach and the planar arm).

Each task keeps its state in a dataclass of arrays with a leading dimension N (``Tasks``,
``ArmTasks``) holding at least ``centers (N, K, 2)`` and ``radii (N, K)``; the functions here
check actions, apply reset options, flatten observations and report a step.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from envs.spec import PLACEHOLDER_RADIUS

__all__ = ["TaskRows", "Transition", "apply_reset_options", "check_actions", "observe"]


class TaskRows:
    """Mixin of the task dataclasses, whose every field is an array with a leading dimension N."""

    def set_row(self, index: int, other: TaskRows) -> None:
        """Copy robot 0 of ``other`` (a batch of one) into row ``index``."""
        for field in fields(self):
            getattr(self, field.name)[index] = getattr(other, field.name)[0]


@dataclass
class Transition:
    """What one control step gave N robots: each field ``(N,)``."""

    reward: np.ndarray
    terminated: np.ndarray
    collision: np.ndarray
    distance_to_goal: np.ndarray
    is_success: np.ndarray

    def info(self, index: int) -> dict[str, Any]:
        """Robot ``index``'s ``info`` dict: ``collision``, ``distance_to_goal``, ``is_success``.

        (The vector envs build all N at once from ``tolist()``, which is faster than N calls.)
        """
        return {
            "collision": bool(self.collision[index]),
            "distance_to_goal": float(self.distance_to_goal[index]),
            "is_success": bool(self.is_success[index]),
        }


def check_actions(action: object, n: int | None, width: int = 2) -> np.ndarray:
    """Validate actions: ``(width,)`` for a single env (``n=None``) or ``(n, width)``, all finite.

    :return: ``(N, width)`` float64.
    """
    expected = (width,) if n is None else (n, width)
    try:
        array = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"action must be numbers of shape {expected}, got {action!r}") from error
    if array.shape != expected:
        raise ValueError(f"action must have shape {expected}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite, got {array.tolist()}")
    return array.reshape(-1, width)


def apply_reset_options(tasks, options: dict, widths: dict[str, int], max_obstacles: int) -> None:
    """Fix parts of robot 0's task from ``reset(options=...)``.

    :param tasks: a task batch; each name of ``widths`` is one of its ``(N, width)`` fields.
    :param options: ``{name: width numbers}`` for names in ``widths``, and ``obstacles``: at most
        ``max_obstacles`` rows of (centre x, centre y, radius), replacing every slot.
    """
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict, got {type(options).__name__}")
    allowed = [*widths, "obstacles"]
    unknown = set(options) - set(allowed)
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)}; expected some of {allowed}")
    for name, width in widths.items():
        if name in options:
            value = np.asarray(options[name], dtype=np.float64)
            if value.shape != (width,) or not np.isfinite(value).all():
                raise ValueError(f"reset option {name!r} must be {width} finite numbers, got {options[name]!r}")
            getattr(tasks, name)[0] = value
    if "obstacles" in options:
        obstacles = np.asarray(options["obstacles"], dtype=np.float64)
        valid = obstacles.ndim == 2 and obstacles.shape[1] == 3 and len(obstacles) <= max_obstacles
        if not valid or not np.isfinite(obstacles).all():
            raise ValueError(
                f"reset option 'obstacles' must be at most {max_obstacles} finite rows "
                f"(centre x, centre y, radius), got {options['obstacles']!r}"
            )
        tasks.centers[0] = 0.0
        tasks.radii[0] = PLACEHOLDER_RADIUS
        tasks.centers[0, : len(obstacles)] = obstacles[:, :2]
        tasks.radii[0, : len(obstacles)] = obstacles[:, 2]


def observe(state: tuple[np.ndarray, ...], centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Flat float32 observations ``(N, size)``: the state fields ``(N, ·)`` in order, then
    ``(centre x, centre y, radius)`` per obstacle slot from ``centers (N, K, 2)``, ``radii (N, K)``."""
    obstacles = np.concatenate((centers, radii[..., None]), axis=2).reshape(len(radii), -1)
    return np.concatenate((*state, obstacles), axis=1).astype(np.float32)
