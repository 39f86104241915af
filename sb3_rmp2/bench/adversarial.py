"""Adversarial states through the point-reach RMP² policy: exceptions, non-finite actions, float32 vs float64.

    python -m sb3_rmp2.bench.adversarial [--states 1000000] [--out docs/figures/numerics]

States (observations of ``sb3_rmp2/PointReach-v0``'s layout) are drawn per case:

- ``inside``: the robot inside an obstacle, anywhere between its centre and its boundary;
- ``near_centre``: a few float32 ulp (up to 1e-5) from an obstacle's centre, exactly on it included;
- ``boundary``: clearance 1e-3 … 0.1, approaching at 0.1 … 10 m/s;
- ``coincident``: two or three obstacles with one centre (and often one radius), the robot near it;
- ``box``: every coordinate anywhere in the observation box the env can produce (±50);
- ``large``: coordinates up to ``RMPGraph.max_observation`` (1e6), far outside anything the env produces.

Every state is rounded to float32 once, so both dtypes see the same numbers. For each learned-RMP
weight scale (×1, ×10, ×100 of a random initialisation) and each backend, the policy's action is
computed with float32 weights and observations (what SB3 runs) and with float64 ones; the table
counts exceptions, non-finite actions and rows whose clipped actions differ by more than 0.1.
Observations beyond ``max_observation`` must be refused with a ValueError, which is checked too.
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numpy as np
import torch

from sb3_rmp2.envs.spec import DEFAULT_SPEC, PLACEHOLDER_RADIUS
from sb3_rmp2.robots.point_reach import PointReachGraph

CASES = ("inside", "near_centre", "boundary", "coincident", "box", "large")
WEIGHT_SCALES = (1.0, 10.0, 100.0)
BACKENDS = ("reverse", "forward", "direct")
AGREEMENT = 0.1  # largest allowed |clip(a32) - clip(a64)|, in action units


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)


def sample_states(case: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` observations ``(n, 15)`` of one case, rounded to float32 (returned as float64)."""
    spec = DEFAULT_SPEC
    observation = np.zeros((n, spec.size))
    centers = rng.uniform(-5.0, 5.0, (n, spec.max_obstacles, 2))
    radii = rng.uniform(1.0, 2.0, (n, spec.max_obstacles))
    radii[rng.random((n, spec.max_obstacles)) < 0.3] = PLACEHOLDER_RADIUS
    radii[:, 0] = rng.uniform(0.5, 2.0, n)  # obstacle 0 is always there: the cases place the robot at it
    velocity = rng.uniform(-5.0, 5.0, (n, 2))
    goal = rng.uniform(-5.0, 5.0, (n, 2))
    direction = _unit(rng, n)
    if case == "inside":
        position = centers[:, 0] + rng.uniform(0.0, 1.0, (n, 1)) * radii[:, :1] * direction
    elif case == "near_centre":
        ulps = np.floor(rng.uniform(0.0, 1.0, (n, 1)) ** 3 * 84)  # 0 … 84 float32 ulp at |c| ~ 5: up to 1e-5
        position = centers[:, 0] + ulps * np.spacing(np.float32(5.0)) * direction
    elif case == "boundary":
        clearance = 10.0 ** rng.uniform(-3.0, -1.0, (n, 1))
        position = centers[:, 0] + (radii[:, :1] + clearance) * direction
        speed = rng.uniform(0.1, 10.0, (n, 1))
        velocity = -speed * direction + rng.uniform(-1.0, 1.0, (n, 1)) * speed * _unit(rng, n)
    elif case == "coincident":
        shared = rng.integers(2, spec.max_obstacles + 1, n)
        for k in range(1, spec.max_obstacles):
            same = shared > k
            centers[same, k] = centers[same, 0]
            equal_radius = same & (rng.random(n) < 0.5)
            radii[equal_radius, k] = radii[equal_radius, 0]
            radii[same & ~equal_radius, k] = rng.uniform(0.5, 2.0, int((same & ~equal_radius).sum()))
        position = centers[:, 0] + rng.uniform(0.0, 1.5, (n, 1)) * radii[:, :1] * direction
    elif case == "box":
        bound = 50.0
        position, velocity, goal = (rng.uniform(-bound, bound, (n, 2)) for _ in range(3))
        centers = rng.uniform(-bound, bound, centers.shape)
        radii = np.where(radii > 0, rng.uniform(1e-3, bound, radii.shape), PLACEHOLDER_RADIUS)
        near = rng.random(n) < 0.5  # half of them at an obstacle, to meet the barrier at its strongest
        position[near] = centers[near, 0] + rng.uniform(0.0, 1.2, (int(near.sum()), 1)) * radii[near, :1] * direction[near]
    elif case == "large":
        scale = 10.0 ** rng.uniform(0.0, np.log10(PointReachGraph.max_observation), (n, 1))
        position, velocity, goal = (rng.uniform(-1.0, 1.0, (n, 2)) * scale for _ in range(3))
        centers = rng.uniform(-1.0, 1.0, centers.shape) * scale[:, :, None]
        radii = np.where(radii > 0, rng.uniform(1e-3, 1.0, radii.shape) * scale, PLACEHOLDER_RADIUS)
    else:
        raise ValueError(f"case must be one of {CASES}, got {case!r}")
    observation[:, spec.configuration] = position
    observation[:, spec.velocity] = velocity
    observation[:, spec.goal] = goal
    obstacles = np.concatenate([centers, radii[:, :, None]], axis=2).reshape(n, -1)
    observation[:, spec.obstacles] = obstacles
    return observation.astype(np.float32).astype(np.float64)


def graphs(
    weight_scale: float, backend: str, seed: int, solve_in_float64: bool = True
) -> tuple[PointReachGraph, PointReachGraph]:
    """The float32 graph (random learned RMP, weights × ``weight_scale``) and its float64 copy."""
    torch.manual_seed(seed)
    graph = PointReachGraph(backend=backend, solve_in_float64=solve_in_float64)
    with torch.no_grad():
        for parameter in graph.parameters():
            parameter.mul_(weight_scale)
    return graph, copy.deepcopy(graph).double()


def run(states: int, batch: int, seed: int, solve_in_float64: bool = True) -> list[dict]:
    rng = np.random.default_rng(seed)
    per_combination = max(1, states // (len(CASES) * len(WEIGHT_SCALES)))
    rows = []
    for case in CASES:
        for weight_scale in WEIGHT_SCALES:
            observations = sample_states(case, per_combination, rng)
            for backend in BACKENDS:
                graph32, graph64 = graphs(weight_scale, backend, seed, solve_in_float64)
                exceptions = non_finite = disagree = 0
                largest = 0.0
                differences = []
                start = time.perf_counter()
                for first in range(0, per_combination, batch):
                    chunk = observations[first : first + batch]
                    try:
                        with torch.no_grad():
                            action32 = graph32(torch.as_tensor(chunk, dtype=torch.float32)).double().numpy()
                            action64 = graph64(torch.as_tensor(chunk, dtype=torch.float64)).numpy()
                    except Exception as error:  # counted, and the first one shown: the table must say zero
                        if exceptions == 0:
                            print(f"  {case} ×{weight_scale:g} {backend}: {type(error).__name__}: {error}")
                        exceptions += len(chunk)
                        continue
                    finite = np.isfinite(action32).all(axis=1) & np.isfinite(action64).all(axis=1)
                    non_finite += int((~finite).sum())
                    difference = np.abs(np.clip(action32, -1, 1) - np.clip(action64, -1, 1)).max(axis=1)[finite]
                    disagree += int((difference > AGREEMENT).sum())
                    largest = max(largest, float(difference.max(initial=0.0)))
                    differences.append(difference)
                rows.append(
                    dict(
                        case=case,
                        weight_scale=weight_scale,
                        backend=backend,
                        states=per_combination,
                        exceptions=exceptions,
                        non_finite=non_finite,
                        disagree=disagree,
                        largest_difference=largest,
                        seconds=time.perf_counter() - start,
                        differences=np.concatenate(differences) if differences else np.zeros(0),
                    )
                )
    return rows


def refusals(seed: int) -> tuple[int, int]:
    """(refused, tried): observations just beyond ``max_observation`` must raise a ValueError."""
    rng = np.random.default_rng(seed)
    observation = sample_states("box", 64, rng)
    index = rng.integers(0, observation.shape[1], 64)
    observation[np.arange(64), index] = (
        rng.choice([-1.0, 1.0], 64) * PointReachGraph.max_observation * rng.uniform(1.01, 1e13, 64)
    )
    refused = 0
    graph, _ = graphs(1.0, "reverse", seed)
    for row in observation:
        try:
            graph(torch.as_tensor(row[None], dtype=torch.float32))
        except ValueError as error:
            refused += "max_observation" in str(error)
    return refused, len(observation)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(BACKENDS), figsize=(13, 3.8), sharey=True)
    bins = np.concatenate([[0.0], np.logspace(-9, 0.5, 40)])
    for axis, backend in zip(axes, BACKENDS, strict=True):
        for case in CASES:
            values = np.concatenate([r["differences"] for r in rows if r["backend"] == backend and r["case"] == case])
            counts, _ = np.histogram(np.clip(values, 1e-9, None), bins=bins)
            axis.stairs(counts / max(1, len(values)), np.clip(bins, 1e-9, None), label=case)
        axis.axvline(AGREEMENT, color="k", linestyle=":", label=f"tolerance {AGREEMENT}")
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_ylim(1e-7, 1.5)
        axis.set_title(f"backend {backend!r}")
        axis.set_xlabel("|clip(a float32) − clip(a float64)|, action units")
    axes[0].set_ylabel("fraction of states (first bin: < 1e-9)")
    axes[-1].legend(fontsize=7)
    figure.suptitle("RMP² policy on adversarial states: float32 vs float64 (weights ×1, ×10, ×100 pooled)")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1_000_000, help="states in all (default: 1000000)")
    parser.add_argument("--batch", type=int, default=8192, help="states per policy call (default: 8192)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the states and weights (default: 0)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the figure (default: none)")
    parser.add_argument(
        "--float32-solve",
        action="store_true",
        help="solve the float32 policy in float32 (solve_in_float64=False), to see what float64 buys (default: off)",
    )
    arguments = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = run(arguments.states, arguments.batch, arguments.seed, solve_in_float64=not arguments.float32_solve)
    print(
        f"{'case':<12} {'weights':>7} {'backend':>8} {'states':>7} {'exceptions':>10} {'non-finite':>10}"
        f" {'|Δa|>0.1':>9} {'max |Δa|':>9} {'s':>6}"
    )
    for r in rows:
        print(
            f"{r['case']:<12} {'×' + format(r['weight_scale'], 'g'):>7} {r['backend']:>8} {r['states']:>7}"
            f" {r['exceptions']:>10}"
            f" {r['non_finite']:>10} {r['disagree']:>9} {r['largest_difference']:>9.2e} {r['seconds']:>6.1f}"
        )
    total = sum(r["states"] for r in rows)
    print(
        f"total: {total} state evaluations in each dtype ({total // len(BACKENDS)} states × {len(BACKENDS)} backends);"
        f" exceptions {sum(r['exceptions'] for r in rows)}, non-finite {sum(r['non_finite'] for r in rows)},"
        f" |Δa| > {AGREEMENT}: {sum(r['disagree'] for r in rows)}"
    )
    refused, tried = refusals(arguments.seed)
    print(
        f"observations beyond max_observation={PointReachGraph.max_observation:g}:"
        f" {refused} of {tried} refused with a ValueError"
    )
    if arguments.out is not None:
        arguments.out.mkdir(parents=True, exist_ok=True)
        name = "float32_agreement_float32_solve.png" if arguments.float32_solve else "float32_agreement.png"
        plot(rows, arguments.out / name)
        print(f"wrote {arguments.out / name}")
    return rows


if __name__ == "__main__":
    main()
