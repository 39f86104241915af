"""Bad input to train.py is refused in one line that names the argument or file, before any file is
written (issue 32): seeds, non-reaching envs, a graph of another robot, files that are no model,
a truncated model, a model beside another robot's config.json, a hand-edited config.json."""

from __future__ import annotations

import json
import shutil

import pytest

from sb3_rmp2 import cli
from sb3_rmp2.run_inputs import check_model_file, check_seeds, reaching_env_ids

pytestmark = pytest.mark.xdist_group("run_inputs")  # one worker builds the saved run once

TINY = ["--iterations", "1", "--n-envs", "2", "--eval-episodes", "2", "--no-progress-bar"]


def refused(argv, capsys) -> str:
    """The one error line of a command line that the parser refuses (exit status 2)."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith("sb3-rmp2: error: ")
    return error


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--seeds", "-1"], "--seeds must be integers in [0, 2**31 - 1], got -1"),
        (["--seeds", "0", str(2**32)], f"--seeds must be integers in [0, 2**31 - 1], got {2**32}"),
        (["--env", "CartPole-v1"], "--env CartPole-v1 is not a reaching env of sb3_rmp2"),
        (["--env", "CartPole-v1", "--policy", "nn"], "--env CartPole-v1 has a Discrete action space"),
        (["--env", "NoSuchEnv-v0"], "--env NoSuchEnv-v0 is not a registered Gymnasium id"),
        (["--env", "sb3_rmp2/PlanarArmReach-v0", "--graph", "learned"], "--graph must be one of"),
        (
            ["--graph", "no-such-graph"],
            "--graph must be one of ['attractor', 'detour', 'detour_attractor', 'learned', 'paper', 'residual'] for",
        ),
        (["--env-kwargs", '{"no_such_option": 1}'], '--env-kwargs {"no_such_option": 1} cannot make'),
    ],
)
def test_train_refuses_bad_options_before_writing_anything(tmp_path, capsys, options, expected):
    out = tmp_path / "runs"
    error = refused(["train", *options, "--out", str(out), *TINY], capsys)
    assert expected in error
    assert not out.exists()


def test_the_refusals_list_what_was_expected(tmp_path, capsys):
    error = refused(["train", "--env", "CartPole-v1", "--out", str(tmp_path / "o"), *TINY], capsys)
    assert all(env_id in error for env_id in reaching_env_ids()) and "sb3_rmp2/PointReach-v0" in error
    error = refused(["train", "--env", "sb3_rmp2/PlanarArmReach-v0", "--graph", "learned", "--out", "o", *TINY], capsys)
    assert (
        "['attractor', 'paper', 'residual', 'route', 'route_attractor', 'route_grid', 'route_grid_attractor', "
        "'route_planned', 'route_planned_attractor', 'route_planned_fallback', 'route_planned_fine_attractor', "
        "'route_planned_fine_fallback', 'route_planned_strong_attractor', 'route_planned_strong_fallback', 'route_scaled', "
        "'route_scaled_attractor']"
        in error
        and "planar_arm" in error
    )
    error = refused(["experiment", "--configs", "npg-rmp2", "--env", "CartPole-v1", "--out", str(tmp_path / "e")], capsys)
    assert "--env CartPole-v1 is not a reaching env" in error and not (tmp_path / "e").exists()


def test_seeds_are_checked_from_python_too():
    from sb3_rmp2.training import TrainConfig

    with pytest.raises(ValueError, match=r"--seeds must be integers"):
        TrainConfig(seeds=[0, -3])
    check_seeds([0, 2**31 - 1])


@pytest.fixture(scope="session")  # built once on the worker of this module's xdist_group
def saved_run(tmp_path_factory):
    """A tiny trained point-robot run: its model.zip and config.json."""
    out = tmp_path_factory.mktemp("run")
    cli.main(["train", "--policy", "nn", "--algorithm", "ppo", "--out", str(out), *TINY])
    return out / "ppo-nn-seed0"


def copy_run(saved_run, tmp_path):
    directory = tmp_path / "copy"
    shutil.copytree(saved_run, directory)
    return directory


def test_evaluate_refuses_a_file_that_is_no_model(tmp_path, capsys):
    garbage = tmp_path / "garbage.zip"
    garbage.write_text("not a zip")
    error = refused(["evaluate", str(garbage)], capsys)
    assert f"{garbage} is not a saved model: expected the zip archive model.save() writes" in error
    assert "config.json" not in error  # the real problem first, not the missing config


def test_evaluate_refuses_a_truncated_model(saved_run, tmp_path, capsys):
    directory = copy_run(saved_run, tmp_path)
    model = directory / "model.zip"
    model.write_bytes(model.read_bytes()[: model.stat().st_size // 2])
    assert f"{model} is not a saved model" in refused(["evaluate", str(model)], capsys)


def test_evaluate_refuses_a_model_beside_another_robots_config(saved_run, tmp_path, capsys):
    directory = copy_run(saved_run, tmp_path)
    config = json.loads((directory / "config.json").read_text())
    (directory / "config.json").write_text(json.dumps({**config, "env": "sb3_rmp2/PlanarArmReach-v0"}))
    error = refused(["evaluate", str(directory / "model.zip")], capsys)
    assert "does not fit sb3_rmp2/PlanarArmReach-v0" in error and "observation space has shape" in error


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda text: text[:-5], "config.json is not valid JSON"),
        (lambda text: "[1, 2]", "config.json must hold a JSON object"),
        (lambda text: text.replace('"ppo"', '"sac"'), "config.json: algorithm must be one of"),
    ],
)
def test_evaluate_refuses_a_hand_edited_config(saved_run, tmp_path, capsys, edit, expected):
    directory = copy_run(saved_run, tmp_path)
    config = directory / "config.json"
    config.write_text(edit(config.read_text()))
    before = sorted(path.name for path in directory.iterdir())
    assert expected in refused(["evaluate", str(directory / "model.zip"), "--json", str(directory / "e.json")], capsys)
    assert sorted(path.name for path in directory.iterdir()) == before  # nothing written


def test_a_zip_without_sb3_data_is_named(tmp_path):
    import zipfile

    archive = tmp_path / "other.zip"
    with zipfile.ZipFile(archive, "w") as handle:
        handle.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match="not a saved SB3 model: it holds no 'data' entry"):
        check_model_file(archive)
    with pytest.raises(FileNotFoundError, match="no model at"):
        check_model_file(tmp_path / "missing.zip")


def test_the_neural_net_still_trains_on_any_box_env_and_rmp2_does_not():
    from sb3_rmp2.run_inputs import check_reaching_env

    check_reaching_env("Pendulum-v1", {}, "nn", "residual")  # trained unevaluated (docs/training.md)
    with pytest.raises(ValueError, match="RMP2Policy needs one"):
        check_reaching_env("Pendulum-v1", {}, "rmp2", "residual")


@pytest.mark.parametrize("env_id", reaching_env_ids())
def test_every_reaching_env_passes_the_check_with_its_default_graph(env_id):
    from sb3_rmp2.run_inputs import check_reaching_env
    from sb3_rmp2.training import TrainConfig

    if "Panda" in env_id:
        pytest.importorskip("pybullet")
    check_reaching_env(env_id, {}, "rmp2", TrainConfig().graph)  # the Panda's spec is on its observation space only
