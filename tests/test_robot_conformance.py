"""The conformance suite: every reaching env registered with ``register_reaching_env`` and its
robot (``register_robot``), and every shipped robot file's arm (``register_robot_file``: the Panda,
the iiwa), pass the same checks. A new robot gets all of them by registering.

- both env checkers (Gymnasium's, rendering included, and SB3's);
- the native vec env equals a DummyVecEnv of single envs step by step (the envs that have one);
- every solver backend equals Direct on the robot's graph (float64 and float32 observations; on the
  URDF arms in the ``slow`` set, forward against reverse in CI);
- save and load give identical deterministic actions;
- deterministic policies with random learned weights never collide on any evaluation task (the
  robot files' arms here on a few episodes; 1,000 each in ``python -m sb3_rmp2.bench.panda_safety``).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS, EVALUATION_TASKS
from sb3_rmp2.rmp.solver import BACKENDS
from sb3_rmp2.robots import robot_for_spec
from sb3_rmp2.vec_env import ReachingVecEnv
from tests.vec_env_checks import assert_steps_equal

NATIVE_ENV_IDS = sorted(EVALUATION_TASKS)
URDF_ENV_IDS = ["sb3_rmp2/IiwaReach-v0", "sb3_rmp2/PandaReach-v0"]
"""The shipped robot files' training envs (their OOD twins differ in task arguments only)."""
ENV_IDS = NATIVE_ENV_IDS + URDF_ENV_IDS
EVALUATION = sorted(
    {
        (eval_id, tuple(sorted(arguments.items())))
        for tasks in EVALUATION_TASKS.values()
        for eval_id, arguments in tasks.values()
    }
)
EPISODES = 100
CI_INITIALISATIONS = 3
"""Random initialisations per safety case that run in CI (~0.6–2 s each, 30 cases); the rest of the
ten run in the slow set, so CI stays under its 10 minutes and the full check still runs before a
release (``pytest -m slow``)."""
INITIALISATIONS = [pytest.param(i, marks=[pytest.mark.slow] if i >= CI_INITIALISATIONS else []) for i in range(10)]


def robot_of(env_id: str):
    return robot_for_spec(gym.make(env_id).unwrapped.task_spec)


def learned_graphs(env_id: str) -> list[str]:
    """The robot's named graphs that have weights to initialise at random (not the attractors alone)."""
    robot, spec = robot_of(env_id), gym.make(env_id).unwrapped.task_spec
    return [name for name in robot.graphs if any(True for _ in robot.make_graph(spec, name).parameters())]


def test_learned_graphs_leaves_out_only_the_graphs_without_weights():
    assert learned_graphs("sb3_rmp2/PointReach-v0") == ["paper", "learned", "residual", "detour"]


def test_every_shipped_env_is_in_the_suite():
    assert {"sb3_rmp2/PointReach-v0", "sb3_rmp2/PointReachOOD-v0", "sb3_rmp2/PlanarArmReach-v0"} <= set(ENV_IDS)
    assert set(URDF_ENV_IDS) <= set(EPISODE_EVALUATION_TASKS)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checkers(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make(env_id, render_mode="rgb_array").unwrapped, skip_render_check=False)
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)


@pytest.mark.parametrize("env_id", NATIVE_ENV_IDS)
def test_the_vec_env_equals_single_envs_step_by_step(env_id):
    n, horizon, steps = 3, 7, 20
    dummy = DummyVecEnv([lambda: gym.make(env_id, max_episode_steps=horizon) for _ in range(n)])
    native = ReachingVecEnv.from_id(env_id, n, max_episode_steps=horizon)
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, size=(steps, n, native.action_space.shape[0]))
    saw_done, _ = assert_steps_equal(dummy, native, actions.astype(np.float32), seed=3)
    assert saw_done


def observations(env_id: str, n: int = 16) -> torch.Tensor:
    if env_id not in EVALUATION_TASKS:  # a simulator env: n / 2 resets and a random step from each
        env, rows = gym.make(env_id), []
        for seed in range(n // 2):
            first, _ = env.reset(seed=seed)
            later, *_ = env.step(np.random.default_rng(seed).uniform(-1, 1, size=env.action_space.shape))
            rows += [first, later]
        env.close()
        return torch.as_tensor(np.stack(rows))
    env = ReachingVecEnv.from_id(env_id, n)
    env.seed(0)
    first = env.reset()
    later, *_ = env.step(np.random.default_rng(1).uniform(-1, 1, size=(n, env.action_space.shape[0])))
    return torch.as_tensor(np.concatenate([first, later]))


# Direct on a URDF arm's graph takes ~9 s a call (one backward pass per leaf coordinate: ~150 on
# the iiwa, whatever the batch), so it is computed once per graph and dtype for all fast backends,
# and those cases are slow, out of CI, which checks the fast backends against each other on the
# arms instead.
FAST_BACKENDS = tuple(sorted(set(BACKENDS) - {"direct"}))
# A planned graph's action is one of its candidates' (each a configuration of the arm's graph, the
# others here are the same code); comparing backends on it would add 100-step rollouts of each
# candidate per backend (tests/test_rollout_selection.py and tests/test_urdf_arm_fallback.py check
# the dispatch).
ROLLOUT_PLANNED_GRAPHS = {
    "residual_fallback",
    "route_planned",
    "route_planned_fallback",
    "route_planned_strong_fallback",
    "route_planned_fine_fallback",
}
BACKEND_CASES = [
    pytest.param(
        env_id, FAST_BACKENDS, "direct", marks=[pytest.mark.slow] if env_id in URDF_ENV_IDS else [], id=f"{env_id}-vs-direct"
    )
    for env_id in ENV_IDS
] + [pytest.param(env_id, ("forward",), "reverse", id=f"{env_id}-forward-vs-reverse") for env_id in URDF_ENV_IDS]


@pytest.mark.parametrize(("env_id", "backends", "reference"), BACKEND_CASES)
def test_every_backend_equals_direct_on_the_robots_graph(env_id, backends, reference):
    robot = robot_of(env_id)
    spec = gym.make(env_id).unwrapped.task_spec
    observation = observations(env_id)
    for graph in learned_graphs(env_id):
        if graph in ROLLOUT_PLANNED_GRAPHS:
            continue
        actions = {}
        for name in (reference, *backends):
            torch.manual_seed(0)  # the same learned weights in all
            solver = robot.make_graph(spec, graph, backend=name, max_action=None)
            with torch.no_grad():  # values only: a kept autograd graph of Direct's ~150 backward passes is GBs
                actions[name] = [solver(observation.to(dtype)) for dtype in (torch.float64, torch.float32)]
        for backend in backends:
            for expected, actual in zip(actions[reference], actions[backend], strict=True):
                assert torch.isfinite(actual).all()
                torch.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-7, msg=lambda m, b=backend: f"{b}: {m}")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_save_and_load_give_identical_actions(env_id, tmp_path):
    model = PPO("RMP2Policy", env_id, n_steps=8, batch_size=8, seed=0)
    observation = observations(env_id).numpy()
    before, _ = model.predict(observation, deterministic=True)
    model.save(tmp_path / "model.zip")
    after, _ = PPO.load(tmp_path / "model.zip").predict(observation, deterministic=True)
    np.testing.assert_array_equal(after, before)


def count_collisions(model: PPO, eval_id: str, arguments: dict, seed: int) -> tuple[int, int]:
    """Run ``EPISODES`` deterministic episodes at once; return (collided episodes, finished ones)."""
    env = ReachingVecEnv.from_id(eval_id, EPISODES, **arguments)
    env.seed(seed)
    obs = env.reset()
    collided = np.zeros(EPISODES, dtype=bool)
    finished = np.zeros(EPISODES, dtype=bool)
    while not finished.all():
        actions, _ = model.predict(obs, deterministic=True)
        obs, _, dones, infos = env.step(actions)
        collided |= np.array([info["collision"] for info in infos]) & ~finished
        finished |= dones
    return int(collided.sum()), int(finished.sum())


# The arm's route graph searches joint-space routes at every step (~10 s eager for 100 episodes, and
# the solve then compiles: 190 s for one initialisation on a loaded 2-core machine), so its 10 x 100
# are in the slow set; tests/test_planar_arm_route.py runs 2 x 100 of it eagerly in CI. The same
# for its grid search (route_grid), which tests/test_planar_arm_route.py runs 1 x 100 of in CI.
# The planned graph rolls every task out with up to 8 candidates first (about 3 times the grid's time).
SLOW_SAFETY_GRAPHS = {
    ("sb3_rmp2/PlanarArmReach-v0", "route"),
    ("sb3_rmp2/PlanarArmReach-v0", "route_grid"),
    ("sb3_rmp2/PlanarArmReach-v0", "route_planned"),
    ("sb3_rmp2/PlanarArmReach-v0", "route_planned_fallback"),
    ("sb3_rmp2/PlanarArmReach-v0", "route_planned_strong_fallback"),
    ("sb3_rmp2/PlanarArmReach-v0", "route_planned_fine_fallback"),
}
SAFETY_CASES = [
    pytest.param(eval_id, arguments, graph, marks=[pytest.mark.slow] if (eval_id, graph) in SLOW_SAFETY_GRAPHS else [])
    for eval_id, arguments in EVALUATION
    for graph in learned_graphs(eval_id)
]


@pytest.mark.parametrize(("eval_id", "arguments", "graph"), SAFETY_CASES)
@pytest.mark.parametrize("initialisation", INITIALISATIONS)
def test_random_learned_weights_never_collide(eval_id, arguments, graph, initialisation):
    torch.manual_seed(initialisation)
    model = PPO("RMP2Policy", eval_id, seed=initialisation, policy_kwargs=dict(graph=graph))
    collided, finished = count_collisions(model, eval_id, dict(arguments), seed=1000 + initialisation)
    assert finished == EPISODES
    assert collided == 0, f"{collided} of {EPISODES} episodes collided"


URDF_SAFETY_CASES = [
    # ~4 s each: CI checks the paper's graph on the training distribution, the slow set the rest
    # (the fallback graph rolls each task out first: about twice the time)
    pytest.param(env_id, label, graph, marks=[] if (label, graph) == ("train", "paper") else [pytest.mark.slow])
    for env_id in URDF_ENV_IDS
    for label in EPISODE_EVALUATION_TASKS[env_id]
    for graph in ("paper", "residual_fallback")
]


@pytest.mark.parametrize(("env_id", "label", "graph"), URDF_SAFETY_CASES)
def test_random_learned_weights_never_collide_on_the_robot_files_arms(env_id, label, graph):
    from sb3_rmp2.evaluation import evaluate_episodes_on

    eval_id, arguments = EPISODE_EVALUATION_TASKS[env_id][label]
    torch.manual_seed(0)
    model = PPO("RMP2Policy", env_id, seed=0, policy_kwargs=dict(graph=graph))
    model.policy.set_training_mode(False)
    result = evaluate_episodes_on(eval_id, model.policy, episodes=4, seed=2000, chunk=4, **arguments)
    assert result.collision_rate == 0 and result.joint_limit_violation_rate == 0


@pytest.mark.parametrize(("eval_id", "arguments"), EVALUATION)
def test_the_collision_count_sees_collisions_without_barriers(eval_id, arguments):
    """Control: the attractor with the barrier metric clipped to 0 drives into obstacles, and the count sees it."""
    torch.manual_seed(0)
    graph_kwargs = dict(goal_rmp="attractor", barrier_kwargs=dict(max_metric=0.0))
    model = PPO("RMP2Policy", eval_id, policy_kwargs=dict(graph="paper", graph_kwargs=graph_kwargs))
    collided, _ = count_collisions(model, eval_id, dict(arguments), seed=1000)
    assert collided > 0
