"""``per_seed.csv``: one row per training run (configuration and seed), what a seed-level test reads.

``train.py train`` and ``train.py experiment`` write it into their ``--out`` folder. The columns:
the training return (the last iteration's, the median of the last 10 iterations, the best
iteration's), the training episodes and those with a collision, per evaluation distribution the
deterministic policy's return, success, collision rate and final distance, and the wall time.
``python -m sb3_rmp2.bench.compare_seeds`` compares two of them seed by seed.

Evaluations made later (``train.py evaluate MODEL --json RUN/NAME.json``, say on fresh tasks) join
their run's row as more columns, ``PREFIX_<distribution>_return`` and so on::

    python -m sb3_rmp2.per_seed OUT/per_seed.csv --prefix fresh OUT/*-seed*/fresh.json
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rmp2.atomic_files import atomic_write_bytes

__all__ = ["add_evaluation_columns", "saved_summaries", "training_returns", "write_per_seed_csv"]

# An evaluation's summary entries, by the column suffix they become.
_EVALUATION_COLUMNS = {
    "return": "mean_return",
    "success": "success_rate",
    "collided": "collision_rate",
    "final_distance": "final_distance",
}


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
            row |= _evaluation_columns("eval", summary.get("evaluation", {}))
            rows.append(row | {"wall_seconds": summary["wall_seconds"]})
    if not rows:
        raise ValueError("write_per_seed_csv needs at least one run's summary")
    _write_rows(rows, list(rows[0]), Path(path))


def _evaluation_columns(prefix: str, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``{PREFIX_<distribution>_<suffix>: value}`` of an evaluation's results by distribution."""
    return {
        f"{prefix}_{variant}_{suffix}": result[key]
        for variant, result in results.items()
        for suffix, key in _EVALUATION_COLUMNS.items()
    }


def _write_rows(rows: list[dict[str, Any]], columns: list[str], path: Path) -> None:
    lines = [",".join(columns)] + [
        ",".join(f"{row.get(c, ''):.6g}" if isinstance(row.get(c), float) else str(row.get(c, "")) for c in columns)
        for row in rows
    ]
    atomic_write_bytes(("\n".join(lines) + "\n").encode(), path)


def add_evaluation_columns(path: Path, evaluations: Sequence[Path], prefix: str) -> None:
    """Add (or replace) the columns ``PREFIX_<distribution>_return``, ``_success``, ``_collided``
    and ``_final_distance`` of ``per_seed.csv`` at ``path`` from evaluation JSON files, atomically.

    Each JSON (``train.py evaluate --json``) must lie in its run's folder, beside the
    ``summary.json`` whose configuration and seed name the row it joins; a row without one keeps
    those columns empty.
    """
    if not prefix.isidentifier():
        raise ValueError(f"prefix must be a word such as 'fresh' (letters, digits, _), got {prefix!r}")
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise ValueError(f"{path} has no rows to add evaluations to")
    by_run = {(row["configuration"], row["seed"]): row for row in rows}
    columns = list(rows[0])
    for evaluation in map(Path, evaluations):
        summary_path = evaluation.parent / "summary.json"
        if not summary_path.is_file():
            raise ValueError(f"{evaluation} must lie in a run's folder beside its summary.json (none at {summary_path})")
        seed = json.loads(summary_path.read_text())["seed"]
        configuration = evaluation.parent.name.removesuffix(f"-seed{seed}")
        row = by_run.get((configuration, str(seed)))
        if row is None:
            raise ValueError(f"{path} has no row for configuration {configuration!r}, seed {seed} (from {evaluation})")
        added = _evaluation_columns(prefix, json.loads(evaluation.read_text()))
        row |= added
        columns += [column for column in added if column not in columns]
    _write_rows(rows, columns, Path(path))


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m sb3_rmp2.per_seed CSV --prefix PREFIX EVALUATION.json...`` (module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m sb3_rmp2.per_seed", description=add_evaluation_columns.__doc__)
    parser.add_argument("per_seed", type=Path, help="the per_seed.csv to add columns to")
    parser.add_argument("evaluations", type=Path, nargs="+", help="train.py evaluate --json files, each in its run's folder")
    parser.add_argument("--prefix", required=True, help="the new columns' prefix, e.g. fresh")
    arguments = parser.parse_args(argv)
    add_evaluation_columns(arguments.per_seed, arguments.evaluations, arguments.prefix)
    print(f"wrote {arguments.per_seed}")


if __name__ == "__main__":
    main()
