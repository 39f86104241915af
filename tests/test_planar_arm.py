"""The planar-arm environment: kinematics, collisions, checkers, seeding, bad input."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_rmp2.envs.planar_arm import PlanarArmEnv, joint_positions, segment_distances
from sb3_rmp2.robots.planar_arm import planar_arm_joint_positions
from sb3_rmp2.vec_env import PlanarArmVecEnv
from tests.vec_env_checks import assert_steps_equal

ARM_ID = "sb3_rmp2/PlanarArmReach-v0"


def test_forward_kinematics_hand_values():
    positions = joint_positions(np.array([0.0, 0.0, 0.0]), 0.25)
    np.testing.assert_allclose(positions[-1], [0.75, 0.0], atol=1e-12)
    positions = joint_positions(np.array([np.pi / 2, -np.pi / 2, 0.0]), 0.25)
    np.testing.assert_allclose(positions, [[0, 0], [0, 0.25], [0.25, 0.25], [0.5, 0.25]], atol=1e-12)


@pytest.mark.parametrize(
    ("q", "expected"),
    [
        # Column i is the end effector's velocity for joint i: the lever (ee - joint i) turned by 90 degrees.
        ([0.0, 0.0, 0.0], [[0.0, 0.0, 0.0], [0.75, 0.5, 0.25]]),
        ([np.pi / 2, -np.pi / 2, 0.0], [[-0.25, 0.0, 0.0], [0.5, 0.5, 0.25]]),
    ],
)
def test_end_effector_jacobian_hand_values(q, expected):
    lengths = torch.full((3,), 0.25, dtype=torch.float64)
    jacobian = torch.autograd.functional.jacobian(
        lambda angles: planar_arm_joint_positions(angles[None], lengths)[0, -1], torch.tensor(q, dtype=torch.float64)
    )
    torch.testing.assert_close(jacobian, torch.tensor(expected, dtype=torch.float64), atol=1e-12, rtol=0)


def test_control_point_margin_covers_the_link():
    from sb3_rmp2.robots.planar_arm import control_point_margin

    assert control_point_margin((0.25, 0.5, 0.75, 1.0), 0.25) == pytest.approx(0.03125)
    assert control_point_margin((0.5, 1.0), 0.2) == pytest.approx(0.05)
    with pytest.raises(ValueError, match=r"include 1\.0"):
        control_point_margin((0.25, 0.5), 0.25)


def test_numpy_kinematics_equal_the_torch_task_map():
    q = np.random.default_rng(0).uniform(-3, 3, size=(5, 3))
    expected = planar_arm_joint_positions(torch.as_tensor(q), torch.full((3,), 0.25, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(joint_positions(q, 0.25), expected, atol=1e-12)


def test_segment_distances_hand_values():
    points = np.array([[0.0, 0.0], [1.0, 0.0]])
    distances = segment_distances(points, np.array([[0.5, 0.3], [2.0, 0.0], [-1.0, 1.0]]))
    np.testing.assert_allclose(distances[0], [0.3, 1.0, np.sqrt(2.0)])


def test_env_checkers_pass_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make(ARM_ID, render_mode="rgb_array").unwrapped, skip_render_check=False)
        sb3_check_env(gym.make(ARM_ID).unwrapped, warn=True)


def test_seeding_and_tasks_start_collision_free():
    env = PlanarArmEnv()
    first, _ = env.reset(seed=3)
    second, _ = PlanarArmEnv().reset(seed=3)
    np.testing.assert_array_equal(first, second)
    for seed in range(50):
        env.reset(seed=seed)
        tasks = env.tasks
        real = tasks.radii[0] > 0
        links = joint_positions(tasks.q[0], env.config.link_length)
        clearances = segment_distances(links, tasks.centers[0, real]).min(axis=0) - tasks.radii[0, real]
        assert (clearances >= env.config.clearance - 1e-9).all()
        assert np.linalg.norm(tasks.goal[0]) <= 0.75


def test_collision_is_detected_and_penalised():
    env = PlanarArmEnv()
    env.reset(seed=0, options=dict(q=np.zeros(3), qd=np.zeros(3), obstacles=[[0.4, 0.0, 0.05]]))
    _, reward, _, _, info = env.step(np.zeros(3))
    assert info["collision"] and reward == pytest.approx(-info["distance_to_goal"] - 100.0)


def test_collision_between_frames_is_caught():
    """The arm sweeps through a small obstacle inside one step: only the sub-frames see it."""
    env = PlanarArmEnv()
    options = dict(q=[0.0, 0.0, 0.0], qd=[1.0, 0.0, 0.0], obstacles=[[0.75 * np.cos(0.05), 0.75 * np.sin(0.05), 0.01]])
    env.reset(seed=0, options=options)
    assert env.step(np.zeros(3))[4]["collision"]
    env.reset(seed=0, options={**options, "qd": [0.0, 0.0, 0.0]})
    assert not env.step(np.zeros(3))[4]["collision"]


def test_reset_options_fix_the_task_and_bad_ones_raise():
    env = PlanarArmEnv()
    observation, _ = env.reset(seed=0, options=dict(q=[4.0, 0.0, -4.0], qd=[1.0, 0.0, 0.5], goal=[0.1, 0.2]))
    spec = env.task_spec
    np.testing.assert_allclose(observation[spec.configuration], [4.0 - 2 * np.pi, 0.0, 2 * np.pi - 4.0], rtol=1e-6)
    np.testing.assert_allclose(observation[spec.velocity], [1.0, 0.0, 0.5])
    np.testing.assert_allclose(observation[spec.goal], [0.1, 0.2], rtol=1e-6)
    bad = [
        ({"qd": [2.0, 0.0, 0.5]}, r"'qd' must be 3 finite numbers in \[-1, 1\] \(the observation box\)"),
        ({"goal": [0.9, 0.0]}, r"'goal' must be 2 finite numbers in \[-0.75, 0.75\]"),
        ({"obstacles": [[0.3, 0.3, 0.2]]}, r"radii in \(0, 0.1\]"),
        ({"q": [0.0, 0.0]}, "'q' must be 3 finite"),
        ({"goal": [np.nan, 0]}, "'goal' must be 2"),
        ({"obstacles": np.zeros((4, 3))}, "'obstacles' must be at most 3"),
        ({"speed": 1}, "unknown reset options"),
    ]
    for options, message in bad:
        with pytest.raises(ValueError, match=message):
            env.reset(options=options)


def test_joint_angles_stay_wrapped_and_inside_the_observation_space():
    env = PlanarArmEnv()
    env.reset(seed=0, options=dict(qd=[1.0, -1.0, 1.0]))
    for _ in range(100):
        observation, *_ = env.step(np.array([1.0, -1.0, 1.0]))
        assert env.observation_space.contains(observation)


def test_joint_speed_is_capped_and_bad_actions_raise():
    env = PlanarArmEnv()
    env.reset(seed=0)
    for _ in range(5):
        observation, *_ = env.step(np.ones(3))
    assert np.abs(observation[env.task_spec.velocity]).max() <= 1.0 + 1e-6
    for action in (np.zeros(2), np.array([np.nan, 0, 0]), "up"):
        with pytest.raises(ValueError, match="action must"):
            env.step(action)
    with pytest.raises(TypeError, match="unknown env arguments"):
        PlanarArmEnv(links=3)


def test_rgb_array_shows_obstacles_goal_links_and_end_effector():
    from sb3_rmp2.envs.rendering import GOAL, OBSTACLE, ROBOT, TRAIL

    env = gym.make(ARM_ID, render_mode="rgb_array")
    env.reset(seed=0, options=dict(q=[0.0, 0.0, 0.0], goal=[0.0, 0.5], obstacles=[[-0.5, -0.5, 0.1]]))
    image = env.render()
    assert image.shape == (256, 256, 3) and image.dtype == np.uint8
    assert {GOAL, OBSTACLE, ROBOT, TRAIL} <= {tuple(pixel) for pixel in image.reshape(-1, 3)}
    # The stretched arm lies along +x from the centre: the row through the base is link-coloured there.
    assert tuple(image[128, 160]) == TRAIL and tuple(image[128, 96]) != TRAIL


def test_link_count_is_configurable():
    env = gym.make(ARM_ID, n_links=5, link_length=0.15)
    observation, _ = env.reset(seed=0)
    assert observation.shape == (2 * 5 + 2 + 9,) and env.action_space.shape == (5,)
    sb3_check_env(env.unwrapped, warn=True)


@pytest.mark.parametrize("overrides", [{}, {"n_links": 4, "link_length": 0.2}])
def test_vector_env_equals_single_envs_step_by_step(overrides):
    n, horizon, steps = 5, 9, 40
    dummy = DummyVecEnv([lambda: gym.make(ARM_ID, max_episode_steps=horizon, **overrides) for _ in range(n)])
    native = PlanarArmVecEnv(n, max_episode_steps=horizon, **overrides)
    # Full-scale random accelerations swing the links into obstacles, so collisions happen.
    actions = np.random.default_rng(0).choice([-1.0, 1.0], size=(steps, n, native.action_space.shape[0]))
    saw_done, saw_collision = assert_steps_equal(dummy, native, actions.astype(np.float32), seed=5)
    assert saw_done and saw_collision


def test_vector_env_bad_input_and_rendering():
    with pytest.raises(ValueError, match="num_envs must be a positive int"):
        PlanarArmVecEnv(0)
    with pytest.raises(TypeError, match="unknown env arguments"):
        PlanarArmVecEnv(2, links=3)
    vec_env = PlanarArmVecEnv(2, render_mode="rgb_array")
    vec_env.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(2, 3\)"):
        vec_env.step(np.zeros((2, 2)))
    images = vec_env.get_images()
    assert len(images) == 2 and images[0].shape == (256, 256, 3) and images[0].dtype == np.uint8
    assert vec_env.get_attr("task_spec") == [vec_env.task_spec] * 2


def arm_observations(count: int, **overrides) -> torch.Tensor:
    env = PlanarArmEnv(**overrides)
    return torch.as_tensor(np.array([env.reset(seed=i)[0] for i in range(count)]))


def test_arm_graph_through_rmp2_equals_direct():
    from sb3_rmp2 import root_rmp
    from sb3_rmp2.robots.planar_arm import PlanarArmGraph

    torch.manual_seed(0)
    graph = PlanarArmGraph().double()
    obs = arm_observations(4).double()
    q, qd, task_map, leaves = graph.build(obs)
    qd = torch.randn_like(qd)  # moving joints, so curvature terms matter
    for backend in ("reverse", "forward"):
        metric, force = root_rmp(task_map, leaves, q, qd, backend=backend)
        direct_metric, direct_force = root_rmp(task_map, leaves, q, qd, backend="direct")
        torch.testing.assert_close(metric, direct_metric, rtol=1e-9, atol=1e-9 * direct_metric.abs().max().item())
        torch.testing.assert_close(force, direct_force, rtol=1e-9, atol=1e-9 * direct_force.abs().max().item())


def test_rmp2_policy_trains_on_the_arm_with_another_graph():
    from stable_baselines3 import PPO

    from sb3_rmp2.robots.planar_arm import PlanarArmGraph

    model = PPO(
        "RMP2Policy", ARM_ID, n_steps=32, batch_size=16, n_epochs=1, seed=0, policy_kwargs=dict(graph_class=PlanarArmGraph)
    )
    model.learn(64)
    actions, _ = model.predict(arm_observations(3).numpy(), deterministic=True)
    assert actions.shape == (3, 3) and np.isfinite(actions).all()


def test_a_yielding_residual_on_the_arm_reads_the_end_effectors_clearance():
    from sb3_rmp2.robots.planar_arm import PlanarArmGraph

    torch.manual_seed(0)
    kwargs = dict(goal_rmp="residual", goal_rmp_kwargs=dict(yield_within=100.0, output_scale=1.0))
    graph = PlanarArmGraph(**kwargs).double()
    observation = arm_observations(3).double()
    q, qd, task_map, leaves = graph.build(observation)
    end_effector = task_map(q)[0]
    context = graph.context(observation)
    expected = graph.goal_rmp(
        end_effector,
        qd[:, :2],
        context.goal,
        None,
        graph.goal_rmp.learned_weight(end_effector, context.centers, context.radii, context.active),
    )
    torch.testing.assert_close(leaves[0](end_effector, qd[:, :2]), expected)
    unyielding = graph.goal_rmp(end_effector, qd[:, :2], context.goal)  # 100 m: every arm is well within it
    assert (leaves[0](end_effector, qd[:, :2])[1] - unyielding[1]).abs().max() > 1e-6


def test_arm_graph_leaves_and_bad_arguments():
    from sb3_rmp2.robots.planar_arm import PlanarArmGraph

    observation = arm_observations(2)
    assert len(PlanarArmGraph().build(observation)[3]) == 4  # goal, barriers, damping, velocity cap
    assert len(PlanarArmGraph(velocity_cap=False).build(observation)[3]) == 3
    assert PlanarArmGraph().barrier_margin == pytest.approx(0.03125)
    assert PlanarArmGraph(barrier_margin=0.0).barrier_margin == 0.0
    with pytest.raises(ValueError, match="barrier_margin must be >= 0"):
        PlanarArmGraph(barrier_margin=-0.1)
    with pytest.raises(ValueError, match="VelocityCap needs"):
        PlanarArmGraph(velocity_cap_kwargs=dict(soft_speed=2.0))
