"""How a trained model is evaluated: the task distributions of its env, their evaluators, the
final evaluation of a run with its trajectory and learning-curve plots, and its one-line summaries."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sb3_rmp2.run_config import TrainConfig

__all__ = ["VARIANT_LABELS", "evaluate_and_plot", "evaluation_suite", "evaluation_tasks", "format_evaluation", "plot_extent"]

VARIANT_LABELS = {"train": "in distribution", "ood": "out of distribution", "arm": "arm tasks"}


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
