"""``sb3-rmp2 experiment``: the paper's comparison, configurations × seeds, aggregated over seeds."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rmp2.training import (
    PAPER_RETURNS,
    VARIANT_LABELS,
    TrainConfig,
    evaluation_suite,
    load_run_model,
    plot_extent,
    train_command,
)

__all__ = ["EXPERIMENT", "experiment_command", "experiment_configs", "write_per_seed_csv"]

EXPERIMENT = ["npg-rmp2", "npg-nn", "ppo-rmp2", "ppo-nn"]


def final_training_return(directory: Path) -> float:
    from sb3_rmp2.plots import read_progress

    return float(read_progress(directory)["rollout/ep_rew_mean"][-1])


def write_per_seed_csv(all_summaries: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """One row per run: final training return, training collisions, evaluation, wall time.

    ``all_summaries`` maps a configuration to its runs' ``summary.json`` contents.
    """
    rows = []
    for name, summaries in all_summaries.items():
        for summary in summaries:
            row = dict(
                configuration=name,
                seed=summary["seed"],
                final_training_return=final_training_return(Path(summary["directory"])),
                training_collided_episodes=summary["training_collided_episodes"],
                training_episodes=summary["training_episodes"],
            )
            for variant, result in summary.get("evaluation", {}).items():
                row |= {
                    f"eval_{variant}_return": result["mean_return"],
                    f"eval_{variant}_success": result["success_rate"],
                    f"eval_{variant}_collided": result["collision_rate"],
                    f"eval_{variant}_final_distance": result["final_distance"],
                }
            rows.append(row | {"wall_seconds": summary["wall_seconds"]})
    columns = list(rows[0])
    lines = [",".join(columns)] + [
        ",".join(f"{row[c]:.6g}" if isinstance(row[c], float) else str(row[c]) for c in columns) for row in rows
    ]
    Path(path).write_text("\n".join(lines) + "\n")


def summary_row(config: TrainConfig, summaries: list[dict[str, Any]]) -> dict[str, float]:
    """One configuration over its seeds: medians and quartiles of the final training return,
    collision rates, evaluation medians and rates, wall time."""
    final = np.array([final_training_return(Path(s["directory"])) for s in summaries])
    row = dict(
        seeds=len(summaries),
        final_training_return_median=float(np.median(final)),
        final_training_return_q1=float(np.percentile(final, 25)),
        final_training_return_q3=float(np.percentile(final, 75)),
        training_collided_episode_rate=sum(s["training_collided_episodes"] for s in summaries)
        / max(1, sum(s["training_episodes"] for s in summaries)),
        wall_seconds_per_run=float(np.mean([s["wall_seconds"] for s in summaries])),
    )
    for variant in evaluation_suite(config.env, config.env_kwargs):
        evaluations = [s["evaluation"][variant] for s in summaries]
        row[f"eval_{variant}_return_median"] = float(np.median([e["mean_return"] for e in evaluations]))
        row[f"eval_{variant}_success_rate"] = float(np.mean([e["success_rate"] for e in evaluations]))
        row[f"eval_{variant}_collision_rate"] = float(np.mean([e["collision_rate"] for e in evaluations]))
    return row


def trajectory_panels(config: TrainConfig, all_summaries: dict[str, list[dict[str, Any]]]) -> list:
    """Figure 1 style panels: up to 4 seeds of each NPG policy (or the first two configurations)
    on two tasks of each evaluation distribution."""
    shown = [name for name in ("npg-rmp2", "npg-nn") if name in all_summaries] or list(all_summaries)[:2]
    models = {name: [load_run_model(Path(s["directory"]) / "model.zip") for s in all_summaries[name][:4]] for name in shown}
    panels = []
    for variant, evaluate in evaluation_suite(config.env, config.env_kwargs).items():
        for task in range(2):
            by_policy = {
                f"{name} seed {summary['seed']}": evaluate(
                    model, episodes=1, seed=20_000 + task, keep_trajectories=1
                ).trajectories[0]
                for name in shown
                for summary, model in zip(all_summaries[name], models[name], strict=False)
            }
            panels.append((f"{VARIANT_LABELS.get(variant, variant)}, task {task}", by_policy))
    return panels


def experiment_configs(config: TrainConfig, configurations: list[str]) -> dict[str, TrainConfig]:
    """``config`` for each ``"<algorithm>-<policy>"`` configuration, at that policy's default step size."""
    run_configs = {}
    for configuration in configurations:
        algorithm, policy = configuration.split("-")
        run_configs[configuration] = dataclasses.replace(config, algorithm=algorithm, policy=policy, step_size=None)
    return run_configs


def experiment_command(config: TrainConfig, configurations: list[str] = EXPERIMENT) -> dict[str, Any]:
    """The paper's comparison: RMP2Policy vs the neural net, with NPG and PPO, over the seeds.

    Writes ``summary.json`` / ``summary.csv`` (per configuration, over seeds), ``per_seed.csv``, ``learning_curves.png``
    (Figure 2 style) and ``trajectories.png`` (Figure 1 style: 4 seeds of each NPG policy on two
    tasks of each evaluation: point reach in and out of distribution, the arm's end effector on its
    tasks) under ``--out``.
    """
    from sb3_rmp2.plots import plot_run_learning_curves, plot_trajectories

    out = Path(config.out)
    all_summaries = {
        name: train_command(run_config) for name, run_config in experiment_configs(config, configurations).items()
    }
    table = {name: summary_row(config, summaries) for name, summaries in all_summaries.items()}
    (out / "summary.json").write_text(json.dumps(table, indent=2))
    columns = list(next(iter(table.values())))
    lines = [",".join(["configuration", *columns])]
    lines += [",".join([name, *(f"{row[c]:.6g}" for c in columns)]) for name, row in table.items()]
    (out / "summary.csv").write_text("\n".join(lines) + "\n")
    write_per_seed_csv(all_summaries, out / "per_seed.csv")
    directories = [Path(s["directory"]) for summaries in all_summaries.values() for s in summaries]
    paper = PAPER_RETURNS.get(config.env)
    plot_run_learning_curves(directories, out / "learning_curves.png", paper_values=paper, best_so_far_panel=True)
    panels = trajectory_panels(config, all_summaries)
    if panels:
        plot_trajectories(panels, out / "trajectories.png", plot_extent(config.env, config.env_kwargs))
    print(json.dumps(table, indent=2))
    print(f"wrote {out}/summary.json, summary.csv, per_seed.csv, learning_curves.png, trajectories.png")
    return table
