"""The benchmark scripts run (they print tables; nothing here asserts on a timing)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from sb3_rmp2.bench import solver, vec_env


def test_vector_env_benchmark_prints_a_table(capsys):
    ratios = vec_env.main(["--envs", "2", "8", "--steps", "20", "--repeats", "1"])
    assert set(ratios) == {2, 8}
    assert "PointReachVecEnv steps/s" in capsys.readouterr().out


@pytest.mark.slow
def test_solver_benchmark_quick_run(tmp_path, capsys):
    solver.main(["--quick", "--out", str(tmp_path)])
    output = capsys.readouterr().out
    assert "Solver latency" in output and "PPO training throughput" in output
    assert (tmp_path / "scaling.png").exists()


def test_training_speed_benchmark_prints_its_table(capsys):
    from sb3_rmp2.bench import training_speed

    arguments = ["--algorithms", "npg", "--envs", "sb3_rmp2/PointReach-v0", "--iterations", "1", "--n-envs", "4"]
    tables = training_speed.main([*arguments, "--max-switch-iterations", "1"])
    rmp2 = tables[("npg", "sb3_rmp2/PointReach-v0")]["RMP2Policy"]
    assert len(rmp2["before_switch"]) == 1 and rmp2["switch"] is None and not rmp2["compiled"]
    assert "| RMP2Policy (not compiled) |" in capsys.readouterr().out


def test_adversarial_benchmark_counts_no_failures_and_writes_its_figure(tmp_path, capsys):
    from sb3_rmp2.bench import adversarial

    rows = adversarial.main(["--states", "1800", "--batch", "500", "--out", str(tmp_path)])
    assert len(rows) == len(adversarial.CASES) * len(adversarial.WEIGHT_SCALES) * len(adversarial.BACKENDS)
    assert sum(r["exceptions"] + r["non_finite"] + r["disagree"] for r in rows) == 0
    printed = capsys.readouterr().out
    assert "exceptions 0, non-finite 0, |Δa| > 0.1: 0" in printed and "64 of 64 refused" in printed
    assert (tmp_path / "float32_agreement.png").stat().st_size > 1000


def test_pd_reference_prints_returns_that_improve_with_the_gain(capsys):
    from sb3_rmp2.bench import pd_reference

    soft, stiff = pd_reference.main(["--episodes", "3", "--gains", "0.4", "1", "9", "6"])
    assert "| 0.4 | 1 |" in capsys.readouterr().out
    assert stiff[(10.0, 0.0)] > soft[(10.0, 0.0)]  # a stiffer PD reaches sooner: less distance summed
    with pytest.raises(SystemExit):
        pd_reference.main(["--gains", "1"])


@pytest.mark.slow  # two arm trainings and their repeats: 17 s; CI keeps the cheaper benchmark tests
def test_return_noise_splits_start_state_returns_by_their_source(tmp_path, capsys):
    from sb3_rmp2 import cli
    from sb3_rmp2.bench import return_noise

    assert return_noise.split_variance(np.array([[1.0, 3.0], [5.0, 7.0]])) == (4.0, 2.0)
    args = ["--iterations", "1", "--n-envs", "4", "--eval-episodes", "2", "--no-progress-bar"]
    cli.main(["train", "--env", "sb3_rmp2/PlanarArmReach-v0", *args, "--out", str(tmp_path / "arm")])
    penalty_free = ["--env-kwargs", '{"collision_penalty": 0}', "--out", str(tmp_path / "free")]
    cli.main(["train", "--env", "sb3_rmp2/PlanarArmReach-v0", *args, *penalty_free])
    arm, free = return_noise.main(
        [str(tmp_path / "arm" / "npg-rmp2-seed0"), str(tmp_path / "free" / "npg-rmp2-seed0"), "--tasks", "3", "--repeats", "2"]
    )
    assert "EV ceiling" in capsys.readouterr().out
    for result in (arm, free):
        assert 0.0 <= result.ceiling <= 1.0 and 0.0 <= result.distance_ceiling <= 1.0
        assert result.within_variance > 0  # the stochastic policy's repeats differ
    # Without a penalty the return is its distance part: the two ceilings agree and nothing "collided".
    assert free.collided_share == 0.0 and free.distance_ceiling == pytest.approx(free.ceiling)
    with pytest.raises(FileNotFoundError, match="not a finished run directory"):
        return_noise.return_noise(tmp_path / "missing")


def test_point_reach_failures_sorts_failed_episodes_by_where_they_ended(tmp_path, capsys):
    from sb3_rmp2 import cli
    from sb3_rmp2.bench import point_reach_failures as failures
    from sb3_rmp2.evaluation import Trajectory

    obstacle = dict(centers=np.array([[2.0, 0.0], [0.0, 0.0]]), radii=np.array([1.0, -1.0]))  # one real, one empty slot
    goal = np.array([4.0, 0.0])

    def ending_at(*final: float) -> Trajectory:
        return Trajectory(positions=np.array([[0.0, -3.0], final]), goal=goal, **obstacle)

    assert failures.classify_failure(ending_at(3.9, 0.0), tolerance=0.25) is None  # reached
    behind = failures.classify_failure(ending_at(0.5, 0.0), tolerance=0.25)
    assert behind.kind == "blocked" and behind.final_distance == pytest.approx(3.5)
    assert behind.goal_clearance == pytest.approx(1.0) and behind.robot_clearance == pytest.approx(0.5)
    assert behind.second_clearance == float("inf")  # one real obstacle: no pocket
    two = dict(centers=np.array([[2.0, 0.0], [0.0, 2.0]]), radii=np.array([1.0, 1.5]))
    pocket = failures.classify_failure(Trajectory(np.array([[0.0, -3.0], [0.7, 0.2]]), goal, **two), tolerance=0.25)
    assert pocket.robot_clearance == pytest.approx(np.hypot(1.3, 0.2) - 1.0)
    assert pocket.second_clearance == pytest.approx(np.hypot(0.7, 1.8) - 1.5)
    printed = failures.format_failures(failures.Evaluation("ood", 2, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), [behind, pocket])
    assert printed.splitlines()[-3].split()[-1] == "1"  # of the two blocked failures, one is in a pocket
    assert failures.classify_failure(ending_at(4.0, 0.6), tolerance=0.25).kind == "short"
    assert failures.classify_failure(ending_at(4.0, 2.0), tolerance=0.25).kind == "other"  # clear line, 2 m off
    assert failures.classify_failure(ending_at(4.0, 2.0), tolerance=0.25, near=3.0).kind == "short"

    cli.main(
        ["train", "--iterations", "1", "--n-envs", "2", "--eval-episodes", "2", "--no-progress-bar", "--out", str(tmp_path)]
    )
    found = failures.main([str(tmp_path / "npg-rmp2-seed0" / "model.zip"), "--episodes", "4"])
    printed = capsys.readouterr().out
    assert f"{len(found)} of 4 episodes failed" in printed and "blocked" in printed
    assert all(failure.kind in failures.FAILURE_KINDS and failure.final_distance > 0.25 for failure in found)
    with pytest.raises(SystemExit):
        failures.main([str(tmp_path / "npg-rmp2-seed0" / "model.zip"), "--episodes", "0"])
    assert "--episodes must be >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        failures.main([])
    assert "pass either a model.zip or --graph NAME" in capsys.readouterr().err

    # The untrained attractor; without barriers (metric clipped to 0) it drives through obstacles.
    failures.main(["--graph", "attractor", "--variant", "ood", "--episodes", "8"])
    assert "collided 0 of 8" in capsys.readouterr().out
    no_barrier = '{"barrier_kwargs": {"max_metric": 0.0}}'
    failures.main(["--graph", "attractor", "--graph-kwargs", no_barrier, "--variant", "ood", "--episodes", "8"])
    assert "collided 0 of 8" not in capsys.readouterr().out


@pytest.mark.slow  # PyBullet and the Panda graph: 9 s; CI keeps the cheaper benchmark tests
def test_panda_speed_benchmark_prints_its_table(capsys):
    pytest.importorskip("pybullet")
    from sb3_rmp2.bench import panda_speed

    rows = panda_speed.main(["--batches", "2", "--grad-batches", "2", "--skip-compiled"])
    assert set(rows) == {("eager, no grad", 2), ("eager, forward + backward", 2)}
    assert all(row["seconds"] > 0 for row in rows.values())
    assert "| 2 | - | " in capsys.readouterr().out  # no official column without --official


def test_panda_speed_benchmark_says_when_the_official_process_fails(tmp_path):
    from sb3_rmp2.bench import panda_speed

    with pytest.raises(RuntimeError, match="the official RMP² process failed"):
        panda_speed.official_seconds(sys.executable, str(tmp_path), [1])  # no checkout there


def test_a_whole_run_is_put_together_from_first_eager_compiling_and_steady_iterations():
    from sb3_rmp2.bench.training_speed import whole_run_seconds

    row = dict(first=50.0, before_switch=[10.0, 10.0], switch=[200.0, 100.0], steady=30.0)
    assert whole_run_seconds(row, 100) == 50 + 20 + 300 + 95 * 30
    assert whole_run_seconds(dict(first=5.0, before_switch=[], steady=2.0), 10) == 5 + 9 * 2


def test_the_memory_benchmark_prints_the_rss_after_each_run(capsys):
    from sb3_rmp2.bench import run_memory

    assert run_memory.resident_megabytes() > 10
    sizes = run_memory.main(["--runs", "2", "--iterations", "1", "--n-envs", "2", "--eval-episodes", "1", "--policy", "nn"])
    assert len(sizes) == 2 and min(sizes) > 10
    printed = capsys.readouterr().out
    assert "| 2 |" in printed and "growth over run 1" in printed
    run_memory.main(["--per-iteration", "--iterations", "2", "--n-envs", "2", "--policy", "nn"])
    printed = capsys.readouterr().out
    assert "|   iteration 2 |" in printed and "iteration 3" not in printed


def test_a_run_hands_its_freed_heap_pages_back(monkeypatch, tmp_path):
    from sb3_rmp2 import process_memory, training

    assert process_memory.resident_megabytes() > 10
    assert process_memory.release_free_memory() is True  # glibc here
    trims = []
    monkeypatch.setattr(training, "release_free_memory", lambda: trims.append(1) or True)
    config = training.TrainConfig(policy="nn", iterations=1, n_envs=2, eval_episodes=1, out=str(tmp_path), progress_bar=False)
    training.train_run(config, 0)
    assert trims == [1]


@pytest.mark.slow  # three kinematics libraries: 8–35 s; CI keeps the cheaper benchmark tests
def test_fk_libraries_benchmark_prints_our_error_against_pybullet(capsys):
    pytest.importorskip("pybullet")
    from sb3_rmp2.bench import fk_libraries

    errors = fk_libraries.main(["--robot", "iiwa", "--repeats", "1", "--libraries", "ours"])
    output = capsys.readouterr().out
    assert errors["KinematicTree (ours)"] < 1e-6 and "| KinematicTree (ours) |" in output
    assert "pytorch_kinematics |" not in output
    assert "torch.compile(fullgraph=True): yes" in output


def test_compare_seeds_counts_wins_seed_by_seed_and_gives_the_sign_test(tmp_path, capsys):
    from sb3_rmp2.bench import compare_seeds

    assert compare_seeds.sign_test(8, 0) == 1 / 256
    assert compare_seeds.sign_test(6, 2) == (28 + 8 + 1) / 256
    assert compare_seeds.sign_test(0, 0) == 1.0
    header = "configuration,seed,eval_ood_success,eval_ood_return\n"
    new, old = tmp_path / "new.csv", tmp_path / "old.csv"
    new.write_text(header + "".join(f"npg-rmp2,{s},{0.99 if s else 0.9},-80\n" for s in range(8)))
    old.write_text(header + "".join(f"npg-rmp2,{s},0.92,-80\n" for s in range(9)))
    compare_seeds.main([str(new), str(old), "--metrics", "eval_ood_success", "eval_ood_return"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["eval_ood_success", "7", "0", "1", f"{9 / 256:.4f}"]  # seed 0 lost, seed 8 not in both
    assert lines[2].split() == ["eval_ood_return", "0", "8", "0", "1.0000"]
    compare_seeds.main([str(new), "--against", "0.95", "--metrics", "eval_ood_success"])
    assert capsys.readouterr().out.splitlines()[1].split()[1:4] == ["7", "0", "1"]
    with pytest.raises(SystemExit):
        compare_seeds.main([str(new)])


def test_point_training_collisions_traces_the_stochastic_episodes_that_collide(capsys):
    from sb3_rmp2.bench import point_training_collisions as probe

    # Control: the attractor with the barrier metric clipped to 0 drives into obstacles.
    arguments = ["--graph", "paper", "--graph-kwargs", '{"goal_rmp": "attractor", "barrier_kwargs": {"max_metric": 0.0}}']
    collided, traces = probe.main([*arguments, "--episodes", "16", "--seed", "5"])
    assert collided > 0 and len(traces) == collided
    assert all(1 <= len(trace.speed) <= probe.TRACE_STEPS and trace.kind in ("fast", "creeping") for trace in traces)
    assert f"{collided} of 16 stochastic training episodes collided" in capsys.readouterr().out
    assert probe.main([*arguments, "--episodes", "16", "--seed", "5"])[1] == traces  # seeded: tasks and noise
    with pytest.raises(SystemExit):
        probe.main(["--episodes", "3"])  # neither a model nor a graph


def test_arm_ceiling_splits_the_policys_successes_by_whether_a_clear_path_joins_the_start(capsys):
    from sb3_rmp2.bench import arm_ceiling

    eager = ["--graph", "route_grid_attractor", "--graph-kwargs", '{"compile_solve": false}']
    rows = arm_ceiling.main([*eager, "--episodes", "6", "--seed", "50000", "--margins", "0.05", "1.0"])
    printed = capsys.readouterr().out
    successes = round(float(printed.split("success ")[1].split(" %")[0]) * 6 / 100)
    near, far = rows
    assert near.joined >= 1 and far.joined == 0  # no configuration keeps 1 m from every obstacle
    for row in rows:
        assert row.succeeded_joined + row.succeeded_other == successes
        assert row.succeeded_joined <= row.joined and row.with_every_joined >= successes / 6
    assert "| 0.05 | " in printed and "| 1 | 0 of 6 | — |" in printed
    with pytest.raises(SystemExit):
        arm_ceiling.main([*eager, "--episodes", "0"])
    assert "--episodes must be >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        arm_ceiling.main([*eager, "--margins", "-0.1"])
    assert "--margins must be >= 0" in capsys.readouterr().err


def test_greedy_picks_add_the_most_tasks_each_time_and_stop_when_none_adds_one():
    from sb3_rmp2.bench.arm_candidates import greedy_picks

    table = np.array([[1, 1, 0, 0, 0], [0, 1, 1, 1, 0], [1, 0, 0, 0, 0], [0, 0, 0, 0, 0]], dtype=bool)
    assert greedy_picks(table) == [1, 0]  # 3 tasks, then 1 more; the third row adds none then
    assert greedy_picks(np.zeros((2, 3), dtype=bool)) == []


def test_arm_candidates_picks_on_one_set_and_reports_the_held_out_one(capsys):
    from sb3_rmp2.bench import arm_candidates

    # Validation task 50,033 fails under the 8 shipped candidates; the route damped by 2 reaches it
    # (and 50,034 is reached by the 8).
    small = ["--pick-seed", "50033", "--pick-episodes", "2", "--check-episodes", "3", "--margins", "0.05"]
    small += ["--gains", "6", "--weights", "40"]
    rows = arm_candidates.main([*small, "--etas", "1", "2"])
    printed = capsys.readouterr().out
    assert "pick set (2 tasks seeded 50033): the 8 base candidates reach 50.0%" in printed and printed.count('| {"grid"') == 2
    assert [row["candidate"]["joint_route_kwargs"]["eta"] for row in rows] == [2.0] and rows[0]["pick"] == 1.0
    assert "pick 1: " in printed
    with pytest.raises(SystemExit):
        arm_candidates.main([*small, "--etas", "0"])
    assert "--etas must be numbers > 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        arm_candidates.main([*small, "--cells", "3"])
    assert "--cells must be integers >= 4" in capsys.readouterr().err


def test_route_combinations_leave_a_grid_setting_at_its_default_out():
    from sb3_rmp2.bench.arm_candidates import route_combinations
    from sb3_rmp2.robots.planar_arm_grid import JointGridField

    session_54 = route_combinations([0.03], [6.0], [40.0], [1.0])
    assert session_54 == [{"joint_route_kwargs": {"grid": {"margin": 0.03}, "gain": 6.0, "weight": 40.0, "eta": 1.0}}]
    finer = route_combinations([0.03], [6.0], [40.0], [1.0], cells=[32, 48], lookaheads=[3])
    assert [c["joint_route_kwargs"]["grid"] for c in finer] == [
        {"margin": 0.03, "lookahead": 3},
        {"margin": 0.03, "cells": 48, "lookahead": 3},
    ]
    default = JointGridField()  # the defaults left out are the grid's own
    assert (default.cells, default.lookahead) == (32, 2)


def test_an_evaluation_lists_each_episodes_success_in_task_order():
    from sb3_rmp2.bench.policy_arguments import untrained_policy
    from sb3_rmp2.evaluation import evaluate_planar_arm

    policy = untrained_policy("attractor", {"compile_solve": False}, env_id="sb3_rmp2/PlanarArmReach-v0")
    evaluation = evaluate_planar_arm(policy, 5, seed=50_000)
    assert len(evaluation.episode_successes) == 5 and "episode_successes" not in evaluation.summary()
    assert np.mean(evaluation.episode_successes) == evaluation.success_rate
    first_two = evaluate_planar_arm(policy, 2, seed=50_000)  # robot i runs task seed + i
    assert first_two.episode_successes == evaluation.episode_successes[:2]


def test_planned_arm_speed_solves_the_candidates_both_ways_with_the_same_outcomes(capsys):
    from sb3_rmp2.bench import planned_arm_speed

    ratio, differ = planned_arm_speed.main(["--episodes", "3"])
    assert ratio > 0 and differ == []
    assert "rows of one solve" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        planned_arm_speed.main(["--episodes", "0"])
