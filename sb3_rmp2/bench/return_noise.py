"""How much of a policy's return a value function can explain at all.

``python -m sb3_rmp2.bench.return_noise RUN [RUN ...] [--tasks 50] [--repeats 8] [--seed 50000]``
loads each run's ``model.zip`` and rolls its *stochastic* policy out ``repeats`` times from each
of ``tasks`` start states (env seeds ``seed, seed + 1, ...``; the training env's arguments). The
discounted return from the start state (the model's gamma) splits into the variance across start
states (what any value function could predict) and the mean variance among the repeats of one
start state (the exploration noise's, which none can). Their ratio bounds the explained variance
at the first step: ``between / (between + within)``. Printed beside it: the critic's own
explained variance at that step, ``1 - Var(G - V(s0)) / Var(G)``, and its R² against the per-task
mean returns. docs/results.md (the arm) reads it.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class ReturnNoise:
    """Start-state returns of one run's stochastic policy, split by their source of variance."""

    run: str
    mean_return: float
    between_variance: float  # of the per-task mean returns
    within_variance: float  # mean over tasks of the variance among repeats
    ceiling: float  # between / (between + within): the explained variance a perfect V(s0) reaches
    distance_ceiling: float  # the same of the distance part alone (no collision penalty)
    collided_share: float  # of the episodes, those whose return holds a collision penalty
    critic_explained_variance: float  # 1 - Var(G - V(s0)) / Var(G) over all episodes
    critic_r2_to_task_means: float  # 1 - mean (mean G - V(s0))^2 / Var(mean G)


def start_returns(
    model, env_id: str, env_kwargs: dict, tasks: int, repeats: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discounted returns ``(tasks, repeats)`` of ``model``'s stochastic policy from each task's
    start state, their distance part (``-info["distance_to_goal"]`` per step; the rest is the
    collision penalty), and the critic's value of that state ``(tasks,)``."""
    import gymnasium as gym
    import torch

    import sb3_rmp2  # noqa: F401  (registers the envs)

    torch.manual_seed(seed)
    envs = [gym.make(env_id, **env_kwargs) for _ in range(tasks * repeats)]
    try:
        observations = np.stack([env.reset(seed=seed + index // repeats)[0] for index, env in enumerate(envs)])
        with torch.no_grad():
            first = torch.as_tensor(observations[::repeats], dtype=torch.float32, device=model.device)
            values = model.policy.predict_values(first).cpu().numpy().ravel()
        returns, distance_part = np.zeros(len(envs)), np.zeros(len(envs))
        discount = np.ones(len(envs))
        running = np.ones(len(envs), dtype=bool)
        model.policy.set_training_mode(False)
        while running.any():
            actions, _ = model.predict(observations, deterministic=False)
            for index in np.flatnonzero(running):
                observations[index], reward, terminated, truncated, info = envs[index].step(actions[index])
                returns[index] += discount[index] * reward
                distance_part[index] -= discount[index] * info["distance_to_goal"]
                discount[index] *= model.gamma
                running[index] = not (terminated or truncated)
    finally:
        for env in envs:
            env.close()
    return returns.reshape(tasks, repeats), distance_part.reshape(tasks, repeats), values


def split_variance(returns: np.ndarray) -> tuple[float, float]:
    """Variance of the per-task means of ``returns`` ``(tasks, repeats)`` and the mean variance
    among one task's repeats (unbiased)."""
    return float(returns.mean(axis=1).var()), float(returns.var(axis=1, ddof=1).mean())


def return_noise(run: Path, tasks: int = 50, repeats: int = 8, seed: int = 50_000) -> ReturnNoise:
    """:class:`ReturnNoise` of the run in directory ``run`` (its ``model.zip`` and ``config.json``)."""
    from sb3_rmp2.training import algorithm_class

    if tasks < 2 or repeats < 2:
        raise ValueError(f"tasks and repeats must be >= 2, got tasks={tasks}, repeats={repeats}")
    if not (run / "model.zip").is_file() or not (run / "config.json").is_file():
        raise FileNotFoundError(f"run {run} has no model.zip and config.json: not a finished run directory")
    config = json.loads((run / "config.json").read_text())
    model = algorithm_class(config["algorithm"]).load(run / "model.zip", device="cpu")
    returns, distance_part, values = start_returns(model, config["env"], config.get("env_kwargs") or {}, tasks, repeats, seed)
    task_means = returns.mean(axis=1)
    between, within = split_variance(returns)
    distance_between, distance_within = split_variance(distance_part)
    residual = returns - values[:, None]
    return ReturnNoise(
        run=str(run),
        mean_return=float(returns.mean()),
        between_variance=between,
        within_variance=within,
        ceiling=between / (between + within),
        distance_ceiling=distance_between / (distance_between + distance_within),
        collided_share=float(np.mean(returns < distance_part - 1e-6)),
        critic_explained_variance=float(1 - residual.var() / returns.var()),
        critic_r2_to_task_means=float(1 - np.mean((task_means - values) ** 2) / between),
    )


def main(argv: list[str] | None = None) -> list[ReturnNoise]:
    parser = argparse.ArgumentParser(prog="python -m sb3_rmp2.bench.return_noise", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories (with model.zip and config.json)")
    parser.add_argument("--tasks", type=int, default=50, help="start states (env seeds seed, seed + 1, ...)")
    parser.add_argument("--repeats", type=int, default=8, help="stochastic episodes from each start state")
    parser.add_argument("--seed", type=int, default=50_000, help="first env seed (validation tasks: 50000)")
    args = parser.parse_args(argv)
    results = [return_noise(run, args.tasks, args.repeats, args.seed) for run in args.runs]
    print(f"start-state returns of the stochastic policy, {args.tasks} tasks x {args.repeats} episodes, seeds {args.seed}+")
    header = ("mean G", "var across", "var within", "EV ceiling", "critic EV", "R2 means", "collided", "ceiling, no penalty")
    print(f"{'run':<44} " + " ".join(f"{name:>{max(len(name), 9)}}" for name in header))
    for r in results:
        row = (r.mean_return, r.between_variance, r.within_variance, r.ceiling, r.critic_explained_variance)
        row += (r.critic_r2_to_task_means, r.collided_share, r.distance_ceiling)
        cells = (f"{value:>{max(len(name), 9)}.2f}" for name, value in zip(header, row, strict=True))
        print(f"{r.run[-44:]:<44} " + " ".join(cells))
    return results


if __name__ == "__main__":
    main()
