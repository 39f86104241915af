"""RL Zoo as a front end (issue 18): ``python -m sb3_rmp2.zoo train|enjoy`` with NPG, sb3_rmp2's
hyperparameters (computed from train.py's settings), and ``--optimize`` with RMP2Policy."""

from __future__ import annotations

import sys

import pytest
import yaml

pytest.importorskip("rl_zoo3")
optuna = pytest.importorskip("optuna")

from sb3_rmp2 import training  # noqa: E402
from sb3_rmp2.zoo import hyperparams_module, register_with_zoo  # noqa: E402
from sb3_rmp2.zoo.__main__ import main, with_default_conf_file  # noqa: E402
from sb3_rmp2.zoo.hyperparams import hyperparams_yaml, zoo_hyperparams  # noqa: E402
from sb3_rmp2.zoo.samplers import policy_aware_sampler, sample_npg_params  # noqa: E402

ENV_ID = "sb3_rmp2/PointReach-v0"
ALGORITHMS = ("npg", "ppo", "a2c", "trpo")
SMALL = ["--hyperparams", "n_envs:2", "--eval-episodes", "2", "--eval-freq", "200"]


def zoo(monkeypatch, *argv: str) -> None:
    monkeypatch.setattr(sys, "argv", ["unused"])  # restored after the test; main sets it for the zoo
    main(list(argv))


def test_zoo_trains_npg_with_the_shipped_file_then_enjoys_it(tmp_path, monkeypatch):
    zoo(monkeypatch, "train", "--algo", "npg", "--env", ENV_ID, "-f", str(tmp_path), "-n", "400", *SMALL)
    (run,) = (tmp_path / "npg").iterdir()
    assert run.name == "sb3_rmp2-PointReach-v0_1"
    # the zoo dumps an OrderedDict, which only the unsafe loader reads (a file this test wrote)
    settings = dict(yaml.load((run / "sb3_rmp2-PointReach-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    assert settings["policy"] == "RMP2Policy" and settings["step_size"] == 0.1 and settings["n_critic_updates"] == 10
    assert {"evaluations.npz", "sb3_rmp2-PointReach-v0.zip"} <= {path.name for path in run.iterdir()}
    assert list(run.glob("*monitor.csv"))
    from sb3_rmp2 import NPG

    model = NPG.load(run / "sb3_rmp2-PointReach-v0.zip")
    assert type(model.policy.graph.goal_rmp).__name__ == "ResidualGoalRMP"
    zoo(monkeypatch, "enjoy", "--algo", "npg", "--env", ENV_ID, "-f", str(tmp_path), "--no-render", "-n", "100")


def test_zoo_trains_the_arm_without_naming_its_graph(tmp_path, monkeypatch):
    """RMP2Policy finds the arm's graph from the env (no ``graph_class`` in the yml, which the zoo could not evaluate)."""
    from stable_baselines3 import PPO

    zoo(monkeypatch, "train", "--algo", "ppo", "--env", "sb3_rmp2/PlanarArmReach-v0", "-f", str(tmp_path), "-n", "200",
        "--hyperparams", "n_envs:2", "batch_size:100", "--eval-freq", "-1")  # fmt: skip
    model = PPO.load(tmp_path / "ppo" / "sb3_rmp2-PlanarArmReach-v0_1" / "sb3_rmp2-PlanarArmReach-v0.zip")
    assert type(model.policy.graph).__name__ == "PlanarArmGraph"


@pytest.mark.slow  # ~100 s on the 2-core CI machine, the suite's slowest; run with -m slow
def test_a_two_trial_optimisation_of_ppo_with_rmp2_policy_completes_in_a_shared_journal(tmp_path, monkeypatch):
    pytest.importorskip("pandas")  # the zoo writes its report with it
    storage = tmp_path / "study.log"
    optimize = ["--optimize", "--n-trials", "2", "--n-evaluations", "1", "--sampler", "random", "--pruner", "none"]
    argv = ["train", "--algo", "ppo", "--env", ENV_ID, "-f", str(tmp_path), "-n", "200", *SMALL, *optimize]
    zoo(monkeypatch, *argv, "--storage", str(storage), "--study-name", "ppo-point")
    journal = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage)))
    study = optuna.load_study(study_name="ppo-point", storage=journal)
    assert [trial.state for trial in study.trials] == [optuna.trial.TrialState.COMPLETE] * 2


def test_samplers_keep_pi_empty_and_the_files_policy_settings():
    from rl_zoo3.hyperparams_opt import sample_ppo_params
    from stable_baselines3 import PPO

    from sb3_rmp2.vec_env import PointReachVecEnv

    trial = optuna.trial.FixedTrial(
        dict(batch_size_pow=6, n_steps_pow=7, one_minus_gamma=0.01, one_minus_gae_lambda=0.05, learning_rate=1e-3,
             ent_coef=1e-8, clip_range=0.2, n_epochs=1, max_grad_norm=0.5, net_arch="tiny", activation_fn="relu")
    )  # fmt: skip
    file_settings = dict(policy="RMP2Policy", policy_kwargs=dict(graph="residual", log_std_init=0.0))
    sampled = policy_aware_sampler(sample_ppo_params, file_settings)(trial, 2, 2, {})
    assert sampled["policy_kwargs"]["net_arch"] == dict(pi=[], vf=[64])
    assert sampled["policy_kwargs"]["graph"] == "residual" and sampled["policy_kwargs"]["log_std_init"] == 0.0
    model = PPO("RMP2Policy", PointReachVecEnv(2), **sampled)
    assert type(model.policy.graph.goal_rmp).__name__ == "ResidualGoalRMP"
    # NPG's sampler: its step size, initial std (over the file's) and value fit.
    npg_trial = optuna.trial.FixedTrial(
        dict(step_size=0.05, log_std_init=-0.5, learning_rate=1e-3, n_critic_updates=5, batch_size=64)
    )
    npg = policy_aware_sampler(sample_npg_params, file_settings)(npg_trial, 2, 2, {})
    assert npg["step_size"] == 0.05 and npg["policy_kwargs"] == dict(graph="residual", log_std_init=-0.5)
    # A neural-net policy keeps the zoo's network.
    mlp = policy_aware_sampler(sample_ppo_params, dict(policy="MlpPolicy"))(trial, 2, 2, {})
    assert mlp["policy_kwargs"]["net_arch"] == dict(pi=[64], vf=[64])


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_the_zoos_entries_make_the_model_train_py_makes_for_every_registered_env(algorithm, tmp_path):
    """A model the zoo's algorithm class makes from the entry (as the zoo reads a YAML file: the
    printed one) equals the one train.py makes (settings, policy, graph)."""
    import gymnasium as gym

    import sb3_rmp2.envs

    register_with_zoo()
    from rl_zoo3.utils import ALGOS

    entries = yaml.safe_load(hyperparams_yaml(algorithm))
    assert entries == zoo_hyperparams(algorithm)
    registered = [env_id for env_id in gym.registry if env_id.startswith("sb3_rmp2/")]
    assert set(registered) <= set(entries) and set(sb3_rmp2.envs.EVALUATION_TASKS) <= set(entries)
    settings = dict(entries[ENV_ID])
    for key in ("n_timesteps", "n_envs", "env_kwargs"):
        settings.pop(key)
    policy, policy_kwargs = settings.pop("policy"), eval(settings.pop("policy_kwargs"))
    config = training.TrainConfig(algorithm=algorithm)  # 32 robots, as the files
    env = training.make_env(config, seed=0)
    ours = training.make_model(config, 0, env, tmp_path)
    theirs = ALGOS[algorithm](policy, env, policy_kwargs=policy_kwargs, **settings)
    for name in (
        "n_steps",
        "gamma",
        "gae_lambda",
        "batch_size",
        "learning_rate",
        "n_epochs",
        "step_size",
        "n_critic_updates",
        "target_kl",
    ):
        assert getattr(theirs, name, None) == getattr(ours, name, None), name
    assert type(theirs.policy.graph.goal_rmp) is type(ours.policy.graph.goal_rmp)
    assert theirs.policy.log_std.tolist() == ours.policy.log_std.tolist()
    assert entries["sb3_rmp2/PointReach-v0"]["n_timesteps"] == config.iterations * 32 * 100
    assert entries["sb3_rmp2/PointReach-v0"]["env_kwargs"] == {"collision_check": config.training_collision_check}


def test_the_conf_file_defaults_to_sb3_rmp2s_module_unless_given():
    assert with_default_conf_file(["--algo", "npg"])[-2:] == ["--conf-file", "sb3_rmp2.zoo.hyperparams.npg"]
    assert with_default_conf_file(["--algo=trpo"])[-1] == hyperparams_module("trpo")
    assert with_default_conf_file([])[-1] == hyperparams_module("ppo")  # the zoo's default algorithm
    assert with_default_conf_file(["--algo", "npg", "-conf", "mine.yml"]) == ["--algo", "npg", "-conf", "mine.yml"]
    assert with_default_conf_file(["--algo", "sac"]) == ["--algo", "sac"]  # no shipped file: the zoo's own


def test_the_hyperparams_command_prints_the_yaml_file_the_zoo_reads(capsys, tmp_path, monkeypatch):
    import importlib

    main(["hyperparams", "--algo", "trpo"])
    printed = capsys.readouterr().out
    assert yaml.safe_load(printed) == importlib.import_module("sb3_rmp2.zoo.hyperparams.trpo").hyperparams
    mine = tmp_path / "mine.yml"
    mine.write_text(printed.replace("target_kl: 0.01", "target_kl: 0.02"))
    zoo(monkeypatch, "train", "--algo", "trpo", "--env", ENV_ID, "-f", str(tmp_path), "-n", "200", "-conf", str(mine), *SMALL)
    (run,) = (tmp_path / "trpo").iterdir()
    settings = dict(yaml.load((run / "sb3_rmp2-PointReach-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    assert settings["target_kl"] == 0.02
    with pytest.raises(SystemExit, match="--algo: algorithm must be one of"):
        main(["hyperparams", "--algo", "sac"])


def test_usage_without_a_command():
    with pytest.raises(SystemExit, match=r"python -m sb3_rmp2\.zoo"):
        main([])


def test_without_rl_zoo_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "rl_zoo3", None)
    with pytest.raises(ImportError, match=r"pip install 'sb3_rmp2\[zoo\]'"):
        register_with_zoo()
