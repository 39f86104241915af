"""train.py: a tiny run writes everything, evaluation, resume, Ctrl-C, plots, the experiment."""

from __future__ import annotations

import json

import pytest

import train
from sb3_rmp2 import NPG
from sb3_rmp2.callbacks import atomic_save
from sb3_rmp2.plots import read_progress

TINY = ["--n-envs", "4", "--eval-episodes", "4", "--no-progress-bar", "--checkpoint-every", "1"]


def run_files(directory):
    return {path.name for path in directory.iterdir()}


def test_tiny_run_writes_model_logs_and_plots(tmp_path):
    (summary,) = train.main(["train", "--iterations", "2", "--out", str(tmp_path), *TINY])
    directory = tmp_path / "npg-rmp2-seed0"
    assert {"model.zip", "checkpoint.zip", "progress.csv", "evaluation.json", "learning_curve.png", "trajectories.png"} <= (
        run_files(directory)
    )
    assert summary["timesteps"] == 2 * 4 * 100
    assert not [name for name in run_files(directory) if name.endswith(".tmp")]
    progress = read_progress(directory)
    assert len(progress["rollout/ep_rew_mean"]) == 2
    assert "rollout/collision_episode_rate" in progress and "train/kl" in progress
    evaluation = json.loads((directory / "evaluation.json").read_text())
    assert set(evaluation) == {"train", "ood"} and evaluation["train"]["episodes"] == 4


def test_evaluate_a_saved_model(tmp_path):
    train.main(["train", "--iterations", "1", "--policy", "nn", "--algorithm", "ppo", "--out", str(tmp_path), *TINY])
    results = train.main(["evaluate", str(tmp_path / "ppo-nn-seed0" / "model.zip"), "--eval-episodes", "3"])
    assert set(results) == {"train", "ood"}
    assert results["ood"]["episodes"] == 3 and 0.0 <= results["ood"]["success_rate"] <= 1.0


@pytest.mark.parametrize("policy", ["rmp2", "nn"])
def test_the_arm_trains_evaluates_and_plots(tmp_path, policy):
    arm = ["--env", "sb3_rmp2/PlanarArmReach-v0", "--iterations", "1", "--policy", policy, "--out", str(tmp_path)]
    (summary,) = train.main(["train", *arm, *TINY])
    directory = tmp_path / f"npg-{policy}-seed0"
    assert {"model.zip", "evaluation.json", "learning_curve.png", "trajectories.png"} <= run_files(directory)
    assert set(summary["evaluation"]) == {"arm"} and summary["evaluation"]["arm"]["episodes"] == 4
    model = train.load_run_model(directory / "model.zip")
    assert type(model.policy.action_net).__name__ == ("PlanarArmGraph" if policy == "rmp2" else "Linear")
    results = train.main(["evaluate", str(directory / "model.zip"), "--eval-episodes", "2"])
    assert set(results) == {"arm"} and results["arm"]["episodes"] == 2


def test_env_kwargs_reach_the_training_env_only(tmp_path):
    config = train.config_from_argv(["--env", train.ARM_ID, "--env-kwargs", '{"collision_penalty": 10}', "--n-envs", "2"])
    env = train.make_env(config, seed=0)
    assert env.get_attr("config")[0].collision_penalty == 10
    assert train.make_env(train.config_from_argv(["--n-envs", "2"]), seed=0).get_attr("config")[0].collision_check == "sampled"


def test_resume_continues_from_the_checkpoint(tmp_path):
    train.main(["train", "--iterations", "2", "--out", str(tmp_path), *TINY])
    (summary,) = train.main(["train", "--iterations", "4", "--resume", "--out", str(tmp_path), *TINY])
    assert summary["timesteps"] == 4 * 4 * 100
    directory = tmp_path / "npg-rmp2-seed0"
    assert {"progress.csv", "progress.1.csv"} <= run_files(directory)
    timesteps = read_progress(directory)["time/total_timesteps"]
    assert list(timesteps) == [400, 800, 1200, 1600]


def test_ctrl_c_saves_a_checkpoint(tmp_path, monkeypatch):
    def interrupted_learn(self, total_timesteps, callback=None, **kwargs):
        self._setup_learn(total_timesteps, callback)
        raise KeyboardInterrupt

    monkeypatch.setattr(NPG, "learn", interrupted_learn)
    with pytest.raises(SystemExit) as exit_info:
        train.main(["train", "--iterations", "3", "--out", str(tmp_path), *TINY])
    assert exit_info.value.code == 130
    assert (tmp_path / "npg-rmp2-seed0" / "checkpoint.zip").exists()
    assert NPG.load(tmp_path / "npg-rmp2-seed0" / "checkpoint.zip").policy is not None


def test_atomic_save_replaces_without_leftovers(tmp_path):
    model = NPG("MlpPolicy", "Pendulum-v1", n_steps=8)
    atomic_save(model, tmp_path / "model.zip")
    atomic_save(model, tmp_path / "model.zip")
    assert run_files(tmp_path) == {"model.zip"}


def test_plot_command_writes_learning_curves(tmp_path):
    train.main(["train", "--iterations", "2", "--seeds", "0", "1", "--out", str(tmp_path), *TINY])
    out = tmp_path / "curves.png"
    train.main(["plot", str(tmp_path), "--out", str(out)])
    assert out.stat().st_size > 1000


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["train", "--algorithm", "sac"], "--algorithm must be one of"),
        (["train", "--iterations", "0"], "--iterations must be >= 1"),
        (["train", "--preset", "fast"], "--preset must be"),
        (["train", "--env", "sb3_rmp2/PlanarArmReach-v0", "--compile"], "--compile is implemented for the point-reach"),
        (["train", "--env-kwargs", "{penalty: 1}"], "--env-kwargs must be a JSON object"),
        (["train", "--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
        (["evaluate", "missing/model.zip"], "no model at"),
    ],
)
def test_bad_command_lines_exit_with_a_message(arguments, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        train.main(arguments)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_paper_preset_sets_defaults_that_explicit_options_override():
    assert train.config_from_argv(["--preset", "paper"]).iterations == 500
    assert train.config_from_argv(["--preset", "paper", "--iterations", "7"]).iterations == 7
    assert train.config_from_argv([]).iterations == 30


@pytest.mark.parametrize(("env_id", "evaluations"), [("sb3_rmp2/PointReach-v0", {"train", "ood"}), (train.ARM_ID, {"arm"})])
def test_experiment_runs_every_configuration(tmp_path, env_id, evaluations):
    table = train.main(["experiment", "--env", env_id, "--iterations", "1", "--out", str(tmp_path), *TINY])
    assert set(table) == {"npg-rmp2", "npg-nn", "ppo-rmp2", "ppo-nn"}
    assert {key.split("_")[1] for key in table["npg-rmp2"] if key.startswith("eval_")} == evaluations
    assert {"summary.json", "summary.csv", "per_seed.csv", "learning_curves.png", "trajectories.png"} <= run_files(tmp_path)
    per_seed = (tmp_path / "per_seed.csv").read_text().splitlines()
    assert len(per_seed) == 1 + 4 and per_seed[1].startswith("npg-rmp2,0,")
