"""What a return on point reach means: the return of PD controllers ``u = -k (x - g) - d xd``.

``python -m sb3_rmp2.bench.pd_reference [--episodes 100] [--seed 123]`` prints, for a few gains,
the mean return of the PD controller on the training distribution with its acceleration
saturated at 10 m/s² (the learned goal RMP's soft bound) or 50 (the action bound), with and
without the Gaussian exploration noise of the paper's RMP² policy (std 1 m/s²). The controller
ignores obstacles and the collision penalty is off: this is the return of reaching alone, the
scale on which docs/learning.md reads the paper's -37.90 (between PD(4, 4) and PD(9, 6)).
"""

from __future__ import annotations

import argparse

import numpy as np

GAINS = ((0.4, 1.0), (1.0, 2.0), (2.0, 3.0), (4.0, 4.0), (9.0, 6.0), (16.0, 8.0), (25.0, 10.0))
"""``(k, d)`` pairs: from the stiffness the paper's class learned in 150 iterations to the tuned attractor's."""


def pd_return(k: float, d: float, max_acceleration: float, noise_std: float, episodes: int, seed: int, env_id: str) -> float:
    """Mean undiscounted return of ``u = sat(-k (x - g) - d xd) + noise`` over ``episodes`` tasks."""
    import gymnasium as gym

    import sb3_rmp2  # noqa: F401  (registers the envs)

    env = gym.make(env_id, collision_penalty=0.0)
    spec = env.unwrapped.task_spec
    noise = np.random.default_rng(seed)
    returns = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            position, velocity, goal = (observation[part] for part in (spec.configuration, spec.velocity, spec.goal))
            command = -k * (position - goal) - d * velocity
            command *= min(1.0, max_acceleration / max(float(np.linalg.norm(command)), 1e-9))
            command = command + noise_std * noise.standard_normal(command.shape)
            action = np.clip(command / spec.action_scale, -1.0, 1.0)
            observation, reward, terminated, truncated, _ = env.step(action.astype(np.float32))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=123)
    parser.add_argument("--env", default="sb3_rmp2/PointReach-v0")
    parser.add_argument("--gains", type=float, nargs="+", help="k d pairs (default: GAINS)")
    arguments = parser.parse_args(argv)
    if arguments.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {arguments.episodes}")
    gains = GAINS
    if arguments.gains:
        if len(arguments.gains) % 2:
            parser.error("--gains takes k d pairs: an even number of values")
        gains = tuple(zip(arguments.gains[::2], arguments.gains[1::2], strict=True))
    print(f"PD controllers on {arguments.env}, {arguments.episodes} tasks (seed {arguments.seed}), mean return")
    print("| k | d | saturated at 10, no noise | at 10, noise std 1 | saturated at 50, no noise | at 50, noise std 1 |")
    print("|---|---|---|---|---|---|")
    rows = []
    for k, d in gains:
        row = dict(k=k, d=d)
        for bound in (10.0, 50.0):
            for noise_std in (0.0, 1.0):
                row[(bound, noise_std)] = pd_return(k, d, bound, noise_std, arguments.episodes, arguments.seed, arguments.env)
        rows.append(row)
        print(
            f"| {k:g} | {d:g} | "
            + " | ".join(f"{row[key]:.1f}" for key in ((10.0, 0.0), (10.0, 1.0), (50.0, 0.0), (50.0, 1.0)))
            + " |"
        )
    return rows


if __name__ == "__main__":
    main()
