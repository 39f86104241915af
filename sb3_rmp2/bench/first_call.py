"""First call of the compiled policy, cold and warm: what a run waits for before its first iteration.

``python -m sb3_rmp2.bench.first_call [--batch 32]`` runs two fresh processes on one new
``TORCHINDUCTOR_CACHE_DIR`` (cold: empty; warm: the cache the first left) and prints, for each,
the first ``no_grad`` call of ``RMP2Policy``'s compiled graph (``backend="forward",
compile_solve=True``) and the first call with grad plus its backward. One torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = """
import json, sys, time
import torch
torch.set_num_threads(1)
from sb3_rmp2.robots import PointReachGraph
from sb3_rmp2.vec_env import PointReachVecEnv
env = PointReachVecEnv({batch}); env.seed(0); observation = torch.as_tensor(env.reset())
graph = PointReachGraph(backend="forward", compile_solve=True)
start = time.perf_counter()
with torch.no_grad():
    graph(observation)
no_grad = time.perf_counter() - start
start = time.perf_counter()
graph(observation).sum().backward()
print(json.dumps(dict(no_grad=no_grad, grad=time.perf_counter() - start, compiled=graph.compile_solve)))
"""


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=32, help="observations per call")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as cache:
        environment = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
        print("| process | first no_grad call (s) | first call with grad + backward (s) |\n|---|---|---|")
        for label in ("cold", "warm"):
            result = subprocess.run(
                [sys.executable, "-c", CHILD.format(batch=args.batch)], env=environment, capture_output=True, text=True
            )
            if result.returncode != 0:
                raise RuntimeError(f"the {label} process failed:\n{result.stderr[-2000:]}")
            times = json.loads(result.stdout.strip().splitlines()[-1])
            note = "" if times["compiled"] else " (compiling failed: eager)"
            print(f"| {label}{note} | {times['no_grad']:.1f} | {times['grad']:.1f} |")


if __name__ == "__main__":
    main()
