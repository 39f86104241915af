"""Plots of training logs and trajectories (matplotlib, imported lazily, Agg backend).

Each ``*_figure`` function returns the matplotlib ``Figure`` (tests read its titles, labels and
legends); each ``plot_*`` function draws one and saves it.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from sb3_rmp2.evaluation import Trajectory

__all__ = [
    "learning_curve_figure",
    "plot_learning_curves",
    "plot_run_learning_curves",
    "plot_run_metrics",
    "plot_trajectories",
    "read_progress",
    "run_curves",
    "trajectory_figure",
]

COLORS = [
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
    "navy",
    "gold",
]
SEED_LINESTYLES = ["-", "--", ":", "-."]
RETURN_METRIC = "rollout/ep_rew_mean"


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


def run_curves(directories: Sequence[Path]) -> tuple[dict[str, list[dict[str, np.ndarray]]], dict]:
    """The progress tables of train.py runs grouped by configuration (``"npg-rmp2"``), and the
    settings the plot's labels need (env id, envs and steps per iteration) from their config.json.

    A directory is a run (it holds ``config.json``) or a folder of runs (``*/config.json``); with
    several folders of runs, each label starts with its folder's name.
    """
    runs: dict[str, list[dict[str, np.ndarray]]] = {}
    settings: dict = {}
    for directory in directories:
        directory = Path(directory)
        found = (
            [directory] if (directory / "config.json").exists() else sorted(p.parent for p in directory.glob("*/config.json"))
        )
        if not found:
            raise FileNotFoundError(f"{directory} holds no run (no config.json in it or in its subfolders)")
        for run in found:
            config = json.loads((run / "config.json").read_text())
            label = f"{config['algorithm']}-{config['policy']}"
            if len(directories) > 1 and run != directory:  # several folders of runs: keep them apart
                label = f"{directory.name}: {label}"
            runs.setdefault(label, []).append(read_progress(run))
            settings = settings or config
    return runs, settings


def _draw_curves(axis, runs, metric: str, paper_values, best_so_far: bool = False) -> list:
    """Median over seeds per configuration (quartiles shaded) on ``axis``; return the legend handles."""
    from matplotlib.patches import Patch

    handles = []
    for index, (label, tables) in enumerate(runs.items()):
        color = COLORS[index] if len(runs) <= len(COLORS) else _pyplot().get_cmap("tab20")(index % 20)  # a grid: 13+
        curves = [table[metric] for table in tables if metric in table]
        if not curves:
            continue
        length = min(len(curve) for curve in curves)
        stacked = np.stack([curve[:length] for curve in curves])
        if best_so_far:  # the best policy up to each iteration (paper Fig. 2b)
            stacked = np.fmax.accumulate(stacked, axis=1)
        iterations = np.arange(1, length + 1)
        low, median, high = np.nanpercentile(stacked, [25, 50, 75], axis=0)
        seeds = f"median of {len(curves)} seeds" if len(curves) > 1 else "1 seed"
        (line,) = axis.plot(iterations, median, color=color, label=f"{label} ({seeds})")
        handles.append(line)
        if len(curves) > 1:
            axis.fill_between(iterations, low, high, color=color, alpha=0.25)
        if paper_values and label in paper_values:
            handles.append(
                axis.axhline(
                    paper_values[label], color=color, linestyle=":", linewidth=1, label=f"{label}: paper, 500 iterations"
                )
            )
    if any(len(tables) > 1 for tables in runs.values()):
        handles.append(Patch(color="0.5", alpha=0.25, label="first to third quartile over seeds"))
    return handles


def learning_curve_figure(
    runs: Mapping[str, Sequence[dict[str, np.ndarray]]],
    title: str,
    steps_per_iteration: str = "",
    paper_values: Mapping[str, float] | None = None,
    metric: str = RETURN_METRIC,
    best_so_far_panel: bool = False,
):
    """Figure 2 style: per configuration, the median over seeds of ``metric`` per iteration with the
    first-to-third quartile shaded (``runs`` maps a label to the progress tables of its seeds);
    with ``best_so_far_panel``, a second panel with the best value up to each iteration (Fig. 2b)."""
    plt = _pyplot()
    panels = 2 if best_so_far_panel else 1
    figure, axes = plt.subplots(1, panels, figsize=(6.5 * panels, 4), squeeze=False)
    for axis, best in zip(axes[0], (False, True)[:panels], strict=True):
        handles = _draw_curves(axis, runs, metric, paper_values, best_so_far=best)
        axis.set_xlabel(f"iteration{f' ({steps_per_iteration})' if steps_per_iteration else ''}")
        label = "mean training episode return" if metric == RETURN_METRIC else metric
        axis.set_ylabel(f"best {label} so far" if best else label)
        axis.set_title(f"{title} (best so far)" if best else title)
        axis.legend(handles=handles, fontsize=7 if len(handles) > 8 else 8)
    figure.tight_layout()
    return figure


def plot_learning_curves(
    runs: Mapping[str, Sequence[dict[str, np.ndarray]]],
    path: Path,
    title: str = "training return per iteration",
    steps_per_iteration: str = "",
    paper_values: Mapping[str, float] | None = None,
    metric: str = RETURN_METRIC,
    best_so_far_panel: bool = False,
) -> None:
    """:func:`learning_curve_figure`, saved to ``path``."""
    figure = learning_curve_figure(runs, title, steps_per_iteration, paper_values, metric, best_so_far_panel)
    figure.savefig(path, dpi=120)
    _pyplot().close(figure)


def plot_run_learning_curves(
    directories: Sequence[Path],
    path: Path,
    paper_values: Mapping[str, float] | None = None,
    best_so_far_panel: bool = False,
) -> None:
    """The learning curves of train.py runs (see :func:`run_curves`), labelled from their settings:
    what ``train`` writes beside a run and what ``plot`` and ``experiment`` write look the same."""
    runs, config = run_curves(directories)
    env = str(config.get("env", "")).split("/")[-1]
    steps = f"{config['n_envs']} envs × {config['n_steps']} steps each" if "n_envs" in config else ""
    title = f"{env}: training return per iteration"
    plot_learning_curves(runs, path, title, steps, paper_values, best_so_far_panel=best_so_far_panel)


METRIC_LABELS = {
    "rollout/ep_rew_mean": "training return",
    "rollout/success_rate": "training success rate",
    "train/kl": "KL of the step",
    "train/gradient_snr": "policy-gradient SNR",
    "train/explained_variance": "value fit: explained variance",
    "train/std": "action std (normalised units)",
    "train/surrogate_improvement": "surrogate improvement",
}


def plot_run_metrics(directories: Sequence[Path], metrics: Sequence[str], path: Path) -> None:
    """One panel per logged metric (``train/kl``, ...): median over seeds per configuration,
    quartiles shaded, as :func:`plot_run_learning_curves` draws the return."""
    plt = _pyplot()
    runs, config = run_curves(directories)
    columns = min(3, len(metrics))
    rows = -(-len(metrics) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4.6 * columns, 3.4 * rows), squeeze=False)
    legend_handles: list = []
    for axis, metric in zip(axes.flat, metrics, strict=False):
        handles = _draw_curves(axis, runs, metric, paper_values=None)
        legend_handles = legend_handles or handles  # the first panel whose metric any run logged
        axis.set_title(METRIC_LABELS.get(metric, metric), fontsize=9)
        axis.set_xlabel("iteration")
        axis.set_ylabel(metric, fontsize=8)
        if metric in ("train/kl", "train/gradient_snr", "train/std"):
            axis.set_yscale("log")
    for axis in list(axes.flat)[len(metrics) :]:
        axis.set_visible(False)
    axes.flat[0].legend(handles=legend_handles, fontsize=7)
    env = str(config.get("env", "")).split("/")[-1]
    figure.suptitle(f"{env}: training diagnostics per iteration (median over seeds, quartiles shaded)", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def trajectory_figure(panels: Sequence[tuple[str, Mapping[str, Trajectory]]], extent: float = 10.0):
    """Figure 1 style: one panel per task; in each, the obstacles, goal and start of the task and
    one path per policy and seed. ``panels`` is ``[(title, {"<policy> seed <k>": trajectory})]``;
    all trajectories of a panel share its task. Colour = policy (the label up to " seed"), line
    style = seed. Panels show ``[-extent, extent]^2`` metres."""
    plt = _pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    figure, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 4.4), squeeze=False)
    policies: list[str] = []
    handles: dict[str, object] = {}
    for axis, (title, by_label) in zip(axes[0], panels, strict=True):
        first = next(iter(by_label.values()))
        for center, radius in zip(first.centers, first.radii, strict=True):
            if radius > 0:
                axis.add_patch(plt.Circle(center, radius, color="0.75"))
        seeds_seen: dict[str, int] = {}
        for label, trajectory in by_label.items():
            policy = label.split(" seed")[0]
            if policy not in policies:
                policies.append(policy)
            color = COLORS[policies.index(policy) % len(COLORS)]
            style = SEED_LINESTYLES[seeds_seen.get(policy, 0) % len(SEED_LINESTYLES)]
            seeds_seen[policy] = seeds_seen.get(policy, 0) + 1
            (line,) = axis.plot(*trajectory.positions.T, color=color, linestyle=style, linewidth=1.2, label=label)
            handles.setdefault(label, line)
        axis.plot(*first.positions[0], "ko", markersize=4)
        axis.plot(*first.goal, "*", color="tab:green", markersize=12)
        axis.set_title(title, fontsize=9)
        axis.set_aspect("equal")
        axis.set_xlim(-extent, extent)
        axis.set_ylim(-extent, extent)
        axis.set_xlabel("x (m)")
        axis.set_ylabel("y (m)")
    marks = [
        Line2D([], [], marker="o", color="k", linestyle="none", markersize=4, label="start"),
        Line2D([], [], marker="*", color="tab:green", linestyle="none", markersize=10, label="goal"),
        Patch(color="0.75", label="obstacle"),
    ]
    legend_handles = [*marks, *handles.values()]
    figure.legend(handles=legend_handles, loc="lower center", ncol=min(len(legend_handles), 5), fontsize=7)
    figure.tight_layout(rect=(0, 0.06 + 0.04 * (len(legend_handles) // 6), 1, 1))
    return figure


def plot_trajectories(panels: Sequence[tuple[str, Mapping[str, Trajectory]]], path: Path, extent: float = 10.0) -> None:
    """:func:`trajectory_figure`, saved to ``path``."""
    figure = trajectory_figure(panels, extent)
    figure.savefig(path, dpi=120)
    _pyplot().close(figure)
