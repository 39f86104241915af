"""Is one configuration better than another, seed by seed? A sign test on per-seed CSVs.

``python -m sb3_rmp2.bench.compare_seeds NEW.csv [OLD.csv | --against VALUE] [--metrics ...]``
reads the ``per_seed.csv`` that ``train.py train`` / ``experiment`` write (one row per
configuration and seed) and, per metric, counts the seeds on which NEW is above OLD (the same
seed's row) or above a constant (a policy without learning, e.g. the prior alone), and the
one-sided sign test's p-value: the chance of at least that many wins among the seeds that differ
if either were as likely (ties are dropped, as the sign test does). Higher is better for every
metric it reads (returns and success rates); for a count such as collisions, read it reversed.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

DEFAULT_METRICS = ("eval_train_return", "eval_train_success", "eval_ood_return", "eval_ood_success")


def sign_test(wins: int, losses: int) -> float:
    """One-sided p-value of ``wins`` against ``losses`` (ties left out): ``P(X >= wins)``, ``X ~ Bin(n, 1/2)``."""
    if wins < 0 or losses < 0:
        raise ValueError(f"wins and losses must be counts >= 0, got {wins} and {losses}")
    n = wins + losses
    return sum(math.comb(n, k) for k in range(wins, n + 1)) / 2**n


def read_per_seed(path: Path, configuration: str | None = None) -> dict[int, dict[str, float]]:
    """``{seed: {column: value}}`` of one configuration of a per-seed CSV (its only one if ``None``)."""
    with open(path, newline="") as file:
        rows = list(csv.DictReader(file))
    names = sorted({row["configuration"] for row in rows})
    if configuration is None:
        if len(names) != 1:
            raise ValueError(f"{path} holds configurations {names}: name one with --configuration")
        configuration = names[0]
    if configuration not in names:
        raise ValueError(f"{path} has no configuration {configuration!r}; it has {names}")
    return {
        int(row["seed"]): {k: float(v) for k, v in row.items() if k not in ("configuration", "seed") and v != ""}
        for row in rows
        if row["configuration"] == configuration
    }


def compare(
    new: dict[int, dict[str, float]], old: dict[int, dict[str, float]] | None, against: float | None, metric: str
) -> tuple[int, int, int, float]:
    """``(wins, ties, losses, p)`` of ``new`` over ``old`` (seeds in both) or over the constant ``against``."""
    if (old is None) == (against is None):
        raise ValueError("compare needs exactly one of old (per-seed rows) and against (a constant)")
    seeds = sorted(new) if old is None else sorted(set(new) & set(old))
    if not seeds:
        raise ValueError("no seed is in both per-seed CSVs")
    differences = [new[s][metric] - (against if old is None else old[s][metric]) for s in seeds]
    wins = sum(d > 0 for d in differences)
    losses = sum(d < 0 for d in differences)
    return wins, len(differences) - wins - losses, losses, sign_test(wins, losses)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("new", type=Path, help="per_seed.csv of the configuration tested")
    parser.add_argument("old", type=Path, nargs="?", help="per_seed.csv to compare with, seed by seed")
    parser.add_argument("--against", type=float, help="instead of OLD: a constant (one value per metric: use one metric)")
    parser.add_argument("--metrics", nargs="+", default=list(DEFAULT_METRICS), help="per-seed columns (higher is better)")
    parser.add_argument("--configuration", help="NEW's configuration, if its CSV holds several")
    parser.add_argument("--old-configuration", help="OLD's configuration, if its CSV holds several")
    args = parser.parse_args(argv)
    if (args.old is None) == (args.against is None):
        parser.error("give either OLD (a per-seed CSV) or --against VALUE")
    if args.against is not None and len(args.metrics) != 1:
        parser.error("--against compares one metric: give --metrics with one column")
    new = read_per_seed(args.new, args.configuration)
    old = None if args.old is None else read_per_seed(args.old, args.old_configuration)
    print("metric                       wins  ties  losses  one-sided sign test p")
    for metric in args.metrics:
        wins, ties, losses, p = compare(new, old, args.against, metric)
        print(f"{metric:<28} {wins:>4}  {ties:>4}  {losses:>6}  {p:.4f}")


if __name__ == "__main__":
    main()
