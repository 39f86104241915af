"""The command line's help, its figures' labels, and the thin train.py entry."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_rmp2 import cli
from sb3_rmp2.evaluation import Trajectory
from sb3_rmp2.plots import learning_curve_figure, trajectory_figure

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = ("train", "evaluate", "plot", "experiment")


def help_text(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 0
    return capsys.readouterr().out


def option_helps(text: str) -> dict[str, str]:
    """Option -> its help text, from argparse's help output (an option's help may wrap over lines)."""
    entries: dict[str, str] = {}
    current = None
    for line in text.splitlines():
        match = re.match(r"^  (-[-\w]+|\w+)(.*)$", line)
        if match:
            current = match.group(1)
            entries[current] = match.group(2)
        elif current and line.startswith("    "):
            entries[current] += " " + line.strip()
        else:
            current = None
    return entries


def test_help_lists_every_subcommand_with_one_line_each(capsys):
    text = help_text(["--help"], capsys)
    for command in COMMANDS:
        assert re.search(rf"^    {command}\s+\S", text, re.M), f"{command} has no help line:\n{text}"


def test_train_help_shows_choices_and_exactly_one_default_per_option(capsys):
    text = help_text(["train", "--help"], capsys)
    for choices in (
        "{npg,ppo,trpo,a2c}",
        "{rmp2,nn}",
        "{sampled,full}",
        "{auto,reverse,forward,direct}",
        "{paper,paper-learned,paper-grid}",
        "{observation,relative}",
    ):
        assert choices in text
    entries = option_helps(text)
    # --graph names the shipped graphs in its help; the env's robot decides (tests/test_run_inputs.py).
    assert all(name in entries["--graph"] for name in ("residual", "paper", "learned", "attractor"))
    assert len(entries) > 20
    for option, help_line in entries.items():
        if option in ("-h",):
            continue
        assert help_line.count("(default: ") == 1, f"{option}: {help_line}"
        assert "(default: None)" not in help_line


@pytest.mark.parametrize("command", ["evaluate", "plot", "experiment"])
def test_every_option_of_the_other_commands_has_a_help_line(command, capsys):
    entries = option_helps(help_text([command, "--help"], capsys))
    assert entries
    for option, help_line in entries.items():
        assert len(help_line.split()) >= 2, f"{command} {option} has no help: {help_line!r}"


def test_train_py_and_the_console_script_are_the_same_cli():
    entry = (ROOT / "train.py").read_text()
    assert "from sb3_rmp2.cli import main" in entry
    assert "sb3-rmp2 = sb3_rmp2.cli:main" in (ROOT / "setup.cfg").read_text()
    result = subprocess.run([sys.executable, str(ROOT / "train.py"), "--help"], capture_output=True, text=True, check=True)
    assert all(command in result.stdout for command in COMMANDS)


def test_learning_curve_figure_has_title_axis_labels_and_a_legend_for_every_mark():
    rng = np.random.default_rng(0)
    runs = {
        "npg-rmp2": [{"rollout/ep_rew_mean": rng.normal(size=5)} for _ in range(3)],
        "npg-nn": [{"rollout/ep_rew_mean": rng.normal(size=5)} for _ in range(3)],
    }
    figure = learning_curve_figure(
        runs, "PointReach-v0: training return per iteration", "32 envs × 100 steps each", {"npg-rmp2": -37.9}
    )
    (axis,) = figure.axes
    assert axis.get_title() == "PointReach-v0: training return per iteration"
    assert axis.get_xlabel() == "iteration (32 envs × 100 steps each)"
    assert axis.get_ylabel() == "mean training episode return"
    labels = [text.get_text() for text in axis.get_legend().get_texts()]
    assert "npg-rmp2 (median of 3 seeds)" in labels and "npg-nn (median of 3 seeds)" in labels
    assert "npg-rmp2: paper, 500 iterations" in labels and "first to third quartile over seeds" in labels


def test_trajectory_figure_has_titles_axis_labels_units_and_a_legend_for_every_mark():
    trajectory = Trajectory(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([2.0, 2.0]), np.array([[1.0, -1.0]]), np.array([0.5]))
    panels = [
        (
            "in distribution, task 0",
            {"npg-rmp2 seed 0": trajectory, "npg-rmp2 seed 1": trajectory, "npg-nn seed 0": trajectory},
        )
    ]
    figure = trajectory_figure(panels)
    (axis,) = figure.axes
    assert axis.get_title() == "in distribution, task 0"
    assert (axis.get_xlabel(), axis.get_ylabel()) == ("x (m)", "y (m)")
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert labels == ["start", "goal", "obstacle", "npg-rmp2 seed 0", "npg-rmp2 seed 1", "npg-nn seed 0"]
    lines = {line.get_label(): line for line in axis.get_lines()}
    assert lines["npg-rmp2 seed 0"].get_color() == lines["npg-rmp2 seed 1"].get_color() != lines["npg-nn seed 0"].get_color()
    assert lines["npg-rmp2 seed 0"].get_linestyle() != lines["npg-rmp2 seed 1"].get_linestyle()


def test_the_best_so_far_panel_is_the_running_maximum_of_each_seed():
    runs = {"npg-rmp2": [{"rollout/ep_rew_mean": np.array([-5.0, -3.0, -4.0, -1.0])}] * 3}
    figure = learning_curve_figure(runs, "t", best_so_far_panel=True)
    (_, best_axis) = figure.axes
    assert best_axis.get_title() == "t (best so far)" and best_axis.get_ylabel() == "best mean training episode return so far"
    np.testing.assert_array_equal(best_axis.get_lines()[0].get_ydata(), [-5.0, -3.0, -3.0, -1.0])
