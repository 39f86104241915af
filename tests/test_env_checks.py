"""Bad env input is refused with an error that names it: config fields, gym.make options, reset options, actions."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import sb3_rmp2  # noqa: F401  (registers the envs)
from sb3_rmp2.envs.planar_arm_core import PlanarArmConfig
from sb3_rmp2.envs.point_reach_core import OUT_OF_DISTRIBUTION, TRAINING, PointReachConfig, sample_task
from sb3_rmp2.vec_env import PlanarArmVecEnv, PointReachVecEnv

POINT_REACH = "sb3_rmp2/PointReach-v0"
ARM = "sb3_rmp2/PlanarArmReach-v0"
NAN, INF = math.nan, math.inf


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("dt", INF, "dt must be a finite number > 0"),
        ("dt", 0.0, "dt must be a finite number > 0"),
        ("max_acceleration", INF, "max_acceleration must be a finite number > 0"),
        ("max_speed", NAN, "max_speed must be a finite number in"),
        ("collision_penalty", NAN, "collision_penalty must be None or a finite number >= 0"),
        ("collision_penalty", -1.0, "collision_penalty must be None or a finite number >= 0"),
        ("clearance", NAN, "clearance must be a finite number >= 0"),
        ("clearance", -0.1, "clearance must be a finite number >= 0"),
        ("max_redraws", 0, "max_redraws must be an int >= 1"),
        ("horizon", True, "horizon must be an int >= 1"),
        ("substeps", 2.5, "substeps must be an int >= 1"),
        ("min_obstacles", 4, "min_obstacles must be an int >= 0 and <= 3"),
        ("goal_range", (5.0, 1.0), "goal_range must be two finite numbers"),
        ("radius_range", (0.0, 1.0), "radius_range must be two finite numbers"),
        ("goal_tolerance", 0.0, "goal_tolerance must be a finite number > 0"),
        ("collision_check", "none", "collision_check must be one of"),
        ("arena", 4.0, "arena must be a finite number in"),
        ("arena", 1e7, "arena must be a finite number in"),
        ("terminate_on_collision", "yes", "terminate_on_collision must be True or False"),
    ],
)
def test_point_reach_config_fields_are_validated(field, value, message):
    with pytest.raises(ValueError, match=f"PointReachConfig.{message}"):
        PointReachConfig(**{field: value})
    if field != "horizon":  # gym.make refuses any horizon, see below
        with pytest.raises(ValueError, match=f"PointReachConfig.{message}"):
            gym.make(POINT_REACH, **{field: value})
    with pytest.raises(ValueError, match=f"PointReachConfig.{message}"):
        PointReachVecEnv(2, **{field: value})


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("n_links", 0, "n_links must be an int >= 1"),
        ("link_length", NAN, "link_length must be a finite number in"),
        ("dt", INF, "dt must be a finite number > 0"),
        ("max_joint_speed", INF, "max_joint_speed must be a finite number in"),
        ("max_joint_acceleration", NAN, "max_joint_acceleration must be a finite number > 0"),
        ("collision_penalty", NAN, "collision_penalty must be a finite number >= 0"),
        ("clearance", -1.0, "clearance must be a finite number >= 0"),
        ("max_redraws", 0, "max_redraws must be an int >= 1"),
        ("goal_tolerance", -1.0, "goal_tolerance must be a finite number > 0"),
    ],
)
def test_planar_arm_config_fields_are_validated(field, value, message):
    with pytest.raises(ValueError, match=f"PlanarArmConfig.{message}"):
        PlanarArmConfig(**{field: value})
    with pytest.raises(ValueError, match=f"PlanarArmConfig.{message}"):
        PlanarArmVecEnv(2, **{field: value})


@pytest.mark.parametrize("env_id", [POINT_REACH, "sb3_rmp2/PointReachOOD-v0", ARM])
def test_gym_make_refuses_a_horizon_it_would_ignore_and_honours_max_episode_steps(env_id):
    with pytest.raises(ValueError, match=r"horizon=5 is not an argument.*max_episode_steps=5"):
        gym.make(env_id, horizon=5)
    env = gym.make(env_id, max_episode_steps=5)
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
        if terminated or truncated:
            break
    assert steps == 5


def test_the_vector_env_honours_a_horizon():
    env = PointReachVecEnv(2, horizon=7)
    env.reset()
    for step in range(1, 8):
        *_, dones, _ = env.step(np.zeros((2, 2)))
        assert dones.all() == (step == 7)


@pytest.mark.parametrize("variant_config", [TRAINING, OUT_OF_DISTRIBUTION])
def test_every_task_holds_at_least_min_obstacles(variant_config):
    rng = np.random.default_rng(0)
    counts = [int((sample_task(rng, variant_config).radii[0] > 0).sum()) for _ in range(3000)]
    assert min(counts) >= variant_config.min_obstacles
    if variant_config is OUT_OF_DISTRIBUTION:
        assert set(counts) == {3}


def test_an_unplaceable_required_obstacle_is_an_error_not_an_empty_slot():
    config = PointReachConfig(min_obstacles=3, clearance=40.0, arena=60.0)
    with pytest.raises(ValueError, match="could not place min_obstacles=3 obstacles"):
        sample_task(np.random.default_rng(0), config)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"position": [60.0, 0.0]}, r"'position' must be 2 finite numbers in \[-50, 50\] \(the observation box\)"),
        ({"velocity": [0.0, -51.0]}, r"'velocity' must be 2 finite numbers in \[-50, 50\]"),
        ({"goal": [NAN, 0.0]}, r"'goal' must be 2 finite numbers"),
        ({"goal": [True, False]}, r"'goal' must be 2 real numbers"),
        ({"obstacles": [[0.0, 0.0, -1.0]]}, r"radii in \(0, 50\]"),
        ({"obstacles": [[70.0, 0.0, 1.0]]}, r"centres in \[-50, 50\]"),
        ({"obstacles": np.zeros((4, 3)) + 1}, r"'obstacles' must be at most 3"),
        ({"obstacles": ["a", "b", "c"]}, r"'obstacles' must be \(k <= 3, 3\) real numbers"),
        ({"speed": 1}, "unknown reset options"),
    ],
)
def test_point_reach_reset_options_outside_the_box_are_refused(options, message):
    env = gym.make(POINT_REACH)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("empty", [[], np.zeros((0, 3))])
def test_no_obstacles_is_an_empty_list_or_an_empty_array(empty):
    observation, _ = gym.make(POINT_REACH).reset(seed=0, options={"obstacles": empty})
    np.testing.assert_array_equal(observation[6:], [0, 0, -1] * 3)


BAD_ACTIONS = {  # each: the env's width, then one of the wrong shape
    POINT_REACH: [True, [True, False], [1 + 2j, 0], "ab", ["0.1", "0.2"], object(), [object()] * 2, [0.1, NAN], [0.1] * 3],
    ARM: [True, [True, False, True], [1 + 2j, 0, 0], "abc", ["0.1"] * 3, object(), [object()] * 3, [0.1, INF, 0], [0.1] * 2],
}


@pytest.mark.parametrize(("env_id", "action"), [(env_id, a) for env_id, actions in BAD_ACTIONS.items() for a in actions])
def test_actions_must_be_real_finite_numbers_of_the_action_shape(env_id, action):
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must"):
        env.step(action)


@pytest.mark.parametrize("env_id", [POINT_REACH, ARM])
def test_integer_actions_are_accepted(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, dtype=np.int64))
