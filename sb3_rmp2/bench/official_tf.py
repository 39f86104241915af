"""The official TensorFlow RMP² beside this package's solver, on the point-robot graph.

``python -m sb3_rmp2.bench.official_tf --official PATH [--tf-python PYTHON] [--batches 1 64 1024 16384]``

``PATH`` is a checkout of https://github.com/UWRobotLearning/rmp2 (the paper's code) and
``PYTHON`` an interpreter with TensorFlow 2 (default: this one). The official side runs in that
interpreter, in a child process started between this process's measurements: its ``RMPGraph``
(``solve_rmp2``, a ``tf.function``, Algorithm 1) subclassed for the point robot, with its own
hand-designed RMPs: ``TargetAttractor`` on the position, one ``ObstacleAvoidance`` leaf per
obstacle distance, ``JointDamping`` on ``q`` (its RMPs and parameters from its 3-link config).
This package's side: ``rmp2`` on the same structure (goal, three obstacle distances, damping),
with :class:`GoalAttractor`, :class:`CollisionBarrier` and :class:`Damping`: the same graph and
leaf dimensions, different RMP formulas (the costs are what is compared, not the values). Both in
float64 on one thread, the same states; per call the median after two warm-up calls, no
gradients. Only ``rmp2/rmpgraph/rmpgraph.py``, ``rmp2/rmpgraph/rmps/rmps.py`` and
``rmp2/utils`` of the checkout are loaded (its package ``__init__`` pulls in the robot kinematics,
not needed here).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import torch

from sb3_rmp2.bench.solver import median_seconds, point_scene
from sb3_rmp2.rmp.closed_form import point_robot_closed_form_root
from sb3_rmp2.rmp.rmps import CollisionBarrier, Damping, GoalAttractor
from sb3_rmp2.rmp.solver import resolve, rmp2
from sb3_rmp2.robots.point_reach import point_robot_graph

OFFICIAL_CHILD = r"""
import json, sys, time, types
import numpy as np
import tensorflow as tf
tf.config.threading.set_intra_op_parallelism_threads(1)
tf.config.threading.set_inter_op_parallelism_threads(1)
official = sys.argv[1]
for name, path in (("rmp2", official + "/rmp2"), ("rmp2.rmpgraph", official + "/rmp2/rmpgraph")):
    package = types.ModuleType(name)  # the package without its __init__ (it imports the kinematics)
    package.__path__ = [path]
    sys.modules[name] = package
from rmp2.rmpgraph.rmpgraph import RMPGraph
from rmp2.rmpgraph.rmps.rmps import JointDamping, ObstacleAvoidance, TargetAttractor

TARGET = dict(accel_p_gain=50., accel_d_gain=70., accel_norm_eps=.075, metric_alpha_length_scale=.05,
              min_metric_alpha=.03, max_metric_scalar=1., min_metric_scalar=.5,
              proximity_metric_boost_scalar=20., proximity_metric_boost_length_scale=.02)
COLLISION = dict(margin=0., damping_gain=50., damping_std_dev=.04, damping_robustness_eps=.01,
                 damping_velocity_gate_length_scale=.01, repulsion_gain=800., repulsion_std_dev=.01,
                 metric_modulation_radius=.5, metric_scalar=1., metric_exploder_std_dev=.02,
                 metric_exploder_eps=.001)
DAMPING = dict(accel_d_gain=30., metric_scalar=.005, inertia=.3)

class PointRobotGraph(RMPGraph):
    def __init__(self, obstacles, dtype):
        rmps = [TargetAttractor(dtype=dtype, **TARGET)]
        rmps += [ObstacleAvoidance(dtype=dtype, **COLLISION) for _ in range(obstacles)]
        rmps += [JointDamping(dtype=dtype, **DAMPING)]
        super().__init__(rmps, dtype=dtype)
        self.obstacles = obstacles

    def forward_mapping(self, q, goal, centers, radii):
        distances = tf.norm(q[:, None, :] - centers, axis=2) - radii
        return [q] + [distances[:, k:k + 1] for k in range(self.obstacles)] + [q]

scenes = json.loads(sys.stdin.read())
results = {}
for batch, scene in scenes.items():
    names = ("q", "qd", "goal", "centers", "radii")
    q, qd, goal, centers, radii = (tf.constant(np.array(scene[k]), dtype=tf.float64) for k in names)
    graph = PointRobotGraph(centers.shape[1], tf.float64)
    call = lambda: graph.solve(q, qd, goal=goal, centers=centers, radii=radii).numpy()
    start = time.perf_counter(); call(); first = time.perf_counter() - start
    call()
    times, begin = [], time.perf_counter()
    for _ in range(200):
        tick = time.perf_counter(); call(); times.append(time.perf_counter() - tick)
        if time.perf_counter() - begin > 2.0:
            break
    results[batch] = dict(seconds=float(np.median(times)), first=first, finite=bool(np.isfinite(call()).all()))
print(json.dumps(results))
"""


def run_official_child(child: str, python: str, official: str, payload: object) -> dict:
    """Run the script ``child`` in ``python`` with the checkout path ``official`` as its argument and
    ``payload`` as JSON on its standard input; return the JSON of its last line of output."""
    result = subprocess.run(
        [python, "-c", child, official], input=json.dumps(payload), capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        raise RuntimeError(f"the official RMP² process failed:\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def official_seconds(python: str, official: str, scenes: dict) -> dict:
    return run_official_child(OFFICIAL_CHILD, python, official, scenes)


def ours(batch: int):
    """``{method: seconds}`` for this package on the point-robot graph, float64, no_grad."""
    q, qd, goal, centers, radii, active = point_scene(batch, 3, torch.float64)
    goal_rmp, barrier, damping = GoalAttractor().double(), CollisionBarrier(), Damping()

    def policy(q, qd, goal, centers, radii, active):
        return rmp2(*point_robot_graph(goal_rmp, goal, centers, radii, active, barrier, damping), q, qd, backend="forward")

    compiled = torch.compile(policy, dynamic=False)
    graph = point_robot_graph(goal_rmp, goal, centers, radii, active, barrier, damping)
    methods = {
        "rmp2() default (auto, eager)": lambda: rmp2(*graph, q, qd),
        "forward + compile (RMP2Policy's path once it compiles)": lambda: compiled(q, qd, goal, centers, radii, active),
        "closed form": lambda: resolve(
            *point_robot_closed_form_root(goal_rmp, goal, centers, radii, active, q, qd, barrier, damping)
        ),
    }
    with torch.no_grad():
        return {name: median_seconds(method, 200) for name, method in methods.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--official", required=True, help="checkout of UWRobotLearning/rmp2")
    parser.add_argument("--tf-python", default=sys.executable, help="a python with tensorflow")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 16384])
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = {}
    for batch in args.batches:
        q, qd, goal, centers, radii, _ = point_scene(batch, 3, torch.float64)
        scene = {"q": q, "qd": qd, "goal": goal, "centers": centers, "radii": radii}
        official = official_seconds(args.tf_python, args.official, {str(batch): {k: v.tolist() for k, v in scene.items()}})
        rows[batch] = (official[str(batch)], ours(batch))
    names = list(next(iter(rows.values()))[1])
    print("Time per call (ms), float64, no_grad, one thread; in brackets: the official time / ours (> 1: ours faster).\n")
    print("| B | official TF RMP² (first call s) | " + " | ".join(names) + " | best / closed form |")
    print("|---" * (len(names) + 3) + "|")
    for batch, (official, mine) in rows.items():
        cells = [f"{mine[n] * 1e3:.3f} ({official['seconds'] / mine[n]:.1f}x)" for n in names]
        best = min(mine[n] for n in names if n != "closed form")
        note = "" if official["finite"] else ", non-finite!"
        print(
            f"| {batch} | {official['seconds'] * 1e3:.3f} ({official['first']:.1f}{note}) | "
            + " | ".join(cells)
            + f" | {best / mine['closed form']:.2f} |"
        )


if __name__ == "__main__":
    main()
