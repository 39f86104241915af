"""TrainConfig applies its presets itself: from Python as from the command line."""

from __future__ import annotations

import dataclasses

import pytest

from sb3_rmp2.cli import config_from_argv
from sb3_rmp2.run_config import DEFAULTS, PAPER_LEARNED_PRESET, RLFAMILY_NPG, TrainConfig


def test_a_preset_fills_the_options_not_given_from_python():
    config = TrainConfig(preset="paper")
    assert (config.iterations, config.graph, config.seeds) == (500, "paper", [0])
    learned = TrainConfig(preset="paper-learned")
    assert (learned.graph, learned.value_features, learned.step_size, learned.gae_lambda) == (
        "learned",
        "relative",
        PAPER_LEARNED_PRESET["step_size"],
        0.95,
    )
    assert config.gae_lambda == DEFAULTS["gae_lambda"] == 0.98
    assert (learned.task_repeats, config.task_repeats) == (2, DEFAULTS["task_repeats"]) == (2, 1)
    assert learned.algorithm_kwargs == RLFAMILY_NPG
    assert TrainConfig(preset="paper-grid").seeds == list(range(8))


def test_a_given_option_wins_even_at_the_value_it_has_without_a_preset():
    assert TrainConfig(preset="paper", iterations=DEFAULTS["iterations"]).iterations == DEFAULTS["iterations"]
    assert TrainConfig(preset="paper", graph="residual").graph == "residual"
    assert TrainConfig(preset="paper-learned", gae_lambda=0.98).gae_lambda == 0.98
    assert TrainConfig(preset="paper-learned", task_repeats=1).task_repeats == 1


def test_a_json_option_given_with_a_preset_adds_to_the_presets_key_by_key():
    config = TrainConfig(preset="paper-learned", algorithm_kwargs={"cg_damping": 0.5})
    assert config.algorithm_kwargs == RLFAMILY_NPG | {"cg_damping": 0.5}


def test_replace_keeps_what_the_preset_gave():
    config = dataclasses.replace(TrainConfig(preset="paper", iterations=30), seeds=[3])
    assert (config.iterations, config.graph, config.seeds) == (30, "paper", [3])


def test_without_a_preset_the_defaults_apply():
    config = TrainConfig()
    assert {name: getattr(config, name) for name in DEFAULTS} == DEFAULTS


@pytest.mark.parametrize(
    ("argv", "given"),
    [
        (["--preset", "paper", "--iterations", "30"], {"preset": "paper", "iterations": 30}),
        (
            ["--preset", "paper-learned", "--algorithm-kwargs", '{"cg_damping": 0.5}'],
            {"preset": "paper-learned", "algorithm_kwargs": {"cg_damping": 0.5}},
        ),
    ],
)
def test_the_command_line_gives_the_config_python_gives(argv, given):
    assert config_from_argv(argv) == TrainConfig(**given)


def test_an_unknown_preset_is_refused_naming_the_option():
    with pytest.raises(ValueError, match=r"--preset must be one of \('paper', 'paper-learned', 'paper-grid'\), got 'fast'"):
        TrainConfig(preset="fast")
