"""Latency, gradients, scaling and training throughput of the RMP² solvers.

``python -m sb3_rmp2.bench [--quick] [--out DIR] [--only PART ...] [--official PATH --tf-python PY]``
(or ``python -m sb3_rmp2.bench.solver``) prints tables and writes ``scaling.png`` under ``--out``.
Parts: ``latency``, ``gradients``, ``leaves``, ``depth``, ``ppo`` (PPO with each backend forced),
and, from their own modules, ``training`` (:mod:`sb3_rmp2.bench.training_speed`: default settings,
PPO and NPG, both robots), ``first-call`` (:mod:`sb3_rmp2.bench.first_call`) and ``official``
(:mod:`sb3_rmp2.bench.official_tf`, the paper's TensorFlow code; needs ``--official``). Every
number in a table comes from one run, all methods timed side by side on one torch thread; ratios
are against the closed form of the same batch and dtype. Timings are medians of repeated calls
after warm-up.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from sb3_rmp2.rmp.closed_form import point_robot_closed_form_root
from sb3_rmp2.rmp.rmpflow import RMPNode, rmpflow
from sb3_rmp2.rmp.rmps import CollisionBarrier, Damping, LearnedGoalRMP, MaskedRMP
from sb3_rmp2.rmp.solver import resolve, rmp2
from sb3_rmp2.rmp.taskmaps import distance_to_circles
from sb3_rmp2.robots.planar_arm import planar_arm_graph
from sb3_rmp2.robots.point_reach import point_robot_graph


def median_seconds(function: Callable[[], object], repeats: int, budget: float = 2.0) -> float:
    """Median wall time of ``function()``, after two warm-up calls; stops early past ``budget`` seconds."""
    function()
    function()
    times = []
    start = time.perf_counter()
    for _ in range(repeats):
        tick = time.perf_counter()
        function()
        times.append(time.perf_counter() - tick)
        if time.perf_counter() - start > budget:
            break
    return float(np.median(times))


def point_scene(batch: int, obstacles: int, dtype: torch.dtype, seed: int = 0):
    generator = torch.Generator().manual_seed(seed)
    q = (torch.rand(batch, 2, generator=generator, dtype=dtype) - 0.5) * 0.2
    qd = torch.randn(batch, 2, generator=generator, dtype=dtype)
    goal = (torch.rand(batch, 2, generator=generator, dtype=dtype) - 0.5) * 10
    angles = torch.rand(batch, obstacles, generator=generator, dtype=dtype) * 6.283
    distance = 2.0 + torch.rand(batch, obstacles, generator=generator, dtype=dtype) * 3
    centers = q.unsqueeze(1) + distance.unsqueeze(-1) * torch.stack((angles.cos(), angles.sin()), dim=-1)
    radii = 1.0 + 0.5 * torch.rand(batch, obstacles, generator=generator, dtype=dtype)
    active = torch.ones(batch, obstacles, dtype=torch.bool)
    return q, qd, goal, centers, radii, active


def point_tree(goal_rmp, goal, centers, radii, active, barrier, damping) -> RMPNode:
    """The point robot as an RMP-tree: goal, distances and damping hang off the root."""
    root = RMPNode("q")
    root.add_child("goal", lambda q: q, lambda x, xd: goal_rmp(x, xd, goal))
    root.add_child("obstacles", lambda q: distance_to_circles(q, centers, radii), MaskedRMP(barrier, active))
    root.add_child("damping", lambda q: q, damping)
    return root


def point_methods(goal_rmp, scene, compiled_forward):
    """Callables computing qdd for every method on one scene."""
    q, qd, goal, centers, radii, active = scene
    barrier, damping = CollisionBarrier(), Damping()
    graph = point_robot_graph(goal_rmp, goal, centers, radii, active, barrier, damping)
    methods = {
        name: (lambda backend=backend: rmp2(*graph, q, qd, backend=backend))
        for name, backend in (("auto (rmp2 default)", "auto"), ("reverse", "reverse"), ("forward", "forward"))
    }
    methods["forward+compile"] = lambda: compiled_forward(q, qd, goal, centers, radii, active)
    methods["direct"] = lambda: rmp2(*graph, q, qd, backend="direct")
    methods["rmpflow"] = lambda: rmpflow(point_tree(goal_rmp, goal, centers, radii, active, barrier, damping), q, qd)
    methods["closed form"] = lambda: resolve(
        *point_robot_closed_form_root(goal_rmp, goal, centers, radii, active, q, qd, barrier, damping)
    )
    return methods


def make_compiled_forward(goal_rmp):
    barrier, damping = CollisionBarrier(), Damping()

    def policy(q, qd, goal, centers, radii, active):
        return rmp2(*point_robot_graph(goal_rmp, goal, centers, radii, active, barrier, damping), q, qd, backend="forward")

    return torch.compile(policy, dynamic=False)


def latency_table(batches, dtypes, repeats) -> dict:
    print("\n## Solver latency per call, no_grad (ms); ratio to the closed form in brackets")
    results = {}
    for dtype in dtypes:
        torch.manual_seed(0)
        goal_rmp = LearnedGoalRMP().to(dtype)
        compiled = make_compiled_forward(goal_rmp)
        for batch in batches:
            scene = point_scene(batch, 3, dtype)
            methods = point_methods(goal_rmp, scene, compiled)
            with torch.no_grad():
                start = time.perf_counter()
                methods["forward+compile"]()
                compile_seconds = time.perf_counter() - start
                row = {name: median_seconds(method, repeats) for name, method in methods.items()}
            results[(str(dtype).split(".")[-1], batch)] = (row, compile_seconds)
    names = list(next(iter(results.values()))[0])
    print("| dtype | B | " + " | ".join(names) + " | first compiled call (s) |")
    print("|---" * (len(names) + 3) + "|")
    for (dtype, batch), (row, compile_seconds) in results.items():
        base = row["closed form"]
        cells = [f"{row[name] * 1e3:.3f} ({row[name] / base:.1f}x)" for name in names]
        print(f"| {dtype} | {batch} | " + " | ".join(cells) + f" | {compile_seconds:.1f} |")
    return results


def gradient_table(batches, repeats) -> dict:
    print("\n## Forward + backward to the learned goal RMP's weights, float32 (ms)")
    torch.manual_seed(0)
    goal_rmp = LearnedGoalRMP()
    compiled = make_compiled_forward(goal_rmp)
    results = {}
    for batch in batches:
        methods = point_methods(goal_rmp, point_scene(batch, 3, torch.float32), compiled)
        methods.pop("rmpflow")  # its edge Jacobians are detached: values only

        def step(method):
            goal_rmp.zero_grad()
            method().square().sum().backward()

        results[batch] = {
            name: median_seconds(lambda method=method: step(method), repeats) for name, method in methods.items()
        }
    names = list(next(iter(results.values())))
    print("| B | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for batch, row in results.items():
        base = row["closed form"]
        print(f"| {batch} | " + " | ".join(f"{row[n] * 1e3:.2f} ({row[n] / base:.1f}x)" for n in names) + " |")
    return results


def saved_bytes(function: Callable[[], torch.Tensor]) -> int:
    """Bytes of the distinct tensors autograd saves for the backward pass of ``function()``.

    This sees ordinary autograd only: tensors saved inside ``torch.func`` transforms (the forward
    backend) escape the hooks, so that backend's memory is reported as not measured.
    """
    storages: dict[int, int] = {}

    def pack(tensor):
        storage = tensor.untyped_storage()
        storages[storage.data_ptr()] = storage.nbytes()
        return tensor

    with torch.autograd.graph.saved_tensors_hooks(pack, lambda tensor: tensor):
        function()
    return sum(storages.values())


EXPLICIT_LIMIT = {"leaves": 64, "links": 16}
"""Largest sizes at which the explicit-Jacobian methods (direct, rmpflow) are run."""


def measure_with_memory(methods: dict, repeats: int, explicit: bool = True) -> dict:
    """``{name: (median seconds, saved bytes or None for the forward backend)}``.

    ``explicit=False`` skips the explicit-Jacobian methods (direct, rmpflow): they keep a graph
    per Jacobian row, so memory grows with the square of the leaf dimension — a run reached
    20 GiB at 256 obstacles and ran out of the 24 GiB at 1024.
    """
    return {
        name: (median_seconds(method, repeats, budget=1.0), None if name == "forward" else saved_bytes(method))
        for name, method in methods.items()
        if explicit or name not in ("direct", "rmpflow")
    }


def memory_cell(seconds: float, saved: int | None) -> str:
    return f"{seconds * 1e3:.2f} / " + ("n/a" if saved is None else f"{saved / 1024:.0f}")


def print_scaling(size_name: str, results: dict) -> None:
    names = list(next(iter(results.values())))
    print(f"| {size_name} | " + " | ".join(f"{n} ms / KiB saved" for n in names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for size, row in results.items():
        cells = [memory_cell(*row[n]) if n in row else "skipped" for n in names]
        print(f"| {size} | " + " | ".join(cells) + " |")


def leaf_scaling(counts, batch, repeats) -> dict:
    print(f"\n## Scaling with the number of obstacles (leaf dimension), B = {batch}, float32, with grad")
    torch.manual_seed(0)
    goal_rmp = LearnedGoalRMP()
    results = {}
    for count in counts:
        scene = point_scene(batch, count, torch.float32)
        methods = point_methods(goal_rmp, scene, compiled_forward=None)
        methods.pop("forward+compile")
        methods.pop("auto (rmp2 default)")  # the reverse backend at this batch size
        q, qd, goal, centers, radii, active = scene
        per_obstacle = point_robot_graph(goal_rmp, goal, centers, radii, active, CollisionBarrier(), Damping(), "per_obstacle")
        methods = {
            "reverse, per-obstacle leaves": lambda graph=per_obstacle, q=q, qd=qd: rmp2(*graph, q, qd, backend="reverse"),
            **methods,
        }
        results[count] = measure_with_memory(methods, repeats, explicit=count <= EXPLICIT_LIMIT["leaves"])
    print_scaling("obstacles", results)
    return results


def arm_tree(goal_rmp, lengths, goal, centers, radii, active, fractions, barrier, damping) -> RMPNode:
    from sb3_rmp2.robots.planar_arm import planar_arm_joint_positions, planar_arm_link_points

    root = RMPNode("q")
    joints = root.add_child("joints", lambda q: planar_arm_joint_positions(q, lengths).reshape(q.shape[0], -1))

    def unstack(flat):
        return flat.reshape(flat.shape[0], -1, 2)

    joints.add_child("end_effector", lambda flat: unstack(flat)[:, -1], lambda x, xd: goal_rmp(x, xd, goal))
    point_active = active.unsqueeze(1).expand(-1, len(lengths) * len(fractions), -1).reshape(active.shape[0], -1)
    joints.add_child(
        "distances",
        lambda flat: distance_to_circles(planar_arm_link_points(unstack(flat), fractions), centers, radii).reshape(
            flat.shape[0], -1
        ),
        MaskedRMP(barrier, point_active),
    )
    root.add_child("joint_space", lambda q: q, damping)
    return root


def arm_methods(goal_rmp, lengths, goal, centers, radii, active, fractions, barrier, damping, q, qd):
    """Callables computing the arm's qdd for every backend and for message-passing RMPflow."""
    graph = planar_arm_graph(goal_rmp, lengths, goal, centers, radii, active, barrier, damping, fractions)
    methods = {b: (lambda b=b: rmp2(*graph, q, qd, backend=b)) for b in ("reverse", "forward", "direct")}
    tree = (goal_rmp, lengths, goal, centers, radii, active, fractions, barrier, damping)
    methods["rmpflow"] = lambda: rmpflow(arm_tree(*tree), q, qd)
    return methods


def depth_scaling(links_list, batch, repeats) -> dict:
    print(f"\n## Scaling with graph depth: planar arm, 2 control points per link, 3 obstacles, B = {batch}, float32")
    torch.manual_seed(0)
    goal_rmp = LearnedGoalRMP()
    barrier, damping = CollisionBarrier(), Damping()
    fractions = torch.tensor([0.5, 1.0])
    results = {}
    for links in links_list:
        generator = torch.Generator().manual_seed(links)
        lengths = torch.full((links,), 1.0 / links)
        q = torch.rand(batch, links, generator=generator) * 0.3
        qd = torch.randn(batch, links, generator=generator) * 0.1
        goal = torch.rand(batch, 2, generator=generator)
        centers = torch.tensor([[[1.5, 1.5], [-1.5, 0.5], [0.0, -1.8]]]).expand(batch, -1, -1)
        radii = torch.full((batch, 3), 0.2)
        active = torch.ones(batch, 3, dtype=torch.bool)
        methods = arm_methods(goal_rmp, lengths, goal, centers, radii, active, fractions, barrier, damping, q, qd)
        results[links] = measure_with_memory(methods, repeats, explicit=links <= EXPLICIT_LIMIT["links"])
    print_scaling("links", results)
    return results


def ppo_throughput(iterations: int) -> dict:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    import sb3_rmp2
    from sb3_rmp2.vec_env import PointReachVecEnv

    print(f"\n## PPO training throughput, native vector env (32 robots x 100 steps per iteration, {iterations} iterations)")
    rows, warm_up = {}, {}
    for label, policy, kwargs in (
        ("MlpPolicy (paper's baseline)", "MlpPolicy", dict(sb3_rmp2.MLP_BASELINE_KWARGS)),
        ("RMP2Policy reverse", "RMP2Policy", dict(graph_kwargs=dict(backend="reverse"))),
        ("RMP2Policy forward", "RMP2Policy", dict(graph_kwargs=dict(backend="forward"))),
        ("RMP2Policy forward + compile", "RMP2Policy", dict(graph_kwargs=dict(backend="forward", compile_solve=True))),
    ):
        model = PPO(
            policy, VecMonitor(PointReachVecEnv(32)), n_steps=100, batch_size=400, n_epochs=10, seed=0, policy_kwargs=kwargs
        )
        start = time.perf_counter()
        model.learn(3200)  # warm-up iteration (compiles, for the compiled policy)
        warm_up[label] = time.perf_counter() - start
        start = time.perf_counter()
        model.learn(3200 * iterations, reset_num_timesteps=False)
        rows[label] = 3200 * iterations / (time.perf_counter() - start)
    base = rows["MlpPolicy (paper's baseline)"]
    print("| policy | steps/s | wall time per step vs MlpPolicy | first iteration (s) |")
    print("|---|---|---|---|")
    for label, rate in rows.items():
        print(f"| {label} | {rate:,.0f} | {base / rate:.2f}x | {warm_up[label]:.1f} |")
    return rows


def plot_scaling(leaves: dict, depth: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    names = list(next(iter(leaves.values())))
    colors = {name: f"C{index}" for index, name in enumerate(names)}
    for column, (results, xlabel) in enumerate(((leaves, "obstacles (leaf dimension)"), (depth, "links"))):
        for name in names:
            xs = [x for x in results if name in results[x]]
            if not xs:
                continue
            style = dict(marker="o", color=colors[name], label=name)
            axes[2 * column].plot(xs, [results[x][name][0] * 1e3 for x in xs], **style)
            if results[xs[0]][name][1] is not None:
                axes[2 * column + 1].plot(xs, [results[x][name][1] / 1024 for x in xs], **style)
        for axis, ylabel in zip(axes[2 * column : 2 * column + 2], ("ms per call", "KiB saved for backward"), strict=True):
            axis.set_xscale("log", base=2)
            axis.set_yscale("log")
            axis.set_xlabel(xlabel)
            axis.set_ylabel(ylabel)
    for axis in axes:
        axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


PARTS = ("latency", "gradients", "leaves", "depth", "ppo", "training", "first-call", "official")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    parser.add_argument("--out", type=Path, default=Path("runs/bench"))
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--only", choices=PARTS, nargs="+", help="run only these parts")
    parser.add_argument("--official", help="checkout of UWRobotLearning/rmp2, for the 'official' part")
    parser.add_argument("--tf-python", default=sys.executable, help="a python with tensorflow, for the 'official' part")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    # Each (batch, dtype, grad mode) is its own compiled graph of one function; allow them all.
    torch._dynamo.config.recompile_limit = 64
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"torch {torch.__version__}, 1 thread")
    quick = args.quick
    parts = set(args.only or PARTS)
    leaves = depth = None
    if "latency" in parts:
        latency_table(
            [1, 64] if quick else [1, 64, 1024, 16384],
            [torch.float32] if quick else [torch.float32, torch.float64],
            5 if quick else args.repeats,
        )
    if "gradients" in parts:
        gradient_table([64] if quick else [64, 4096], 5 if quick else args.repeats)
    if "leaves" in parts:
        leaves = leaf_scaling([1, 4] if quick else [1, 4, 16, 64, 256, 1024], 8 if quick else 64, 3 if quick else 20)
    if "depth" in parts:
        depth = depth_scaling([2, 4] if quick else [2, 4, 8, 16, 32, 64], 8 if quick else 64, 3 if quick else 20)
    if "ppo" in parts:
        ppo_throughput(1 if quick else 5)
    if "training" in parts:
        from sb3_rmp2.bench import training_speed

        print("\n## Training throughput with default settings")
        training_speed.main(["--iterations", "1", "--max-switch-iterations", "1"] if quick else [])
    if "first-call" in parts:
        from sb3_rmp2.bench import first_call

        print("\n## First iteration and first compiled call, cold and warm")
        first_call.main(["--envs", "sb3_rmp2/PointReach-v0"] if quick else [])
    if "official" in parts:
        if args.official is None:
            print("\n(the 'official' part needs --official PATH, a checkout of UWRobotLearning/rmp2: skipped)")
        else:
            from sb3_rmp2.bench import official_tf

            print("\n## The official TensorFlow RMP² beside ours")
            official_tf.main(["--official", args.official, "--tf-python", args.tf_python])
    if leaves is None or depth is None:
        return
    plot_scaling(leaves, depth, args.out / "scaling.png")
    print(f"\nwrote {args.out / 'scaling.png'}")


if __name__ == "__main__":
    main()
