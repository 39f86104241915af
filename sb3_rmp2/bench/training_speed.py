"""Training throughput with default settings: RMP2Policy against MlpPolicy, PPO and NPG, both robots.

``python -m sb3_rmp2.bench.training_speed [--algorithms ppo npg] [--envs ...] [--iterations 5]``
builds each model exactly as ``train.py`` does with its defaults (32 robots x 100 steps per
iteration; NPG: 10 CG steps, value fit 10 epochs of 128; PPO: 10 epochs of minibatch 400) and
trains it one iteration at a time, in one process on one torch thread, the policies one after
another. For RMP2Policy (``backend="auto"``) it trains until the graph has switched to the
compiled solve, then on until an iteration compiles nothing (Dynamo's count of compiled graphs
tells), then times ``--iterations`` more. Printed per row: the first iteration, the eager
iterations before the switch (mean), the iterations in which it compiled (count and total), the
steady state (median), and a whole run of ``--run-iterations`` put together from those parts
(first + eager + compiling + steady x the rest), relative to MlpPolicy's.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

DEFAULT_ENVS = ("sb3_rmp2/PointReach-v0", "sb3_rmp2/PlanarArmReach-v0")


def iteration_times(model, steps_per_iteration: int, iterations: int) -> list[float]:
    times = []
    for _ in range(iterations):
        start = time.perf_counter()
        model.learn(steps_per_iteration, reset_num_timesteps=False)
        times.append(time.perf_counter() - start)
    return times


def measure(
    algorithm: str, env_id: str, iterations: int, max_switch_iterations: int, n_envs: int | None = None
) -> dict[str, dict]:
    """Both policies' rows of one table. MlpPolicy's eager-phase iterations run interleaved with
    RMP2Policy's, and the steady-state iterations alternate between the two models, so that
    whatever else the machine does slows both alike."""
    from sb3_rmp2.training import TrainConfig, make_env, make_model

    with tempfile.TemporaryDirectory() as directory:
        models, rows = {}, {}
        for label, policy in (("MlpPolicy", "nn"), ("RMP2Policy", "rmp2")):
            sizes = {} if n_envs is None else {"n_envs": n_envs}
            config = TrainConfig(algorithm=algorithm, policy=policy, env=env_id, progress_bar=False, **sizes)
            models[label] = make_model(config, 0, make_env(config, 0), Path(directory) / policy)
            steps = config.n_envs * config.n_steps
            rows[label] = dict(first=iteration_times(models[label], steps, 1)[0], steps=steps, before_switch=[])
        mlp, rmp2 = models["MlpPolicy"], models["RMP2Policy"]
        graph = rmp2.policy.graph
        switch: list[float] = []
        while not graph.uses_compiled_solve() and len(rows["RMP2Policy"]["before_switch"]) < max_switch_iterations:
            rows["RMP2Policy"]["before_switch"] += iteration_times(rmp2, steps, 1)
            rows["MlpPolicy"]["before_switch"] += iteration_times(mlp, steps, 1)
        if graph.uses_compiled_solve():
            if rows["RMP2Policy"]["before_switch"]:  # the threshold was crossed inside the last of those
                switch.append(rows["RMP2Policy"]["before_switch"].pop())
            # Each grad mode and batch size compiles at its first call, which may come an iteration
            # or two after the switch (NPG's Fisher batch): those iterations belong to the switch,
            # not to the steady state (a Panda NPG table once counted two of them as steady).
            while len(switch) < max_switch_iterations:
                before = compiled_graphs()
                seconds = iteration_times(rmp2, steps, 1)[0]
                if compiled_graphs() == before:
                    break
                switch.append(seconds)
        steady: dict[str, list[float]] = {"MlpPolicy": [], "RMP2Policy": []}
        if graph.uses_compiled_solve() and len(switch) < max_switch_iterations:
            steady["RMP2Policy"].append(seconds)  # the iteration that compiled nothing
            steady["MlpPolicy"] += iteration_times(mlp, steps, 1)
        while len(steady["RMP2Policy"]) < iterations:
            for label, model in models.items():
                steady[label] += iteration_times(model, steps, 1)
    for label, row in rows.items():
        row["steady"] = float(np.median(steady[label]))
    rows["RMP2Policy"].update(switch=switch or None, compiled=graph.uses_compiled_solve())
    return rows


def compiled_graphs() -> int:
    """How many graphs Dynamo has compiled in this process (a private counter of torch's; it
    only tells whether an iteration compiled)."""
    from torch._dynamo.utils import counters

    return int(counters["stats"]["unique_graphs"])


def whole_run_seconds(row: dict, run_iterations: int) -> float:
    """A ``run_iterations`` run put together from the measured parts of one table row."""
    parts = [row["first"], *row["before_switch"], *(row.get("switch") or [])]
    return sum(parts) + max(run_iterations - len(parts), 0) * row["steady"]


def print_table(algorithm: str, env_id: str, rows: dict[str, dict], run_iterations: int) -> None:
    base = rows["MlpPolicy"]["steady"]
    base_run = whole_run_seconds(rows["MlpPolicy"], run_iterations)
    mlp_eager = rows["MlpPolicy"]["before_switch"]
    base_eager = float(np.median(mlp_eager)) if mlp_eager else base
    print(f"\n### {algorithm.upper()} on {env_id}, default settings ({rows['MlpPolicy']['steps']} env steps per iteration)\n")
    print(
        "| policy | first iteration (s) | eager iterations after the first: count, mean s (x MLP's, interleaved) "
        "| iterations that compiled: count, total (s) | steady state s per iteration (x MLP) "
        f"| a {run_iterations}-iteration run from these parts, s (x MLP) |"
    )
    print("|---|---|---|---|---|---|")
    for label, row in rows.items():
        eager = row["before_switch"]
        if label == "MlpPolicy":
            eager_cell, switch_cell = "-", "-"
        else:
            mean = float(np.mean(eager)) if eager else float("nan")
            eager_cell = f"{len(eager)}, {mean:.2f} ({mean / base_eager:.2f}x)"
            switch_cell = "-" if row["switch"] is None else f"{len(row['switch'])}, {sum(row['switch']):.1f}"
        note = "" if label == "MlpPolicy" or row["compiled"] else " (not compiled)"
        steady = f"{row['steady']:.2f} ({row['steady'] / base:.2f}x)"
        run = whole_run_seconds(row, run_iterations)
        run_cell = f"{run:.0f} ({run / base_run:.2f}x)"
        print(f"| {label}{note} | {row['first']:.2f} | {eager_cell} | {switch_cell} | {steady} | {run_cell} |")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algorithms", nargs="+", default=["ppo", "npg"], choices=["ppo", "npg"])
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS))
    parser.add_argument("--iterations", type=int, default=10, help="steady-state iterations timed, per policy")
    parser.add_argument(
        "--max-switch-iterations", type=int, default=300, help="give up waiting for the compiled solve after this many"
    )
    parser.add_argument("--n-envs", type=int, default=None, help="robots per rollout (default: train.py's)")
    parser.add_argument("--run-iterations", type=int, default=100, help="length of the whole run put together from the parts")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread")
    tables = {}
    for algorithm in args.algorithms:
        for env_id in args.envs:
            rows = measure(algorithm, env_id, args.iterations, args.max_switch_iterations, args.n_envs)
            print_table(algorithm, env_id, rows, args.run_iterations)
            tables[(algorithm, env_id)] = rows
    return tables


if __name__ == "__main__":
    main()
