"""``sb3-rmp2 experiment``: the paper's comparison, configurations × seeds (× grid points) as one
list of runs on a process pool or Ray (:mod:`sb3_rmp2.executors`), aggregated over seeds.

Re-running the same command skips the runs that finished (their ``summary.json`` and settings
are on disk) and resumes the others from their checkpoints; a run whose saved settings differ
from the command's is refused unless ``--resume`` or ``--overwrite`` says what to do with it.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rmp2.executors import RunTask, run_tasks
from sb3_rmp2.per_seed import training_returns, write_per_seed_csv
from sb3_rmp2.run_directory import RunDirectoryError, run_directory
from sb3_rmp2.run_inputs import check_reaching_env
from sb3_rmp2.training import (
    PAPER_RETURNS,
    VARIANT_LABELS,
    TrainConfig,
    algorithm_class,
    evaluation_suite,
    load_run_model,
    plot_extent,
)

__all__ = [
    "EXPERIMENT",
    "PAPER_GRID",
    "ExperimentPlan",
    "experiment_command",
    "experiment_configs",
    "plan_experiment",
    "write_per_seed_csv",
]

EXPERIMENT = ["npg-rmp2", "npg-nn", "ppo-rmp2", "ppo-nn"]
PAPER_GRID = dict(step_size=(0.01, 0.05, 0.1, 0.2), log_std_init=(-1.0, 0.0, 1.0))
"""The neural net's search of the paper (Fig. 2): NPG step size × initial log std {e⁻¹, 1, e}."""
RUN_INDEPENDENT_FIELDS = ("seeds", "workers", "resume", "overwrite", "progress_bar")
"""Settings that do not change what a run computes: a finished run is the same run without them."""

FIELDS_ADDED_LATER = {"task_repeats": 1}
"""Options newer than some saved runs: a ``config.json`` without the key was trained with this value."""


def final_training_return(directory: Path) -> float:
    return training_returns(directory)["final_training_return"]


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


def trajectory_panels(config: TrainConfig, shown: dict[str, list[dict[str, Any]]]) -> list:
    """Figure 1 style panels: up to 4 seeds of each configuration in ``shown`` (label -> its runs'
    summaries) on two tasks of each evaluation distribution."""
    models = {
        name: [load_run_model(Path(summary["directory"]) / "model.zip") for summary in summaries[:4]]
        for name, summaries in shown.items()
    }
    panels = []
    for variant, evaluate in evaluation_suite(config.env, config.env_kwargs).items():
        for task in range(2):
            by_policy = {
                f"{name} seed {summary['seed']}": evaluate(
                    model, episodes=1, seed=20_000 + task, keep_trajectories=1
                ).trajectories[0]
                for name in shown
                for summary, model in zip(shown[name], models[name], strict=False)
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


def paper_grid_configs(config: TrainConfig) -> dict[str, TrainConfig]:
    """The paper's Fig. 2 as configurations: NPG with the RMP² policy (the paper's class) and the
    neural net at every point of :data:`PAPER_GRID`, each in its own folder ``<out>/<label>/``."""
    out = Path(config.out)
    rmp2 = dict(algorithm="npg", policy="rmp2", graph="paper", step_size=None, log_std_init=None)
    run_configs = {"rmp2-paper": dataclasses.replace(config, **rmp2, out=str(out / "rmp2-paper"))}
    for log_std in PAPER_GRID["log_std_init"]:
        for step in PAPER_GRID["step_size"]:
            label = f"nn-step{step:g}-logstd{log_std:g}"
            run_configs[label] = dataclasses.replace(
                config, algorithm="npg", policy="nn", step_size=step, log_std_init=log_std, out=str(out / label)
            )
    return run_configs


def finished_summary(directory: Path, config: TrainConfig, seed: int) -> dict[str, Any] | None:
    """The summary of the run in ``directory`` if it finished with ``config``'s settings; None if it
    is to be trained (absent, unfinished, or replaced by ``--overwrite``).

    :raises RunDirectoryError: the directory holds a run with other settings, and neither
        ``--resume`` (continue it with the new ones) nor ``--overwrite`` was given.
    """
    saved_path, summary_path = directory / "config.json", directory / "summary.json"
    if config.overwrite or not saved_path.exists():
        return None
    saved = json.loads(saved_path.read_text())
    wanted = json.loads(json.dumps(dataclasses.asdict(config) | {"seed": seed}, default=str))
    differing = sorted(
        key
        for key in wanted.keys() | saved.keys()
        if key not in RUN_INDEPENDENT_FIELDS and saved.get(key, FIELDS_ADDED_LATER.get(key)) != wanted.get(key)
    )
    if differing and not config.resume:
        raise RunDirectoryError(
            f"{directory} holds a run with other settings ({', '.join(differing)}): pass --resume to continue it with"
            " these, --overwrite to replace it, or another --out"
        )
    if not differing and summary_path.exists():
        return json.loads(summary_path.read_text())
    return None


@dataclasses.dataclass
class ExperimentPlan:
    """An experiment's configurations (label -> config), the runs to train, and those already finished."""

    config: TrainConfig
    run_configs: dict[str, TrainConfig]
    tasks: list[RunTask]
    finished: dict[tuple[str, int], dict[str, Any]]
    grid: bool


def plan_experiment(config: TrainConfig, configurations: list[str] | None = None) -> ExperimentPlan:
    """Check and list an experiment's runs before anything is written: ``configurations`` (default
    :data:`EXPERIMENT`), or with ``--preset paper-grid`` the paper's grid.

    :raises MissingExtraError: an algorithm's package is missing.
    :raises ValueError: a run's env is no reaching env, or its graph not one of the env's robot.
    :raises RunDirectoryError: a run directory holds a run with other settings.
    """
    # Absolute, so a run writes to the same place whatever the working directory of its worker.
    config = dataclasses.replace(config, out=str(Path(config.out).resolve()))
    grid = config.preset == "paper-grid"
    run_configs = paper_grid_configs(config) if grid else experiment_configs(config, configurations or EXPERIMENT)
    tasks, finished, checked_envs = [], {}, set()
    for label, run_config in run_configs.items():
        algorithm_class(run_config.algorithm)
        env_check = (run_config.env, json.dumps(run_config.env_kwargs, sort_keys=True), run_config.policy, run_config.graph)
        if env_check not in checked_envs:  # each makes the env once
            check_reaching_env(run_config.env, run_config.env_kwargs, run_config.policy, run_config.graph)
            checked_envs.add(env_check)
        # Each run is one task in one process: no pool inside it, no progress bar beside others.
        task_config = dataclasses.replace(
            run_config, resume=not run_config.overwrite, workers=1, progress_bar=config.progress_bar and config.workers == 1
        )
        for seed in run_config.seeds:
            summary = finished_summary(run_directory(run_config.out, run_config.name, seed), run_config, seed)
            if summary is not None:
                finished[label, seed] = summary
            else:
                tasks.append(RunTask(label, task_config, seed))
    return ExperimentPlan(config, run_configs, tasks, finished, grid)


def experiment_command(
    config: TrainConfig | ExperimentPlan,
    configurations: list[str] | None = None,
    executor: str = "process",
    ray_address: str | None = None,
) -> dict[str, Any]:
    """The paper's comparison: RMP2Policy vs the neural net, with NPG and PPO, over the seeds (or,
    with ``--preset paper-grid``, the paper's Fig. 2 grid), on ``executor``.

    Writes ``summary.json`` / ``summary.csv`` (per configuration, over seeds), ``per_seed.csv``, ``learning_curves.png``
    (Figure 2 style: median per iteration, and best so far) and ``trajectories.png`` (Figure 1 style: 4 seeds of
    the RMP² policy and of the (best) neural net on two tasks of each evaluation) under ``--out``.
    """
    from sb3_rmp2.plots import plot_run_learning_curves, plot_trajectories

    plan = config if isinstance(config, ExperimentPlan) else plan_experiment(config, configurations)
    config = plan.config
    out = Path(config.out)
    if plan.finished:
        print(f"{len(plan.finished)} run(s) already finished in {out}: skipped", flush=True)
    summaries = run_tasks(plan.tasks, executor, config.workers, ray_address)
    by_run = plan.finished | {(task.label, task.seed): summary for task, summary in zip(plan.tasks, summaries, strict=True)}
    all_summaries = {
        label: [by_run[label, seed] for seed in run_config.seeds] for label, run_config in plan.run_configs.items()
    }
    table = {name: summary_row(config, summaries) for name, summaries in all_summaries.items()}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(table, indent=2))
    columns = list(next(iter(table.values())))
    lines = [",".join(["configuration", *columns])]
    lines += [",".join([name, *(f"{row[c]:.6g}" for c in columns)]) for name, row in table.items()]
    (out / "summary.csv").write_text("\n".join(lines) + "\n")
    write_per_seed_csv(all_summaries, out / "per_seed.csv")
    if plan.grid:  # one folder per grid point: the curves are labelled with the folder's name
        directories = [Path(run_config.out) for run_config in plan.run_configs.values()]
        nets = [label for label in table if label.startswith("nn-")]
        shown = ["rmp2-paper", max(nets, key=lambda label: table[label]["final_training_return_median"])]
    else:
        directories = [Path(s["directory"]) for summaries in all_summaries.values() for s in summaries]
        shown = [name for name in ("npg-rmp2", "npg-nn") if name in all_summaries] or list(all_summaries)[:2]
    paper = PAPER_RETURNS.get(config.env)
    plot_run_learning_curves(directories, out / "learning_curves.png", paper_values=paper, best_so_far_panel=True)
    panels = trajectory_panels(config, {name: all_summaries[name] for name in shown})
    if panels:
        plot_trajectories(panels, out / "trajectories.png", plot_extent(config.env, config.env_kwargs))
    print(json.dumps(table, indent=2))
    print(f"wrote {out}/summary.json, summary.csv, per_seed.csv, learning_curves.png, trajectories.png")
    return table
