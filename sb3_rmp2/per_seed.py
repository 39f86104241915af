"""``per_seed.csv``: one row per training run (configuration and seed), what a seed-level test reads.

``train.py train`` and ``train.py experiment`` write it into their ``--out`` folder. The columns:
the training return (the last iteration's, the median of the last 10 iterations, the best
iteration's), the training episodes and those with a collision, per evaluation distribution the
deterministic policy's return, success, collision rate and final distance, and the wall time.
``python -m sb3_rmp2.bench.compare_seeds`` compares two of them seed by seed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rmp2.atomic_files import atomic_write_bytes

__all__ = ["saved_summaries", "training_returns", "write_per_seed_csv"]


def training_returns(directory: Path) -> dict[str, float]:
    """The run's training return (``rollout/ep_rew_mean``) over the iterations that logged one (SB3
    logs none before an episode ends): the last, the median of the last 10, the best; NaN if none did."""
    from sb3_rmp2.plots import read_progress

    returns = np.asarray(read_progress(directory).get("rollout/ep_rew_mean", []), dtype=float)
    returns = returns[np.isfinite(returns)]
    if len(returns) == 0:
        nan = float("nan")
        return dict(final_training_return=nan, last_10_median_training_return=nan, best_training_return=nan)
    return dict(
        final_training_return=float(returns[-1]),
        last_10_median_training_return=float(np.median(returns[-10:])),
        best_training_return=float(returns.max()),
    )


def saved_summaries(out: Path, name: str) -> list[dict[str, Any]]:
    """The ``summary.json`` of every finished run of configuration ``name`` under ``out``, by seed
    (so seeds trained by separate commands into one folder are all in it)."""
    summaries = [json.loads(path.read_text()) for path in Path(out).glob(f"{name}-seed*/summary.json")]
    return sorted(summaries, key=lambda summary: summary["seed"])


def write_per_seed_csv(all_summaries: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Write one row per run (the module docstring's columns), atomically.

    ``all_summaries`` maps a configuration to its runs' ``summary.json`` contents.
    """
    rows = []
    for name, summaries in all_summaries.items():
        for summary in summaries:
            row = dict(configuration=name, seed=summary["seed"], **training_returns(Path(summary["directory"])))
            row |= dict(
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
    if not rows:
        raise ValueError("write_per_seed_csv needs at least one run's summary")
    columns = list(rows[0])
    lines = [",".join(columns)] + [
        ",".join(f"{row.get(c, ''):.6g}" if isinstance(row.get(c), float) else str(row.get(c, "")) for c in columns)
        for row in rows
    ]
    atomic_write_bytes(("\n".join(lines) + "\n").encode(), Path(path))
