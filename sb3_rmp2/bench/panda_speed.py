"""The Franka Panda's RMP² solve beside the official TensorFlow RMP² franka graph (issue 30).

``python -m sb3_rmp2.bench.panda_speed [--batches 1 16 400 4096] [--grad-batches 400]
[--official PATH --tf-python PYTHON] [--skip-compiled]``

Ours: ``URDFArmGraph(spec=URDFReachSpec.shipped("panda"), goal_rmp="residual")`` (train.py's Panda
policy: the tuned attractor with a learned residual, barriers on 29 spheres x 3 obstacles, the floor, the joint limits and 126
self-collision distances, joint damping and a velocity cap), on observations of
``sb3_rmp2/PandaReach-v0`` resets with random joint velocities, float32 observations solved in
float64 (the default). Rows:

- *eager*: the default graph before it compiles (``backend="auto"`` solves eagerly with the
  reverse backend until its eager solves have taken ``compile_after_seconds``): what the first
  calls of a run, the first seconds of control, cost;
- *compiled*: ``compile_solve=True``, what ``backend="auto"`` switches to; the first call's time
  (the compile, warm or cold Inductor caches as the machine has them) and the steady state.

The official side runs in ``PYTHON`` (an interpreter with TensorFlow 2, e.g. ``tensorflow-cpu``
2.16), in a child process started between our measurements: the checkout's
``RobotRMPGraph("franka")`` (its ``franka_config.yaml``: c-space target, joint limits, velocity
cap, target attractor, collision RMPs on 48 control points, damping), float64, with 3 ball
obstacles and a goal; its solve is a ``tf.function`` (Algorithm 1). The two graphs are the same
kind of policy with different leaves (ours has more collision distances and the self-collision
leaf); the costs are what is compared. One thread each; per call the median after warm-up calls.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from collections.abc import Callable

import numpy as np
import torch

from sb3_rmp2.bench.official_tf import run_official_child
from sb3_rmp2.bench.solver import median_seconds

OFFICIAL_CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import tensorflow as tf
tf.config.threading.set_intra_op_parallelism_threads(1)
tf.config.threading.set_inter_op_parallelism_threads(1)
from rmp2.rmpgraph.robotics import RobotRMPGraph
graph = RobotRMPGraph("franka", dtype=tf.float64)
results = {}
for batch in json.loads(sys.stdin.read()):
    rng = np.random.default_rng(batch)
    q = tf.constant(rng.uniform(-0.5, 0.5, (batch, 7)) + graph.default_config.numpy(), tf.float64)
    qd = tf.constant(rng.normal(0.0, 0.5, (batch, 7)), tf.float64)
    goal = tf.constant(rng.uniform([0.3, -0.5, 0.1], [0.7, 0.5, 0.8], (batch, 3)), tf.float64)
    centers = rng.uniform([0.2, -0.6, 0.0], [0.8, 0.6, 0.8], (batch, 3, 3))
    obstacles = tf.constant(np.concatenate([centers, np.full((batch, 3, 1), 0.05)], -1).reshape(batch, 12), tf.float64)
    call = lambda: graph(q, qd, goal=goal, obstacles=obstacles).numpy()
    start = time.perf_counter(); call(); first = time.perf_counter() - start
    call()
    times, begin = [], time.perf_counter()
    for _ in range(200):
        tick = time.perf_counter(); call(); times.append(time.perf_counter() - tick)
        if time.perf_counter() - begin > 3.0:
            break
    results[batch] = dict(seconds=float(np.median(times)), first=first, finite=bool(np.isfinite(call()).all()))
print(json.dumps(results))
"""


def official_seconds(python: str, official: str, batches: list[int]) -> dict[int, dict]:
    """``{batch: {"seconds", "first", "finite"}}`` of the official franka graph, run by ``python``."""
    rows = run_official_child(OFFICIAL_CHILD, python, official, batches)
    return {int(batch): row for batch, row in rows.items()}


def panda_observations(batch: int, seed: int = 0) -> torch.Tensor:
    """``(batch, n_obs)`` float32 observations of PandaReach-v0 resets, with random joint velocities."""
    import gymnasium as gym

    import sb3_rmp2  # noqa: F401  (registers the envs)
    from sb3_rmp2.envs.spec import URDFReachSpec

    env = gym.make("sb3_rmp2/PandaReach-v0")
    resets = [env.reset(seed=seed + index)[0] for index in range(min(batch, 64))]
    env.close()
    observations = np.array([resets[index % len(resets)] for index in range(batch)])
    spec = URDFReachSpec.shipped("panda")
    observations[:, spec.velocity] = np.random.default_rng(seed).normal(0.0, 0.5, (batch, spec.configuration_dim))
    return torch.as_tensor(observations, dtype=torch.float32)


def timed_first_call(function: Callable[[], object]) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def ours(batches: list[int], grad_batches: list[int], compiled: bool) -> dict[tuple[str, int], dict]:
    """``{(row, batch): {"seconds", "first"}}`` for our Panda graph; rows: eager / compiled, no grad / with grad."""
    from sb3_rmp2.envs.spec import URDFReachSpec
    from sb3_rmp2.robots.urdf_arm import URDFArmGraph

    torch.manual_seed(0)
    eager = URDFArmGraph(spec=URDFReachSpec.shipped("panda"), goal_rmp="residual", compile_solve=False)
    fast = URDFArmGraph(spec=URDFReachSpec.shipped("panda"), goal_rmp="residual", compile_solve=True)
    fast.load_state_dict(eager.state_dict())
    results = {}
    for batch in sorted(set(batches) | set(grad_batches)):
        observation = panda_observations(batch)
        graphs = {"eager": eager, "compiled": fast} if compiled else {"eager": eager}
        for name, graph in graphs.items():
            if batch in batches:
                with torch.no_grad():
                    call = functools.partial(graph, observation)
                    first = timed_first_call(call)
                    results[(f"{name}, no grad", batch)] = dict(first=first, seconds=median_seconds(call, 200, 3.0))
            if batch in grad_batches:

                def forward_backward(graph=graph, observation=observation):
                    graph(observation).square().sum().backward()

                first = timed_first_call(forward_backward)
                results[(f"{name}, forward + backward", batch)] = dict(
                    first=first, seconds=median_seconds(forward_backward, 50, 5.0)
                )
        if compiled:
            with torch.no_grad():
                difference = (fast(observation) - eager(observation)).abs().max().item()
            print(f"(B = {batch}: compiled and eager actions differ by {difference:.1e} at most)", flush=True)
    return results


def main(argv: list[str] | None = None) -> dict[tuple[str, int], dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 16, 400, 4096])
    parser.add_argument("--grad-batches", type=int, nargs="*", default=[400], help="batches timed with a backward pass")
    parser.add_argument("--official", help="checkout of UWRobotLearning/rmp2 (none: our rows only)")
    parser.add_argument("--tf-python", default=sys.executable, help="a python with tensorflow")
    parser.add_argument("--skip-compiled", action="store_true", help="eager rows only (no compile)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    official = official_seconds(args.tf_python, args.official, args.batches) if args.official else {}
    mine = ours(args.batches, args.grad_batches, not args.skip_compiled)
    print("\nPanda RMP² solve, ms per call (one thread); first call in brackets (s); x: official / ours (> 1: ours faster)\n")
    print("| B | official TF franka graph | " + " | ".join(dict.fromkeys(row for row, _ in mine)) + " |")
    rows = list(dict.fromkeys(row for row, _ in mine))
    print("|---" * (len(rows) + 2) + "|")
    for batch in sorted({batch for _, batch in mine}):
        reference = official.get(batch)
        cells = [f"{reference['seconds'] * 1e3:.2f} ({reference['first']:.0f})" if reference else "-"]
        for row in rows:
            result = mine.get((row, batch))
            if result is None:
                cells.append("-")
                continue
            ratio = f", {reference['seconds'] / result['seconds']:.1f}x" if reference and "no grad" in row else ""
            cells.append(f"{result['seconds'] * 1e3:.2f} ({result['first']:.1f}{ratio})")
        print(f"| {batch} | " + " | ".join(cells) + " |")
    return mine


if __name__ == "__main__":
    main()
