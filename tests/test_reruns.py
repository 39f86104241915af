"""The same train.py command with the same seed twice gives the same run (issue 32): identical
progress.csv rows (but for wall-clock columns) and identical model parameters."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from sb3_rmp2 import cli, training

TINY = ["--iterations", "2", "--n-envs", "4", "--eval-episodes", "2", "--no-progress-bar", "--seeds", "3"]
WALL_CLOCK = ("time/fps", "time/time_elapsed")


def progress_rows(directory):
    with open(directory / "progress.csv", newline="") as handle:
        return [{key: value for key, value in row.items() if key not in WALL_CLOCK} for row in csv.DictReader(handle)]


def parameters(directory):
    return training.load_run_model(directory / "model.zip").policy.state_dict()


def assert_same_run(first, second):
    assert progress_rows(first) == progress_rows(second) and len(progress_rows(first)) == 2
    a, b = parameters(first), parameters(second)
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], torch.Tensor):
            assert torch.equal(a[key], b[key]), key
        else:
            assert a[key] == b[key], key


@pytest.mark.parametrize(
    "options",
    [
        # 24 s; in CI the resumed-run test below compares two runs of the rmp2 policy bit for bit
        pytest.param(["--policy", "rmp2"], marks=pytest.mark.slow),
        ["--policy", "nn", "--algorithm", "ppo"],
    ],
)
def test_the_same_command_twice_gives_the_same_run(tmp_path, options):
    for out in ("a", "b"):
        cli.main(["train", *options, *TINY, "--out", str(tmp_path / out)])
    name = f"{'ppo' if 'ppo' in options else 'npg'}-{options[1]}-seed3"
    assert_same_run(tmp_path / "a" / name, tmp_path / "b" / name)


@pytest.mark.slow  # two compiles of the point robot's solve per run, ~2 min
def test_the_same_command_twice_gives_the_same_run_compiled(tmp_path):
    for out in ("a", "b"):
        cli.main(["train", "--compile", *TINY, "--out", str(tmp_path / out)])
    assert_same_run(tmp_path / "a" / "npg-rmp2-seed3", tmp_path / "b" / "npg-rmp2-seed3")


@pytest.mark.parametrize(
    "env_options",
    [
        pytest.param([], id="point reach (native vec env)"),
        # the native vec env keeps no state of its groups beyond its tasks: the slow set checks it
        pytest.param(["--task-repeats", "2"], id="point reach, robots sharing tasks", marks=pytest.mark.slow),
        pytest.param(
            ["--env", "sb3_rmp2/IiwaReach-v0", "--n-envs", "2", "--n-steps", "20", "--task-repeats", "2"],
            id="iiwa, envs sharing tasks (TaskGroupVecEnv)",
            marks=pytest.mark.slow,
        ),
        # three PyBullet runs: ~40 s alone, more beside CI's other work
        pytest.param(
            ["--env", "sb3_rmp2/IiwaReach-v0", "--n-envs", "2", "--n-steps", "20"],
            id="iiwa (PyBullet envs)",
            marks=pytest.mark.slow,
        ),
    ],
)
def test_a_resumed_run_logs_the_rows_of_an_uninterrupted_one(env_options, tmp_path, monkeypatch):
    from sb3_rmp2.callbacks import AtomicCheckpointCallback
    from sb3_rmp2.plots import read_progress

    if "--env" in env_options:
        pytest.importorskip("pybullet")
    options = [*TINY, "--iterations", "3", "--checkpoint-every", "1", "--eval-every", "0", *env_options]
    cli.main(["train", *options, "--out", str(tmp_path / "whole")])
    real_save, saves = AtomicCheckpointCallback.save, []

    def save_once(self):  # the process "dies" after the checkpoint at iteration 1
        saves.append(self.model.num_timesteps)
        return real_save(self) if len(saves) == 1 else None

    monkeypatch.setattr(AtomicCheckpointCallback, "save", save_once)
    cli.main(["train", *options, "--out", str(tmp_path / "cut")])
    (tmp_path / "cut" / "npg-rmp2-seed3" / "summary.json").unlink()
    monkeypatch.setattr(AtomicCheckpointCallback, "save", real_save)
    cli.main(["train", *options, "--resume", "--out", str(tmp_path / "cut")])
    whole, cut = (read_progress(tmp_path / out / "npg-rmp2-seed3") for out in ("whole", "cut"))
    assert whole.keys() == cut.keys() and len(whole["time/total_timesteps"]) == 3
    for column in whole:
        if not column.startswith("time/"):  # wall clock, and SB3's per-call iteration count
            np.testing.assert_array_equal(whole[column], cut[column], err_msg=column)
    assert parameters(tmp_path / "whole" / "npg-rmp2-seed3").keys() == parameters(tmp_path / "cut" / "npg-rmp2-seed3").keys()
    for key, value in parameters(tmp_path / "whole" / "npg-rmp2-seed3").items():
        other = parameters(tmp_path / "cut" / "npg-rmp2-seed3")[key]
        assert torch.equal(value, other) if isinstance(value, torch.Tensor) else value == other, key
