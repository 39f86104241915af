"""First iteration and first compiled call, cold and warm: what a run waits for.

``python -m sb3_rmp2.bench.first_call [--batch 32] [--envs ...]`` runs, per env, two fresh
processes on one new ``TORCHINDUCTOR_CACHE_DIR`` (cold: empty; warm: the cache the first left)
and prints, for each: the first NPG iteration of ``train.py``'s default configuration (RMP2Policy
with ``backend="auto"``, which starts eager), and the first ``no_grad`` call and the first call
with grad plus backward of the robot's default graph compiled (``compile_solve=True``: the solve
``backend="auto"`` switches to once compiling pays, so these are the stall it pays then). One
torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = """
import json, sys, tempfile, time
from pathlib import Path
import torch
torch.set_num_threads(1)
from sb3_rmp2.robots import robot_for_spec
from sb3_rmp2.training import TrainConfig, make_env, make_model
from sb3_rmp2.vec_env import ReachingVecEnv
config = TrainConfig(env={env_id!r}, progress_bar=False)
with tempfile.TemporaryDirectory() as directory:
    model = make_model(config, 0, make_env(config, 0), Path(directory))
    start = time.perf_counter()
    model.learn(config.n_envs * config.n_steps)
    iteration = time.perf_counter() - start
env = ReachingVecEnv.from_id({env_id!r}, {batch}); env.seed(0); observation = torch.as_tensor(env.reset())
spec = env.observation_space.task_spec
robot = robot_for_spec(spec)
graph = robot.make_graph(spec, compile_solve=True)
start = time.perf_counter()
with torch.no_grad():
    graph(observation)
no_grad = time.perf_counter() - start
start = time.perf_counter()
graph(observation).sum().backward()
grad = time.perf_counter() - start
print(json.dumps(dict(iteration=iteration, no_grad=no_grad, grad=grad, compiled=graph.compile_solve)))
"""


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=32, help="observations per call")
    parser.add_argument("--envs", nargs="+", default=["sb3_rmp2/PointReach-v0", "sb3_rmp2/PlanarArmReach-v0"])
    args = parser.parse_args(argv)
    print(
        "| env | process | first NPG iteration, default settings (s) | first compiled no_grad call (s) "
        "| first compiled call with grad + backward (s) |\n|---|---|---|---|---|"
    )
    for env_id in args.envs:
        with tempfile.TemporaryDirectory() as cache:
            environment = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
            for label in ("cold", "warm"):
                child = CHILD.format(batch=args.batch, env_id=env_id)
                result = subprocess.run([sys.executable, "-c", child], env=environment, capture_output=True, text=True)
                if result.returncode != 0:
                    raise RuntimeError(f"the {label} process failed:\n{result.stderr[-2000:]}")
                times = json.loads(result.stdout.strip().splitlines()[-1])
                note = "" if times["compiled"] else " (compiling failed: eager)"
                print(
                    f"| {env_id} | {label}{note} | {times['iteration']:.1f} | {times['no_grad']:.1f} | {times['grad']:.1f} |"
                )


if __name__ == "__main__":
    main()
