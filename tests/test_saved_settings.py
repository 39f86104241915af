"""A saved RMP² model loads as the policy that was saved, whatever today's defaults (issue 32)."""

from __future__ import annotations

import copy
import dataclasses
import io
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.save_util import load_from_zip_file, save_to_zip_file

import sb3_rmp2
from sb3_rmp2.rmp.saved_settings import SavedSettingsError, module_settings, restore_module_settings
from sb3_rmp2.robots.registry import ROBOTS

ENV_ID = "sb3_rmp2/PointReach-v0"
SETTINGS_KEY = "action_net._extra_state"
DATA = Path(__file__).resolve().parent / "data"


def point_robot():
    return next(robot for robot in ROBOTS.values() if robot.name == "point_reach")


@pytest.fixture
def saved(tmp_path):
    """A PPO model with the residual graph, saved, and its actions on 16 start states."""
    env = gym.make(ENV_ID)
    model = PPO("RMP2Policy", env, n_steps=64, batch_size=64, policy_kwargs=dict(graph="residual"), seed=0)
    path = tmp_path / "model.zip"
    model.save(path)
    observations = torch.as_tensor(np.stack([env.reset(seed=seed)[0] for seed in range(16)]))
    with torch.no_grad():
        actions = model.policy.graph(observations)
    return path, observations, actions


def actions_of(model, observations):
    with torch.no_grad():
        return model.policy.graph(observations)


@pytest.fixture
def changed_defaults():
    robot = point_robot()
    original = robot.graphs
    graphs = copy.deepcopy(dict(original))
    residual = graphs["residual"]
    residual["goal_rmp_kwargs"]["yield_within"] = 0.3
    residual["goal_rmp_kwargs"]["prior_kwargs"]["gain"] = 40.0
    residual["barrier_kwargs"] = {**residual["barrier_kwargs"], "lookahead": 0.2}
    object.__setattr__(robot, "graphs", graphs)  # the Robot dataclass is frozen: as if the module had changed
    yield
    object.__setattr__(robot, "graphs", original)


def test_a_loaded_model_acts_as_saved_when_the_defaults_changed(saved, changed_defaults):
    path, observations, actions = saved
    today = PPO("RMP2Policy", ENV_ID, n_steps=64, batch_size=64, policy_kwargs=dict(graph="residual"), seed=0)
    assert (actions_of(today, observations) - actions).abs().max() > 1e-4  # today's defaults do act otherwise
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # same version: loads without a word
        loaded = PPO.load(path)
    torch.testing.assert_close(actions_of(loaded, observations), actions, rtol=0, atol=0)
    goal = loaded.policy.graph.goal_rmp
    assert goal.yield_within == 1.0 and loaded.policy.graph.barrier.lookahead == 0.05


def test_train_py_and_the_zoo_load_through_the_same_path(saved, changed_defaults):
    from sb3_rmp2.training import load_run_model

    path, observations, actions = saved
    torch.testing.assert_close(actions_of(load_run_model(path, "ppo"), observations), actions, rtol=0, atol=0)


def rewrite_settings(path, edit):
    """A copy of the model at ``path`` whose saved settings ``edit(record)`` changed (None: removed)."""
    data, params, variables = load_from_zip_file(path)
    record = params["policy"].pop(SETTINGS_KEY)
    record = edit(copy.deepcopy(record))
    if record is not None:
        params["policy"][SETTINGS_KEY] = record
    edited = path.with_name("edited.zip")
    save_to_zip_file(edited, data=data, params=params, pytorch_variables=variables)
    return edited


def test_a_model_saved_before_the_settings_loads_with_a_warning(saved):
    path, observations, actions = saved
    edited = rewrite_settings(path, lambda record: None)
    with pytest.warns(UserWarning, match="carry no saved settings"):
        loaded = PPO.load(edited)
    torch.testing.assert_close(actions_of(loaded, observations), actions)  # today's defaults are its own here


def test_another_version_loads_and_says_so_once(saved):
    path, observations, actions = saved
    edited = rewrite_settings(path, lambda record: {**record, "version": "0.0.1"})
    with pytest.warns(UserWarning, match=r"saved by sb3_rmp2 0\.0\.1, this is") as caught:
        loaded = PPO.load(edited)
    assert sum("saved by sb3_rmp2 0.0.1" in str(w.message) for w in caught) == 1
    torch.testing.assert_close(actions_of(loaded, observations), actions, rtol=0, atol=0)


def test_a_setting_that_no_longer_exists_is_refused_by_name_and_version(saved):
    path, *_ = saved

    def add_a_setting(record):
        record["modules"]["barrier"]["settings"]["retired_gain"] = 2.0
        record["version"] = "0.0.9"
        return record

    with pytest.raises(SavedSettingsError, match=r"barrier\.retired_gain = 2\.0 .*saved by sb3_rmp2 0\.0\.9"):
        PPO.load(rewrite_settings(path, add_a_setting))

    def rename_a_module(record):
        record["modules"]["wall"] = record["modules"].pop("barrier")
        return record

    with pytest.raises(SavedSettingsError, match="the module 'barrier' was not in the saved graph"):
        PPO.load(rewrite_settings(path, rename_a_module))


def test_the_record_is_plain_data_and_round_trips_dataclasses_and_tensors():
    graph = sb3_rmp2.PointReachGraph()
    record = module_settings(graph, "1.0", runtime=graph.HOW_TO_SOLVE)
    assert "eager_solve_seconds" not in record["modules"][""]["settings"]
    assert record["modules"][""]["settings"]["spec"]["__dataclass__"].endswith(":PointReachSpec")
    buffer = io.BytesIO()
    torch.save(record, buffer)
    buffer.seek(0)
    assert torch.load(buffer, weights_only=True) == record  # what SB3's loader reads

    other = sb3_rmp2.PointReachGraph(max_action=2.0)
    other.barrier.coast_when_leaving = True
    other.probe = torch.arange(3.0)  # a plain tensor attribute is a setting too
    graph.probe = torch.zeros(3)
    changed = restore_module_settings(graph, module_settings(other, "1.0"), "1.0")
    assert set(changed) == {"max_action", "barrier.coast_when_leaving", "probe"}
    assert graph.max_action == 2.0 and graph.barrier.coast_when_leaving and torch.equal(graph.probe, torch.arange(3.0))


def test_a_model_saved_with_the_default_graph_keeps_it_when_the_default_changes(tmp_path, monkeypatch):
    """No graph named: the policy records the configuration it built (the robot's default), and
    loading builds that one, not today's default."""
    env = gym.make(ENV_ID)
    model = PPO("RMP2Policy", env, n_steps=64, batch_size=64, seed=0)
    assert model.policy.graph.configuration == point_robot().default_graph == "detour"
    model.save(tmp_path / "model.zip")
    observations = np.stack([env.reset(seed=seed)[0] for seed in range(8)])
    before, _ = model.predict(observations, deterministic=True)
    robot = point_robot()
    spec_class = next(spec for spec, registered in ROBOTS.items() if registered is robot)
    monkeypatch.setitem(ROBOTS, spec_class, dataclasses.replace(robot, default_graph="paper"))
    assert type(PPO("RMP2Policy", env, n_steps=64, batch_size=64).policy.graph.goal_rmp).__name__ == "LearnedGoalRMP"
    loaded = PPO.load(tmp_path / "model.zip", env=env)
    assert type(loaded.policy.graph.goal_rmp).__name__ == "ResidualGoalRMP"
    after, _ = loaded.predict(observations, deterministic=True)
    np.testing.assert_array_equal(after, before)
    loaded.learn(64)  # the rebuilt graph's parameters are the optimizer's


@pytest.mark.parametrize("load", ["PPO.load", "load_run_model"])
def test_a_point_reach_model_saved_by_0_2_0_acts_as_it_did_and_says_so_once(load):
    """0.2.0 built the paper's class when no graph was named; today's default is the residual."""
    from sb3_rmp2.training import load_run_model

    saved = np.load(DATA / "point_reach_0.2.0_actions.npz")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = DATA / "point_reach_0.2.0.zip"
        model = PPO.load(path) if load == "PPO.load" else load_run_model(path, algorithm="ppo")
    about_version = [str(w.message) for w in caught if "saved by sb3_rmp2 0.2.0" in str(w.message)]
    assert len(about_version) == 1, [str(w.message) for w in caught]
    assert type(model.policy.graph.goal_rmp).__name__ == "LearnedGoalRMP"
    actions, _ = model.predict(saved["observations"], deterministic=True)
    # To float32 round-off, not bit for bit: the actions were recorded on another machine, and
    # float32 kernels are not bit-identical across CPUs (on an Intel Xeon @ 2.60GHz they differ
    # by up to 3.2e-10, with commit dba1a1b's code too, which matched bit for bit on the machine
    # before). Exact reloads on one machine are tested above.
    np.testing.assert_allclose(actions, saved["actions"], rtol=1e-5, atol=1e-8)


def test_a_panda_model_saved_by_0_2_0_is_refused_saying_why():
    from sb3_rmp2.envs.spec import RemovedSpecError
    from sb3_rmp2.training import load_run_model

    with pytest.raises(RemovedSpecError, match=r"PandaSpec: a Franka Panda model saved by sb3_rmp2 0\.2\.0.*retrain it"):
        PPO.load(DATA / "panda_0.2.0.zip")
    with pytest.raises(ValueError, match=r"panda_0\.2\.0\.zip does not load as a ppo model: RemovedSpecError"):
        load_run_model(DATA / "panda_0.2.0.zip", algorithm="ppo")
