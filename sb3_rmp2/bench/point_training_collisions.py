"""Where a point-reach policy's *training* episodes collide: its stochastic rollouts, traced.

``python -m sb3_rmp2.bench.point_training_collisions --graph detour [--graph-kwargs JSON] [--episodes 51200] [--seed 3]``
rolls out the stochastic policy NPG starts from (an untrained RMP² policy of the named graph,
acceleration noise ``exp(--log-std-init)`` m/s², 1 by default) on training-distribution tasks
with the paper's sampled collision check, as training collects them, or a saved model's
stochastic policy (``MODEL.zip``). It prints how many episodes collided and the last steps before
each first contact, sorted into

- ``fast``: the robot met the obstacle at 1 m/s or more (docs/learning.md, section 7: launched by
  the paper's barrier while leaving another surface, faster than the action bound can stop);
- ``creeping``: slower, within centimetres of a surface, where one noise sample decides (an action
  moves the robot only a step later).

Each trace row: the step, the clearance to the nearest surface (m), the speed (m/s), the mean
acceleration and the noise's magnitude (m/s²).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np
import torch

from sb3_rmp2.bench.policy_arguments import add_policy_arguments, policy_or_model

CHUNK = 500
"""Episodes rolled out at once (one batched RMP² solve per step)."""
TRACE_STEPS = 6
"""Steps before a first contact kept in its trace."""
FAST_CONTACT = 1.0
"""Speed (m/s) from which a contact counts as ``fast``."""


@dataclass(frozen=True)
class ContactTrace:
    """The last steps of one collided episode before its first contact (one entry per step)."""

    episode: int
    step: int
    clearance: list[float] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    mean_acceleration: list[float] = field(default_factory=list)
    noise: list[float] = field(default_factory=list)

    @property
    def kind(self) -> str:
        return "fast" if self.speed[-1] >= FAST_CONTACT else "creeping"


def _clearance(positions: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """``(N,)`` distance from each robot to its nearest real obstacle surface (inf without one)."""
    surface = np.linalg.norm(positions[:, None] - centers, axis=-1) - radii
    return np.where(radii > 0, surface, np.inf).min(axis=1)


def training_collisions(policy, episodes: int, seed: int) -> tuple[int, list[ContactTrace]]:
    """Roll ``policy``'s stochastic actions out on ``episodes`` training tasks (task ``i`` seeded
    ``seed + i``, the noise by ``torch.manual_seed(seed)``), sampled check; return the number of
    episodes that collided and their traces."""
    from sb3_rmp2.vec_env import ReachingVecEnv

    torch.manual_seed(seed)
    collided_episodes, traces = 0, []
    for start in range(0, episodes, CHUNK):
        count = min(CHUNK, episodes - start)
        env = ReachingVecEnv.from_id("sb3_rmp2/PointReach-v0", count, collision_check="sampled")
        env.seed(seed + start)
        observations = env.reset()
        spec = env.task_spec
        collided = np.zeros(count, dtype=bool)
        history: list[tuple[np.ndarray, ...]] = []
        for step in range(env.max_episode_steps):
            with torch.no_grad():
                distribution = policy.get_distribution(torch.as_tensor(observations)).distribution
                mean = distribution.mean.numpy()
                actions = distribution.sample().numpy()
            centers = np.stack([spec.obstacle_centers(row) for row in observations])
            radii = np.stack([spec.obstacle_radii(row) for row in observations])
            history.append(
                (
                    _clearance(env.robot_positions(observations), centers, radii),
                    np.linalg.norm(observations[:, spec.velocity], axis=1),
                    np.linalg.norm(mean, axis=1) * spec.action_scale,
                    np.linalg.norm(actions - mean, axis=1) * spec.action_scale,
                )
            )
            observations, _, _, infos = env.step(actions)
            first = np.array([info["collision"] for info in infos]) & ~collided
            for i in np.flatnonzero(first):
                rows = history[-TRACE_STEPS:]
                columns = [[float(row[k][i]) for row in rows] for k in range(4)]
                traces.append(ContactTrace(int(start + i), step, *columns))
            collided |= first
        collided_episodes += int(collided.sum())
    return collided_episodes, traces


def format_traces(collided: int, episodes: int, traces: list[ContactTrace]) -> str:
    kinds = {kind: sum(trace.kind == kind for trace in traces) for kind in ("fast", "creeping")}
    counts = f"{kinds['fast']} fast, {kinds['creeping']} creeping"
    lines = [f"{collided} of {episodes} stochastic training episodes collided ({counts})"]
    for trace in traces:
        lines.append(f"episode {trace.episode}, contact at step {trace.step} ({trace.kind}):")
        lines.append("  clearance (m) " + " ".join(f"{v:6.2f}" for v in trace.clearance))
        lines.append("  speed (m/s)   " + " ".join(f"{v:6.2f}" for v in trace.speed))
        lines.append("  mean (m/s²)   " + " ".join(f"{v:6.1f}" for v in trace.mean_acceleration))
        lines.append("  noise (m/s²)  " + " ".join(f"{v:6.2f}" for v in trace.noise))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> tuple[int, list[ContactTrace]]:
    parser = argparse.ArgumentParser(
        prog="python -m sb3_rmp2.bench.point_training_collisions", description=__doc__.split("\n")[0]
    )
    add_policy_arguments(parser)
    parser.add_argument("--log-std-init", type=float, default=0.0, help="with --graph: log std of the acceleration noise")
    parser.add_argument("--episodes", type=int, default=51200, help="training tasks to roll out (default: 51200)")
    parser.add_argument("--seed", type=int, default=3, help="the first task's seed and the noise's (default: 3)")
    arguments = parser.parse_args(argv)

    if arguments.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {arguments.episodes}")
    policy = policy_or_model(parser, arguments, log_std_init=arguments.log_std_init)
    if arguments.model is not None:  # a saved model: its policy, in evaluation mode
        policy = policy.policy
        policy.set_training_mode(False)
    collided, traces = training_collisions(policy, arguments.episodes, arguments.seed)
    print(format_traces(collided, arguments.episodes, traces))
    return collided, traces


if __name__ == "__main__":
    main()
