"""The configuration of a training run: :class:`TrainConfig` (every option of ``sb3-rmp2 train``,
one field each) and its presets, which the config applies itself."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

from sb3_rmp2.rmp.solver import BACKENDS
from sb3_rmp2.run_inputs import check_seeds
from sb3_rmp2.value_features import VALUE_FEATURES

__all__ = [
    "ALGORITHMS",
    "PAPER_LEARNED_PRESET",
    "PAPER_PRESET",
    "POLICIES",
    "PRESETS",
    "RLFAMILY_NPG",
    "MissingExtraError",
    "TrainConfig",
    "json_object",
]

ALGORITHMS = ("npg", "ppo", "trpo", "a2c")
POLICIES = ("rmp2", "nn")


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
    graph: str | None = field(
        default=None,
        metadata={
            "default_text": "the env's robot's default graph, residual for the shipped robots; paper with --preset"
            " paper, learned with paper-learned",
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
    iterations: int | None = field(
        default=None,
        metadata={"help": "training iterations (rollout + update)", "default_text": "30; 500 with a paper preset"},
    )
    timesteps: int | None = field(
        default=None, metadata={"help": "budget in env steps; overrides --iterations", "default_text": "unset"}
    )
    n_envs: int = field(default=32, metadata={"help": "parallel environments (robots) per rollout"})
    n_steps: int = field(default=100, metadata={"help": "steps per environment per iteration (100 = one episode)"})
    task_repeats: int | None = field(
        default=None,
        metadata={
            "help": "robots per task: groups of this many robots run the same task in step, and NPG takes each"
            " advantage relative to its group's (sibling_baseline, docs/npg.md); must divide --n-envs",
            "default_text": "1; 2 with --preset paper-learned",
        },
    )
    seeds: list[int] | None = field(
        default=None, metadata={"help": "seeds, one run each", "default_text": "0; 0 to 7 with --preset paper-grid"}
    )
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
            " re-parameterised to learn (graph learned, relative value features, rlfamily's NPG settings, two robots per task;"
            " docs/learning.md); paper-grid (experiment only): paper, 8 seeds, and the neural net's grid of the"
            " paper's Fig. 2",
            "choices": ("paper", "paper-learned", "paper-grid"),
            "default_text": "none",
        },
    )
    training_collision_check: str | None = field(
        default=None,
        metadata={
            "default_text": "sampled",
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
            "help": "RMP² solver backend of RMP2Policy's eager calls; auto: reverse below 4096 samples, forward from there"
            " (rmp2()'s rule); the solve is compiled once compiling pays unless a backend is named (or --compile)",
            "choices": ("auto", *BACKENDS),
        },
    )
    compile: bool = field(
        default=False,
        metadata={"help": "torch.compile RMP2Policy's solve from the first call (auto compiles once eager solves took 60 s)"},
    )
    value_features: str | None = field(
        default=None,
        metadata={
            "default_text": "observation; relative with --preset paper-learned",
            "help": "what RMP2Policy's value function reads: observation (the raw observation, the paper's critic) or "
            "relative (goal- and obstacle-relative features; the arm's through its forward kinematics: a better value fit)",
            "choices": VALUE_FEATURES,
        },
    )
    gamma: float = field(default=0.99, metadata={"help": "discount factor"})
    gae_lambda: float | None = field(
        default=None,
        metadata={"help": "GAE lambda of the advantages", "default_text": "0.98; 0.95 with --preset paper-learned"},
    )
    progress_bar: bool = field(default=True, metadata={"help": "show a progress bar (single worker only)"})

    def __post_init__(self) -> None:
        for name in ("env_kwargs", "graph_kwargs", "algorithm_kwargs"):
            option = f"--{name.replace('_', '-')}"
            if isinstance(getattr(self, name), str):  # a JSON text, as the command line and old config.json give it
                setattr(self, name, json_object(getattr(self, name), option))
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"{option} must be a JSON object, got {getattr(self, name)!r}")
        self._apply_preset()
        for item in dataclasses.fields(self):
            allowed = item.metadata.get("choices")
            value = getattr(self, item.name)
            if allowed is not None and value not in allowed and not (value is None and item.default is None):
                raise ValueError(f"--{item.name.replace('_', '-')} must be one of {allowed}, got {value!r}")
        for name in ("iterations", "n_envs", "n_steps", "task_repeats", "workers", "eval_episodes", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.n_envs % self.task_repeats:
            raise ValueError(f"--task-repeats must divide --n-envs={self.n_envs}, got {self.task_repeats}")
        if self.eval_every < 0:
            raise ValueError(f"--eval-every must be >= 0, got {self.eval_every}")
        if self.timesteps is not None and self.timesteps < 1:
            raise ValueError(f"--timesteps must be >= 1, got {self.timesteps}")
        if self.policy != "rmp2" and self.value_features != "observation":
            raise ValueError(f"--value-features {self.value_features} is an RMP2Policy option: use --policy rmp2")
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite exclude each other: continue a run, or replace it")
        check_seeds(self.seeds)

    def _apply_preset(self) -> None:
        """Fill the options left unset (None) from the preset, then from :data:`DEFAULTS`; a JSON
        option given with a preset adds to the preset's, key by key. Once filled, an option is set:
        ``dataclasses.replace`` of a config keeps what its preset gave it."""
        if self.preset is not None and self.preset not in PRESETS:
            raise ValueError(f"--preset must be one of {tuple(PRESETS)}, got {self.preset!r}")
        preset = PRESETS.get(self.preset, {})
        for name, default in DEFAULTS.items():
            if getattr(self, name) is None:
                setattr(self, name, copy.deepcopy(preset.get(name, default)))
        for name in ("env_kwargs", "graph_kwargs", "algorithm_kwargs"):
            if name in preset:
                setattr(self, name, preset[name] | getattr(self, name))

    @property
    def name(self) -> str:
        return f"{self.algorithm}-{self.policy}"

    @property
    def total_timesteps(self) -> int:
        return self.timesteps if self.timesteps is not None else self.iterations * self.n_envs * self.n_steps


DEFAULTS: dict[str, Any] = dict(
    iterations=30,
    seeds=[0],
    graph=None,
    training_collision_check="sampled",
    value_features="observation",
    step_size=None,
    gae_lambda=0.98,
    task_repeats=1,
)
"""The options a preset may set, at their values without one (the fields' default is None: unset).
``graph=None`` is the env's robot's default graph (``Robot.default_graph``), as for RMP2Policy."""

PAPER_PRESET = dict(iterations=500, training_collision_check="sampled", graph="paper")
"""The paper's run length, training-time collision check and policy class (Appendix D.1, D.2); the
step sizes and initial standard deviations per policy are the NPG defaults below (0.1 / 0.0 and 0.05 / e)."""

RLFAMILY_NPG = dict(moment_decay=0.999, cg_max_steps=20, cg_damping=0.1, value_target_lambda=0.98)
"""NPG settings of rlfamily, the code the paper trained with ([4], ``scripts/configs.py`` and its
adaptive second-order update): moving average of ``g^T F^-1 g`` at rate 0.999, 20 CG iterations,
Fisher damping 0.1, TD(0.98) value targets. Its step size ``eta`` bounds the KL of a step by
``eta^2`` where ours bounds it by ``eta^2 / 2``: the paper's 0.1 is our ``0.1 * sqrt(2)``."""

PAPER_LEARNED_PRESET = PAPER_PRESET | dict(
    graph="learned",
    value_features="relative",
    step_size=0.1 * math.sqrt(2),
    gae_lambda=0.95,
    task_repeats=2,
    algorithm_kwargs=RLFAMILY_NPG,
)
"""The paper's run (500 NPG iterations, sampled collision check, its damping) with what made its
policy class learn (docs/learning.md): the ``"learned"`` graph (its goal RMP, and the paper's
barrier made to coast when leaving and to brake half a step early), relative value features,
rlfamily's NPG settings at the paper's step size, and GAE lambda 0.95: a critic error shared along an
episode (the task the critic misjudges) enters an advantage with weight ``(1 - gamma) / (1 - gamma
lambda)``, 0.34 at lambda 0.98 and 0.17 at 0.95; and two robots per task, each the other's baseline
(``task_repeats=2``, NPG's ``sibling_baseline``), which cancels that error instead of weighting it
down (docs/learning.md, section 3)."""

PRESETS: dict[str, dict[str, Any]] = {
    "paper": PAPER_PRESET,
    "paper-learned": PAPER_LEARNED_PRESET,
    "paper-grid": PAPER_PRESET | dict(seeds=list(range(8))),
}
"""``--preset``'s values: options a preset sets where they are not given (``TrainConfig(preset=...)``,
or the command line)."""
assert all(set(preset) <= {*DEFAULTS, "algorithm_kwargs"} for preset in PRESETS.values()), (
    "a preset sets an option DEFAULTS lacks"
)
