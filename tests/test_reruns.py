"""The same train.py command with the same seed twice gives the same run (issue 32): identical
progress.csv rows (but for wall-clock columns) and identical model parameters."""

from __future__ import annotations

import csv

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


@pytest.mark.parametrize("options", [["--policy", "rmp2"], ["--policy", "nn", "--algorithm", "ppo"]])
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
