"""The driver's memory over runs in one process: RSS after each of ``--runs`` runs of ``train.py``.

``python -m sb3_rmp2.bench.run_memory --env sb3_rmp2/PointReach-v0 --runs 8 --iterations 2``
trains, saves, evaluates and plots ``--runs`` seeds one after another in this process, exactly
as ``train.py train --workers 1`` does (:func:`sb3_rmp2.training.train_run`), and prints the
resident set size after each, with its growth over the first run's. Issue 32's target: growth
after the first run <= 5 %. The largest Python allocations that grew between the first and the
last run are listed with ``--trace`` (tracemalloc; slows the runs). ``--trim`` hands the C
allocator's free pages back to the system after each run (glibc's ``malloc_trim``), which tells
memory that is held from memory that is only kept free (a run does it itself since it was found;
``--no-trim-in-run`` measures without that). ``--per-iteration`` prints the RSS after
every iteration of each run (one long run: is its memory flat?).
"""

from __future__ import annotations

import argparse
import gc
import tempfile
import tracemalloc
from pathlib import Path

from sb3_rmp2.process_memory import release_free_memory, resident_megabytes

__all__ = ["main"]


def rss_per_iteration_callback():
    """An SB3 callback that prints the RSS at the end of each rollout (iteration)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class PrintResidentMemory(BaseCallback):
        def _on_rollout_end(self) -> None:
            iteration = self.model.num_timesteps // self.model.n_steps // self.model.n_envs
            print(f"|   iteration {iteration} | {resident_megabytes():.0f} | |", flush=True)

        def _on_step(self) -> bool:
            return True

    return PrintResidentMemory()


def main(argv: list[str] | None = None) -> list[float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="sb3_rmp2/PointReach-v0")
    parser.add_argument("--algorithm", default="npg")
    parser.add_argument("--policy", default="rmp2", choices=("rmp2", "nn"))
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--backend", default="auto", help="RMP2Policy's backend (a named one never compiles)")
    parser.add_argument("--trace", action="store_true", help="list the Python allocations that grew (tracemalloc)")
    parser.add_argument("--trim", action="store_true", help="malloc_trim(0) after each run here too (glibc)")
    parser.add_argument("--no-trim-in-run", action="store_true", help="runs do not trim their freed memory (as before)")
    parser.add_argument("--per-iteration", action="store_true", help="also print the RSS after every iteration")
    args = parser.parse_args(argv)

    import torch

    import sb3_rmp2.training
    from sb3_rmp2.training import TrainConfig, train_run

    torch.set_num_threads(1)
    if args.no_trim_in_run:
        sb3_rmp2.training.release_free_memory = lambda: False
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
            backend=args.backend,
            out=str(Path(out)),
            progress_bar=False,
        )
        label = f"{args.algorithm}-{args.policy} on {args.env}, {args.iterations} iterations each"
        if args.per_iteration:  # one long run's training loop (no evaluation), RSS per iteration
            from sb3_rmp2.training import make_env, make_model

            env = make_env(config, seed=0)
            print(f"one run of {label}: RSS after each iteration")
            print("| iteration | RSS (MB) | |")
            print("|---|---|---|")
            make_model(config, 0, env, Path(out)).learn(config.total_timesteps, callback=rss_per_iteration_callback())
            env.close()
            return [resident_megabytes()]
        print(f"{args.runs} runs of {label}, one process")
        print("| run | RSS after it (MB) | growth over run 1 |")
        print("|---|---|---|")
        for seed in range(args.runs):
            train_run(config, seed)
            gc.collect()
            if args.trim:
                release_free_memory()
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
