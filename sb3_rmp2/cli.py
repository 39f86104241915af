"""The command line of sb3_rmp2: ``sb3-rmp2`` (installed) and ``python train.py`` are this CLI.

    sb3-rmp2                                   # short default run: NPG + RMP2Policy, then evaluate and plot
    sb3-rmp2 train --policy nn --seeds 0 1 2 3 --workers 2 --iterations 100
    sb3-rmp2 train --preset paper --policy rmp2 --seeds 0 1 2 3 4 5 6 7 --workers 2
    sb3-rmp2 train --out runs/default --resume  # continue from runs/default/*/checkpoint.zip
    sb3-rmp2 evaluate runs/default/npg-rmp2-seed0/model.zip --eval-episodes 200
    sb3-rmp2 plot runs/default                 # writes runs/default/learning_curves.png
    sb3-rmp2 experiment --iterations 500 --seeds 0 1 2 3 4 5 6 7 --workers 2 --out runs/paper
    sb3-rmp2 experiment --preset paper-grid --executor ray --out runs/grid  # Fig. 2 on Ray (RAY_ADDRESS or local)

Every run writes, under ``<out>/<algorithm>-<policy>-seed<k>/``: ``model.zip``, ``checkpoint.zip``
(atomic, every ``--checkpoint-every`` iterations and on Ctrl-C), ``progress*.csv`` and
TensorBoard logs (SB3's logger), ``evaluation.json``, ``learning_curve.png`` and ``trajectories.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from sb3_rmp2.executors import EXECUTORS, RunsFailedError, check_ray_installed
from sb3_rmp2.experiment import EXPERIMENT, experiment_command, plan_experiment
from sb3_rmp2.run_directory import RunDirectoryError
from sb3_rmp2.training import (
    MissingExtraError,
    TrainConfig,
    check_can_train,
    format_evaluation,
    load_run_model,
    saved_run_evaluation_suite,
    train_command,
)

__all__ = ["build_parser", "config_from_argv", "evaluate_command", "main", "plot_command"]

JSON_OPTIONS = ("env_kwargs", "graph_kwargs", "algorithm_kwargs")


def evaluate_command(
    model_path: Path,
    episodes: int,
    seed: int,
    algorithm: str | None = None,
    json_path: Path | None = None,
    barrier_lookahead: float | None = None,
    video_episodes: int = 0,
) -> dict[str, Any]:
    """Evaluate a saved model on its run's task distributions; print the summary ``train`` prints,
    and write the results as JSON to ``json_path`` if given. ``barrier_lookahead`` replaces the
    ``lookahead`` of every :class:`CollisionBarrier` of an RMP² model's graph: the hand-specified
    part of the policy changes without retraining. ``video_episodes``: also write that many
    episodes of each distribution as ``video_<label>.gif`` beside the model."""
    from sb3_rmp2.atomic_files import atomic_write_json

    if video_episodes < 0:
        raise ValueError(f"--video must be >= 0 episodes, got {video_episodes}")
    model = load_run_model(model_path, algorithm)
    if barrier_lookahead is not None:
        set_barrier_lookahead(model.policy, barrier_lookahead)
    suite = saved_run_evaluation_suite(model_path)
    if not suite:
        raise ValueError(f"{model_path} was not trained on an sb3_rmp2 task: there is nothing to evaluate it on")
    results = {variant: evaluate(model, episodes=episodes, seed=seed).summary() for variant, evaluate in suite.items()}
    print(f"{model_path}:")
    print(format_evaluation(results))
    if json_path is not None:
        atomic_write_json(results, json_path)
        print(f"wrote {json_path}")
    if video_episodes:
        from sb3_rmp2.training import saved_run_env
        from sb3_rmp2.videos import write_evaluation_videos

        env_id, env_kwargs = saved_run_env(model_path)
        for path in write_evaluation_videos(model, env_id, env_kwargs, Path(model_path).parent, video_episodes, seed):
            print(f"wrote {path}")
    return results


def set_barrier_lookahead(policy, lookahead: float) -> int:
    """Set ``lookahead`` (seconds, >= 0) on every :class:`CollisionBarrier` in ``policy``; return how many."""
    from sb3_rmp2 import CollisionBarrier

    if not lookahead >= 0:
        raise ValueError(f"--barrier-lookahead must be >= 0 seconds, got {lookahead}")
    barriers = [module for module in policy.modules() if isinstance(module, CollisionBarrier)]
    if not barriers:
        raise ValueError("--barrier-lookahead needs an RMP² model: this policy has no CollisionBarrier")
    for barrier in barriers:
        barrier.lookahead = lookahead
    return len(barriers)


def plot_command(
    directories: list[Path], out: Path | None, metrics: list[str] | None = None, best_so_far: bool = False
) -> Path:
    """Learning curves of the runs in ``directories`` (or, with ``metrics``, one panel per logged
    metric); by default next to the first directory."""
    from sb3_rmp2.plots import plot_run_learning_curves, plot_run_metrics

    default_name = "diagnostics.png" if metrics else "learning_curves.png"
    out = Path(directories[0]) / default_name if out is None else out
    if metrics:
        plot_run_metrics(directories, metrics, out)
    else:
        plot_run_learning_curves(directories, out, best_so_far_panel=best_so_far)
    print(f"wrote {out}")
    return out


# --- argument parsing -----------------------------------------------------------------------------
def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """One option per :class:`TrainConfig` field, with its choices and one default in the help."""
    for item in dataclasses.fields(TrainConfig):
        option = "--" + item.name.replace("_", "-")
        default = item.default_factory() if item.default_factory is not dataclasses.MISSING else item.default
        shown = item.metadata.get("default_text", default)
        help_text = f"{item.metadata['help']} (default: {shown})"
        choices = item.metadata.get("choices")
        if item.type in ("bool", bool):
            parser.add_argument(option, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif item.name == "seeds":
            parser.add_argument(option, type=int, nargs="+", default=default, metavar="SEED", help=help_text)
        elif item.name in JSON_OPTIONS:
            parser.add_argument(option, type=str, default="{}", metavar="JSON", help=help_text)
        else:
            kind = {"int": int, "float": float, "int | None": int, "float | None": float}.get(str(item.type), str)
            parser.add_argument(option, type=kind, default=default, choices=choices, help=help_text)


def config_from_arguments(arguments: argparse.Namespace) -> TrainConfig:
    """The config of parsed options; the config fills what was not given from its preset."""
    return TrainConfig(**{item.name: getattr(arguments, item.name) for item in dataclasses.fields(TrainConfig)})


def config_from_argv(argv: list[str]) -> TrainConfig:
    """The config of a ``train`` command line (without the word ``train``)."""
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    return config_from_arguments(parser.parse_args(argv))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sb3-rmp2",
        description="Train, evaluate and plot RMP² and neural-net policies on the point-reach and planar-arm tasks.",
        epilog="Without a command, 'train' runs with its defaults: 30 NPG iterations of RMP2Policy on sb3_rmp2/PointReach-v0.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="{train,evaluate,plot,experiment}")
    train = commands.add_parser("train", help="train one configuration over seeds, then evaluate and plot (the default)")
    add_config_arguments(train)
    evaluate = commands.add_parser("evaluate", help="evaluate a saved model on its task distributions")
    evaluate.add_argument("model", type=Path, help="a model.zip (or checkpoint.zip) that train wrote")
    evaluate.add_argument("--eval-episodes", type=int, default=100, help="episodes per task distribution (default: 100)")
    evaluate.add_argument("--seed", type=int, default=10_000, help="seed of the evaluation tasks (default: 10000, as train)")
    evaluate.add_argument(
        "--algorithm",
        choices=("npg", "ppo", "trpo", "a2c"),
        default=None,
        help="the model's algorithm; only for models without a config.json beside them (default: from config.json)",
    )
    evaluate.add_argument("--json", type=Path, default=None, help="also write the results to this JSON file (default: none)")
    evaluate.add_argument(
        "--barrier-lookahead",
        type=float,
        default=None,
        metavar="SECONDS",
        help="evaluate with the RMP² graph's collision barriers anticipating this many seconds of approach "
        "(CollisionBarrier lookahead; 0 is the paper's barrier; default: as trained)",
    )
    evaluate.add_argument(
        "--video",
        type=int,
        default=0,
        metavar="EPISODES",
        help="also write this many episodes of each task distribution as video_<label>.gif beside the model (default: 0)",
    )
    plot = commands.add_parser("plot", help="plot learning curves from saved runs")
    plot.add_argument("directories", type=Path, nargs="+", help="run directories, or folders of runs")
    plot.add_argument(
        "--out", type=Path, default=None, help="the figure's path (default: learning_curves.png in the first directory)"
    )
    plot.add_argument(
        "--best-so-far",
        action="store_true",
        help="add a panel with the best return up to each iteration (the paper's Fig. 2b) (default: off)",
    )
    plot.add_argument(
        "--metrics",
        nargs="+",
        default=None,
        metavar="NAME",
        help="logged columns to plot instead of the return, one panel each, e.g. train/kl train/std (default: none)",
    )
    experiment = commands.add_parser("experiment", help="the paper's comparison: RMP² vs the neural net, NPG and PPO")
    add_config_arguments(experiment)
    experiment.add_argument(
        "--configs",
        nargs="+",
        choices=EXPERIMENT,
        default=EXPERIMENT,
        help=f"configurations to run (default: all {len(EXPERIMENT)}; --preset paper-grid: the paper's grid instead)",
    )
    experiment.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="process",
        help="where the runs execute: process (a local pool of --workers processes) or ray (one CPU per run; a local"
        " Ray of --workers CPUs, or the cluster at --ray-address / RAY_ADDRESS; needs the [ray] extra) (default: process)",
    )
    experiment.add_argument(
        "--ray-address",
        default=None,
        help="address of a running Ray cluster, e.g. 127.0.0.1:6379 (default: RAY_ADDRESS if set, else a local Ray)",
    )
    return parser


def main(argv: list[str] | None = None) -> Any:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return what the command returns."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        argv = ["train", *argv]
    parser = build_parser()
    arguments = parser.parse_args(argv)
    try:
        if arguments.command == "evaluate":
            return evaluate_command(
                arguments.model,
                arguments.eval_episodes,
                arguments.seed,
                arguments.algorithm,
                arguments.json,
                arguments.barrier_lookahead,
                arguments.video,
            )
        if arguments.command == "plot":
            return plot_command(arguments.directories, arguments.out, arguments.metrics, arguments.best_so_far)
        config = config_from_arguments(arguments)
        if arguments.command == "experiment":
            plan = plan_experiment(config, arguments.configs)
            if arguments.executor == "ray":
                check_ray_installed()
        elif config.preset == "paper-grid":
            raise ValueError("--preset paper-grid is a grid of runs: use `experiment --preset paper-grid`")
        else:
            check_can_train(config)
    except (ValueError, FileNotFoundError, MissingExtraError, RunDirectoryError) as error:
        parser.error(str(error))
    try:
        if arguments.command == "experiment":
            return experiment_command(plan, executor=arguments.executor, ray_address=arguments.ray_address)
        return train_command(config)
    except RunDirectoryError as error:  # a damaged checkpoint, found when a run loads it
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    except RunsFailedError as error:
        parser.exit(1, f"{parser.prog}: error: {error}\n")


if __name__ == "__main__":
    main()
