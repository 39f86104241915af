"""Train, evaluate and plot RMP² and neural-net policies on the point-reach and planar-arm tasks.

    python train.py                                  # short default run: NPG + RMP2Policy, then evaluate and plot
    python train.py train --policy nn --seeds 0 1 2 3 --workers 2 --iterations 100
    python train.py train --preset paper --policy rmp2 --seeds 0 1 2 3 4 5 6 7 --workers 2
    python train.py train --out runs/default --resume  # continue from runs/default/*/checkpoint.zip
    python train.py evaluate runs/default/npg-rmp2-seed0/model.zip --eval-episodes 200
    python train.py plot runs/default --out runs/default/curves.png
    python train.py experiment --iterations 500 --seeds 0 1 2 3 4 5 6 7 --workers 2 --out runs/paper
    python train.py experiment --env sb3_rmp2/PlanarArmReach-v0 --iterations 150 --seeds 0 1 2 --out runs/arm

Every run writes, under ``<out>/<algorithm>-<policy>-seed<k>/``: ``model.zip``, ``checkpoint.zip``
(atomic, every ``--checkpoint-every`` iterations and on Ctrl-C), ``progress*.csv`` and
TensorBoard logs (SB3's logger), ``evaluation.json`` (point reach: in and out of distribution;
the arm: its one task distribution), ``learning_curve.png`` and ``trajectories.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

POINT_REACH_IDS = {"sb3_rmp2/PointReach-v0": "train", "sb3_rmp2/PointReachOOD-v0": "ood"}
ARM_ID = "sb3_rmp2/PlanarArmReach-v0"
PLOT_EXTENT = {ARM_ID: 0.8}  # half-width of trajectory plots; point reach: 10
ALGORITHMS = ("npg", "ppo", "trpo", "a2c")
POLICIES = ("rmp2", "nn")
PAPER_RETURNS = {"npg-rmp2": -37.90, "npg-nn": -1187.66}  # paper Sec. 4, after 500 iterations


@dataclass
class TrainConfig:
    """One training configuration; every field is a command-line option (``--n-envs`` for ``n_envs``)."""

    algorithm: str = field(default="npg", metadata={"help": f"one of {ALGORITHMS}"})
    policy: str = field(default="rmp2", metadata={"help": "rmp2 (RMP2Policy) or nn (the paper's MLP baseline)"})
    env: str = field(default="sb3_rmp2/PointReach-v0", metadata={"help": "Gymnasium id to train on"})
    env_kwargs: str = field(
        default="{}",
        metadata={
            "help": "JSON object of training-env arguments, e.g. '{\"collision_penalty\": 10}'; evaluation uses the defaults"
        },
    )
    iterations: int = field(default=30, metadata={"help": "training iterations (rollout + update)"})
    timesteps: int | None = field(default=None, metadata={"help": "budget in timesteps; overrides --iterations"})
    n_envs: int = field(default=32, metadata={"help": "parallel environments (robots) per rollout"})
    n_steps: int = field(default=100, metadata={"help": "steps per environment per iteration (100 = one episode)"})
    seeds: list[int] = field(default_factory=lambda: [0], metadata={"help": "seeds, one run each"})
    workers: int = field(default=1, metadata={"help": "parallel processes for the seeds"})
    out: str = field(default="runs/default", metadata={"help": "output directory"})
    eval_episodes: int = field(default=100, metadata={"help": "evaluation episodes per distribution"})
    checkpoint_every: int = field(default=10, metadata={"help": "iterations between atomic checkpoints"})
    resume: bool = field(default=False, metadata={"help": "continue each run from its checkpoint.zip"})
    device: str = field(default="cpu", metadata={"help": "torch device (cpu, cuda, auto)"})
    preset: str | None = field(default=None, metadata={"help": "'paper': the paper's iterations and settings"})
    training_collision_check: str = field(
        default="sampled",
        metadata={"help": "point reach: sampled (paper's training mode, penalty 1000) or full (penalty 100)"},
    )
    step_size: float | None = field(default=None, metadata={"help": "NPG step size (default 0.1 rmp2, 0.05 nn)"})
    log_std_init: float | None = field(default=None, metadata={"help": "initial log std of the acceleration"})
    backend: str = field(default="reverse", metadata={"help": "RMP² solver backend of RMP2Policy"})
    compile: bool = field(
        default=False,
        metadata={"help": "torch.compile RMP2Policy's solve (forward backend): ~2.5x faster PPO, ~50 s to compile"},
    )
    gamma: float = field(default=0.99, metadata={"help": "discount factor"})
    gae_lambda: float = field(default=0.98, metadata={"help": "GAE lambda"})
    progress_bar: bool = field(default=True, metadata={"help": "show a progress bar (single worker only)"})

    def __post_init__(self) -> None:
        choices = {"algorithm": ALGORITHMS, "policy": POLICIES, "training_collision_check": ("sampled", "full")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"--{name.replace('_', '-')} must be one of {allowed}, got {getattr(self, name)!r}")
        if self.preset not in (None, "paper"):
            raise ValueError(f"--preset must be 'paper' or absent, got {self.preset!r}")
        try:
            env_kwargs = json.loads(self.env_kwargs)
        except json.JSONDecodeError as error:
            raise ValueError(f"--env-kwargs must be a JSON object, got {self.env_kwargs!r} ({error})") from None
        if not isinstance(env_kwargs, dict):
            raise ValueError(f"--env-kwargs must be a JSON object, got {self.env_kwargs!r}")
        if self.compile and self.env not in POINT_REACH_IDS:
            raise ValueError(f"--compile is implemented for the point-reach graph only, not --env {self.env}")
        for name in ("iterations", "n_envs", "n_steps", "workers", "eval_episodes", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")

    @property
    def name(self) -> str:
        return f"{self.algorithm}-{self.policy}"

    @property
    def total_timesteps(self) -> int:
        return self.timesteps if self.timesteps is not None else self.iterations * self.n_envs * self.n_steps


PAPER_PRESET = dict(iterations=500, training_collision_check="sampled")
"""The paper's run length and training-time collision check (Appendix D.1, D.2); the step sizes and
initial standard deviations per policy are the NPG defaults below (0.1 / 0.0 and 0.05 / e)."""


# --- building a model ---------------------------------------------------------------------------
def make_env(config: TrainConfig, seed: int):
    """The training vector env: the native batched one for our ids, SB3's make_vec_env otherwise."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from sb3_rmp2.vec_env import PlanarArmVecEnv, PointReachVecEnv

    env_kwargs = json.loads(config.env_kwargs)
    if config.env in POINT_REACH_IDS:
        env_kwargs = {"collision_check": config.training_collision_check, **env_kwargs}
        env = PointReachVecEnv(config.n_envs, variant=POINT_REACH_IDS[config.env], **env_kwargs)
    elif config.env == ARM_ID:
        env = PlanarArmVecEnv(config.n_envs, **env_kwargs)
    else:
        return make_vec_env(config.env, n_envs=config.n_envs, seed=seed, env_kwargs=env_kwargs)
    env.seed(seed)
    return VecMonitor(env)


def make_model(config: TrainConfig, seed: int, env, log_directory: Path):
    from stable_baselines3.common.logger import configure

    import sb3_rmp2
    from sb3_rmp2.graphs import PlanarArmGraph

    # Our envs publish their observation layout and acceleration per unit of action (50 point
    # reach, 10 the arm); the graph reads the env's own spec, so --env-kwargs that change it work.
    task_spec = env.get_attr("task_spec")[0] if config.env in (*POINT_REACH_IDS, ARM_ID) else None
    action_scale = task_spec.action_scale if task_spec is not None else 1.0
    if config.policy == "rmp2":
        policy = "RMP2Policy"
        graph_kwargs = dict(backend="forward", compile=True) if config.compile else dict(backend=config.backend)
        if task_spec is not None:
            graph_kwargs["spec"] = task_spec
        policy_kwargs: dict[str, Any] = dict(log_std_init=0.0, graph_kwargs=graph_kwargs)
        if config.env == ARM_ID:
            policy_kwargs["graph_class"] = PlanarArmGraph
    else:
        policy = "MlpPolicy"
        policy_kwargs = sb3_rmp2.mlp_baseline_kwargs(action_scale)
    if config.log_std_init is not None:
        # RMP2Policy takes the log std of the acceleration; MlpPolicy's is in units of the normalised action.
        shift = 0.0 if config.policy == "rmp2" else float(np.log(action_scale))
        policy_kwargs["log_std_init"] = config.log_std_init - shift
    batch = config.n_envs * config.n_steps
    common = dict(n_steps=config.n_steps, gamma=config.gamma, gae_lambda=config.gae_lambda, stats_window_size=config.n_envs)
    settings: dict[str, Any] = {
        # Value-function fit: 10 epochs of minibatches of 128 at lr 3e-3 explained the returns
        # better early in training than SB3-like 5 x 256 at 1e-3 (docs/results.md).
        "npg": dict(
            batch_size=min(128, batch),
            learning_rate=3e-3,
            step_size=config.step_size or (0.1 if config.policy == "rmp2" else 0.05),
            n_critic_updates=10,
        ),
        "ppo": dict(batch_size=min(400, batch), n_epochs=10, learning_rate=3e-4),
        "trpo": dict(batch_size=min(256, batch), target_kl=0.01),
        "a2c": dict(learning_rate=7e-4),
    }[config.algorithm]
    model = algorithm_class(config.algorithm)(
        policy, env, seed=seed, device=config.device, policy_kwargs=policy_kwargs, verbose=0, **common, **settings
    )
    model.set_logger(configure(str(log_directory), ["csv", "tensorboard"]))
    return model


# --- one run --------------------------------------------------------------------------------------
def run_directory(config: TrainConfig, seed: int) -> Path:
    return Path(config.out) / f"{config.name}-seed{seed}"


def train_run(config: TrainConfig, seed: int) -> dict[str, Any]:
    """Train one seed (or resume it), save, evaluate and plot; return a summary."""
    import torch

    from sb3_rmp2.callbacks import AtomicCheckpointCallback, CollisionStatsCallback, atomic_save, atomic_write_json

    if config.workers > 1:
        torch.set_num_threads(1)
    directory = run_directory(config, seed)
    directory.mkdir(parents=True, exist_ok=True)
    env = make_env(config, seed)
    checkpoint = directory / "checkpoint.zip"
    if config.resume and checkpoint.exists():
        # SB3's CSV logger overwrites progress.csv: keep the earlier segment under another name.
        segments = len(list(directory.glob("progress*.csv")))
        if (directory / "progress.csv").exists():
            (directory / "progress.csv").rename(directory / f"progress.{segments}.csv")
        from stable_baselines3.common.logger import configure

        model = algorithm_class(config.algorithm).load(checkpoint, env=env, device=config.device)
        model.set_logger(configure(str(directory), ["csv", "tensorboard"]))
        reset = False
    else:
        model = make_model(config, seed, env, directory)
        reset = True
    atomic_write_json(dataclasses.asdict(config) | {"seed": seed}, directory / "config.json")
    collisions = CollisionStatsCallback()
    checkpoints = AtomicCheckpointCallback(directory, every=config.checkpoint_every)
    remaining = config.total_timesteps - (0 if reset else model.num_timesteps)
    start = time.perf_counter()
    try:
        if remaining > 0:
            model.learn(
                remaining,
                callback=[collisions, checkpoints],
                reset_num_timesteps=reset,
                progress_bar=config.progress_bar and config.workers == 1,
            )
    except KeyboardInterrupt:
        path = checkpoints.save()
        print(f"interrupted: saved {path} at {model.num_timesteps} timesteps; continue with --resume", flush=True)
        raise SystemExit(130) from None
    wall = time.perf_counter() - start
    checkpoints.save()
    atomic_save(model, directory / "model.zip")
    summary: dict[str, Any] = dict(
        name=config.name,
        seed=seed,
        directory=str(directory),
        timesteps=model.num_timesteps,
        wall_seconds=wall,
        training_collided_episodes=collisions.total_collided_episodes,
        training_episodes=collisions.total_episodes,
        compile_seconds=getattr(model.policy.action_net, "compile_seconds", None),
    )
    if evaluation_suite(config.env):
        summary["evaluation"] = evaluate_and_plot(model, config.env, directory, config.eval_episodes, seed)
    atomic_write_json(summary, directory / "summary.json")
    return summary


def evaluation_suite(env_id: str) -> dict[str, Any]:
    """How a model trained on ``env_id`` is evaluated: label -> ``evaluate(model, *, episodes, seed,
    keep_trajectories)``; point reach in and out of distribution, the arm on its tasks, others not."""
    from functools import partial

    from sb3_rmp2.evaluation import evaluate_planar_arm, evaluate_point_reach

    if env_id in POINT_REACH_IDS:
        return {variant: partial(evaluate_point_reach, variant=variant) for variant in ("train", "ood")}
    if env_id == ARM_ID:
        return {"arm": evaluate_planar_arm}
    return {}


def evaluate_and_plot(model, env_id: str, directory: Path, episodes: int, seed: int) -> dict[str, Any]:
    from sb3_rmp2.plots import plot_learning_curves, plot_trajectories, read_progress

    results = {}
    panels = []
    for variant, evaluate in evaluation_suite(env_id).items():
        evaluation = evaluate(model, episodes=episodes, seed=10_000, keep_trajectories=2)
        results[variant] = evaluation.summary()
        for index, trajectory in enumerate(evaluation.trajectories):
            panels.append((f"{variant} task {index}", {f"seed {seed}": [trajectory]}))
    (directory / "evaluation.json").write_text(json.dumps(results, indent=2))
    plot_trajectories(panels, directory / "trajectories.png", PLOT_EXTENT.get(env_id, 10.0))
    plot_learning_curves({directory.name: [read_progress(directory)]}, directory / "learning_curve.png")
    return results


# --- commands -------------------------------------------------------------------------------------
def train_command(config: TrainConfig) -> list[dict[str, Any]]:
    if config.workers == 1 or len(config.seeds) == 1:
        summaries = [train_run(config, seed) for seed in config.seeds]
    else:
        with ProcessPoolExecutor(min(config.workers, len(config.seeds))) as pool:
            summaries = list(pool.map(train_run, [config] * len(config.seeds), config.seeds))
    for summary in summaries:
        print(f"{summary['name']} seed {summary['seed']}: {summary['timesteps']} timesteps in {summary['wall_seconds']:.0f} s")
        if summary.get("compile_seconds") is not None:
            print(f"  first compiled call of the RMP² solve: {summary['compile_seconds']:.1f} s")
        for variant, result in summary.get("evaluation", {}).items():
            print(
                f"  eval {variant:>5}: return {result['mean_return']:9.2f}  success {result['success_rate']:6.1%}"
                f"  collided episodes {result['collision_rate']:6.1%}"
            )
        print(f"  wrote {summary['directory']}/ (model.zip, checkpoint.zip, progress.csv, evaluation.json, *.png)")
    return summaries


def algorithm_class(name: str):
    from sb3_contrib import TRPO
    from stable_baselines3 import A2C, PPO

    from sb3_rmp2 import NPG

    return {"npg": NPG, "ppo": PPO, "trpo": TRPO, "a2c": A2C}[name]


def run_env_id(model_path: Path) -> str:
    """The env a saved model was trained on, from the config.json beside it (point reach if none)."""
    config_path = Path(model_path).parent / "config.json"
    return json.loads(config_path.read_text())["env"] if config_path.exists() else "sb3_rmp2/PointReach-v0"


def load_run_model(model_path: Path, algorithm: str | None = None):
    """Load a saved model; the algorithm comes from the config.json train.py writes beside it."""
    model_path = Path(model_path)
    if not model_path.exists():
        raise FileNotFoundError(f"no model at {model_path}")
    if algorithm is None:
        config_path = model_path.parent / "config.json"
        if not config_path.exists():
            raise FileNotFoundError(f"{config_path} not found: pass --algorithm for a model train.py did not write")
        algorithm = json.loads(config_path.read_text())["algorithm"]
    if algorithm not in ALGORITHMS:
        raise ValueError(f"--algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    return algorithm_class(algorithm).load(model_path, device="cpu")


def evaluate_command(model_path: Path, episodes: int, seed: int, algorithm: str | None = None) -> dict[str, Any]:
    model = load_run_model(model_path, algorithm)
    suite = evaluation_suite(run_env_id(model_path))
    results = {variant: evaluate(model, episodes=episodes, seed=seed).summary() for variant, evaluate in suite.items()}
    print(json.dumps(results, indent=2))
    return results


def plot_command(directories: list[Path], out: Path) -> None:
    from sb3_rmp2.plots import plot_learning_curves, read_progress

    runs: dict[str, list] = {}
    for directory in directories:
        for run in sorted(p.parent for p in Path(directory).glob("*/config.json")) or [Path(directory)]:
            label = json.loads((run / "config.json").read_text())
            runs.setdefault(f"{label['algorithm']}-{label['policy']}", []).append(read_progress(run))
            env_id = label["env"]
    plot_learning_curves(runs, out, title=f"{short_name(env_id)}: return per iteration")
    print(f"wrote {out}")


EXPERIMENT = ["npg-rmp2", "npg-nn", "ppo-rmp2", "ppo-nn"]


def write_per_seed_csv(all_summaries: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """One row per run: final training return, training collisions, evaluation, wall time.

    ``all_summaries`` maps a configuration to its runs' ``summary.json`` contents.
    """
    from sb3_rmp2.plots import read_progress

    rows = []
    for name, summaries in all_summaries.items():
        for summary in summaries:
            row = dict(
                configuration=name,
                seed=summary["seed"],
                final_training_return=float(read_progress(Path(summary["directory"]))["rollout/ep_rew_mean"][-1]),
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


def short_name(env_id: str) -> str:
    """``"sb3_rmp2/PlanarArmReach-v0"`` -> ``"PlanarArmReach-v0"``, for plot titles."""
    return env_id.split("/")[-1]


def experiment_command(config: TrainConfig, configurations: list[str] = EXPERIMENT) -> dict[str, Any]:
    """The paper's comparison: RMP2Policy vs the neural net, with NPG and PPO, over the seeds.

    Writes ``summary.json`` / ``summary.csv`` (per configuration, over seeds), ``per_seed.csv``, ``learning_curves.png``
    (Figure 2 style) and ``trajectories.png`` (Figure 1 style: 4 seeds of each NPG policy on two
    tasks of each evaluation: point reach in and out of distribution, the arm's end effector on its
    tasks) under ``--out``.
    """
    from sb3_rmp2.plots import plot_learning_curves, plot_trajectories, read_progress

    out = Path(config.out)
    all_summaries: dict[str, list[dict[str, Any]]] = {}
    for configuration in configurations:
        algorithm, policy = configuration.split("-")
        run_config = dataclasses.replace(config, algorithm=algorithm, policy=policy, step_size=None)
        all_summaries[run_config.name] = train_command(run_config)
    table = {}
    for name, summaries in all_summaries.items():
        progress = [read_progress(Path(s["directory"])) for s in summaries]
        final = np.array([p["rollout/ep_rew_mean"][-1] for p in progress])
        row = dict(
            seeds=len(summaries),
            final_training_return_median=float(np.median(final)),
            final_training_return_q1=float(np.percentile(final, 25)),
            final_training_return_q3=float(np.percentile(final, 75)),
            training_collided_episode_rate=sum(s["training_collided_episodes"] for s in summaries)
            / max(1, sum(s["training_episodes"] for s in summaries)),
            wall_seconds_per_run=float(np.mean([s["wall_seconds"] for s in summaries])),
        )
        for variant in evaluation_suite(config.env):
            evaluations = [s["evaluation"][variant] for s in summaries]
            row[f"eval_{variant}_return_median"] = float(np.median([e["mean_return"] for e in evaluations]))
            row[f"eval_{variant}_success_rate"] = float(np.mean([e["success_rate"] for e in evaluations]))
            row[f"eval_{variant}_collision_rate"] = float(np.mean([e["collision_rate"] for e in evaluations]))
        table[name] = row
    (out / "summary.json").write_text(json.dumps(table, indent=2))
    columns = list(next(iter(table.values())))
    lines = [",".join(["configuration", *columns])]
    lines += [",".join([name, *(f"{row[c]:.6g}" for c in columns)]) for name, row in table.items()]
    (out / "summary.csv").write_text("\n".join(lines) + "\n")
    write_per_seed_csv(all_summaries, out / "per_seed.csv")
    curves = {name: [read_progress(Path(s["directory"])) for s in summaries] for name, summaries in all_summaries.items()}
    paper = PAPER_RETURNS if config.env in POINT_REACH_IDS else None
    title = f"{short_name(config.env)}, training return"
    plot_learning_curves(curves, out / "learning_curves.png", title=title, paper_values=paper)
    shown = [name for name in ("npg-rmp2", "npg-nn") if name in all_summaries] or list(all_summaries)[:2]
    labels = {"train": "in distribution", "ood": "out of distribution", "arm": "arm"}
    panels = []
    for variant, evaluate in evaluation_suite(config.env).items():
        for task in range(2):
            by_policy = {
                name: [
                    evaluate(
                        load_run_model(Path(s["directory"]) / "model.zip"), episodes=1, seed=20_000 + task, keep_trajectories=1
                    ).trajectories[0]
                    for s in all_summaries[name][:4]
                ]
                for name in shown
            }
            panels.append((f"{labels.get(variant, variant)}, task {task}", by_policy))
    if panels:
        plot_trajectories(panels, out / "trajectories.png", PLOT_EXTENT.get(config.env, 10.0))
    print(json.dumps(table, indent=2))
    print(f"wrote {out}/summary.json, summary.csv, per_seed.csv, learning_curves.png, trajectories.png")
    return table


# --- command line ---------------------------------------------------------------------------------
def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    for item in dataclasses.fields(TrainConfig):
        option = "--" + item.name.replace("_", "-")
        default = item.default_factory() if item.default_factory is not dataclasses.MISSING else item.default
        help_text = f"{item.metadata['help']} (default: {default})"
        if item.type in ("bool", bool):
            parser.add_argument(option, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif item.name == "seeds":
            parser.add_argument(option, type=int, nargs="+", default=default, help=help_text)
        else:
            kind = {"int": int, "float": float, "int | None": int, "float | None": float}.get(str(item.type), str)
            parser.add_argument(option, type=kind, default=default, help=help_text)


def config_from_arguments(arguments: argparse.Namespace, given: list[str]) -> TrainConfig:
    """The config of parsed options; a preset fills in the options not ``given`` on the command line."""
    values = {item.name: getattr(arguments, item.name) for item in dataclasses.fields(TrainConfig)}
    if values["preset"] == "paper":
        explicit = {token.split("=")[0][2:].replace("-", "_") for token in given if token.startswith("--")}
        values.update({key: value for key, value in PAPER_PRESET.items() if key not in explicit})
    return TrainConfig(**values)


def config_from_argv(argv: list[str]) -> TrainConfig:
    """The config of a ``train`` command line (without the word ``train``)."""
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    return config_from_arguments(parser.parse_args(argv), argv)


def main(argv: list[str] | None = None) -> Any:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0].startswith("-"):
        argv = ["train", *argv]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    add_config_arguments(commands.add_parser("train", help="train (the default command)"))
    experiment = commands.add_parser("experiment", help="the paper's comparison, NPG and PPO")
    add_config_arguments(experiment)
    experiment.add_argument("--configs", nargs="+", choices=EXPERIMENT, default=EXPERIMENT, help="configurations to run")
    evaluate = commands.add_parser("evaluate", help="evaluate a saved model in and out of distribution")
    evaluate.add_argument("model", type=Path)
    evaluate.add_argument("--eval-episodes", type=int, default=100)
    evaluate.add_argument("--seed", type=int, default=10_000)
    evaluate.add_argument("--algorithm", default=None, help="only for models without a config.json beside them")
    plot = commands.add_parser("plot", help="plot learning curves from saved logs")
    plot.add_argument("directories", type=Path, nargs="+")
    plot.add_argument("--out", type=Path, default=Path("learning_curves.png"))
    arguments = parser.parse_args(argv)
    try:
        if arguments.command == "evaluate":
            return evaluate_command(arguments.model, arguments.eval_episodes, arguments.seed, arguments.algorithm)
        if arguments.command == "plot":
            return plot_command(arguments.directories, arguments.out)
        config = config_from_arguments(arguments, argv[1:])
    except (ValueError, FileNotFoundError) as error:
        parser.error(str(error))
    if arguments.command == "experiment":
        return experiment_command(config, arguments.configs)
    return train_command(config)


if __name__ == "__main__":
    main()
