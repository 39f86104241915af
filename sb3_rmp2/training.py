"""One training run of the command line: its configuration, model, run directory and report.

:class:`TrainConfig` holds every option of ``sb3-rmp2 train`` (one field each, ``--n-envs`` for
``n_envs``); :func:`train_command` trains its seeds, each through :func:`train_run`, which writes
``<out>/<algorithm>-<policy>-seed<k>/``. See docs/training.md for the files of a run.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rmp2.rmp.solver import BACKENDS
from sb3_rmp2.run_directory import (
    check_run_directory,
    keep_logged_iterations_up_to,
    load_checkpoint,
    load_checkpoint_state,
    prepare_run_directory,
    run_directory,
)
from sb3_rmp2.run_inputs import check_model_file, check_model_fits_env, check_reaching_env, check_seeds, read_run_config
from sb3_rmp2.value_features import VALUE_FEATURES

__all__ = [
    "ALGORITHMS",
    "PAPER_LEARNED_PRESET",
    "PAPER_PRESET",
    "PAPER_RETURNS",
    "POLICIES",
    "RLFAMILY_NPG",
    "MissingExtraError",
    "TrainConfig",
    "algorithm_class",
    "check_can_train",
    "evaluation_suite",
    "format_evaluation",
    "make_env",
    "make_logger",
    "make_model",
    "train_command",
    "train_run",
]

ALGORITHMS = ("npg", "ppo", "trpo", "a2c")
POLICIES = ("rmp2", "nn")
_PAPER_POINT_REACH = {"npg-rmp2": -37.90, "npg-nn": -1187.66}
PAPER_RETURNS = {"sb3_rmp2/PointReach-v0": _PAPER_POINT_REACH, "sb3_rmp2/PointReachOOD-v0": _PAPER_POINT_REACH}
"""The paper's final training returns (Sec. 4, after 500 iterations), by the env they were trained on."""
VARIANT_LABELS = {"train": "in distribution", "ood": "out of distribution", "arm": "arm tasks"}


class MissingExtraError(ImportError):
    """An optional feature was asked for whose extra is not installed."""


def json_object(text: str, option: str = "--env-kwargs") -> dict[str, Any]:
    """Parse a JSON-object option (``--env-kwargs``, ``--graph-kwargs``), or a ValueError that says so."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{option} must be a JSON object, got {text!r} ({error})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{option} must be a JSON object, got {text!r}")
    return value


@dataclass
class TrainConfig:
    """One training configuration; every field is a command-line option (``--n-envs`` for ``n_envs``).

    ``choices`` in a field's metadata lists its allowed values; ``default_text`` replaces the
    default shown by ``--help`` where the default depends on other options.
    """

    algorithm: str = field(default="npg", metadata={"help": "training algorithm", "choices": ALGORITHMS})
    policy: str = field(
        default="rmp2", metadata={"help": "rmp2 (RMP2Policy) or nn (the paper's 64-64 MLP baseline)", "choices": POLICIES}
    )
    env: str = field(default="sb3_rmp2/PointReach-v0", metadata={"help": "Gymnasium id to train on"})
    env_kwargs: dict[str, Any] = field(
        default_factory=dict,
        metadata={"help": "JSON object of training-env arguments, e.g. '{\"collision_penalty\": 10}'", "default_text": "{}"},
    )
    graph: str = field(
        default="residual",
        metadata={
            "help": "RMP2Policy's graph, one of the env's robot's named graphs (checked against the env's robot "
            "before anything is written; a robot registered from your package may name its own). Shipped: "
            "residual (a learned residual on a tuned attractor), paper (the paper's learned goal RMP from scratch), "
            "learned (point reach only: the paper's class re-parameterised to learn, docs/learning.md), "
            "attractor (the tuned attractor, no learning)",
        },
    )
    graph_kwargs: dict[str, Any] = field(
        default_factory=dict,
        metadata={
            "help": 'JSON object of RMP2Policy graph arguments, e.g. \'{"goal_rmp": "attractor"}\'',
            "default_text": "{}",
        },
    )
    algorithm_kwargs: dict[str, Any] = field(
        default_factory=dict,
        metadata={
            "help": "JSON object of algorithm arguments over the defaults, e.g. '{\"cg_damping\": 0.1}'",
            "default_text": "{}",
        },
    )
    iterations: int = field(default=30, metadata={"help": "training iterations (rollout + update)"})
    timesteps: int | None = field(
        default=None, metadata={"help": "budget in env steps; overrides --iterations", "default_text": "unset"}
    )
    n_envs: int = field(default=32, metadata={"help": "parallel environments (robots) per rollout"})
    n_steps: int = field(default=100, metadata={"help": "steps per environment per iteration (100 = one episode)"})
    seeds: list[int] = field(default_factory=lambda: [0], metadata={"help": "seeds, one run each"})
    workers: int = field(default=1, metadata={"help": "parallel processes for the seeds (one torch thread each)"})
    out: str = field(default="runs/default", metadata={"help": "output directory"})
    eval_episodes: int = field(default=100, metadata={"help": "evaluation episodes per task distribution"})
    eval_seed: int = field(
        default=10_000,
        metadata={"help": "seed of the evaluation tasks; tune settings on another one than the results use"},
    )
    checkpoint_every: int = field(default=10, metadata={"help": "iterations between atomic checkpoints"})
    eval_every: int = field(
        default=10,
        metadata={
            "help": "iterations between evaluations during training, 20 episodes each, written to evaluations.npz"
            " as SB3's EvalCallback writes it (0: none)"
        },
    )
    resume: bool = field(default=False, metadata={"help": "continue each run from its checkpoint.zip"})
    overwrite: bool = field(default=False, metadata={"help": "delete an existing run in the same directory first"})
    device: str = field(default="cpu", metadata={"help": "torch device (cpu, cuda, auto)"})
    preset: str | None = field(
        default=None,
        metadata={
            "help": "paper: the paper's 500 iterations and policy class (explicit options win); paper-learned: that,"
            " re-parameterised to learn (graph learned, relative value features, rlfamily's NPG settings;"
            " docs/learning.md); paper-grid (experiment only): paper, 8 seeds, and the neural net's grid of the"
            " paper's Fig. 2",
            "choices": ("paper", "paper-learned", "paper-grid"),
            "default_text": "none",
        },
    )
    training_collision_check: str = field(
        default="sampled",
        metadata={
            "help": "point reach: sampled (the paper's training mode, penalty 1000) or full (penalty 100)",
            "choices": ("sampled", "full"),
        },
    )
    step_size: float | None = field(
        default=None, metadata={"help": "NPG step size", "default_text": "0.1 for rmp2, 0.05 for nn"}
    )
    log_std_init: float | None = field(
        default=None,
        metadata={"help": "initial log std of the acceleration", "default_text": "0 for rmp2, 1 (std e) for nn"},
    )
    backend: str = field(
        default="auto",
        metadata={
            "help": "RMP² solver backend of RMP2Policy; auto: eager reverse, compiled forward once compiling pays",
            "choices": ("auto", *BACKENDS),
        },
    )
    compile: bool = field(
        default=False,
        metadata={"help": "torch.compile RMP2Policy's solve from the first call (auto compiles once eager solves took 20 s)"},
    )
    value_features: str = field(
        default="observation",
        metadata={
            "help": "what RMP2Policy's value function reads: observation (the raw observation, the paper's critic) or "
            "relative (goal- and obstacle-relative features; the arm's through its forward kinematics: a better value fit)",
            "choices": VALUE_FEATURES,
        },
    )
    gamma: float = field(default=0.99, metadata={"help": "discount factor"})
    gae_lambda: float = field(default=0.98, metadata={"help": "GAE lambda"})
    progress_bar: bool = field(default=True, metadata={"help": "show a progress bar (single worker only)"})

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            allowed = item.metadata.get("choices")
            value = getattr(self, item.name)
            if allowed is not None and value not in allowed and not (value is None and item.default is None):
                raise ValueError(f"--{item.name.replace('_', '-')} must be one of {allowed}, got {value!r}")
        for name in ("env_kwargs", "graph_kwargs", "algorithm_kwargs"):
            option = f"--{name.replace('_', '-')}"
            if isinstance(getattr(self, name), str):  # a JSON text, as the command line and old config.json give it
                setattr(self, name, json_object(getattr(self, name), option))
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"{option} must be a JSON object, got {getattr(self, name)!r}")
        for name in ("iterations", "n_envs", "n_steps", "workers", "eval_episodes", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.eval_every < 0:
            raise ValueError(f"--eval-every must be >= 0, got {self.eval_every}")
        if self.timesteps is not None and self.timesteps < 1:
            raise ValueError(f"--timesteps must be >= 1, got {self.timesteps}")
        if self.policy != "rmp2" and self.value_features != "observation":
            raise ValueError(f"--value-features {self.value_features} is an RMP2Policy option: use --policy rmp2")
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite exclude each other: continue a run, or replace it")
        check_seeds(self.seeds)

    @property
    def name(self) -> str:
        return f"{self.algorithm}-{self.policy}"

    @property
    def total_timesteps(self) -> int:
        return self.timesteps if self.timesteps is not None else self.iterations * self.n_envs * self.n_steps


PAPER_PRESET = dict(iterations=500, training_collision_check="sampled", graph="paper")
"""The paper's run length, training-time collision check and policy class (Appendix D.1, D.2); the
step sizes and initial standard deviations per policy are the NPG defaults below (0.1 / 0.0 and 0.05 / e)."""

RLFAMILY_NPG = dict(moment_decay=0.999, cg_max_steps=20, cg_damping=0.1, value_target_lambda=0.98)
"""NPG settings of rlfamily, the code the paper trained with ([4], ``scripts/configs.py`` and its
adaptive second-order update): moving average of ``g^T F^-1 g`` at rate 0.999, 20 CG iterations,
Fisher damping 0.1, TD(0.98) value targets. Its step size ``eta`` bounds the KL of a step by
``eta^2`` where ours bounds it by ``eta^2 / 2``: the paper's 0.1 is our ``0.1 * sqrt(2)``."""

PAPER_LEARNED_PRESET = PAPER_PRESET | dict(
    graph="learned", value_features="relative", step_size=0.1 * math.sqrt(2), algorithm_kwargs=RLFAMILY_NPG
)
"""The paper's run (500 NPG iterations, sampled collision check, its damping) with what made its
policy class learn (docs/learning.md): the ``"learned"`` graph (its goal RMP, and the paper's
barrier made to coast when leaving and to brake half a step early), relative value features, and
rlfamily's NPG settings at the paper's step size."""


# --- building a model ---------------------------------------------------------------------------
def algorithm_class(name: str) -> type:
    """The SB3 algorithm class of ``name``; sb3-contrib's TRPO only when asked for (an extra)."""
    if name == "npg":
        from sb3_rmp2 import NPG

        return NPG
    if name == "trpo":
        try:
            from sb3_contrib import TRPO
        except ImportError:
            raise MissingExtraError(
                "--algorithm trpo needs sb3-contrib, which is not installed: pip install 'sb3_rmp2[trpo]'"
            ) from None
        import sb3_rmp2.policies

        sb3_rmp2.policies.register_policy_aliases()  # TRPO was imported after sb3_rmp2: add "RMP2Policy" now
        return TRPO
    if name in ("ppo", "a2c"):
        import stable_baselines3

        return getattr(stable_baselines3, name.upper())
    raise ValueError(f"--algorithm must be one of {ALGORITHMS}, got {name!r}")


def make_env(config: TrainConfig, seed: int, monitor_directory: Path | None = None):
    """The training vector env: the native batched one for reaching envs, SB3's make_vec_env otherwise.

    ``--training-collision-check`` sets the env's ``collision_check`` where its config has one.
    With ``monitor_directory``, the episodes are logged there as SB3's monitors log them
    (``monitor.csv``, or ``<k>.monitor.csv`` per env of ``make_vec_env``), which RL Zoo's plots read.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from sb3_rmp2.vec_env import ReachingVecEnv, reaching_env_class

    monitor = None if monitor_directory is None else str(monitor_directory)
    env_class = reaching_env_class(config.env)
    if env_class is None:
        return make_vec_env(config.env, n_envs=config.n_envs, seed=seed, env_kwargs=config.env_kwargs, monitor_dir=monitor)
    env_kwargs = dict(config.env_kwargs)
    if "collision_check" in env_class.task_class.config_class.__dataclass_fields__:
        env_kwargs = {"collision_check": config.training_collision_check, **env_kwargs}
    env = ReachingVecEnv.from_id(config.env, config.n_envs, **env_kwargs)
    env.seed(seed)
    return VecMonitor(env, filename=monitor)


_warned_about_tensorboard = False


def make_logger(directory: Path):
    """SB3's logger writing ``progress.csv`` and TensorBoard files into ``directory``; without
    tensorboard installed, CSV and stdout, with one warning per process."""
    global _warned_about_tensorboard
    from stable_baselines3.common import logger

    if logger.SummaryWriter is not None:
        return logger.configure(str(directory), ["csv", "tensorboard"])
    if not _warned_about_tensorboard:
        warnings.warn(
            "tensorboard is not installed: logging to progress.csv and stdout only (pip install 'sb3_rmp2[tensorboard]')",
            stacklevel=2,
        )
        _warned_about_tensorboard = True
    return logger.configure(str(directory), ["csv", "stdout"])


def make_model(config: TrainConfig, seed: int, env, log_directory: Path):
    import sb3_rmp2

    # Our envs publish their observation layout and acceleration per unit of action (50 point
    # reach, 10 the arm) on the observation space; RMP2Policy finds the robot's graph from it.
    task_spec = getattr(env.observation_space, "task_spec", None)
    action_scale = task_spec.action_scale if task_spec is not None else 1.0
    if config.policy == "rmp2":
        policy = "RMP2Policy"
        graph_kwargs = dict(backend=config.backend, compile_solve=True if config.compile else None)
        graph_kwargs |= config.graph_kwargs
        policy_kwargs: dict[str, Any] = dict(
            log_std_init=0.0, graph=config.graph, graph_kwargs=graph_kwargs, value_features=config.value_features
        )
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
    }[config.algorithm] | config.algorithm_kwargs
    model = algorithm_class(config.algorithm)(
        policy, env, seed=seed, device=config.device, policy_kwargs=policy_kwargs, verbose=0, **common, **settings
    )
    model.set_logger(make_logger(log_directory))
    return model


# --- one run --------------------------------------------------------------------------------------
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


def evaluation_tasks(env_id: str) -> dict[str, tuple[str, dict[str, Any]]]:
    """The task distributions a model trained on ``env_id`` is evaluated on: label -> (env id,
    its arguments); none for an env that is no reaching env."""
    from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS, EVALUATION_TASKS, registered_env_id

    env_id = registered_env_id(env_id)
    tasks = EVALUATION_TASKS.get(env_id)
    return dict(tasks if tasks is not None else EPISODE_EVALUATION_TASKS.get(env_id, {}))


def evaluation_suite(env_id: str, env_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """How a model trained on ``env_id`` is evaluated: label -> ``evaluate(model, *, episodes, seed,
    keep_trajectories)``, from ``sb3_rmp2.envs.EVALUATION_TASKS`` (point reach in and out of
    distribution, the arm on its tasks; other envs: none). ``env_kwargs`` (the training env's
    arguments) apply to the evaluation envs too, so a run whose arguments change the observation
    layout is evaluated on the layout it was trained on; the suite's own arguments win."""
    from functools import partial

    from sb3_rmp2.envs import EVALUATION_TASKS, registered_env_id
    from sb3_rmp2.evaluation import evaluate_episodes_on, evaluate_on

    evaluator = evaluate_on if registered_env_id(env_id) in EVALUATION_TASKS else evaluate_episodes_on
    tasks = evaluation_tasks(env_id)
    return {
        label: partial(evaluator, eval_id, label=label, **{**(env_kwargs or {}), **arguments})
        for label, (eval_id, arguments) in tasks.items()
    }


def plot_extent(env_id: str, env_kwargs: dict[str, Any] | None = None) -> float:
    """Half-width in metres of trajectory plots: the largest view of the evaluation tasks (10 if
    none; 1 for an episode-evaluated simulator env: the Panda's workspace)."""
    from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS, EVALUATION_TASKS, registered_env_id

    env_id = registered_env_id(env_id)
    if env_id in EPISODE_EVALUATION_TASKS:
        return 1.0
    from sb3_rmp2.vec_env import reaching_task_of

    views = [
        reaching_task_of(eval_id, **{**(env_kwargs or {}), **arguments})[0].view
        for eval_id, arguments in EVALUATION_TASKS.get(env_id, {}).values()
    ]
    return max(views, default=10.0)


def evaluate_and_plot(model, config: TrainConfig, directory: Path, seed: int) -> dict[str, Any]:
    from sb3_rmp2.atomic_files import atomic_write_json
    from sb3_rmp2.plots import plot_run_learning_curves, plot_trajectories

    results = {}
    panels = []
    for variant, evaluate in evaluation_suite(config.env, config.env_kwargs).items():
        evaluation = evaluate(model, episodes=config.eval_episodes, seed=config.eval_seed, keep_trajectories=2)
        results[variant] = evaluation.summary()
        for index, trajectory in enumerate(evaluation.trajectories):
            panels.append(
                (f"{VARIANT_LABELS.get(variant, variant)}, task {index}", {f"{config.name} seed {seed}": trajectory})
            )
    atomic_write_json(results, directory / "evaluation.json")
    plot_trajectories(panels, directory / "trajectories.png", plot_extent(config.env, config.env_kwargs))
    plot_run_learning_curves([directory], directory / "learning_curve.png")
    return results


# --- reports --------------------------------------------------------------------------------------
def format_evaluation(results: dict[str, dict[str, Any]]) -> str:
    """The human summary of an evaluation (``{variant: Evaluation.summary()}``), one line a distribution."""
    lines = []
    for variant, result in results.items():
        lines.append(
            f"  {VARIANT_LABELS.get(variant, variant):>19}: return {result['mean_return']:9.2f}"
            f"  success {result['success_rate']:6.1%}  collided {result['collision_rate']:6.1%}"
            f"  final distance {result['final_distance']:.3f} m  ({result['episodes']} episodes)"
        )
    return "\n".join(lines)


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
    if config.preset is None and config.iterations == TrainConfig.iterations and config.timesteps is None:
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
    """Train every seed of ``config`` (in ``config.workers`` processes), print and return the summaries.

    Checked before any run starts: see :func:`check_can_train`.
    """
    check_can_train(config)
    if config.workers == 1 or len(config.seeds) == 1:
        summaries = [train_run(config, seed) for seed in config.seeds]
    else:
        with ProcessPoolExecutor(min(config.workers, len(config.seeds))) as pool:
            summaries = list(pool.map(train_run, [config] * len(config.seeds), config.seeds))
    print_summaries(config, summaries)
    return summaries


# --- saved runs -----------------------------------------------------------------------------------
def saved_run_config(model_path: Path) -> dict[str, Any] | None:
    """The ``config.json`` that train.py wrote beside a saved model, or None."""
    return read_run_config(model_path)


def load_run_model(model_path: Path, algorithm: str | None = None):
    """Load a saved model; the algorithm comes from the config.json train.py writes beside it.
    A file that is no model archive, a config.json that is not train.py's, or a model that does
    not fit the env its config.json names is refused in one line naming the file."""
    model_path = Path(model_path)
    check_model_file(model_path)
    saved = saved_run_config(model_path)
    if algorithm is None:
        if saved is None:
            raise FileNotFoundError(
                f"{model_path.parent / 'config.json'} not found: pass --algorithm for a model train.py did not write"
            )
        algorithm = saved.get("algorithm")
        where = f"{model_path.parent / 'config.json'}: algorithm"
    else:
        where = "--algorithm"
    if algorithm not in ALGORITHMS:
        raise ValueError(f"{where} must be one of {ALGORITHMS}, got {algorithm!r}")
    try:
        model = algorithm_class(algorithm).load(model_path, device="cpu")
    except (KeyError, ValueError, RuntimeError, EOFError) as error:  # an archive of another algorithm or version
        raise ValueError(f"{model_path} does not load as a {algorithm} model: {type(error).__name__}: {error}") from None
    if saved is not None and "env" in saved:
        check_model_fits_env(model, *saved_run_env(model_path), model_path)
    return model


def saved_run_env(model_path: Path) -> tuple[str, dict[str, Any]]:
    """The env id and env arguments of a saved run, from its config.json (point reach without
    arguments if it names none; older config.json files hold the arguments as JSON text)."""
    saved = saved_run_config(model_path) or {}
    env_kwargs = saved.get("env_kwargs") or {}
    if isinstance(env_kwargs, str):
        env_kwargs = json_object(env_kwargs, "config.json: env_kwargs")
    return saved.get("env", "sb3_rmp2/PointReach-v0"), env_kwargs


def saved_run_evaluation_suite(model_path: Path) -> dict[str, Any]:
    """The evaluation suite of a saved run: its env and env arguments from config.json (point reach if none)."""
    return evaluation_suite(*saved_run_env(model_path))
