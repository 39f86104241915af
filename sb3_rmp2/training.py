"""One training run of the command line: train a seed (or resume it), save, evaluate, report.

:func:`train_command` trains a config's seeds, each through :func:`train_run`, which writes
``<out>/<algorithm>-<policy>-seed<k>/`` (docs/training.md lists its files). The run's parts are
modules of their own: its configuration and presets (:mod:`sb3_rmp2.run_config`), what it is made
of (:mod:`sb3_rmp2.run_factories`), its evaluation (:mod:`sb3_rmp2.run_evaluation`) and saved runs
read back (:mod:`sb3_rmp2.saved_runs`); their names are importable from here too.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from sb3_rmp2.per_seed import saved_summaries, write_per_seed_csv
from sb3_rmp2.process_memory import release_free_memory
from sb3_rmp2.run_config import (
    ALGORITHMS,
    DEFAULTS,
    PAPER_LEARNED_PRESET,
    PAPER_PRESET,
    POLICIES,
    PRESETS,
    RLFAMILY_NPG,
    MissingExtraError,
    TrainConfig,
    json_object,
)
from sb3_rmp2.run_directory import (
    check_run_directory,
    keep_logged_iterations_up_to,
    load_checkpoint,
    load_checkpoint_state,
    prepare_run_directory,
    run_directory,
)
from sb3_rmp2.run_evaluation import (
    VARIANT_LABELS,
    evaluate_and_plot,
    evaluation_suite,
    evaluation_tasks,
    format_evaluation,
    plot_extent,
)
from sb3_rmp2.run_factories import algorithm_class, make_env, make_logger, make_model
from sb3_rmp2.run_inputs import check_reaching_env
from sb3_rmp2.saved_runs import load_run_model, saved_run_config, saved_run_env, saved_run_evaluation_suite

__all__ = [
    "ALGORITHMS",
    "PAPER_LEARNED_PRESET",
    "PAPER_PRESET",
    "PAPER_RETURNS",
    "POLICIES",
    "PRESETS",
    "RLFAMILY_NPG",
    "VARIANT_LABELS",
    "MissingExtraError",
    "TrainConfig",
    "algorithm_class",
    "check_can_train",
    "evaluate_and_plot",
    "evaluation_suite",
    "evaluation_tasks",
    "format_evaluation",
    "json_object",
    "load_run_model",
    "make_env",
    "make_logger",
    "make_model",
    "plot_extent",
    "print_summaries",
    "saved_run_config",
    "saved_run_env",
    "saved_run_evaluation_suite",
    "train_command",
    "train_run",
]

_PAPER_POINT_REACH = {"npg-rmp2": -37.90, "npg-nn": -1187.66}
PAPER_RETURNS = {"sb3_rmp2/PointReach-v0": _PAPER_POINT_REACH, "sb3_rmp2/PointReachOOD-v0": _PAPER_POINT_REACH}
"""The paper's final training returns (Sec. 4, after 500 iterations), by the env they were trained on."""


def train_run(config: TrainConfig, seed: int) -> dict[str, Any]:
    """Train one seed (or resume it), save, evaluate and plot; return a summary."""
    import torch

    if config.workers > 1:
        torch.set_num_threads(1)
    directory = run_directory(config.out, config.name, seed)
    checkpoint = prepare_run_directory(directory, config.resume, config.overwrite)
    resumed_state = load_checkpoint_state(checkpoint) if checkpoint is not None else {}
    if checkpoint is not None:
        # Before the env opens new monitor files: drop what was logged after the checkpoint.
        keep_logged_iterations_up_to(directory, resumed_state)
    env = make_env(config, seed, monitor_directory=directory)
    # Closed whatever happens: a PyBullet env holds a physics server per robot, and runs that
    # share a process (--workers 1, or a pool worker's next seed) piled them up (docs/results.md, the Panda).
    try:
        return _train_and_evaluate(config, seed, env, directory, checkpoint, resumed_state)
    finally:
        env.close()
        # Runs that share a process would otherwise keep the freed heap pages of this one.
        gc.collect()
        release_free_memory()


def _train_and_evaluate(
    config: TrainConfig, seed: int, env, directory: Path, checkpoint: Path | None, resumed_state: dict[str, Any]
) -> dict[str, Any]:
    """The body of :func:`train_run` on an open ``env``: build or resume the model, learn, save, evaluate."""
    from sb3_rmp2.callbacks import (
        AtomicCheckpointCallback,
        CollisionStatsCallback,
        EvaluationHistoryCallback,
        atomic_save,
        atomic_write_json,
    )

    if checkpoint is not None:
        from sb3_rmp2.resume_state import STATE_FILE, restore_resume_state

        model = load_checkpoint(algorithm_class(config.algorithm), checkpoint, env, config.device)
        model.set_logger(make_logger(directory))
        restore_resume_state(model, directory / STATE_FILE)  # where it can: the run continues exactly
    else:
        model = make_model(config, seed, env, directory)
    atomic_write_json(dataclasses.asdict(config) | {"seed": seed}, directory / "config.json")
    link_for_rl_zoo(config, seed, directory)
    collisions = CollisionStatsCallback(resumed_state.get("training_totals"))
    checkpoints = AtomicCheckpointCallback(directory, every=config.checkpoint_every, training_totals=collisions.totals)
    callbacks = [collisions, checkpoints]
    suite = evaluation_suite(config.env, config.env_kwargs)
    if suite and config.eval_every > 0:
        callbacks.append(
            EvaluationHistoryCallback(
                next(iter(suite.values())),
                directory / "evaluations.npz",
                config.eval_every,
                min(config.eval_episodes, HISTORY_EPISODES),
                config.eval_seed,
            )
        )
    remaining = config.total_timesteps - (0 if checkpoint is None else model.num_timesteps)
    start = time.perf_counter()
    try:
        if remaining > 0:
            model.learn(
                remaining,
                callback=callbacks,
                reset_num_timesteps=checkpoint is None,
                progress_bar=config.progress_bar and config.workers == 1,
            )
    except KeyboardInterrupt:
        path = checkpoints.save()
        print(f"interrupted: saved {path} at {model.num_timesteps} timesteps; continue with --resume", flush=True)
        raise SystemExit(130) from None
    wall = time.perf_counter() - start
    if remaining > 0:  # (a resumed run that had finished trained nothing: its checkpoint stands)
        checkpoints.save()
    atomic_save(model, directory / "model.zip")
    summary: dict[str, Any] = dict(
        name=config.name,
        seed=seed,
        directory=str(directory),
        timesteps=model.num_timesteps,
        iterations=model.num_timesteps // (config.n_envs * config.n_steps),
        wall_seconds=wall,
        training_collided_episodes=collisions.total_collided_episodes,
        training_episodes=collisions.total_episodes,
        compile_seconds=getattr(model.policy.action_net, "compile_seconds", None),
    )
    if evaluation_suite(config.env, config.env_kwargs):
        summary["evaluation"] = evaluate_and_plot(model, config, directory, seed)
    atomic_write_json(summary, directory / "summary.json")
    return summary


HISTORY_EPISODES = 20
"""Episodes of each evaluation during training (``evaluations.npz``); the final one has ``--eval-episodes``."""


def link_for_rl_zoo(config: TrainConfig, seed: int, directory: Path) -> None:
    """Make the run visible to RL Zoo's plot scripts, which look for ``<folder>/<algo>/<env>_<k>/``:
    ``<out>/zoo/<policy>/<algorithm>/<env id with - for />_<seed>`` is a link to the run, so
    ``python -m rl_zoo3.plots.all_plots -a npg -e PointReach-v0 -f <out>/zoo/rmp2 <out>/zoo/nn``
    compares the policies (and ``plot_train`` reads the monitors)."""
    link = Path(config.out) / "zoo" / config.policy / config.algorithm / f"{config.env.replace('/', '-')}_{seed}"
    target = Path("..", "..", "..", directory.name)  # relative: the folder can move
    if link.is_symlink() and Path(os.readlink(link)) == target:
        return
    link.parent.mkdir(parents=True, exist_ok=True)
    if link.is_symlink():
        link.unlink()
    try:
        link.symlink_to(target, target_is_directory=True)
    except OSError as error:  # e.g. a file system without links: the run itself is unaffected
        warnings.warn(f"could not link {link} to the run for RL Zoo's plots ({error})", stacklevel=2)


# --- reports ------------------------------------------------------------------------------------
EVALUATION_LEGEND = (
    "  (deterministic policy on tasks unseen in training; return: episode sum of -distance to the goal"
    " and collision penalties, higher is better; success: ends within the goal tolerance; collided:"
    " episodes with any contact)"
)


def print_summaries(config: TrainConfig, summaries: list[dict[str, Any]]) -> None:
    for summary in summaries:
        print(
            f"{summary['name']} seed {summary['seed']}: {summary['iterations']} iterations"
            f" ({summary['timesteps']} env steps) in {summary['wall_seconds']:.0f} s"
        )
        if summary.get("compile_seconds") is not None:
            print(f"  first compiled call of the RMP² solve: {summary['compile_seconds']:.1f} s")
        if summary.get("evaluation"):
            print(format_evaluation(summary["evaluation"]))
        written = "model.zip, checkpoint.zip, progress.csv" + (", evaluation.json, *.png" if summary.get("evaluation") else "")
        print(f"  wrote {summary['directory']}/ ({written})")
    if any(summary.get("evaluation") for summary in summaries):
        print(EVALUATION_LEGEND)
    if config.preset is None and config.iterations == DEFAULTS["iterations"] and config.timesteps is None:
        print(
            f"This was the short default run ({config.iterations} iterations); the paper's run is"
            " `--preset paper` (500 iterations; paper's final training return -37.90 for npg-rmp2)."
        )


# --- the command --------------------------------------------------------------------------------------
def check_can_train(config: TrainConfig) -> None:
    """Raise before anything is written if ``config`` cannot train: its algorithm's package is
    missing (:class:`MissingExtraError`), its env is no reaching env or its graph not one of the
    env's robot (:func:`sb3_rmp2.run_inputs.check_reaching_env`, ``ValueError``), or a run
    directory holds a run (:class:`RunDirectoryError`)."""
    algorithm_class(config.algorithm)
    check_reaching_env(config.env, config.env_kwargs, config.policy, config.graph)
    for seed in config.seeds:
        check_run_directory(run_directory(config.out, config.name, seed), config.resume, config.overwrite)


def train_command(config: TrainConfig) -> list[dict[str, Any]]:
    """Train every seed of ``config`` (in ``config.workers`` processes), print and return the summaries,
    and write ``per_seed.csv`` (:mod:`sb3_rmp2.per_seed`) into ``config.out``.

    Checked before any run starts: see :func:`check_can_train`.
    """
    check_can_train(config)
    if config.workers == 1 or len(config.seeds) == 1:
        summaries = [train_run(config, seed) for seed in config.seeds]
    else:
        with ProcessPoolExecutor(min(config.workers, len(config.seeds))) as pool:
            summaries = list(pool.map(train_run, [config] * len(config.seeds), config.seeds))
    print_summaries(config, summaries)
    # Every finished seed of this configuration in the folder, also those of earlier commands.
    write_per_seed_csv({config.name: saved_summaries(config.out, config.name)}, Path(config.out) / "per_seed.csv")
    return summaries
