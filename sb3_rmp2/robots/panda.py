"""The Franka Panda: task map and leaf RMPs from its URDF (issue 17).

The kinematics are read at run time from the description PyBullet ships
(``pybullet_data/franka_panda/panda.urdf``, the ``[panda]`` extra), never copied here. The task
map is a DAG over :class:`~sb3_rmp2.robots.kinematic_tree.KinematicTree`: every link frame is
computed once and shared by the end effector (``panda_grasptarget``) and the collision spheres
(:mod:`~sb3_rmp2.robots.collision_spheres`, fitted to the links' collision meshes). Leaves: the
goal RMP on the end effector, one barrier leaf on every sphere's distance to every obstacle, one
on the spheres' heights above the floor (links 2 and beyond: the base sits on it), one on the
distances to the joint limits, damping and a velocity cap in joint space.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import nn

from sb3_rmp2.envs.panda_reach import ARM_JOINTS, END_EFFECTOR, FINGER_JOINTS, FINGER_OPENING
from sb3_rmp2.envs.spec import PandaSpec
from sb3_rmp2.rmp.contract import LeafRMP, TaskMap, bind_goal_rmp
from sb3_rmp2.rmp.rmps import CollisionBarrier, MaskedRMP, VelocityCap
from sb3_rmp2.robots.collision_spheres import link_spheres
from sb3_rmp2.robots.kinematic_tree import AttachedPoints, KinematicTree
from sb3_rmp2.robots.reaching import ReachingGraph
from sb3_rmp2.robots.registry import Robot, register_robot
from sb3_rmp2.robots.urdf import URDFTree, read_urdf

__all__ = [
    "PANDA_ARM_JOINTS",
    "PANDA_GRAPHS",
    "PANDA_SELF_COLLISION_PAIRS",
    "PANDA_SPHERES",
    "PANDA_TUNED_ATTRACTOR",
    "PANDA_WRIST_CLEARANCE",
    "PandaGraph",
    "panda_urdf",
    "panda_urdf_path",
]

# The joint names and finger opening are the env's (one source for the simulator and the graph).
PANDA_ARM_JOINTS = ARM_JOINTS
PANDA_END_EFFECTOR = END_EFFECTOR
PANDA_FINGERS = dict.fromkeys(FINGER_JOINTS, FINGER_OPENING)
"""Finger joints, held open (not part of the configuration)."""
PANDA_SPHERES = {f"panda_link{i}": 3 for i in range(8)} | {"panda_hand": 3, "panda_leftfinger": 1, "panda_rightfinger": 1}
"""Collision spheres per link (radii 3.7–12.8 cm, fitted to the collision meshes with a 5 mm margin)."""
FLOOR_FREE_LINKS = ("panda_link0", "panda_link1")
"""Links whose spheres may touch the floor: the base stands on it."""
PANDA_SELF_COLLISION_PAIRS = tuple(
    (base, far)
    for base in ("panda_link0", "panda_link1", "panda_link2")
    for far in ("panda_link5", "panda_link6", "panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger")
)
"""Links the self-collision barrier keeps apart: the base and shoulder against the forearm, wrist
and hand. Of the pairs no joint connects, these (and the wrist's, :data:`PANDA_WRIST_CLEARANCE`)
are the ones PyBullet finds in contact in random configurations within the joint limits
(``tests/test_panda_self_collision.py``); the others never touch, so they need no barrier."""
PANDA_WRIST_CLEARANCE = {"panda_joint6": 0.75}
"""Lower joint limits (rad) the joint-limit barrier uses instead of the URDF's, for self-collision.
Link 5 (the forearm) against link 7, the hand and the fingers: their relative pose depends on
joints 6 and 7 alone, and they sit within 2 cm of each other whatever the angles, too close for
spheres to tell apart; PyBullet finds them in contact only below q6 = 0.73 (for some q7), so
keeping q6 >= 0.75 (the URDF allows -0.087) keeps the wrist off the forearm."""

PANDA_TUNED_ATTRACTOR = dict(gain=5.0, alpha=20.0, eta=10.0, w_u=100.0, w_l=100.0)
"""RMPflow's attractor at the Panda's end effector, tuned on validation tasks (env seeds 50,000 and
60,000; docs/results.md) as the planar arm's: a constant metric of 100, so the goal outweighs the
joint damping and velocity cap, stiffness ``gain * alpha = 100``, damping ``eta = 10``, and a pull
that saturates at 5 m/s², so the end effector cruises at ``gain / eta = 0.5`` m/s. On 100
validation tasks in and 100 out of distribution: 99 % / 98 % success, no collision (the default
gains: 59 % / 29 %, 1 collision); gain 10 (1 m/s) collided once."""

PANDA_GRAPHS: dict[str, dict] = {
    "paper": {},
    "residual": dict(goal_rmp="residual", goal_rmp_kwargs=dict(prior_kwargs=PANDA_TUNED_ATTRACTOR)),
    "attractor": dict(goal_rmp="attractor", goal_rmp_kwargs=PANDA_TUNED_ATTRACTOR),
}
"""``PandaGraph`` arguments by name: the learned goal RMP from scratch, a learned residual on the
tuned attractor (train.py's default), or that attractor alone (no learning)."""


def panda_urdf_path() -> str:
    """Where the installed ``pybullet_data`` keeps ``franka_panda/panda.urdf``."""
    try:
        import pybullet_data
    except ImportError as error:
        raise ImportError("the Franka Panda's description comes with PyBullet: pip install 'sb3_rmp2[panda]'") from error
    return os.path.join(pybullet_data.getDataPath(), "franka_panda", "panda.urdf")


@functools.cache
def panda_urdf() -> URDFTree:
    return read_urdf(panda_urdf_path())


class PandaGraph(ReachingGraph):
    """RMP² policy of the Franka Panda on a :class:`~sb3_rmp2.envs.spec.PandaSpec` observation.

    :param spec: the observation layout.
    :param goal_rmp: ``"learned"``, ``"residual"``, ``"attractor"``, a goal RMP class or instance.
    :param goal_rmp_kwargs: its arguments.
    :param barrier_kwargs: the obstacle and floor barriers' :class:`CollisionBarrier` arguments.
    :param damping_kwargs: :class:`Damping` arguments.
    :param joint_limit_kwargs: the joint-limit barrier's :class:`CollisionBarrier` arguments.
    :param sphere_counts: collision spheres per link.
    :param self_collision_pairs: pairs of links whose spheres a barrier keeps apart.
    :param joint_lower_limits: lower joint limits to use instead of the URDF's where higher.
    :param solver_options: ``backend``, ``max_action``, ``compile_solve``, ``solve_in_float64``,
        ``compile_after_seconds`` of :class:`RMPGraph`.
    """

    spec_class = PandaSpec

    def __init__(
        self,
        spec: PandaSpec | None = None,
        goal_rmp: str | type | nn.Module = "learned",
        goal_rmp_kwargs: dict | None = None,
        barrier_kwargs: dict | None = None,
        damping_kwargs: dict | None = None,
        joint_limit_kwargs: dict | None = None,
        sphere_counts: dict[str, int] | None = None,
        self_collision_pairs: Sequence[tuple[str, str]] = PANDA_SELF_COLLISION_PAIRS,
        joint_lower_limits: Mapping[str, float] | None = None,
        **solver_options: Any,
    ) -> None:
        spec = PandaSpec() if spec is None else spec
        super().__init__(spec, goal_rmp, goal_rmp_kwargs, barrier_kwargs, damping_kwargs, **solver_options)
        tree = panda_urdf()
        self.kinematics = KinematicTree(tree, PANDA_ARM_JOINTS, held=PANDA_FINGERS)
        spheres = link_spheres(tree, dict(PANDA_SPHERES if sphere_counts is None else sphere_counts))
        links = [link for link, (centers, _) in spheres.items() for _ in centers]
        sphere_centers = torch.cat([torch.as_tensor(c) for c, _ in spheres.values()]).double().reshape(-1, 3)
        # The end effector first, then the sphere centres: one batched placement for all of them.
        self.points = AttachedPoints(
            self.kinematics, [PANDA_END_EFFECTOR, *links], torch.cat((torch.zeros(1, 3, dtype=torch.float64), sphere_centers))
        )
        self.register_buffer(
            "sphere_radii", torch.cat([torch.as_tensor(r) for _, r in spheres.values()]).double(), persistent=False
        )
        # Indices, not a mask: a boolean index has a data-dependent shape, which torch.compile cannot trace.
        floor_spheres = [index for index, link in enumerate(links) if link not in FLOOR_FREE_LINKS]
        self.register_buffer("floor_spheres", torch.tensor(floor_spheres, dtype=torch.long), persistent=False)
        self.register_buffer("self_collision_spheres", sphere_pairs(links, self_collision_pairs), persistent=False)
        lower_limits = PANDA_WRIST_CLEARANCE if joint_lower_limits is None else joint_lower_limits
        self.register_buffer("lower", raised_limits(self.kinematics, lower_limits), persistent=False)
        self.joint_limit = CollisionBarrier(**(joint_limit_kwargs or {}))
        self.velocity_cap = VelocityCap(max_speed=float(self.kinematics.max_velocity.min()), soft_speed=1.5)

    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        c = self.context(observation)
        dtype = observation.dtype
        sphere_radii = self.sphere_radii.to(dtype)
        lower, upper = self.lower.to(dtype), self.kinematics.upper.to(dtype)
        floor = self.floor_spheres
        first, second = self.self_collision_spheres
        pair_radii = sphere_radii[first] + sphere_radii[second]
        self_collision = len(pair_radii) > 0  # a leaf of dimension 0 would be refused

        def task_map(q: torch.Tensor) -> list[torch.Tensor]:
            points = self.points(self.kinematics.anchor_frames(q))  # (B, 1 + S, 3)
            end_effector, spheres = points[:, 0], points[:, 1:]  # (B, 3), (B, S, 3)
            gaps = (spheres.unsqueeze(2) - c.centers.unsqueeze(1)).norm(dim=-1) - c.radii.unsqueeze(1)
            obstacle_distances = gaps - sphere_radii[:, None]  # (B, S, K)
            floor_heights = spheres[:, floor, 2] - sphere_radii[floor]  # (B, S_floor)
            limits = torch.cat((q - lower, upper - q), dim=1)  # (B, 2 * 7)
            outputs = [end_effector, obstacle_distances.flatten(1), floor_heights, limits, q, q]
            if self_collision:
                outputs.append((spheres[:, first] - spheres[:, second]).norm(dim=-1) - pair_radii)  # (B, P)
            return outputs

        sphere_count = len(sphere_radii)
        active = c.active.unsqueeze(1).expand(-1, sphere_count, -1).flatten(1)
        leaves = [
            bind_goal_rmp(self.goal_rmp, c.goal, c.centers, c.radii, c.active),
            MaskedRMP(self.barrier, active),
            self.barrier,
            self.joint_limit,
            self.damping,
            self.velocity_cap,
        ]
        if self_collision:
            leaves.append(self.barrier)
        return c.q, c.qd, task_map, leaves


def sphere_pairs(sphere_links: Sequence[str], link_pairs: Sequence[tuple[str, str]]) -> torch.Tensor:
    """Indices ``(2, P)`` of every pair of spheres on two links that ``link_pairs`` names."""
    known = set(sphere_links)
    for pair in link_pairs:
        if len(pair) != 2 or not set(pair) <= known:
            raise ValueError(f"self_collision_pairs must name two links with spheres ({sorted(known)}), got {pair!r}")
    wanted = {frozenset(pair) for pair in link_pairs}
    indices = [
        (i, j)
        for i, a in enumerate(sphere_links)
        for j, b in enumerate(sphere_links)
        if i < j and a != b and frozenset((a, b)) in wanted
    ]
    return torch.tensor(indices, dtype=torch.long).reshape(-1, 2).T


def raised_limits(kinematics: KinematicTree, lower_limits: Mapping[str, float]) -> torch.Tensor:
    """The actuated joints' lower limits ``(n,)``, each raised to ``lower_limits[joint]`` where that is higher."""
    lower = kinematics.lower.clone()
    for joint, limit in lower_limits.items():
        if joint not in kinematics.actuated:
            raise ValueError(f"joint_lower_limits names {joint!r}, not one of the actuated joints {kinematics.actuated}")
        index = kinematics.actuated.index(joint)
        upper = float(kinematics.upper[index])
        if not limit < upper:
            raise ValueError(f"joint_lower_limits[{joint!r}] = {limit} must be below the upper limit {upper}")
        lower[index] = max(float(lower[index]), float(limit))
    return lower


register_robot(Robot("panda", PandaSpec, PandaGraph, PANDA_GRAPHS))
