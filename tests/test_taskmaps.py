"""The task-map helpers that only change what torch.compile traces: eagerly they are the plain ops."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from sb3_rmp2.rmp.taskmaps import fusable_matmul, traced_constant


def test_eagerly_the_helpers_are_the_plain_ops():
    a, b = torch.randn(5, 4, 4, dtype=torch.float64), torch.randn(5, 4, 3, dtype=torch.float64)
    constant, like = torch.randn(3, 4), torch.randn(2, 7)
    assert traced_constant(constant, like) is constant
    assert torch.equal(fusable_matmul(a, b), a @ b)


COMPILED_KINEMATICS = """
import sys, torch
from sb3_rmp2 import Damping, rmp2
from sb3_rmp2.rmp.taskmaps import fusable_matmul, traced_constant
torch.manual_seed(0)
constant = torch.randn(3, 4, 4, dtype=torch.float64)
def task_map(q):  # (B, 3): the Panda kinematics' pattern, a constant contracted with functions of q
    weights = torch.stack((torch.ones_like(q), q.sin(), 1 - q.cos()), dim=-1)  # (B, 3, 3)
    frames = torch.einsum("bnk,kij->bnij", weights, traced_constant(constant, q))  # (B, 3, 4, 4)
    chain = fusable_matmul(fusable_matmul(frames[:, 0], frames[:, 1]), frames[:, 2])
    return [chain[:, :3, 3], q]
def solve(q, qd):
    return rmp2(task_map, [Damping(mass=1.0, gain=2.0), Damping()], q, qd, backend="forward")  # well conditioned
q, qd = torch.randn(2, 3, dtype=torch.float64), torch.randn(2, 3, dtype=torch.float64)
with torch.no_grad():
    print((torch.compile(solve, dynamic=False)(q, qd) - solve(q, qd)).abs().max().item())
"""


# 27 s (a compile); the compile path stays in CI through test_compiled_solve.py and test_solver.py.
@pytest.mark.slow
def test_a_compiled_forward_solve_through_constants_runs_and_equals_eager():
    """With a bare ``constant`` instead of ``traced_constant(constant, q)`` this script crashes
    the interpreter (segmentation fault in Inductor's code, torch 2.13): it runs in a subprocess,
    so a crash fails the test instead of ending the test session."""
    result = subprocess.run([sys.executable, "-c", COMPILED_KINEMATICS], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert float(result.stdout.strip().splitlines()[-1]) < 1e-12
