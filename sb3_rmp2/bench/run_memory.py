"""The driver's memory over runs in one process: RSS after each of ``--runs`` runs of ``train.py``.

``python -m sb3_rmp2.bench.run_memory --env sb3_rmp2/PointReach-v0 --runs 8 --iterations 2``
trains, saves, evaluates and plots ``--runs`` seeds one after another in this process, exactly
as ``train.py train --workers 1`` does (:func:`sb3_rmp2.training.train_run`), and prints the
resident set size after each, with its growth over the first run's. Issue 32's target: growth
after the first run <= 5 %. The largest Python allocations that grew between the first and the
last run are listed with ``--trace`` (tracemalloc; slows the runs).
"""

from __future__ import annotations

import argparse
import gc
import tempfile
import tracemalloc
from pathlib import Path

__all__ = ["main", "resident_megabytes"]


def resident_megabytes() -> float:
    """This process's resident set size in MB (Linux ``/proc``; elsewhere the peak from ``resource``)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv: list[str] | None = None) -> list[float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="sb3_rmp2/PointReach-v0")
    parser.add_argument("--algorithm", default="npg")
    parser.add_argument("--policy", default="rmp2", choices=("rmp2", "nn"))
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--trace", action="store_true", help="list the Python allocations that grew (tracemalloc)")
    args = parser.parse_args(argv)

    import torch

    from sb3_rmp2.training import TrainConfig, train_run

    torch.set_num_threads(1)
    if args.trace:
        tracemalloc.start(10)
    sizes, first_snapshot = [], None
    with tempfile.TemporaryDirectory() as out:
        config = TrainConfig(
            env=args.env,
            algorithm=args.algorithm,
            policy=args.policy,
            iterations=args.iterations,
            n_envs=args.n_envs,
            eval_episodes=args.eval_episodes,
            out=str(Path(out)),
            progress_bar=False,
        )
        label = f"{args.algorithm}-{args.policy} on {args.env}, {args.iterations} iterations each"
        print(f"{args.runs} runs of {label}, one process")
        print("| run | RSS after it (MB) | growth over run 1 |")
        print("|---|---|---|")
        for seed in range(args.runs):
            train_run(config, seed)
            gc.collect()
            sizes.append(resident_megabytes())
            print(f"| {seed + 1} | {sizes[-1]:.0f} | {100 * (sizes[-1] / sizes[0] - 1):+.1f} % |", flush=True)
            if args.trace and seed == 0:
                first_snapshot = tracemalloc.take_snapshot()
    if first_snapshot is not None:
        grown = tracemalloc.take_snapshot().compare_to(first_snapshot, "lineno")
        print("\nPython allocations that grew most after run 1:")
        for stat in grown[:10]:
            print(f"  {stat}")
    return sizes


if __name__ == "__main__":
    main()
