"""The safety property: the deterministic RMP2Policy with random learned-RMP weights never collides,
on the point robot and on the planar arm."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from sb3_rmp2.robots.planar_arm import PlanarArmGraph
from sb3_rmp2.robots.point_reach import POINT_REACH_GRAPHS
from sb3_rmp2.vec_env import PlanarArmVecEnv, PointReachVecEnv

EPISODES = 100
INITIALISATIONS = range(10)


def count_collisions(model: PPO, variant: str, seed: int) -> tuple[int, int]:
    """Run ``EPISODES`` deterministic episodes at once (full dt/10 check); return (collided episodes, finished).

    ``variant``: ``"train"`` or ``"ood"`` point reach, or ``"arm"``.
    """
    env = PlanarArmVecEnv(EPISODES) if variant == "arm" else PointReachVecEnv(EPISODES, variant=variant)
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


@pytest.mark.parametrize("graph", ["paper", "residual"])
@pytest.mark.parametrize("variant", ["train", "ood"])
@pytest.mark.parametrize("initialisation", INITIALISATIONS)
def test_random_learned_rmp_never_collides(graph, variant, initialisation):
    """The paper's policy class and the residual on the tuned attractor (train.py's default graph)."""
    torch.manual_seed(initialisation)
    policy_kwargs = dict(graph_kwargs=POINT_REACH_GRAPHS[graph])
    model = PPO("RMP2Policy", PointReachVecEnv(1, variant=variant), seed=initialisation, policy_kwargs=policy_kwargs)
    collided, finished = count_collisions(model, variant, seed=1000 + initialisation)
    assert finished == EPISODES
    assert collided == 0, f"{collided} of {EPISODES} episodes collided"


def test_the_check_detects_collisions_without_barrier():
    """Control: the attractor alone, with the barrier metric clipped to 0, drives into obstacles, and the count sees it."""
    torch.manual_seed(0)
    graph_kwargs = dict(goal_rmp="attractor", barrier_kwargs=dict(max_metric=0.0))
    model = PPO("RMP2Policy", PointReachVecEnv(1), policy_kwargs=dict(graph_kwargs=graph_kwargs))
    collided, _ = count_collisions(model, "train", seed=1000)
    assert collided > 0


@pytest.mark.parametrize("initialisation", INITIALISATIONS)
def test_random_learned_rmp_never_collides_on_the_arm(initialisation):
    """Every link segment (the env checks segments at 10 sub-frames, not the barrier's control points)."""
    torch.manual_seed(initialisation)
    model = PPO("RMP2Policy", PlanarArmVecEnv(1), seed=initialisation, policy_kwargs=dict(graph_class=PlanarArmGraph))
    collided, finished = count_collisions(model, "arm", seed=1000 + initialisation)
    assert finished == EPISODES
    assert collided == 0, f"{collided} of {EPISODES} episodes collided"


def test_the_arm_check_detects_collisions_without_barrier():
    """Control: the attractor without the barrier drives links into obstacles, and the count sees it."""
    torch.manual_seed(0)
    graph_kwargs = dict(goal_rmp="attractor", barrier_kwargs=dict(max_metric=0.0))
    model = PPO("RMP2Policy", PlanarArmVecEnv(1), policy_kwargs=dict(graph_class=PlanarArmGraph, graph_kwargs=graph_kwargs))
    collided, _ = count_collisions(model, "arm", seed=1000)
    assert collided > 0
