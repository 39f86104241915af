"""Self-collision of the Franka Panda: which link pairs can touch (PyBullet, random configurations),
the wrist's joint-space clearance, and the graph's self-collision leaf."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

pytest.importorskip("pybullet")

import sb3_rmp2  # noqa: F401  (registers the envs)
from sb3_rmp2.envs.spec import URDFReachSpec
from sb3_rmp2.robots.urdf_arm import URDFArmGraph, raised_limits, sphere_pairs

PANDA_SPEC = URDFReachSpec.shipped("panda")
PANDA_SELF_COLLISION_PAIRS = PANDA_SPEC.robot.self_collision_pairs
PANDA_WRIST_CLEARANCE = dict(PANDA_SPEC.robot.joint_lower_limits)

WRIST = ("panda_link5", ("panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger"))


@pytest.fixture(scope="module")
def env():
    env = gym.make("sb3_rmp2/PandaReach-v0", count_self_collisions=True).unwrapped
    env.reset(seed=0)
    yield env
    env.close()


def link_names(env) -> dict[int, str]:
    names = {-1: "panda_link0"}
    for joint in range(env._p.getNumJoints(env.robot, physicsClientId=env.client)):
        names[joint] = env._p.getJointInfo(env.robot, joint, physicsClientId=env.client)[12].decode()
    return names


def pairs_in_contact(env) -> set[frozenset[str]]:
    names = link_names(env)
    points = env._p.getClosestPoints(env.robot, env.robot, 0.0, physicsClientId=env.client)
    pairs = {(min(p[3], p[4]), max(p[3], p[4])) for p in points}
    return {frozenset((names[a], names[b])) for a, b in pairs & env.self_collision_pairs}


def test_only_the_barriers_pairs_and_the_wrists_touch_in_random_configurations(env):
    """3,000 configurations uniform within the joint limits: every pair of unjoined links PyBullet
    finds in contact is one the graph's barrier keeps apart or one of the wrist's; and each of the
    barrier's pairs is found in contact at least once (none is there for nothing)."""
    barrier = {frozenset(pair) for pair in PANDA_SELF_COLLISION_PAIRS}
    wrist = {frozenset((WRIST[0], other)) for other in WRIST[1]}
    rng = np.random.default_rng(0)
    seen: set[frozenset[str]] = set()
    for _ in range(3000):
        env._set_configuration(rng.uniform(env.lower, env.upper))
        seen |= pairs_in_contact(env)
    assert seen - barrier - wrist == set()
    assert barrier <= seen
    assert wrist <= seen


def test_the_wrist_does_not_touch_the_forearm_above_its_clearance(env):
    """Link 5 against link 7, the hand and the fingers on a grid of joints 6 and 7 (the only joints
    between them): contacts below ``PANDA_WRIST_CLEARANCE``, none at or above it."""
    names = link_names(env)
    index = {name: joint for joint, name in names.items()}
    bound = PANDA_WRIST_CLEARANCE["panda_joint6"]
    q = (env.lower + env.upper) / 2
    below = above = 0
    for q7 in np.linspace(env.lower[6], env.upper[6], 61):
        for q6 in np.concatenate([np.linspace(env.lower[5], bound, 12, endpoint=False), np.linspace(bound, env.upper[5], 25)]):
            q[5], q[6] = q6, q7
            env._set_configuration(q)
            touching = any(
                env._p.getClosestPoints(env.robot, env.robot, 0.0, index[WRIST[0]], index[other], physicsClientId=env.client)
                for other in WRIST[1]
            )
            if q6 < bound:
                below += touching
            else:
                above += touching
    assert above == 0
    assert below > 50  # the clearance is needed: the URDF's range lets the wrist fold onto the forearm


def test_the_attractor_keeps_the_wrist_above_its_clearance_when_driven_towards_it(env):
    """Joint 6 thrown towards its lower limit at 2 rad/s from just above the clearance: the tuned
    attractor's graph stops it above the clearance, with no self-contact."""
    from sb3_rmp2.policies import RMP2Policy

    policy = RMP2Policy(env.observation_space, env.action_space, lambda _: 0.0, graph="attractor")
    policy.set_training_mode(False)
    env.reset(seed=3)
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.0, 0.8])
    qd = np.zeros(7)
    qd[5] = -2.0
    env._set_configuration(q, qd)
    observation = env._observe()
    lowest = np.inf
    for _ in range(15):
        observation, _, _, _, info = env.step(policy.predict(observation, deterministic=True)[0])
        lowest = min(lowest, observation[5])
        assert not info["self_collision"] and not info["collision"]
    assert PANDA_WRIST_CLEARANCE["panda_joint6"] - 0.02 < lowest < 1.0


def test_the_self_collision_leaf_pairs_the_named_links_spheres():
    links = ["a", "a", "b", "c", "c"]
    indices = sphere_pairs(links, [("a", "c")])
    assert indices.tolist() == [[0, 0, 1, 1], [3, 4, 3, 4]]
    assert sphere_pairs(links, []).shape == (2, 0)
    with pytest.raises(ValueError, match="self_collision_pairs must name two links with spheres"):
        sphere_pairs(links, [("a", "z")])
    graph = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="attractor")
    assert graph.self_collision_spheres.shape[1] == 126  # 9 spheres on links 0-2 x 14 on links 5-fingers
    assert float(graph.lower[5]) == PANDA_WRIST_CLEARANCE["panda_joint6"]
    assert float(graph.lower[0]) == float(graph.kinematics.lower[0])
    with pytest.raises(ValueError, match="joint_lower_limits names 'panda_joint9'"):
        raised_limits(graph.kinematics, {"panda_joint9": 0.0})
    with pytest.raises(ValueError, match=r"joint_lower_limits\['panda_joint6'\] = 4.0 must be below"):
        raised_limits(graph.kinematics, {"panda_joint6": 4.0})


def test_the_graph_without_self_collision_leaves_still_solves():
    graph = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="attractor", self_collision_pairs=(), joint_lower_limits={})
    assert graph.self_collision_spheres.shape == (2, 0)
    assert torch.equal(graph.lower, graph.kinematics.lower)
    observation = torch.zeros(2, graph.spec.size, dtype=torch.float64)
    observation[:, :7] = (graph.kinematics.lower + graph.kinematics.upper) / 2
    observation[:, 14:17] = torch.tensor([0.4, 0.0, 0.5])
    observation[:, 20::4] = -1.0  # empty obstacle slots
    with torch.no_grad():
        assert torch.isfinite(graph(observation)).all()
