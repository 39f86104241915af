"""Episodes a person can watch (issue 31): the envs render rgb_array frames, `evaluate --video`
writes each evaluation distribution's episodes as a GIF, Gymnasium's RecordVideo records them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sb3_rmp2 import cli

TINY = ["--iterations", "1", "--n-envs", "2", "--eval-episodes", "1", "--no-progress-bar"]


def test_the_panda_renders_its_scene_without_a_display():
    pytest.importorskip("pybullet")
    env = gym.make("sb3_rmp2/PandaReachOOD-v0", render_mode="rgb_array")
    env.reset(seed=3)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50  # a scene, not a blank image
    env.step(env.action_space.sample())
    assert not np.array_equal(env.render(), frame)  # the arm moved
    env.close()


def test_rendering_does_not_change_the_panda_simulation():
    pytest.importorskip("pybullet")
    runs = []
    for render_mode in (None, "rgb_array"):
        env = gym.make("sb3_rmp2/PandaReachOOD-v0", render_mode=render_mode)
        observations = [env.reset(seed=5)[0]]
        for action in np.random.default_rng(0).uniform(-1, 1, (5, 7)):
            observations.append(env.step(action)[0])
        runs.append(np.array(observations))
        env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_an_unknown_render_mode_is_refused():
    pytest.importorskip("pybullet")
    from sb3_rmp2.envs import shipped_robot_file
    from sb3_rmp2.envs.urdf_reach import URDFReachEnv

    with pytest.raises(ValueError, match="render_mode must be one of"):
        URDFReachEnv(shipped_robot_file("panda"), render_mode="ansi")


def test_evaluate_video_writes_a_gif_per_distribution(tmp_path, capsys):
    from PIL import Image

    cli.main(["train", "--policy", "nn", "--algorithm", "ppo", "--out", str(tmp_path), *TINY])
    model = tmp_path / "ppo-nn-seed0" / "model.zip"
    cli.main(["evaluate", str(model), "--eval-episodes", "1", "--video", "1"])
    printed = capsys.readouterr().out
    for label, env_id in (("train", "sb3_rmp2/PointReach-v0"), ("ood", "sb3_rmp2/PointReachOOD-v0")):
        path = tmp_path / "ppo-nn-seed0" / f"video_{label}.gif"
        steps = gym.spec(env_id).max_episode_steps
        assert f"wrote {path}" in printed
        with Image.open(path) as gif:  # Pillow merges repeated frames (a robot at rest) into longer ones
            durations = []
            for index in range(gif.n_frames):
                gif.seek(index)
                durations.append(gif.info["duration"])
        assert len(durations) > 10 and sum(durations) == (steps + 1) * 100  # the first frame, then one a step, 10 fps
    with pytest.raises(SystemExit):
        cli.main(["evaluate", str(model), "--video", "-1"])
    assert "--video must be >= 0 episodes, got -1" in capsys.readouterr().err


def test_gymnasiums_record_video_records_a_reaching_env(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("sb3_rmp2/PointReach-v0", render_mode="rgb_array"), str(tmp_path), disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.close()
    assert [path.suffix for path in tmp_path.iterdir()] == [".mp4"]
