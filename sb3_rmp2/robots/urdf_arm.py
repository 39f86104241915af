"""Any URDF arm of a robot file: its task map and leaf RMPs, from the robot file and the URDF.

One generic graph for every robot file (:mod:`sb3_rmp2.envs.robot_file`); the Franka Panda and the
KUKA iiwa are files (``envs/robots/*.toml``), not code. The kinematics are read at run time from the
URDF the file names, never copied here. The task map is a DAG over
:class:`~sb3_rmp2.robots.kinematic_tree.KinematicTree`: every link frame is computed once and shared
by the end effector and the collision spheres (:mod:`~sb3_rmp2.robots.collision_spheres`, fitted to
the links' collision geometry). Leaves: the goal RMP on the end effector, one barrier leaf on every
sphere's distance to every obstacle, one on the spheres' heights above the floor (all links but the
file's floor-free ones), one on the distances to the joint limits (the file's raised limits
included), damping and a velocity cap in joint space, one on the distances between the spheres
of the file's self-collision pairs, and, where the file has a ``[posture]``, a posture RMP on the
joints (:class:`~sb3_rmp2.rmp.posture.PostureRMP`).
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import nn

from sb3_rmp2.envs.robot_file import POSTURE_KEYS, RobotDescription
from sb3_rmp2.envs.spec import URDFReachSpec
from sb3_rmp2.rmp.contract import LeafRMP, TaskMap, bind_goal_rmp
from sb3_rmp2.rmp.posture import PostureRMP
from sb3_rmp2.rmp.rmps import CollisionBarrier, MaskedRMP, VelocityCap
from sb3_rmp2.robots.collision_spheres import link_spheres
from sb3_rmp2.robots.kinematic_tree import AttachedPoints, KinematicTree
from sb3_rmp2.robots.reaching import ReachingGraph
from sb3_rmp2.robots.registry import Robot, register_robot
from sb3_rmp2.robots.rollout_selection import RolloutOutcome, RolloutSelector
from sb3_rmp2.robots.urdf import URDFTree, read_urdf
from sb3_rmp2.robots.urdf_arm_rollout import simulate_urdf_arm

__all__ = ["URDF_ARM_GRAPHS", "URDFArmGraph", "lowered_limits", "raised_limits", "robot_urdf", "sphere_pairs"]

URDF_ARM_GRAPHS: dict[str, dict] = {
    "paper": {},
    "residual": dict(goal_rmp="residual"),
    "attractor": dict(goal_rmp="attractor"),
    "residual_fallback": dict(goal_rmp="residual", prior_fallback=True),
}
"""``URDFArmGraph`` arguments by name: the learned goal RMP from scratch, a learned residual on the
robot file's tuned attractor (``[prior]``; train.py's default), that attractor alone, or the
residual with the attractor as its fallback on the tasks where a simulated episode of the residual
does not reach the goal (``prior_fallback``; see :meth:`URDFArmGraph.forward`)."""


@functools.cache
def robot_urdf(robot: RobotDescription) -> URDFTree:
    """The URDF tree of a robot file (read once per process)."""
    return read_urdf(robot.urdf_path())


class URDFArmGraph(ReachingGraph):
    """RMP² policy of a robot file's arm on a :class:`~sb3_rmp2.envs.spec.URDFReachSpec` observation.

    :param spec: the observation layout, carrying the robot file (required: a URDF arm has no default).
    :param goal_rmp: ``"learned"``, ``"residual"``, ``"attractor"``, a goal RMP class or instance.
    :param goal_rmp_kwargs: its arguments; for ``"attractor"`` and ``"residual"`` the robot file's
        ``[prior]`` unless given.
    :param barrier_kwargs: the obstacle, floor and self-collision barriers' :class:`CollisionBarrier` arguments.
    :param damping_kwargs: :class:`Damping` arguments.
    :param joint_limit_kwargs: the joint-limit barrier's :class:`CollisionBarrier` arguments.
    :param sphere_counts: collision spheres per link, instead of the file's.
    :param self_collision_pairs: pairs of links whose spheres a barrier keeps apart, instead of the file's.
    :param joint_lower_limits: raised lower joint limits, instead of the file's.
    :param posture_kwargs: :class:`~sb3_rmp2.rmp.posture.PostureRMP` arguments over the file's
        ``[posture]`` (``target`` as a list in ``actuated_joints`` order); ``{"weight": 0}``: no posture leaf.
    :param prior_fallback: per task, run the residual's prior alone where the residual's simulated
        episode does not reach the goal collision-free (needs ``goal_rmp="residual"``; see
        :meth:`forward`). Each episode then runs one RMPflow policy, the residual's or its prior's,
        with every barrier of the graph.
    :param solver_options: ``backend``, ``max_action``, ``compile_solve``, ``solve_in_float64``,
        ``compile_after_seconds`` of :class:`RMPGraph`.
    """

    spec_class = URDFReachSpec

    def __init__(
        self,
        spec: URDFReachSpec | None = None,
        goal_rmp: str | type | nn.Module = "learned",
        goal_rmp_kwargs: dict | None = None,
        barrier_kwargs: dict | None = None,
        damping_kwargs: dict | None = None,
        joint_limit_kwargs: dict | None = None,
        sphere_counts: Mapping[str, int] | None = None,
        self_collision_pairs: Sequence[tuple[str, str]] | None = None,
        joint_lower_limits: Mapping[str, float] | None = None,
        posture_kwargs: Mapping[str, Any] | None = None,
        prior_fallback: bool = False,
        **solver_options: Any,
    ) -> None:
        if not isinstance(spec, URDFReachSpec):
            raise TypeError(
                f"spec must be a URDFReachSpec (URDFReachSpec.from_file(robot_file), or an env's task_spec), got {spec!r}"
            )
        robot = spec.robot
        if goal_rmp_kwargs is None and goal_rmp == "attractor":
            goal_rmp_kwargs = dict(robot.prior)
        elif goal_rmp_kwargs is None and goal_rmp == "residual":
            goal_rmp_kwargs = dict(prior_kwargs=dict(robot.prior))
        super().__init__(spec, goal_rmp, goal_rmp_kwargs, barrier_kwargs, damping_kwargs, **solver_options)
        tree = robot_urdf(robot)
        try:
            self.kinematics = KinematicTree(tree, robot.actuated_joints, held=dict(robot.held_joints))
            counts = dict(robot.spheres) if sphere_counts is None else dict(sphere_counts)
            spheres = link_spheres(tree, counts, margin=robot.sphere_margin, fit=robot.sphere_fit)
            self.kinematics.link_index(robot.end_effector)
        except (ValueError, KeyError) as error:
            raise ValueError(f"{robot.source}: {error}") from error
        for link in robot.floor_free_links:
            if link not in tree.links:
                raise ValueError(f"{robot.source}: floor_free_links: {link!r} is not a link of {tree.name!r}")
        links = [link for link, (centers, _) in spheres.items() for _ in centers]
        sphere_centers = torch.cat([torch.as_tensor(c) for c, _ in spheres.values()]).double().reshape(-1, 3)
        # The end effector first, then the sphere centres: one batched placement for all of them.
        self.points = AttachedPoints(
            self.kinematics, [robot.end_effector, *links], torch.cat((torch.zeros(1, 3, dtype=torch.float64), sphere_centers))
        )
        self.register_buffer(
            "sphere_radii", torch.cat([torch.as_tensor(r) for _, r in spheres.values()]).double(), persistent=False
        )
        # Indices, not a mask: a boolean index has a data-dependent shape, which torch.compile cannot trace.
        floor_spheres = [index for index, link in enumerate(links) if link not in robot.floor_free_links]
        self.register_buffer("floor_spheres", torch.tensor(floor_spheres, dtype=torch.long), persistent=False)
        pairs = robot.self_collision_pairs if self_collision_pairs is None else self_collision_pairs
        self.register_buffer("self_collision_spheres", sphere_pairs(links, pairs), persistent=False)
        lower_limits = dict(robot.joint_lower_limits) if joint_lower_limits is None else joint_lower_limits
        self.register_buffer("lower", raised_limits(self.kinematics, lower_limits), persistent=False)
        self.register_buffer("upper", lowered_limits(self.kinematics, dict(robot.joint_upper_limits)), persistent=False)
        self.joint_limit = CollisionBarrier(**(joint_limit_kwargs or {}))
        max_speed = float(self.kinematics.max_velocity.min())
        if robot.max_joint_speed is not None:
            max_speed = min(max_speed, robot.max_joint_speed)
        self.velocity_cap = VelocityCap(max_speed=max_speed, soft_speed=min(robot.soft_joint_speed, 0.9 * max_speed))
        self.posture = posture_rmp(robot, self.kinematics.actuated, self.lower, self.upper, posture_kwargs)
        if not isinstance(prior_fallback, bool):
            raise ValueError(f"prior_fallback must be True or False, got {prior_fallback!r}")
        self.prior_fallback = prior_fallback
        self.prior_graph, self.rollout_selector, self._rollout_rows = None, None, 0
        if prior_fallback:
            prior = self.residual_prior("prior_fallback=True")
            same = dict(
                barrier_kwargs=barrier_kwargs,
                damping_kwargs=damping_kwargs,
                joint_limit_kwargs=joint_limit_kwargs,
                sphere_counts=sphere_counts,
                self_collision_pairs=self_collision_pairs,
                joint_lower_limits=joint_lower_limits,
                posture_kwargs=posture_kwargs,
            )
            self.prior_graph = URDFArmGraph(spec, goal_rmp=prior, **same, **solver_options)
            self.rollout_selector = RolloutSelector(2)  # 0: the residual, 1: its prior alone

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """The action ``(B, n_obs) -> (B, d)``; with ``prior_fallback``, each row's task is run by the
        residual or by its prior alone, the first of the two whose episode, simulated from the task's
        first observation (:func:`~sb3_rmp2.robots.urdf_arm_rollout.simulate_urdf_arm`), reaches the
        goal collision-free, else the one with the higher simulated return; chosen once per task
        (:class:`~sb3_rmp2.robots.rollout_selection.RolloutSelector`)."""
        if self.rollout_selector is None:
            return super().forward(observation)
        self.check_input(observation)
        spec = self.spec
        scene = torch.cat((observation[:, spec.goal], observation[:, spec.obstacles]), dim=1)
        return self.act_as(self.rollout_selector.choose(observation, scene, self._simulate), observation)

    def act_as(self, choices: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        """``(B, n_obs) -> (B, d)``: the residual's action on the rows whose ``choices (B,)`` is 0, its
        prior's on those where it is 1, for an observation already checked (:meth:`forward` checks a
        policy's; a rollout's come from the env). Both solve the whole batch (a compiled solve is compiled per
        batch size; a subset's would be one more compile each); the prior's without gradients, as it
        has no trainable parameters."""
        on_prior = choices.to(observation.device) == 1
        if on_prior.all() and not torch.is_grad_enabled():  # a rollout of the prior alone
            return self.prior_graph.act_checked(observation)
        action = self.act_checked(observation)
        if on_prior.any():
            with torch.no_grad():
                prior = self.prior_graph.act_checked(observation)
            action = torch.where(on_prior.unsqueeze(1), prior, action)
        return action

    def _simulate(self, choices: torch.Tensor, observation: torch.Tensor) -> RolloutOutcome:
        """The episodes from the states ``(B, n_obs)``, each row run as candidate ``choices (B,)``; the
        solves padded to the largest batch simulated so far, so that the open rows of a batch reuse
        its compiled solve."""
        rows = len(observation)
        size = self._rollout_rows = max(rows, self._rollout_rows)
        padded_choices = torch.cat((choices, choices[:1].expand(size - rows)))

        def act(state: torch.Tensor) -> torch.Tensor:
            return self.act_as(padded_choices, torch.cat((state, state[:1].expand(size - rows, -1))))[:rows]

        return simulate_urdf_arm(act, self.spec, observation)

    @contextlib.contextmanager
    def evaluating(self):
        """:meth:`RMPGraph.evaluating`, the prior's graph too; with ``prior_fallback`` the choices inside
        are made afresh and forgotten on leaving (:meth:`RolloutSelector.isolated`): an evaluation's
        tasks come back at the next one with other weights."""
        if self.rollout_selector is None:
            with super().evaluating():
                yield self
            return
        rows, self._rollout_rows = self._rollout_rows, 0
        try:
            with super().evaluating(), self.prior_graph.evaluating(), self.rollout_selector.isolated():
                yield self
        finally:
            self._rollout_rows = rows

    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        c = self.context(observation)
        dtype = observation.dtype
        sphere_radii = self.sphere_radii.to(dtype)
        lower, upper = self.lower.to(dtype), self.upper.to(dtype)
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
            limits = torch.cat((q - lower, upper - q), dim=1)  # (B, 2 d)
            outputs = [end_effector, obstacle_distances.flatten(1), floor_heights, limits, q, q]
            if self_collision:
                outputs.append((spheres[:, first] - spheres[:, second]).norm(dim=-1) - pair_radii)  # (B, P)
            if self.posture is not None:
                outputs.append(q)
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
        if self.posture is not None:
            leaves.append(self.posture.bind_batch(c.q))
        return c.q, c.qd, task_map, leaves


def posture_rmp(
    robot: RobotDescription,
    joints: Sequence[str],
    lower: torch.Tensor,
    upper: torch.Tensor,
    overrides: Mapping[str, Any] | None,
) -> PostureRMP | None:
    """The posture leaf of the robot file's ``[posture]`` with ``overrides`` on top, or None (no
    ``[posture]`` and no overrides, or a weight of 0). The target must lie within the graph's joint
    limits ``lower``, ``upper`` ``(d,)`` (the file's narrowed ones) of ``joints``."""
    arguments = {**dict(robot.posture), **dict(overrides or {})}
    if not arguments or arguments.get("weight", 1.0) == 0:
        return None
    if "target" not in arguments:
        raise ValueError(
            f"posture_kwargs needs a target (a list of {len(joints)} joint positions, {list(joints)}): "
            f"{robot.source} has no [posture]"
        )
    unknown = sorted(set(arguments) - set(POSTURE_KEYS))
    if unknown:
        raise ValueError(f"posture_kwargs: unknown key {unknown[0]!r}; expected one of {', '.join(POSTURE_KEYS)}")
    target = torch.as_tensor(arguments["target"], dtype=torch.float64).flatten()
    if target.shape != lower.shape:
        raise ValueError(
            f"posture_kwargs: target must have {len(joints)} joint positions {list(joints)}, got {arguments['target']!r}"
        )
    outside = (target < lower) | (target > upper)
    if outside.any():
        index = int(outside.nonzero()[0])
        raise ValueError(
            f"posture_kwargs: the target of {joints[index]} ({float(target[index])}) lies outside its joint limits "
            f"[{float(lower[index])}, {float(upper[index])}]"
        )
    return PostureRMP(target.tolist(), **{key: float(value) for key, value in arguments.items() if key != "target"})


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
    return _narrowed_limits(kinematics, lower_limits, raise_lower=True)


def lowered_limits(kinematics: KinematicTree, upper_limits: Mapping[str, float]) -> torch.Tensor:
    """The actuated joints' upper limits ``(n,)``, each lowered to ``upper_limits[joint]`` where that is lower."""
    return _narrowed_limits(kinematics, upper_limits, raise_lower=False)


def _narrowed_limits(kinematics: KinematicTree, limits: Mapping[str, float], *, raise_lower: bool) -> torch.Tensor:
    """One side of the joint range ``(n,)``, narrowed (never widened) to ``limits``; each limit must
    stay inside the other side's URDF limit."""
    side, other = ("lower", "upper") if raise_lower else ("upper", "lower")
    narrowed = getattr(kinematics, side).clone()
    for joint, limit in limits.items():
        if joint not in kinematics.actuated:
            raise ValueError(f"joint_{side}_limits names {joint!r}, not one of the actuated joints {kinematics.actuated}")
        index = kinematics.actuated.index(joint)
        bound = float(getattr(kinematics, other)[index])
        if not (limit < bound if raise_lower else limit > bound):
            relation = "below" if raise_lower else "above"
            raise ValueError(f"joint_{side}_limits[{joint!r}] = {limit} must be {relation} the {other} limit {bound}")
        pick = max if raise_lower else min
        narrowed[index] = pick(float(narrowed[index]), float(limit))
    return narrowed


register_robot(Robot("urdf_arm", URDFReachSpec, URDFArmGraph, URDF_ARM_GRAPHS, default_graph="residual"))
