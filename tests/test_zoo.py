"""RL Zoo trains RMP2Policy from a yml with no graph arguments, and refuses normalised observations."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("rl_zoo3")

ARM = "sb3_rmp2/PlanarArmReach-v0"


def zoo_train(tmp_path, hyperparams: str) -> subprocess.CompletedProcess:
    config = tmp_path / "arm.yml"
    config.write_text(
        f"{ARM}:\n  policy: 'RMP2Policy'\n  n_timesteps: 64\n  n_envs: 2\n  n_steps: 16\n  batch_size: 16\n{hyperparams}"
    )
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ARM, "--gym-packages", "sb3_rmp2"]
    command += ["-conf", str(config), "-f", str(tmp_path / "logs"), "--seed", "0"]
    return subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=tmp_path)


def test_rl_zoo_trains_the_arm_with_the_registrys_graph(tmp_path):
    result = zoo_train(tmp_path, "  n_epochs: 1\n")
    assert result.returncode == 0, result.stderr[-3000:]
    from stable_baselines3 import PPO

    from sb3_rmp2.robots import PlanarArmGraph

    (model_path,) = (tmp_path / "logs" / "ppo").glob("*/sb3_rmp2-PlanarArmReach-v0.zip")
    assert type(PPO.load(model_path).policy.graph) is PlanarArmGraph


def test_rl_zoo_normalize_true_is_refused_with_what_to_do(tmp_path):
    result = zoo_train(tmp_path, "  n_epochs: 1\n  normalize: true\n")
    assert result.returncode != 0
    assert "not in the env's units" in result.stderr and "norm_obs" in result.stderr
