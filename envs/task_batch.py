"""Pieces shared by the batched reaching tasks (point reach and the planar arm).

Each task keeps its state in a dataclass of arrays with a leading dimension N (``Tasks``,
``ArmTasks``) holding at least ``centers (N, K, 2)`` and ``radii (N, K)``; the functions here
check actions, apply reset options, flatten observations and report a step.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .spec import PLACEHOLDER_RADIUS

__all__ = ["TaskRows", "Transition", "apply_reset_options", "check_actions", "observe", "refuse_horizon"]


class TaskRows:
    """Mixin of the task dataclasses, whose every field is an array with a leading dimension N."""

    def set_row(self, index: int, other: TaskRows) -> None:
        """Copy robot 0 of ``other`` (a batch of one) into row ``index``."""
        for field in fields(self):
            getattr(self, field.name)[index] = getattr(other, field.name)[0]

    def row(self, index: int) -> TaskRows:
        """Robot ``index``'s task as a batch of one (a copy)."""
        return type(self)(**{field.name: getattr(self, field.name)[index : index + 1].copy() for field in fields(self)})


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


def refuse_horizon(overrides: dict[str, Any]) -> None:
    """A single (Gymnasium) env does not truncate itself: ``gym.make``'s TimeLimit does, after the
    registered ``max_episode_steps``. So ``horizon`` would be ignored there, and is refused."""
    if "horizon" in overrides:
        raise ValueError(
            f"horizon={overrides['horizon']!r} is not an argument of the Gymnasium env (episodes end at gym.make's "
            f"max_episode_steps): use gym.make(env_id, max_episode_steps={overrides['horizon']!r})"
        )


def check_actions(action: object, n: int | None, width: int = 2) -> np.ndarray:
    """Validate actions: real numbers (ints or floats, not bools, complex, strings or objects) of
    shape ``(width,)`` for a single env (``n=None``) or ``(n, width)``, all finite.

    :return: ``(N, width)`` float64.
    """
    expected = (width,) if n is None else (n, width)
    array = np.asarray(action)
    if array.dtype == np.bool_ or not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
        raise ValueError(f"action must be real numbers (an int or float array) of shape {expected}, got {action!r}")
    if array.shape != expected:
        raise ValueError(f"action must have shape {expected}, got {array.shape}")
    array = array.astype(np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite, got {array.tolist()}")
    return array.reshape(-1, width)


def _option_numbers(name: str, value: object, shape: str) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype == np.bool_ or not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
        raise ValueError(f"reset option {name!r} must be {shape} real numbers, got {value!r}")
    return array.astype(np.float64)


def apply_reset_options(
    tasks, options: dict, widths: dict[str, int], max_obstacles: int, bounds: dict[str, tuple[float, float]]
) -> None:
    """Fix parts of robot 0's task from ``reset(options=...)``, refusing values outside the
    observation box.

    :param tasks: a task batch; each name of ``widths`` is one of its ``(N, width)`` fields.
    :param options: ``{name: width numbers}`` for names in ``widths``, and ``obstacles``: at most
        ``max_obstacles`` rows of (centre x, centre y, radius), replacing every slot; ``[]`` or an
        empty ``(0, 3)`` array: no obstacles.
    :param bounds: ``(low, high)`` of each name of ``widths``, of ``"center"`` (each coordinate)
        and of ``"radius"`` (whose low bound is exclusive: a radius must be positive).
    """
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict, got {type(options).__name__}")
    allowed = [*widths, "obstacles"]
    unknown = set(options) - set(allowed)
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)}; expected some of {allowed}")
    values = {}
    for name, width in widths.items():
        if name in options:
            value = _option_numbers(name, options[name], f"{width}")
            low, high = bounds[name]
            if value.shape != (width,) or not np.isfinite(value).all() or (value < low).any() or (value > high).any():
                raise ValueError(
                    f"reset option {name!r} must be {width} finite numbers in [{low:g}, {high:g}] (the observation box), "
                    f"got {options[name]!r}"
                )
            values[name] = value
    if "obstacles" in options:
        obstacles = _option_numbers("obstacles", options["obstacles"], f"(k <= {max_obstacles}, 3)")
        if obstacles.size == 0:
            obstacles = obstacles.reshape(0, 3)
        (center_low, center_high), (radius_low, radius_high) = bounds["center"], bounds["radius"]
        valid = (
            obstacles.ndim == 2
            and obstacles.shape[1] == 3
            and len(obstacles) <= max_obstacles
            and np.isfinite(obstacles).all()
            and ((obstacles[:, :2] >= center_low) & (obstacles[:, :2] <= center_high)).all()
            and ((obstacles[:, 2] > radius_low) & (obstacles[:, 2] <= radius_high)).all()
        )
        if not valid:
            raise ValueError(
                f"reset option 'obstacles' must be at most {max_obstacles} finite rows (centre x, centre y, radius) "
                f"with centres in [{center_low:g}, {center_high:g}] and radii in ({radius_low:g}, {radius_high:g}], "
                f"got {options['obstacles']!r}"
            )
        values["obstacles"] = obstacles
    for name in widths:  # nothing is changed before every option has been checked
        if name in values:
            getattr(tasks, name)[0] = values[name]
    if "obstacles" in values:
        obstacles = values["obstacles"]
        tasks.centers[0] = 0.0
        tasks.radii[0] = PLACEHOLDER_RADIUS
        tasks.centers[0, : len(obstacles)] = obstacles[:, :2]
        tasks.radii[0, : len(obstacles)] = obstacles[:, 2]


def observe(state: tuple[np.ndarray, ...], centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Flat float32 observations ``(N, size)``: the state fields ``(N, ·)`` in order, then
    ``(centre x, centre y, radius)`` per obstacle slot from ``centers (N, K, 2)``, ``radii (N, K)``."""
    obstacles = np.concatenate((centers, radii[..., None]), axis=2).reshape(len(radii), -1)
    return np.concatenate((*state, obstacles), axis=1).astype(np.float32)
