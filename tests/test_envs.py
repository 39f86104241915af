"""The point-reach environments: checkers, seeding, the vector env, collisions, variants, bad input."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_rmp2.envs
from sb3_rmp2.envs import DEFAULT_SPEC, ENV_IDS, PointReachEnv
from sb3_rmp2.vec_env import PointReachVecEnv
from tests.vec_env_checks import assert_steps_equal

IDS = list(ENV_IDS)
ENV_IDS_BY_VARIANT = {variant: env_id for env_id, variant in ENV_IDS.items()}


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_both_env_checkers_pass_without_warnings(env_id, render_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make(env_id, render_mode=render_mode).unwrapped, skip_render_check=render_mode is None)
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)


def test_registration_is_idempotent_and_module_prefix_works():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_rmp2.envs.register_envs()
    assert gym.make("sb3_rmp2.envs:sb3_rmp2/PointReach-v0").spec.max_episode_steps == 100
    assert gym.make("sb3_rmp2:sb3_rmp2/PointReachOOD-v0").spec.max_episode_steps == 150


def rollout(env, seed: int, steps: int = 30):
    observation, _ = env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, 2))
    records = [observation]
    for action in actions:
        observation, reward, _, _, info = env.step(action)
        records += [observation, reward, info["collision"]]
    return records


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode(env_id):
    first = rollout(gym.make(env_id, collision_check="sampled"), seed=3)
    second = rollout(gym.make(env_id, collision_check="sampled"), seed=3)
    other = rollout(gym.make(env_id, collision_check="sampled"), seed=4)
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))
    assert not np.array_equal(first[0], other[0])


@pytest.mark.parametrize(
    "overrides",
    [{}, {"collision_check": "sampled"}, {"terminate_on_collision": True}, {"variant": "ood"}],
)
def test_vector_env_equals_single_envs_step_by_step(overrides):
    n, horizon, steps = 6, 7, 40
    overrides = dict(overrides)
    variant = overrides.pop("variant", "train")
    dummy = DummyVecEnv(
        [lambda: gym.make(ENV_IDS_BY_VARIANT[variant], max_episode_steps=horizon, **overrides) for _ in range(n)]
    )
    native = PointReachVecEnv(n, variant=variant, max_episode_steps=horizon, **overrides)
    # Large actions drive robots into obstacles, so collisions and terminations happen.
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, n, 2)).astype(np.float32)
    saw_done, saw_collision = assert_steps_equal(dummy, native, actions, seed=11)
    assert saw_done and saw_collision


def test_collision_between_frames_is_caught():
    """The step from x=0 to x=1 passes through a disc of radius 0.2 at x=0.5; both ends are clear."""
    env = PointReachEnv()
    options = {"position": [0.0, 0.0], "velocity": [10.0, 0.0], "goal": [4.0, 4.0], "obstacles": [[0.5, 0.0, 0.2]]}
    env.reset(seed=0, options=options)
    observation, reward, _, _, info = env.step(np.zeros(2))
    assert observation[0] == pytest.approx(1.0)
    assert np.linalg.norm(observation[:2] - [0.5, 0.0]) > 0.2
    assert info["collision"]
    assert reward == pytest.approx(-info["distance_to_goal"] - 100.0)


def test_sampled_check_sees_one_frame_and_penalises_1000():
    env = PointReachEnv(collision_check="sampled")
    options = {"position": [0.0, 0.0], "velocity": [10.0, 0.0], "goal": [4.0, 4.0], "obstacles": [[0.5, 0.0, 0.12]]}
    hits = []
    for seed in range(40):
        env.reset(seed=seed, options=options)
        _, reward, _, _, info = env.step(np.zeros(2))
        hits.append(info["collision"])
        if info["collision"]:
            assert reward == pytest.approx(-info["distance_to_goal"] - 1000.0)
    # Sub-frames at x = 0.4, 0.5, 0.6 are inside: 3 of 10 frames.
    assert 0 < sum(hits) < len(hits)


def test_placeholders_never_collide():
    env = PointReachEnv()
    # One real obstacle far away; the two placeholder slots have centre (0, 0), right under the robot.
    env.reset(seed=0, options={"position": [0.0, 0.0], "velocity": [0.0, 0.0], "obstacles": [[4.0, 4.0, 1.0]]})
    observation, _, _, _, info = env.step(np.zeros(2))
    radii = DEFAULT_SPEC.obstacle_radii(observation)
    assert list(radii[1:]) == [-1.0, -1.0]
    assert np.allclose(DEFAULT_SPEC.obstacle_centers(observation)[1:], 0.0)
    assert not info["collision"]


def draw_tasks(variant: str, count: int = 300):
    env = PointReachEnv(variant=variant)
    observations = np.array([env.reset(seed=seed)[0] for seed in range(count)])
    return env, observations


@pytest.mark.parametrize("variant", ["train", "ood"])
def test_every_task_starts_and_ends_clear_of_obstacles(variant):
    env, observations = draw_tasks(variant)
    spec = env.task_spec
    for point in (spec.configuration, spec.goal):
        offsets = observations[:, None, point] - spec.obstacle_centers(observations)
        clearance = np.linalg.norm(offsets, axis=2) - spec.obstacle_radii(observations)
        real = spec.obstacle_radii(observations) > 0
        assert (clearance[real] >= env.config.clearance - 1e-6).all()


def test_out_of_distribution_differs_as_documented():
    train_env, train = draw_tasks("train")
    ood_env, ood = draw_tasks("ood")
    spec = train_env.task_spec
    # Goals: inside U(-5, 5)^2 for training, in the ring 5 <= max|g| <= 8 out of distribution.
    assert np.abs(train[:, spec.goal]).max() <= 5.0
    assert (np.abs(ood[:, spec.goal]).max(axis=1) >= 5.0).all() and np.abs(ood[:, spec.goal]).max() <= 8.0
    # Starts: within 0.1 of the origin for training, spread to 2 out of distribution.
    assert np.abs(train[:, spec.configuration]).max() <= 0.1 and np.abs(ood[:, spec.configuration]).max() > 1.0
    # Obstacles: 0 to 3 of radius 1 to 2 for training; always 3 of radius 1.5 to 2.5 out of distribution.
    train_radii, ood_radii = spec.obstacle_radii(train), spec.obstacle_radii(ood)
    assert set((train_radii > 0).sum(axis=1)) == {0, 1, 2, 3}
    assert (train_radii[train_radii > 0] >= 1.0).all() and (train_radii <= 2.0).all()
    assert (ood_radii > 0).sum(axis=1).min() >= 2  # a redraw can fail only in rare crowded cases
    assert (ood_radii[ood_radii > 0] >= 1.5).all() and (ood_radii <= 2.5).all()
    assert ood_env.config.horizon == 150 and train_env.config.horizon == 100


@pytest.mark.parametrize(
    "action",
    [np.zeros(3), np.zeros((1, 2)), np.array([np.nan, 0.0]), np.array([0.0, np.inf]), "left"],
)
def test_bad_actions_raise(action):
    env = PointReachEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must"):
        env.step(action)


def test_vector_env_rejects_bad_actions():
    vec_env = PointReachVecEnv(3)
    vec_env.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(3, 2\)"):
        vec_env.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        vec_env.step(np.full((3, 2), np.nan))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"gaol": [1, 2]}, "unknown reset options"),
        ({"goal": [1, 2, 3]}, "'goal' must be 2 finite numbers"),
        ({"position": [np.nan, 0]}, "'position' must be 2 finite numbers"),
        ({"obstacles": [[0, 0, 1]] * 4}, "at most 3 finite rows"),
        ({"obstacles": [0, 0]}, "at most 3 finite rows"),
    ],
)
def test_bad_reset_options_raise(options, message):
    with pytest.raises(ValueError, match=message):
        PointReachEnv().reset(seed=0, options=options)


def test_bad_constructor_arguments_raise():
    with pytest.raises(ValueError, match="variant must be one of"):
        PointReachEnv(variant="hard")
    with pytest.raises(TypeError, match="unknown env arguments"):
        PointReachEnv(horizn=5)
    with pytest.raises(ValueError, match="collision_check"):
        PointReachEnv(collision_check="some")
    with pytest.raises(ValueError, match="render_mode"):
        PointReachEnv(render_mode="ascii")


def test_rgb_array_shows_obstacles_goal_and_robot():
    env = gym.make("sb3_rmp2/PointReach-v0", render_mode="rgb_array")
    env.reset(seed=0, options={"position": [0, 0], "goal": [3, 3], "obstacles": [[-3, -3, 1.5]]})
    for _ in range(5):
        env.step(np.array([1.0, 0.0]))
    image = env.render()
    assert image.dtype == np.uint8 and image.shape == (256, 256, 3)
    colors = {tuple(pixel) for pixel in image.reshape(-1, 3)}
    from sb3_rmp2.envs.rendering import GOAL, OBSTACLE, ROBOT, TRAIL

    assert {GOAL, OBSTACLE, ROBOT, TRAIL} <= colors
    assert env.metadata["render_fps"] == 10


def test_vector_env_renders_and_reports_attributes():
    vec_env = PointReachVecEnv(2, render_mode="rgb_array")
    vec_env.reset()
    vec_env.step(np.zeros((2, 2)))
    images = vec_env.get_images()
    assert len(images) == 2 and images[0].shape == (256, 256, 3)
    assert vec_env.get_attr("render_mode") == ["rgb_array", "rgb_array"]
    assert vec_env.env_is_wrapped(gym.Wrapper) == [False, False]


def test_subprocess_vector_env_with_module_prefix():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec_env = make_vec_env("sb3_rmp2:sb3_rmp2/PointReach-v0", n_envs=2, vec_env_cls=SubprocVecEnv)
    try:
        observations = vec_env.reset()
        assert observations.shape == (2, DEFAULT_SPEC.size)
        vec_env.step(np.zeros((2, 2)))
    finally:
        vec_env.close()
