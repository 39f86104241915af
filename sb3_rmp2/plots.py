"""Plots of training logs and trajectories (matplotlib, imported lazily, Agg backend)."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from sb3_rmp2.evaluation import Trajectory

__all__ = ["plot_learning_curves", "plot_trajectories", "read_progress"]

COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def read_progress(run_directory: Path) -> dict[str, np.ndarray]:
    """Every ``progress*.csv`` of a run (a resumed run writes one per segment), concatenated and
    sorted by ``time/total_timesteps``; empty cells become NaN."""
    rows: list[dict[str, str]] = []
    for path in sorted(Path(run_directory).glob("progress*.csv")):
        with open(path, newline="") as handle:
            rows.extend(csv.DictReader(handle))
    if not rows:
        raise FileNotFoundError(f"no progress*.csv in {run_directory}")
    columns = sorted({key for row in rows for key in row})

    def number(text: str | None) -> float:
        try:
            return float(text)
        except (TypeError, ValueError):
            return float("nan")

    table = {column: np.array([number(row.get(column)) for row in rows]) for column in columns}
    order = np.argsort(table["time/total_timesteps"], kind="stable")
    return {column: values[order] for column, values in table.items()}


def plot_learning_curves(
    runs: Mapping[str, Sequence[dict[str, np.ndarray]]],
    path: Path,
    metric: str = "rollout/ep_rew_mean",
    title: str = "",
    paper_values: Mapping[str, float] | None = None,
) -> None:
    """Figure 2 style: per configuration, the median over seeds of ``metric`` per iteration with the
    first-to-third quartile shaded. ``runs`` maps a label to the progress tables of its seeds."""
    plt = _pyplot()
    figure, axis = plt.subplots(figsize=(6.5, 4))
    for index, (label, tables) in enumerate(runs.items()):
        color = COLORS[index % len(COLORS)]
        curves = [table[metric] for table in tables if metric in table]
        if not curves:
            continue
        length = min(len(curve) for curve in curves)
        stacked = np.stack([curve[:length] for curve in curves])
        iterations = np.arange(1, length + 1)
        low, median, high = np.nanpercentile(stacked, [25, 50, 75], axis=0)
        axis.plot(iterations, median, color=color, label=f"{label} ({len(curves)} seeds)")
        axis.fill_between(iterations, low, high, color=color, alpha=0.25)
        if paper_values and label in paper_values:
            axis.axhline(paper_values[label], color=color, linestyle=":", linewidth=1)
    axis.set_xlabel("iteration")
    axis.set_ylabel(metric)
    axis.set_title(title)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def plot_trajectories(
    panels: Sequence[tuple[str, Mapping[str, Sequence[Trajectory]]]], path: Path, extent: float = 10.0
) -> None:
    """Figure 1 style: one panel per task; in each, the obstacles, goal and start of the task and
    one path per policy and seed. ``panels`` is ``[(title, {policy label: [trajectory per seed]})]``;
    all trajectories of a panel share its task. Panels show ``[-extent, extent]^2``."""
    plt = _pyplot()
    figure, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.8), squeeze=False)
    for axis, (title, by_policy) in zip(axes[0], panels, strict=True):
        first = next(iter(by_policy.values()))[0]
        for center, radius in zip(first.centers, first.radii, strict=True):
            if radius > 0:
                axis.add_patch(plt.Circle(center, radius, color="0.75"))
        for policy_index, (label, trajectories) in enumerate(by_policy.items()):
            color = COLORS[policy_index % len(COLORS)]
            for index, trajectory in enumerate(trajectories):
                axis.plot(*trajectory.positions.T, color=color, linewidth=1.2, label=label if index == 0 else None)
        axis.plot(*first.positions[0], "ko", markersize=4)
        axis.plot(*first.goal, "*", color="tab:green", markersize=12)
        axis.set_title(title, fontsize=9)
        axis.set_aspect("equal")
        axis.set_xlim(-extent, extent)
        axis.set_ylim(-extent, extent)
    axes[0][0].legend(fontsize=7, loc="lower left")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
