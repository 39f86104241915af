"""The command line (sb3_rmp2.cli, train.py): a tiny run writes everything; evaluate, resume, Ctrl-C, plot, experiment."""

from __future__ import annotations

import csv
import json
import math
import os
import sys

import numpy as np
import pytest

from sb3_rmp2 import NPG, cli, run_factories, training
from sb3_rmp2.atomic_files import atomic_save
from sb3_rmp2.plots import read_progress

ARM_ID = "sb3_rmp2/PlanarArmReach-v0"

TINY = ["--n-envs", "4", "--eval-episodes", "4", "--no-progress-bar", "--checkpoint-every", "1"]


def run_files(directory):
    return {path.name for path in directory.iterdir()}


def test_tiny_run_writes_model_logs_and_plots(tmp_path):
    (summary,) = cli.main(["train", "--iterations", "2", "--out", str(tmp_path), *TINY])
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


def test_train_writes_per_seed_csv_with_every_finished_seed_in_the_folder(tmp_path):
    cli.main(["train", "--iterations", "1", "--seeds", "1", "--out", str(tmp_path), *TINY])
    cli.main(["train", "--iterations", "1", "--seeds", "0", "--out", str(tmp_path), *TINY])
    with open(tmp_path / "per_seed.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(row["configuration"], row["seed"]) for row in rows] == [("npg-rmp2", "0"), ("npg-rmp2", "1")]
    keys = ("final_training_return", "last_10_median_training_return", "best_training_return")
    returns = [float(rows[0][key]) for key in keys]
    assert returns[0] == returns[1] == returns[2]  # one iteration: all three are its return
    assert {"eval_train_success", "eval_ood_success", "training_collided_episodes", "wall_seconds"} <= set(rows[0])


def test_later_evaluations_join_their_runs_rows_of_per_seed_csv(tmp_path):
    from sb3_rmp2.per_seed import main as per_seed_main

    cli.main(["train", "--iterations", "1", "--seeds", "0", "1", "--out", str(tmp_path), *TINY])
    fresh = {}
    for seed in (1, 0):  # in any order
        run = tmp_path / f"npg-rmp2-seed{seed}"
        fresh[seed] = cli.main(
            ["evaluate", str(run / "model.zip"), "--eval-episodes", "3", "--seed", "20000", "--json", str(run / "fresh.json")]
        )
    before = (tmp_path / "per_seed.csv").read_text().splitlines()
    per_seed_main(
        [
            str(tmp_path / "per_seed.csv"),
            "--prefix",
            "fresh",
            *(str(tmp_path / f"npg-rmp2-seed{s}" / "fresh.json") for s in (1, 0)),
        ]
    )
    with open(tmp_path / "per_seed.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[: len(before[0].split(","))] == before[0].split(",")  # the old columns first, kept
    for row in rows:
        result = fresh[int(row["seed"])]["ood"]
        assert float(row["fresh_ood_success"]) == pytest.approx(result["success_rate"], rel=1e-5)
        assert float(row["fresh_ood_return"]) == pytest.approx(result["mean_return"], rel=1e-5)
        assert {"fresh_train_collided", "fresh_train_final_distance"} <= set(row)
    assert [line.split(",")[:8] for line in before[1:]] == [
        [row[c] for c in list(rows[0])[:8]] for row in rows
    ]  # the old values as they were
    with pytest.raises(ValueError, match=r"beside its summary\.json"):
        per_seed_main([str(tmp_path / "per_seed.csv"), "--prefix", "fresh", str(tmp_path / "fresh.json")])
    with pytest.raises(ValueError, match="prefix must be a word"):
        per_seed_main(
            [str(tmp_path / "per_seed.csv"), "--prefix", "fresh tasks", str(tmp_path / "npg-rmp2-seed0" / "fresh.json")]
        )


def test_evaluate_a_saved_model(tmp_path):
    cli.main(["train", "--iterations", "1", "--policy", "nn", "--algorithm", "ppo", "--out", str(tmp_path), *TINY])
    results = cli.main(["evaluate", str(tmp_path / "ppo-nn-seed0" / "model.zip"), "--eval-episodes", "3"])
    assert set(results) == {"train", "ood"}
    assert results["ood"]["episodes"] == 3 and 0.0 <= results["ood"]["success_rate"] <= 1.0


@pytest.mark.parametrize("policy", ["rmp2", "nn"])
def test_the_arm_trains_evaluates_and_plots(tmp_path, policy):
    arm = ["--env", "sb3_rmp2/PlanarArmReach-v0", "--iterations", "1", "--policy", policy, "--out", str(tmp_path)]
    (summary,) = cli.main(["train", *arm, *TINY])
    directory = tmp_path / f"npg-{policy}-seed0"
    assert {"model.zip", "evaluation.json", "learning_curve.png", "trajectories.png"} <= run_files(directory)
    assert set(summary["evaluation"]) == {"arm"} and summary["evaluation"]["arm"]["episodes"] == 4
    model = training.load_run_model(directory / "model.zip")
    assert type(model.policy.action_net).__name__ == ("PlanarArmGraph" if policy == "rmp2" else "Linear")
    results = cli.main(["evaluate", str(directory / "model.zip"), "--eval-episodes", "2"])
    assert set(results) == {"arm"} and results["arm"]["episodes"] == 2


def test_env_kwargs_reach_the_training_env_only(tmp_path):
    config = cli.config_from_argv(["--env", ARM_ID, "--env-kwargs", '{"collision_penalty": 10}', "--n-envs", "2"])
    env = training.make_env(config, seed=0)
    assert env.get_attr("config")[0].collision_penalty == 10
    assert (
        training.make_env(cli.config_from_argv(["--n-envs", "2"]), seed=0).get_attr("config")[0].collision_check == "sampled"
    )


@pytest.mark.slow  # 18 s; in CI, the killed-run test below and tests/test_reruns.py resume runs
def test_resume_continues_from_the_checkpoint(tmp_path):
    cli.main(["train", "--iterations", "2", "--out", str(tmp_path), *TINY])
    (summary,) = cli.main(["train", "--iterations", "4", "--resume", "--out", str(tmp_path), *TINY])
    assert summary["timesteps"] == 4 * 4 * 100
    directory = tmp_path / "npg-rmp2-seed0"
    assert {"progress.csv", "progress.1.csv"} <= run_files(directory)
    timesteps = read_progress(directory)["time/total_timesteps"]
    assert list(timesteps) == [400, 800, 1200, 1600]


def test_a_killed_run_resumes_with_each_iteration_logged_once(tmp_path, monkeypatch):
    from sb3_rmp2.callbacks import AtomicCheckpointCallback

    saves = []
    real_save = AtomicCheckpointCallback.save

    def save_once(self):  # the process "dies" after the checkpoint at iteration 2: no later checkpoint
        saves.append(self.model.num_timesteps)
        return real_save(self) if len(saves) == 1 else None

    monkeypatch.setattr(AtomicCheckpointCallback, "save", save_once)
    cli.main(["train", "--iterations", "3", "--out", str(tmp_path), *TINY, "--checkpoint-every", "2", "--eval-every", "2"])
    directory = tmp_path / "npg-rmp2-seed0"
    assert list(read_progress(directory)["time/total_timesteps"]) == [400, 800, 1200]
    monkeypatch.setattr(AtomicCheckpointCallback, "save", real_save)
    cli.main(["train", "--iterations", "4", "--resume", "--out", str(tmp_path), *TINY, "--eval-every", "2"])
    assert list(read_progress(directory)["time/total_timesteps"]) == [400, 800, 1200, 1600]
    # RL Zoo's files too: the 4 robots' episodes of iterations 1-2, then those of the resumed 3-4
    # (not the lost run's iteration 3), and evaluations every 2 iterations and at the end.
    from stable_baselines3.common.monitor import load_results

    assert len(load_results(str(directory))) == 4 * 4
    assert sorted(path.name for path in directory.glob("*monitor.csv")) == ["monitor.csv", "resumed1-monitor.csv"]
    with np.load(directory / "evaluations.npz") as history:
        assert list(history["timesteps"]) == [800, 1600] and history["results"].shape == (2, 4)
    # and the training statistics count every episode of the run once, the resumed ones included
    summary = json.loads((directory / "summary.json").read_text())
    assert summary["training_episodes"] == 4 * 4


@pytest.mark.parametrize("fails", [False, True])
def test_a_run_closes_its_training_env_when_it_ends_or_fails(tmp_path, monkeypatch, fails):
    # Runs that share a process (--workers 1) kept every earlier run's envs open: on the Panda,
    # PyBullet servers, +350 MB a run (docs/training.md).
    opened = []
    real_make_env = training.make_env

    def recording_make_env(*args, **kwargs):
        env = real_make_env(*args, **kwargs)
        real_close, env.closed_by_run = env.close, False

        def close():
            env.closed_by_run = True
            real_close()

        env.close = close
        opened.append(env)
        return env

    def broken_learn(*args, **kwargs):
        raise RuntimeError("training broke")

    monkeypatch.setattr(training, "make_env", recording_make_env)
    if fails:
        monkeypatch.setattr(NPG, "learn", broken_learn)
        with pytest.raises(RuntimeError, match="training broke"):
            cli.main(["train", "--iterations", "1", "--out", str(tmp_path), *TINY])
    else:
        cli.main(["train", "--iterations", "1", "--seeds", "0", "1", "--out", str(tmp_path), *TINY])
    assert len(opened) == (1 if fails else 2) and all(env.closed_by_run for env in opened)


@pytest.mark.slow  # 20 s: two runs, then RL Zoo's plotting in a new process (seaborn, scipy)
def test_runs_write_what_rl_zoo_plots_read(tmp_path):
    """``rl_zoo3.plots.all_plots`` reads evaluations.npz through the zoo-style links, ``plot_train``
    the monitors (``load_results``)."""
    import pickle
    import subprocess

    from stable_baselines3.common.monitor import load_results

    pytest.importorskip("seaborn")
    pytest.importorskip("scipy")
    cli.main(["train", "--iterations", "2", "--eval-every", "1", "--seeds", "0", "1", "--out", str(tmp_path), *TINY])
    folder = tmp_path / "zoo" / "rmp2"
    links = sorted(path.name for path in (folder / "npg").iterdir())
    assert links == ["sb3_rmp2-PointReach-v0_0", "sb3_rmp2-PointReach-v0_1"]
    assert len(load_results(str(folder / "npg" / links[0]))) == 2 * 4
    output = tmp_path / "zoo.pkl"
    command = [sys.executable, "-m", "rl_zoo3.plots.all_plots", "-a", "npg", "-e", "PointReach-v0", "-f", str(folder)]
    subprocess.run(
        [*command, "--no-display", "-o", str(output)], check=True, capture_output=True, env={**os.environ, "MPLBACKEND": "Agg"}
    )
    with open(f"{output}.pkl", "rb") as handle:  # all_plots adds the suffix
        results = pickle.load(handle)
    curve = results["PointReach-v0"][f"NPG-{folder}"]
    assert list(curve["timesteps"]) == [400, 800] and len(curve["last_evals"]) == 2


def test_a_second_run_into_the_same_directory_is_refused_unless_overwrite(tmp_path, capsys):
    cli.main(["train", "--iterations", "1", "--out", str(tmp_path), *TINY])
    directory = tmp_path / "npg-rmp2-seed0"
    (directory / "progress.1.csv").write_text("time/total_timesteps\n99999\n")  # a stale segment
    before = (directory / "model.zip").stat().st_mtime_ns
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--iterations", "1", "--out", str(tmp_path), *TINY])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert "already holds a run" in error and "--resume" in error and "--overwrite" in error
    assert (directory / "model.zip").stat().st_mtime_ns == before
    cli.main(["train", "--iterations", "1", "--overwrite", "--out", str(tmp_path), *TINY])
    assert "progress.1.csv" not in run_files(directory)
    assert list(read_progress(directory)["time/total_timesteps"]) == [400]


def test_a_damaged_checkpoint_is_reported_with_its_path_and_nothing_is_renamed(tmp_path, capsys):
    cli.main(["train", "--iterations", "1", "--out", str(tmp_path), *TINY])
    directory = tmp_path / "npg-rmp2-seed0"
    checkpoint = directory / "checkpoint.zip"
    checkpoint.write_bytes(checkpoint.read_bytes()[:100])  # truncated, as a full disk or a copy cut short leaves it
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--iterations", "2", "--resume", "--out", str(tmp_path), *TINY])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert f"checkpoint {checkpoint} is damaged" in error and "--overwrite" in error
    assert {name for name in run_files(directory) if name.startswith("progress")} == {"progress.csv"}


@pytest.mark.parametrize(
    ("env_id", "env_kwargs"), [("sb3_rmp2/PointReach-v0", '{"max_obstacles": 2}'), (ARM_ID, '{"n_links": 2}')]
)
def test_env_kwargs_that_change_the_observation_layout_train_and_evaluate(tmp_path, env_id, env_kwargs):
    (summary,) = cli.main(
        ["train", "--env", env_id, "--env-kwargs", env_kwargs, "--iterations", "1", "--out", str(tmp_path), *TINY]
    )
    assert summary["evaluation"] and all(result["episodes"] == 4 for result in summary["evaluation"].values())
    directory = tmp_path / "npg-rmp2-seed0"
    assert {"evaluation.json", "summary.json"} <= run_files(directory)
    results = cli.main(["evaluate", str(directory / "model.zip"), "--eval-episodes", "2"])
    assert all(result["episodes"] == 2 for result in results.values())


def test_trpo_missing_is_a_clear_error_only_when_trpo_is_asked_for(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # import sb3_contrib raises ImportError
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algorithm", "trpo", "--iterations", "1", "--out", str(tmp_path / "trpo"), *TINY])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert "--algorithm trpo needs sb3-contrib" in error and "pip install 'sb3_rmp2[trpo]'" in error
    assert not (tmp_path / "trpo").exists()  # nothing written for a run that cannot start
    (summary,) = cli.main(["train", "--iterations", "1", "--out", str(tmp_path / "npg"), *TINY])
    assert summary["timesteps"] == 400


def test_without_tensorboard_the_logs_are_csv_with_one_warning_and_the_plot_command_draws_them(tmp_path, monkeypatch):
    from stable_baselines3.common import logger

    monkeypatch.setattr(logger, "SummaryWriter", None)
    monkeypatch.setattr(run_factories, "_warned_about_tensorboard", False)
    with pytest.warns(UserWarning, match="tensorboard is not installed") as warned:
        cli.main(["train", "--iterations", "2", "--seeds", "0", "1", "--out", str(tmp_path), *TINY])
    about_tensorboard = [str(w.message) for w in warned if "tensorboard is not installed" in str(w.message)]
    assert len(about_tensorboard) == 1, [str(w.message) for w in warned]
    for seed in (0, 1):
        files = run_files(tmp_path / f"npg-rmp2-seed{seed}")
        assert "progress.csv" in files and not [name for name in files if name.startswith("events.out.tfevents")]
        assert len(read_progress(tmp_path / f"npg-rmp2-seed{seed}")["rollout/ep_rew_mean"]) == 2
    # The plot command draws those runs (one training for both checks: CI's time).
    out = tmp_path / "curves.png"
    cli.main(["plot", str(tmp_path), "--out", str(out)])
    assert out.stat().st_size > 1000
    monkeypatch.chdir(tmp_path / "npg-rmp2-seed0")  # without --out: next to the input, not in the current directory
    assert cli.main(["plot", str(tmp_path)]) == tmp_path / "learning_curves.png"
    assert (tmp_path / "learning_curves.png").exists() and not (tmp_path / "npg-rmp2-seed0" / "learning_curves.png").exists()


def test_config_json_stores_env_kwargs_as_an_object_and_evaluate_prints_the_summary_and_writes_json_only_when_asked(
    tmp_path, capsys
):
    cli.main(["train", "--iterations", "1", "--env-kwargs", '{"collision_penalty": 10}', "--out", str(tmp_path), *TINY])
    config = json.loads((tmp_path / "npg-rmp2-seed0" / "config.json").read_text())
    assert config["env_kwargs"] == {"collision_penalty": 10}
    model = tmp_path / "npg-rmp2-seed0" / "model.zip"
    capsys.readouterr()
    cli.main(["evaluate", str(model), "--eval-episodes", "2"])
    printed = capsys.readouterr().out
    assert "in distribution: return" in printed and "out of distribution: return" in printed and "success" in printed
    assert not list(tmp_path.rglob("*.json.tmp")) and "wrote" not in printed
    cli.main(["evaluate", str(model), "--eval-episodes", "2", "--json", str(tmp_path / "eval.json")])
    assert set(json.loads((tmp_path / "eval.json").read_text())) == {"train", "ood"}


def test_evaluate_can_swap_the_barrier_lookahead_of_an_rmp2_model_only(tmp_path, capsys):
    from sb3_rmp2 import CollisionBarrier

    cli.main(["train", "--iterations", "1", "--out", str(tmp_path), *TINY])
    cli.main(["train", "--iterations", "1", "--policy", "nn", "--out", str(tmp_path), *TINY])
    rmp2, nn = (tmp_path / f"npg-{policy}-seed0" / "model.zip" for policy in ("rmp2", "nn"))
    results = cli.main(["evaluate", str(rmp2), "--eval-episodes", "2", "--barrier-lookahead", "0.1"])
    assert set(results) == {"train", "ood"}
    model = NPG.load(rmp2)
    assert cli.set_barrier_lookahead(model.policy, 0.1) == 1
    assert [m.lookahead for m in model.policy.modules() if isinstance(m, CollisionBarrier)] == [0.1]
    capsys.readouterr()
    for model_path, lookahead, message in ((nn, "0.1", "needs an RMP² model"), (rmp2, "-1", "must be >= 0 seconds")):
        with pytest.raises(SystemExit):
            cli.main(["evaluate", str(model_path), "--barrier-lookahead", lookahead])
        assert message in capsys.readouterr().err


def test_ctrl_c_saves_a_checkpoint(tmp_path, monkeypatch):
    def interrupted_learn(self, total_timesteps, callback=None, **kwargs):
        self._setup_learn(total_timesteps, callback)
        raise KeyboardInterrupt

    monkeypatch.setattr(NPG, "learn", interrupted_learn)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--iterations", "3", "--out", str(tmp_path), *TINY])
    assert exit_info.value.code == 130
    assert (tmp_path / "npg-rmp2-seed0" / "checkpoint.zip").exists()
    assert NPG.load(tmp_path / "npg-rmp2-seed0" / "checkpoint.zip").policy is not None


def test_atomic_save_replaces_without_leftovers(tmp_path):
    model = NPG("MlpPolicy", "Pendulum-v1", n_steps=8)
    atomic_save(model, tmp_path / "model.zip")
    atomic_save(model, tmp_path / "model.zip")
    assert run_files(tmp_path) == {"model.zip"}


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["train", "--algorithm", "sac"], "argument --algorithm: invalid choice"),
        (["train", "--iterations", "0"], "--iterations must be >= 1"),
        (["train", "--preset", "fast"], "argument --preset: invalid choice"),
        (["train", "--resume", "--overwrite"], "--resume and --overwrite exclude each other"),
        (["train", "--policy", "nn", "--value-features", "relative"], "is an RMP2Policy option"),
        (["train", "--env-kwargs", "{penalty: 1}"], "--env-kwargs must be a JSON object"),
        (["train", "--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
        (["evaluate", "missing/model.zip"], "no model at"),
    ],
)
def test_bad_command_lines_exit_with_a_message(arguments, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(arguments)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("graph", "goal_rmp"),
    [
        ("residual", "ResidualGoalRMP"),
        ("paper", "LearnedGoalRMP"),
        ("learned", "LearnedGoalRMP"),
        ("attractor", "GoalAttractor"),
    ],
)
def test_the_graph_option_picks_the_point_reach_graph(graph, goal_rmp, tmp_path):
    config = cli.config_from_argv(["--graph", graph, "--n-envs", "2"])
    model = training.make_model(config, 0, training.make_env(config, 0), log_directory=tmp_path)
    assert type(model.policy.graph.goal_rmp).__name__ == goal_rmp
    barrier = model.policy.graph.barrier
    assert barrier.epsilon == 0.2  # the paper's metric floor in every graph
    if graph in ("paper", "learned"):  # the paper's barriers and damping
        assert barrier.max_acceleration == 1e10 and model.policy.graph.damping.mass == 0.1
    else:
        assert barrier.max_acceleration == 100.0 and model.policy.graph.damping.mass == 1.0
    # The learned graph's two changes to the paper's barrier: coasting away, braking half a step early.
    assert barrier.coast_when_leaving is (graph == "learned")
    assert barrier.lookahead == (0.0 if graph == "paper" else 0.05)
    assert getattr(model.policy.graph.goal_rmp, "zero_at_goal", False) is (graph == "learned")


def test_paper_learned_preset_is_the_paper_run_with_the_learning_fixes(tmp_path):
    config = cli.config_from_argv(["--preset", "paper-learned", "--n-envs", "2", "--algorithm-kwargs", '{"cg_damping": 0.5}'])
    assert (config.iterations, config.graph, config.value_features) == (500, "learned", "relative")
    assert config.algorithm_kwargs == training.RLFAMILY_NPG | {"cg_damping": 0.5}  # given JSON adds to the preset's
    model = training.make_model(config, 0, training.make_env(config, 0), log_directory=tmp_path)
    assert (model.moment_decay, model.cg_max_steps, model.cg_damping, model.value_target_lambda) == (0.999, 20, 0.5, 0.98)
    assert model.step_size == pytest.approx(0.1414, abs=1e-4) and model.policy.value_features == "relative"


def test_paper_preset_sets_defaults_that_explicit_options_override():
    assert cli.config_from_argv(["--preset", "paper"]).graph == "paper"
    assert cli.config_from_argv([]).graph is None  # the env's robot's default graph: residual for the shipped robots
    assert cli.config_from_argv(["--preset", "paper"]).iterations == 500
    assert cli.config_from_argv(["--preset", "paper", "--iterations", "7"]).iterations == 7
    assert cli.config_from_argv([]).iterations == 30


@pytest.mark.parametrize(
    ("env_id", "evaluations"),
    [
        ("sb3_rmp2/PointReach-v0", {"train", "ood"}),
        # 18–24 s in CI; the arm's training and evaluation are in CI through test_the_arm_trains_evaluates_and_plots
        pytest.param(ARM_ID, {"arm"}, marks=pytest.mark.slow),
    ],
)
def test_experiment_runs_every_configuration(tmp_path, env_id, evaluations):
    table = cli.main(["experiment", "--env", env_id, "--iterations", "1", "--out", str(tmp_path), *TINY])
    assert set(table) == {"npg-rmp2", "npg-nn", "ppo-rmp2", "ppo-nn"}
    assert {key.split("_")[1] for key in table["npg-rmp2"] if key.startswith("eval_")} == evaluations
    assert {"summary.json", "summary.csv", "per_seed.csv", "learning_curves.png", "trajectories.png"} <= run_files(tmp_path)
    per_seed = (tmp_path / "per_seed.csv").read_text().splitlines()
    assert len(per_seed) == 1 + 4 and per_seed[1].startswith("npg-rmp2,0,")


def test_graph_and_algorithm_kwargs_reach_the_model_and_plot_metrics_draws_them(tmp_path):
    graph = '{"goal_rmp": "residual", "goal_rmp_kwargs": {"prior_kwargs": {"gain": 10}}}'
    argv = ["train", "--iterations", "2", "--graph-kwargs", graph, "--algorithm-kwargs", '{"gradient_snr_chunks": 4}']
    cli.main([*argv, "--out", str(tmp_path), *TINY])
    model = training.load_run_model(tmp_path / "npg-rmp2-seed0" / "model.zip")
    assert type(model.policy.graph.goal_rmp).__name__ == "ResidualGoalRMP" and model.policy.graph.goal_rmp.prior.gain == 10
    assert model.gradient_snr_chunks == 4
    out = cli.main(["plot", str(tmp_path), "--metrics", "train/kl", "train/gradient_snr", "train/std"])
    assert out == tmp_path / "diagnostics.png" and out.stat().st_size > 1000


def test_per_seed_returns_are_nan_when_no_episode_ended(tmp_path):
    from sb3_rmp2.per_seed import training_returns

    (tmp_path / "progress.csv").write_text("time/total_timesteps,rollout/ep_rew_mean\n1,\n2,-30\n3,\n")
    assert training_returns(tmp_path) == dict(
        final_training_return=-30.0, last_10_median_training_return=-30.0, best_training_return=-30.0
    )
    (tmp_path / "progress.csv").write_text("time/total_timesteps\n1\n")
    assert all(math.isnan(v) for v in training_returns(tmp_path).values())
