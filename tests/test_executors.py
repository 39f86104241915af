"""Experiments as one list of runs: the process and Ray executors, retries, skipping finished runs,
and the paper's grid (issue 18)."""

from __future__ import annotations

import csv
import dataclasses
import json
import sys
from pathlib import Path

import pytest

from sb3_rmp2 import cli
from sb3_rmp2.executors import RunOutcome, RunsFailedError, RunTask, run_tasks
from sb3_rmp2.experiment import plan_experiment
from sb3_rmp2.run_directory import RunDirectoryError
from sb3_rmp2.training import TrainConfig

# One pytest-xdist worker runs this module: its module fixture is built once, and two local Ray
# clusters never start side by side.
pytestmark = pytest.mark.xdist_group("executors")

TINY = ["--iterations", "2", "--n-envs", "4", "--eval-episodes", "4", "--no-progress-bar"]
# Neural-net configurations: what these tests check is the executors, which any policy shows, and
# an eager RMP² run costs several times an MLP's (CI's time, issue 32).
TWO_BY_TWO = ["experiment", "--configs", "npg-nn", "ppo-nn", "--seeds", "0", "1", "--workers", "2", *TINY]


def per_seed_rows(out: Path) -> list[dict[str, str]]:
    """per_seed.csv without the wall time, which differs between any two runs."""
    with open(out / "per_seed.csv", newline="") as handle:
        return [{key: value for key, value in row.items() if key != "wall_seconds"} for row in csv.DictReader(handle)]


# Session scope: pytest tears a module fixture down whenever the worker runs another module's test
# in between, which pytest-xdist does; the xdist_group keeps every user of it on one worker.
@pytest.fixture(scope="session")
def process_experiment(tmp_path_factory):
    out = tmp_path_factory.mktemp("process")
    cli.main([*TWO_BY_TWO, "--out", str(out)])
    return out


@pytest.mark.slow  # a local Ray start: 20-60 s in CI beside the main job
def test_ray_gives_the_process_executors_per_seed_rows(process_experiment, tmp_path):
    pytest.importorskip("ray")
    cli.main([*TWO_BY_TWO, "--executor", "ray", "--out", str(tmp_path)])
    rows = per_seed_rows(tmp_path)
    assert [(row["configuration"], row["seed"]) for row in rows] == [
        ("npg-nn", "0"),
        ("npg-nn", "1"),
        ("ppo-nn", "0"),
        ("ppo-nn", "1"),
    ]
    assert rows == per_seed_rows(process_experiment)
    assert (tmp_path / "learning_curves.png").exists() and (tmp_path / "trajectories.png").exists()


def test_rerunning_skips_finished_runs_and_refuses_changed_settings(process_experiment, capsys):
    before = {path: path.stat().st_mtime_ns for path in process_experiment.glob("*/model.zip")}
    cli.main([*TWO_BY_TWO, "--out", str(process_experiment)])
    assert "4 run(s) already finished" in capsys.readouterr().out
    assert {path: path.stat().st_mtime_ns for path in process_experiment.glob("*/model.zip")} == before
    changed = [*TWO_BY_TWO, "--gamma", "0.9", "--out", str(process_experiment)]
    with pytest.raises(SystemExit):
        cli.main(changed)
    assert "holds a run with other settings (gamma)" in capsys.readouterr().err


def test_an_unfinished_run_resumes_from_its_checkpoint(tmp_path):
    argv = ["experiment", "--configs", "npg-nn", "--seeds", "0", *TINY, "--checkpoint-every", "1", "--out", str(tmp_path)]
    cli.main(argv)
    run = tmp_path / "npg-nn-seed0"
    (run / "summary.json").unlink()  # as if the driver died after the checkpoint, before the end
    cli.main(argv)
    with open(run / "progress.csv", newline="") as handle:  # the resumed segment logged nothing twice
        assert not list(csv.DictReader(handle))
    assert (run / "summary.json").exists()


# --- retries and failures (with a stand-in for training) --------------------------------------------
def flaky_train(task: RunTask) -> RunOutcome:
    """Fails the first attempt of seed 1 (a marker file says it was tried) and every attempt of seed 2."""
    marker = Path(task.config.out) / f"tried-{task.seed}"
    if task.seed == 2 or (task.seed == 1 and not marker.exists()):
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
        raise RuntimeError(f"seed {task.seed} broke")
    directory = Path(task.config.out) / f"run-{task.seed}"
    summary = dict(directory=str(directory), iterations=1, wall_seconds=0.0, seed=task.seed)
    return RunOutcome(summary, {"result.txt": f"seed {task.seed}".encode()})


# Each Ray test starts a local Ray (6–60 s on 2 cores): they are in the slow set; CI keeps the
# error a missing Ray extra gives (test_ray_without_the_extra_is_a_clear_error).
@pytest.mark.parametrize("executor", ["process", pytest.param("ray", marks=pytest.mark.slow)])
def test_a_run_that_raises_is_retried_once_then_reported(tmp_path, executor, capsys):
    if executor == "ray":
        ray = pytest.importorskip("ray")
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import the tests
    config = TrainConfig(out=str(tmp_path))
    tasks = [RunTask("flaky", config, seed) for seed in (0, 1, 2)]
    with pytest.raises(RunsFailedError) as failed:
        run_tasks(tasks, executor, workers=2, train=flaky_train)
    assert list(failed.value.failures) == ["flaky seed 2"] and "seed 2 broke" in failed.value.failures["flaky seed 2"]
    printed = capsys.readouterr().out
    assert "flaky seed 1 failed on attempt 1" in printed and "flaky seed 2 FAILED on attempt 2" in printed
    # The runs that finished (seed 1 on its second attempt) sent their files back to the driver.
    assert (tmp_path / "run-0" / "result.txt").read_text() == "seed 0"
    assert (tmp_path / "run-1" / "result.txt").read_text() == "seed 1"


def test_ray_without_the_extra_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(SystemExit):
        cli.main(["experiment", "--executor", "ray", "--out", "unused"])
    assert "pip install 'sb3_rmp2[ray]'" in capsys.readouterr().err


# --- the paper's grid ---------------------------------------------------------------------------------
def test_the_paper_grid_is_the_rmp2_run_and_twelve_nets_with_eight_seeds_each():
    config = cli.config_from_argv(["--preset", "paper-grid", "--out", "grid"])
    plan = plan_experiment(config)
    assert config.iterations == 500 and config.seeds == list(range(8))
    assert len(plan.run_configs) == 13 and len(plan.tasks) == 13 * 8
    rmp2 = plan.run_configs["rmp2-paper"]
    assert (rmp2.policy, rmp2.graph, rmp2.step_size) == ("rmp2", "paper", None)
    net = plan.run_configs["nn-step0.05-logstd1"]
    assert (net.policy, net.step_size, net.log_std_init) == ("nn", 0.05, 1.0)
    assert Path(net.out) == Path("grid").resolve() / "nn-step0.05-logstd1"
    assert all(c.algorithm == "npg" and c.iterations == 500 and c.seeds == list(range(8)) for c in plan.run_configs.values())


def test_train_refuses_the_grid_preset(capsys):
    with pytest.raises(SystemExit):
        cli.main(["train", "--preset", "paper-grid"])
    assert "use `experiment --preset paper-grid`" in capsys.readouterr().err


def test_a_changed_run_is_refused_before_anything_runs(tmp_path):
    config = TrainConfig(out=str(tmp_path), policy="nn", iterations=1, n_envs=2, eval_episodes=2, progress_bar=False)
    cli.main(["experiment", "--configs", "npg-nn", "--iterations", "1", "--n-envs", "2", "--eval-episodes", "2",
              "--no-progress-bar", "--out", str(tmp_path)])  # fmt: skip
    with pytest.raises(RunDirectoryError, match="n_envs"):
        plan_experiment(dataclasses.replace(config, n_envs=3), ["npg-nn"])
    assert len(plan_experiment(dataclasses.replace(config, n_envs=3, resume=True), ["npg-nn"]).tasks) == 1
    assert len(plan_experiment(dataclasses.replace(config, n_envs=3, overwrite=True), ["npg-nn"]).tasks) == 1


def test_a_run_saved_before_an_option_existed_reads_it_as_it_trained(tmp_path):
    config = TrainConfig(out=str(tmp_path), policy="nn", iterations=1, n_envs=2, eval_episodes=2, progress_bar=False)
    cli.main(["experiment", "--configs", "npg-nn", "--iterations", "1", "--n-envs", "2", "--eval-episodes", "2",
              "--no-progress-bar", "--out", str(tmp_path)])  # fmt: skip
    saved = next(tmp_path.glob("*/config.json"))
    old = json.loads(saved.read_text())
    del old["task_repeats"]  # as written before --task-repeats existed
    saved.write_text(json.dumps(old))
    assert plan_experiment(config, ["npg-nn"]).tasks == []  # finished, with task_repeats 1
    with pytest.raises(RunDirectoryError, match="task_repeats"):
        plan_experiment(dataclasses.replace(config, task_repeats=2), ["npg-nn"])


def report_niceness(task) -> int:
    import os

    return os.nice(0)


@pytest.mark.slow  # a local Ray start; see above
def test_a_local_ray_runs_the_runs_at_normal_priority(monkeypatch):
    ray = pytest.importorskip("ray")
    from sb3_rmp2.executors import _ray_submitter

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import the tests
    submit, shutdown = _ray_submitter(report_niceness, 1, None)
    try:
        assert submit(None).result(timeout=120) == 0  # Ray's default for its workers is 15
    finally:
        shutdown()
