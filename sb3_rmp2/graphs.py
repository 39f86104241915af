"""RMP graphs: a robot's task map and leaf RMPs for one batch of task contexts.

:func:`point_robot_graph` builds the paper's point-robot policy (Appendix D.1.1): a goal RMP on
the position, one barrier per obstacle on its distance, damping on the position.
:class:`RMPGraph` is what :class:`sb3_rmp2.policies.RMP2Policy` plugs in as its mean action:
an ``nn.Module`` from observations to actions; :class:`PointReachGraph` is the default one.
"""

from __future__ import annotations

import itertools
import time
import warnings
from collections.abc import Callable

import torch
from torch import nn

from envs.spec import DEFAULT_SPEC, PlanarArmSpec, PointReachSpec
from sb3_rmp2.contract import LeafRMP, TaskMap
from sb3_rmp2.rmps import (
    CollisionBarrier,
    Damping,
    GoalAttractor,
    LearnedGoalRMP,
    MaskedRMP,
    ResidualGoalRMP,
    VelocityCap,
)
from sb3_rmp2.solver import BACKENDS, rmp2
from sb3_rmp2.taskmaps import distance_to_circles, planar_arm_joint_positions, planar_arm_link_points

__all__ = [
    "ARM_TUNED_ATTRACTOR",
    "BARRIER_LAYOUTS",
    "PLANAR_ARM_GRAPHS",
    "POINT_REACH_GRAPHS",
    "TUNED_ATTRACTOR",
    "PlanarArmGraph",
    "PointReachGraph",
    "RMPGraph",
    "control_point_margin",
    "goal_leaf",
    "planar_arm_graph",
    "point_robot_graph",
]


def goal_leaf(goal_rmp: GoalAttractor | LearnedGoalRMP, goal: torch.Tensor) -> LeafRMP:
    """Bind a goal ``(B, m)`` to a goal RMP, giving a leaf RMP on the robot's position.

    The hand-specified attractor works on the offset ``x - g`` (identity Jacobian, so the same
    leaf); the learned RMP takes ``x``, ``xd`` and ``g`` as the paper's inputs.
    """
    if isinstance(goal_rmp, LearnedGoalRMP):
        return lambda x, xd: goal_rmp(x, xd, goal)
    return lambda x, xd: goal_rmp(x - goal, xd)


BARRIER_LAYOUTS = ("joint", "per_obstacle")


def point_robot_graph(
    goal_rmp: Callable,
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    barrier: CollisionBarrier,
    damping: Damping,
    barrier_layout: str = "joint",
) -> tuple[TaskMap, list[LeafRMP]]:
    """Task map and leaf RMPs of the point robot among circular obstacles.

    With ``barrier_layout="joint"`` the task map is ``q (B, 2) -> [q, z (B, K), q]``: the goal
    leaf, the K obstacle distances as one leaf with a diagonal barrier metric, the damping leaf.
    With ``"per_obstacle"`` each distance is its own 1-D leaf, ``[q, z_1, ..., z_K, q]``: the same
    policy (to round-off), memory linear in K instead of quadratic (the joint leaf's K x K metric
    is dense), but more Python work per call, so slower for small K (docs/benchmarks.md).

    :param goal_rmp: a :class:`GoalAttractor` or :class:`LearnedGoalRMP`.
    :param goal: ``(B, 2)``.
    :param centers: obstacle centres ``(B, K, 2)``.
    :param radii: obstacle radii ``(B, K)``.
    :param active: ``(B, K)`` bool, False for placeholder obstacles (their barrier is switched off).
    :param barrier_layout: ``"joint"`` or ``"per_obstacle"``.
    """
    if barrier_layout not in BARRIER_LAYOUTS:
        raise ValueError(f"barrier_layout must be one of {BARRIER_LAYOUTS}, got {barrier_layout!r}")
    if barrier_layout == "joint":

        def task_map(q: torch.Tensor) -> list[torch.Tensor]:
            return [q, distance_to_circles(q, centers, radii), q]

        barriers = [MaskedRMP(barrier, active)]
    else:

        def task_map(q: torch.Tensor) -> list[torch.Tensor]:
            distances = distance_to_circles(q, centers, radii)
            return [q, *distances.split(1, dim=1), q]

        barriers = [MaskedRMP(barrier, active[:, k]) for k in range(active.shape[1])]
    return task_map, [goal_leaf(goal_rmp, goal), *barriers, damping]


GOAL_RMPS = {"learned": LearnedGoalRMP, "attractor": GoalAttractor, "residual": ResidualGoalRMP}

TUNED_ATTRACTOR = dict(gain=100.0, alpha=0.25, eta=10.0, w_u=1.0)
"""RMPflow's attractor tuned for the point-reach env's control period (docs/learning.md): a constant
metric (``w_u = w_l = 1``), stiffness ``gain * alpha = 25`` and damping ``eta = 10`` near the goal,
so ``k dt^2 = 0.25`` and ``d dt = 1`` keep the discrete-time loop well damped; far from the goal the
pull saturates at ``gain`` (the action bound) and the speed at ``gain / eta = 10`` m/s. The default
attractor (``gain=1``) crawls; its stiffer variants (gain 20–40 with ``w_u = 10``) orbit the goal."""

POINT_REACH_GRAPHS: dict[str, dict] = {
    "paper": {},
    "residual": dict(
        goal_rmp="residual",
        goal_rmp_kwargs=dict(max_acceleration=50.0, prior_kwargs=TUNED_ATTRACTOR),
        barrier_kwargs=dict(epsilon=1.0, max_acceleration=100.0),
        damping_kwargs=dict(mass=1.0),
    ),
    "attractor": dict(
        goal_rmp="attractor",
        goal_rmp_kwargs=TUNED_ATTRACTOR,
        barrier_kwargs=dict(epsilon=1.0, max_acceleration=100.0),
        damping_kwargs=dict(mass=1.0),
    ),
}
"""``PointReachGraph`` arguments by name. ``"paper"``: the paper's policy class (learned goal RMP on
``[x, xd, g]``, barriers with epsilon 0.2, damping 0.1; the class defaults). ``"residual"``: a
learned residual on :data:`TUNED_ATTRACTOR` (:class:`ResidualGoalRMP`, residual accelerations up to
the action bound), with barriers of metric floor ``epsilon = 1`` and accelerations capped at 100
m/s², and damping of mass 1: a fast prior collided in 6 of 400 out-of-distribution episodes with
the paper's barrier and damping (chattering between overlapping obstacles at 0.1 s steps), none
with these (docs/learning.md). ``"attractor"``: the same graph without learning."""

ARM_TUNED_ATTRACTOR = dict(gain=10.0, alpha=10.0, eta=10.0, w_u=100.0, w_l=100.0)
"""RMPflow's attractor at the planar arm's end effector, tuned on validation tasks (docs/learning.md):
a constant metric of 100, so the goal outweighs the joint-space damping and velocity cap
(the default's metric 1–10 leaves the end effector 0.16 m short on average), stiffness
``gain * alpha = 100`` and damping ``eta = 10``."""

PLANAR_ARM_GRAPHS: dict[str, dict] = {
    "paper": {},
    "residual": dict(goal_rmp="residual", goal_rmp_kwargs=dict(prior_kwargs=ARM_TUNED_ATTRACTOR)),
    "attractor": dict(goal_rmp="attractor", goal_rmp_kwargs=ARM_TUNED_ATTRACTOR),
}
"""``PlanarArmGraph`` arguments by name: the paper-style learned goal RMP at the end effector, a
learned residual on :data:`ARM_TUNED_ATTRACTOR`, or that attractor alone (barriers, damping and
velocity cap as in :class:`PlanarArmGraph`)."""


def make_leaf_rmps(
    goal_rmp: str, goal_rmp_kwargs: dict | None, barrier_kwargs: dict | None, damping_kwargs: dict | None, goal_dim: int
) -> tuple[nn.Module, CollisionBarrier, Damping]:
    """The goal RMP (``"learned"`` on ``[x, xd, g]`` of width ``goal_dim``, ``"residual"`` on an
    attractor, or ``"attractor"``), the barrier and the damping RMP of a reaching graph, from their
    keyword arguments."""
    if goal_rmp not in GOAL_RMPS:
        raise ValueError(f"goal_rmp must be one of {sorted(GOAL_RMPS)}, got {goal_rmp!r}")
    goal_rmp_kwargs = dict(goal_rmp_kwargs or {})
    if goal_rmp in ("learned", "residual"):
        goal_rmp_kwargs.setdefault("dim", goal_dim)
        goal_rmp_kwargs.setdefault("context_dim", goal_dim)
    return (
        GOAL_RMPS[goal_rmp](**goal_rmp_kwargs),
        CollisionBarrier(**(barrier_kwargs or {})),
        Damping(**(damping_kwargs or {})),
    )


class RMPGraph(nn.Module):
    """Observation ``(B, n_obs)`` -> normalised action ``(B, d)``, through an RMP² graph.

    Subclasses implement :meth:`build`, which turns a batch of observations into the root state
    and the per-sample task map and leaf RMPs; this class solves with :func:`sb3_rmp2.rmp2` and
    divides by ``action_scale`` (the env's acceleration per unit of action). Everything trainable
    (a learned RMP, a task-map parameter) is a submodule or parameter of the graph.

    The action is saturated with its direction kept: divided by ``max(1, |a|_inf / max_action)``,
    so with the default ``max_action = 1`` it lies in the action box ``[-1, 1]^d`` and SB3's and
    the env's per-axis clip change nothing. Why the direction: a barrier's push out of an obstacle
    is mostly along the obstacle's normal; clipped per axis, (100, -48) m/s² became (50, -48), a
    44° turn towards a neighbouring obstacle. With the hand-tuned attractor (gain 10) the per-axis
    clip let 3 of 500 out-of-distribution episodes collide, the saturation none (docs/policies.md).
    The saturation also keeps the enormous accelerations a barrier asks for close to or inside an
    obstacle (up to ~1e10) out of the Gaussian's mean, where in float32 they would swamp
    log-probability gradients and Fisher-vector products with round-off.

    :param observation_size: ``n_obs``, checked against the policy's observation space.
    :param action_size: ``d``, checked against the action space.
    :param action_scale: acceleration per unit of action.
    With ``compile=True`` the solve (everything after the input checks) runs through
    ``torch.compile`` with the ``"forward"`` backend (reverse mode cannot be compiled: it
    differentiates inside the forward pass). The first call of each grad mode compiles, which
    takes seconds (``compile_seconds`` records the first); if compiling fails, the graph warns
    once and runs eagerly from then on.

    **Precision.** With ``solve_in_float64=True`` (the default) the task map, the leaf RMPs'
    outputs, the pullback and the resolve run in float64 whatever the policy's dtype, and the
    action is returned in the observation's dtype; learned RMPs keep their own (float32) weights
    and run their networks in that dtype. Why: next to an obstacle the barrier metric reaches
    ``max_metric`` (1e10) while the goal and damping metrics are ~0.1–10, so in float32 the round-off
    of the pulled-back barrier (~1e10 × 6e-8) swamps every tangential term: float32 and float64
    actions disagreed in half of such states, and a robot within ~1e-5 of an obstacle's centre
    made the float32 solve singular (``python -m sb3_rmp2.bench.adversarial``, docs/policies.md).
    Observations larger than :attr:`max_observation` in magnitude are refused with a ValueError.

    :param backend: solver backend, see :data:`sb3_rmp2.BACKENDS`.
    :param max_action: largest action component after the saturation, in action units, ``>= 1``;
        ``None``: no saturation.
    :param compile: compile the solve (requires ``backend="forward"``).
    :param solve_in_float64: solve in float64 (see Precision); ``False``: in the observation's dtype.
    """

    max_observation: float = 1e6
    """Largest observation magnitude accepted: far beyond any workspace in metres or speed in m/s
    (the envs produce at most 50), and small enough that every intermediate of the graph (``z^4``,
    the learned RMP's float32 layers) stays finite."""

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        action_scale: float,
        backend: str = "reverse",
        max_action: float | None = 1.0,
        compile: bool = False,
        solve_in_float64: bool = True,
    ) -> None:
        super().__init__()
        self.solve_in_float64 = solve_in_float64
        if compile and backend != "forward":
            raise ValueError(f"compile=True needs backend='forward' (reverse mode cannot be compiled), got {backend!r}")
        self.compile = compile
        self.compile_seconds: float | None = None
        self._compiled = None
        if max_action is not None and max_action < 1:
            raise ValueError(f"max_action must be >= 1 (the action box) or None, got {max_action}")
        self.max_action = max_action
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {sorted(BACKENDS)}, got {backend!r}")
        if action_scale <= 0:
            raise ValueError(f"action_scale must be > 0, got {action_scale}")
        self.observation_size = observation_size
        self.action_size = action_size
        self.action_scale = action_scale
        self.backend = backend

    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        """``observation (B, n_obs) -> (q (B, d), qd (B, d), task_map, leaf_rmps)``."""
        raise NotImplementedError

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        if observation.dim() != 2 or observation.shape[1] != self.observation_size:
            raise ValueError(f"observation must have shape (B, {self.observation_size}), got {tuple(observation.shape)}")
        too_large = ~(observation.abs() <= self.max_observation)  # NaN compares False: caught here too
        if too_large.any():  # one reduction on the hot path; the rows are found only for the error
            non_finite = ~torch.isfinite(observation)
            if non_finite.any():
                rows = non_finite.any(dim=1).nonzero().flatten().tolist()
                raise ValueError(f"observation must be finite; rows {rows[:10]} hold NaN or inf")
            rows = too_large.any(dim=1).nonzero().flatten().tolist()
            raise ValueError(
                f"observation magnitudes must be <= max_observation={self.max_observation:g}; rows {rows[:10]} exceed it"
            )
        if self.compile:
            return self._compiled_solve(observation)
        return self.solve(observation)

    def solve(self, observation: torch.Tensor) -> torch.Tensor:
        """The action of checked observations, ``(B, n_obs) -> (B, d)``, in the observation's dtype."""
        dtype = observation.dtype
        if self.solve_in_float64:
            observation = observation.to(torch.float64)
        q, qd, task_map, leaf_rmps = self.build(observation)
        action = rmp2(task_map, leaf_rmps, q, qd, backend=self.backend) / self.action_scale
        if self.max_action is not None:  # direction-preserving saturation, see the class docstring
            action = action / (action.abs().amax(dim=1, keepdim=True) / self.max_action).clamp(min=1.0)
        return action.to(dtype)

    def _compiled_solve(self, observation: torch.Tensor) -> torch.Tensor:
        # Every call may compile (the first of each grad mode, a new shape, a recompile after a
        # guard fails), so every call is guarded: a failure warns once and runs eagerly from then on.
        if self._compiled is None:
            self._compiled = torch.compile(self.solve, dynamic=True)
        start = time.perf_counter()
        try:
            action = self._compiled(observation)
        except Exception as error:  # torch.compile can fail for want of a compiler toolchain, or on a new graph
            warnings.warn(f"torch.compile failed ({type(error).__name__}: {error}); running eagerly", stacklevel=3)
            self.compile = False
            self._compiled = None
            return self.solve(observation)
        if self.compile_seconds is None:
            self.compile_seconds = time.perf_counter() - start
        return action


class PointReachGraph(RMPGraph):
    """The paper's point-robot RMP² policy on a point-reach observation (Appendix D.1.1).

    A barrier RMP per obstacle slot (placeholders, radius <= 0, switched off), a goal RMP on the
    position (the learned one by default; ``goal_rmp="attractor"`` for the hand-specified RMPflow
    attractor, the no-learning baseline) and damping. Offsets come from the env's published
    :class:`envs.spec.PointReachSpec`.

    :param spec: the env's observation layout and action scale.
    :param goal_rmp: ``"learned"``, ``"residual"`` or ``"attractor"`` (see :data:`GOAL_RMPS`).
    :param goal_rmp_kwargs: arguments of :class:`LearnedGoalRMP` or :class:`GoalAttractor`.
    :param barrier_kwargs: arguments of :class:`CollisionBarrier`.
    :param damping_kwargs: arguments of :class:`Damping`.
    :param backend: solver backend.
    :param max_action: clamp of the action, see :class:`RMPGraph`.
    :param compile: compile the solve, see :class:`RMPGraph`.
    :param barrier_layout: one leaf for all obstacles or one each, see :func:`point_robot_graph`.
    :param solve_in_float64: see :class:`RMPGraph`.
    """

    def __init__(
        self,
        spec: PointReachSpec = DEFAULT_SPEC,
        goal_rmp: str = "learned",
        goal_rmp_kwargs: dict | None = None,
        barrier_kwargs: dict | None = None,
        damping_kwargs: dict | None = None,
        backend: str = "reverse",
        max_action: float | None = 1.0,
        compile: bool = False,
        barrier_layout: str = "joint",
        solve_in_float64: bool = True,
    ) -> None:
        super().__init__(spec.size, spec.dim, spec.action_scale, backend, max_action, compile, solve_in_float64)
        if barrier_layout not in BARRIER_LAYOUTS:
            raise ValueError(f"barrier_layout must be one of {BARRIER_LAYOUTS}, got {barrier_layout!r}")
        self.barrier_layout = barrier_layout
        self.spec = spec
        self.goal_rmp, self.barrier, self.damping = make_leaf_rmps(
            goal_rmp, goal_rmp_kwargs, barrier_kwargs, damping_kwargs, goal_dim=spec.dim
        )

    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        spec = self.spec
        radii = spec.obstacle_radii(observation)
        task_map, leaves = point_robot_graph(
            self.goal_rmp,
            observation[:, spec.goal],
            spec.obstacle_centers(observation),
            radii,
            radii > 0,
            self.barrier,
            self.damping,
            self.barrier_layout,
        )
        return observation[:, spec.position], observation[:, spec.velocity], task_map, leaves


def planar_arm_graph(
    goal_rmp: Callable,
    link_lengths: torch.Tensor,
    goal: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    active: torch.Tensor,
    barrier: CollisionBarrier,
    damping: Damping,
    fractions: torch.Tensor,
    velocity_cap: VelocityCap | None = None,
    barrier_margin: float = 0.0,
) -> tuple[TaskMap, list[LeafRMP]]:
    """Task map and leaf RMPs of a planar N-link arm reaching among circular obstacles.

    The task map is a DAG: the forward kinematics are computed once and shared by the
    end-effector leaf and every control point. Leaves: the goal RMP on the end effector, one
    barrier leaf on the distances of all ``N * P`` control points to all ``K`` obstacles (each
    obstacle grown by ``barrier_margin``), damping in joint space, and optionally a velocity cap
    in joint space.

    :param link_lengths: ``(N,)``. :param goal: ``(B, 2)``. :param centers: ``(B, K, 2)``.
    :param radii: ``(B, K)``. :param active: ``(B, K)`` bool.
    :param fractions: ``(P,)`` control-point positions along each link.
    :param velocity_cap: a joint-space leaf such as :class:`VelocityCap`, or ``None``.
    :param barrier_margin: added to every radius the barriers see, see :func:`control_point_margin`.
    """
    point_active = active.unsqueeze(1).expand(-1, len(link_lengths) * len(fractions), -1).reshape(active.shape[0], -1)
    grown = radii + barrier_margin

    def task_map(q: torch.Tensor) -> list[torch.Tensor]:
        joints = planar_arm_joint_positions(q, link_lengths)
        points = planar_arm_link_points(joints, fractions)
        distances = distance_to_circles(points, centers, grown)  # (B, N * P, K)
        outputs = [joints[:, -1], distances.reshape(q.shape[0], -1), q]
        return outputs if velocity_cap is None else [*outputs, q]

    leaves = [goal_leaf(goal_rmp, goal), MaskedRMP(barrier, point_active), damping]
    return task_map, leaves if velocity_cap is None else [*leaves, velocity_cap]


def control_point_margin(fractions: tuple[float, ...], link_length: float) -> float:
    """Half the largest gap between neighbouring control points on a link, in metres.

    Every point of a link lies within this distance of a control point or of the link's start
    joint (the previous link's end point, or the fixed base), so control points kept
    ``margin`` outside an obstacle keep the whole link segment out of it: the barrier sees radii
    grown by this margin. ``fractions`` must include 1 (the joint ending the link).
    """
    stops = sorted({0.0, *fractions})
    if stops[-1] != 1.0 or stops[0] < 0.0:
        raise ValueError(f"fractions must lie in [0, 1] and include 1.0 (the link's end), got {fractions}")
    return 0.5 * link_length * max(b - a for a, b in itertools.pairwise(stops))


class PlanarArmGraph(RMPGraph):
    """RMP² policy of the planar arm (``sb3_rmp2/PlanarArmReach-v0``): the same policy class, another graph.

    Leaves (:func:`planar_arm_graph`): the goal RMP at the end effector (learned by default), a
    barrier on the distance of every control point to every obstacle (radii grown by
    :func:`control_point_margin`, so the barrier protects the whole link, not only its control
    points), damping and a :class:`VelocityCap` at the env's joint speed limit in joint space.

    :param spec: the env's :class:`envs.planar_arm.PlanarArmSpec`.
    :param fractions: control points along each link (0 = its joint, 1 = its end; must include 1).
    :param goal_rmp: ``"learned"``, ``"residual"`` or ``"attractor"`` (see :data:`GOAL_RMPS`).
    :param goal_rmp_kwargs: arguments of the goal RMP.
    :param barrier_kwargs: arguments of :class:`CollisionBarrier`.
    :param damping_kwargs: arguments of :class:`Damping`.
    :param barrier_margin: added to the radii the barriers see; ``None``: :func:`control_point_margin`.
    :param velocity_cap: include the :class:`VelocityCap` leaf.
    :param velocity_cap_kwargs: its arguments (``max_speed`` defaults to the spec's ``max_joint_speed``).
    :param backend: solver backend. :param max_action: see :class:`RMPGraph`.
    :param solve_in_float64: see :class:`RMPGraph`.
    """

    def __init__(
        self,
        spec: PlanarArmSpec | None = None,
        fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0),
        goal_rmp: str = "learned",
        goal_rmp_kwargs: dict | None = None,
        barrier_kwargs: dict | None = None,
        damping_kwargs: dict | None = None,
        barrier_margin: float | None = None,
        velocity_cap: bool = True,
        velocity_cap_kwargs: dict | None = None,
        backend: str = "reverse",
        max_action: float | None = 1.0,
        solve_in_float64: bool = True,
    ) -> None:
        spec = PlanarArmSpec() if spec is None else spec
        super().__init__(spec.size, spec.n_links, spec.action_scale, backend, max_action, solve_in_float64=solve_in_float64)
        self.spec = spec
        self.goal_rmp, self.barrier, self.damping = make_leaf_rmps(
            goal_rmp, goal_rmp_kwargs, barrier_kwargs, damping_kwargs, goal_dim=2
        )
        if barrier_margin is not None and barrier_margin < 0:
            raise ValueError(f"barrier_margin must be >= 0 or None, got {barrier_margin}")
        margin = control_point_margin(tuple(fractions), spec.link_length)
        self.barrier_margin = margin if barrier_margin is None else barrier_margin
        self.velocity_cap = None
        if velocity_cap:
            self.velocity_cap = VelocityCap(**{"max_speed": spec.max_joint_speed, **(velocity_cap_kwargs or {})})
        # Buffers (not saved): they follow the policy's .to(device / dtype), built once, not per call.
        self.register_buffer("link_lengths", torch.full((spec.n_links,), spec.link_length), persistent=False)
        self.register_buffer("fractions", torch.tensor(tuple(fractions)), persistent=False)

    def build(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, TaskMap, list[LeafRMP]]:
        spec = self.spec
        radii = spec.obstacle_radii(observation)
        task_map, leaves = planar_arm_graph(
            self.goal_rmp,
            self.link_lengths.to(observation.dtype),
            observation[:, spec.goal],
            spec.obstacle_centers(observation),
            radii,
            radii > 0,
            self.barrier,
            self.damping,
            self.fractions.to(observation.dtype),
            self.velocity_cap,
            self.barrier_margin,
        )
        return observation[:, spec.joint_angles], observation[:, spec.joint_velocities], task_map, leaves
