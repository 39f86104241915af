"""A user's own robot in three steps, exactly as docs/extending.md says, with a URDF this package
does not ship a robot file for (the xArm 6 of pybullet_data): write the robot file (and let the
self-collision tool fill in its pairs), register it with one call from the user's own package,
then gym.make, PPO("RMP2Policy", env) and train.py train and evaluate it."""

from __future__ import annotations

import json
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

pytest.importorskip("pybullet")

ROBOT_FILE = """\
name = "xarm6"
urdf = "xarm/xarm6_robot.urdf"
package = "pybullet_data"
actuated_joints = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
end_effector = "link6"
max_joint_speed = 2.0

[collision]
spheres = { link_base = 2, link1 = 2, link2 = 3, link3 = 2, link4 = 2, link5 = 2, link6 = 1 }
floor_free_links = ["link_base", "link1"]
"""

PACKAGE_INIT = """\
from pathlib import Path

from sb3_rmp2.envs import register_robot_file

register_robot_file(Path(__file__).parent / "xarm6.toml")
"""


@pytest.fixture(scope="module")
def users_package(tmp_path_factory):
    root = tmp_path_factory.mktemp("user")
    package = root / "my_robots"
    package.mkdir()
    (package / "xarm6.toml").write_text(ROBOT_FILE)  # step 1: the robot file ...
    from sb3_rmp2.robots.self_collision import main as self_collision

    pairs = self_collision([str(package / "xarm6.toml"), "--samples", "300", "--write"])  # ... and its pairs
    (package / "__init__.py").write_text(PACKAGE_INIT)  # step 2: one registration call
    sys.path.insert(0, str(root))
    yield package, pairs
    sys.path.remove(str(root))


def test_the_robot_file_gets_its_self_collision_pairs_from_the_tool(users_package):
    from sb3_rmp2.envs import read_robot_file

    package, pairs = users_package
    assert read_robot_file(package / "xarm6.toml").self_collision_pairs == tuple(pairs)


def test_gym_make_and_ppo_train_the_users_robot(users_package):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3 import PPO

    env = gym.make("my_robots:xarm6/Reach-v0")  # step 3
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (2 * 6 + 3 + 4 * 3,)
    model = PPO("RMP2Policy", env, n_steps=16, batch_size=16, seed=0)
    assert type(model.policy.graph).__name__ == "URDFArmGraph"
    model.learn(32)
    assert all(torch.isfinite(p).all() for p in model.policy.parameters())
    # The policy acts on the robot's observations with the barriers of its file: finite actions in [-1, 1].
    observation, _ = env.reset(seed=1)
    action, _ = model.predict(observation, deterministic=True)
    assert action.shape == (6,) and np.isfinite(action).all() and np.abs(action).max() <= 1


def test_train_py_trains_and_evaluates_the_users_robot(users_package, tmp_path):
    from sb3_rmp2.cli import main

    main(["--env", "my_robots:xarm6/Reach-v0", "--iterations", "1", "--n-envs", "2", "--n-steps", "20",
          "--eval-episodes", "2", "--out", str(tmp_path), "--no-progress-bar"])  # fmt: skip
    run = tmp_path / "npg-rmp2-seed0"
    evaluation = json.loads((run / "evaluation.json").read_text())
    assert set(evaluation) == {"train"} and evaluation["train"]["episodes"] == 2
    assert (run / "trajectories.png").exists()
