"""Would a native batched vec env pay off for the Panda? Simulator time per env step, measured.

``python -m sb3_rmp2.bench.panda_vec_env [--envs 16] [--steps 50]`` times, per env step (24
physics steps of 1/240 s, the contact checks the env makes at each, and its self-collision check):

- ``DummyVecEnv``: SB3's vec env of ``--envs`` ``URDFReachEnv`` (one PyBullet world each), random
  actions: what training uses;
- ``one world, N arms``: the bound a native vec env could reach, the physics of N arms in *one*
  PyBullet world (arms 3 m apart, velocity-servoed, contacts queried per arm) stepped once per
  physics step for all of them, without any env logic.

If the second is not much faster than the first, N worlds stepped one after another cost what one
world of N arms costs, and a native vec env would save only Python overhead.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np


def dummy_vec_env_seconds_per_step(envs: int, steps: int) -> float:
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_rmp2  # noqa: F401  (registers the env)

    env = make_vec_env("sb3_rmp2/PandaReach-v0", n_envs=envs, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(rng.uniform(-0.2, 0.2, (envs, 7)).astype(np.float32))
    elapsed = time.perf_counter() - start
    env.close()
    return elapsed / (steps * envs)


def one_world_seconds_per_step(envs: int, steps: int) -> float:
    import pybullet
    import pybullet_data

    client = pybullet.connect(pybullet.DIRECT)
    data = pybullet_data.getDataPath()
    floor = pybullet.loadURDF(os.path.join(data, "plane.urdf"), physicsClientId=client)
    pybullet.setTimeStep(1 / 240, physicsClientId=client)
    arms = [
        pybullet.loadURDF(
            os.path.join(data, "franka_panda", "panda.urdf"), [3.0 * k, 0, 0], useFixedBase=True, physicsClientId=client
        )
        for k in range(envs)
    ]
    joints = list(range(7))
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        for arm in arms:
            pybullet.getJointStates(arm, joints, physicsClientId=client)
            pybullet.setJointMotorControlArray(
                arm,
                joints,
                pybullet.VELOCITY_CONTROL,
                targetVelocities=rng.uniform(-0.2, 0.2, 7).tolist(),
                forces=[87.0] * 7,
                physicsClientId=client,
            )
        for _ in range(24):
            pybullet.stepSimulation(physicsClientId=client)
            for arm in arms:
                pybullet.getContactPoints(arm, floor, physicsClientId=client)
        for arm in arms:  # the env's self-collision query, once a step
            pybullet.getClosestPoints(arm, arm, 0.0, physicsClientId=client)
    elapsed = time.perf_counter() - start
    pybullet.disconnect(client)
    return elapsed / (steps * envs)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=50)
    args = parser.parse_args(argv)
    gym.logger.min_level = 40  # the env checker's render-mode warning is noise here
    rows = {
        "DummyVecEnv of URDFReachEnv": dummy_vec_env_seconds_per_step(args.envs, args.steps),
        f"one world, {args.envs} arms (physics and contact queries only)": one_world_seconds_per_step(args.envs, args.steps),
    }
    print(f"| {args.envs} envs × {args.steps} steps | ms per env step |")
    print("|---|---|")
    for label, seconds in rows.items():
        print(f"| {label} | {1000 * seconds:.2f} |")
    return rows


if __name__ == "__main__":
    main()
