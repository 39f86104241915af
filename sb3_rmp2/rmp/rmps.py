"""Leaf RMPs in natural form: ``forward(x (B, m), xd (B, m)) -> (M (B, m, m), f (B, m))``.

Hand-specified: :class:`CollisionBarrier` (paper Appendix D.1.1), :class:`Damping`,
:class:`VelocityCap`, :class:`GoalAttractor` (RMPflow, Cheng et al. 2018). Learned: :class:`LearnedGoalRMP`
(Appendix D.1.1), :class:`ResidualGoalRMP` (a learned correction of the attractor) and
:class:`ObstacleAwareResidualGoalRMP` (the same, reading the obstacles). :class:`MaskedRMP`
switches a leaf off per sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from sb3_rmp2.rmp.contract import LeafRMP
from sb3_rmp2.rmp.detour import detour_goal
from sb3_rmp2.rmp.taskmaps import distance_to_circles

__all__ = [
    "CollisionBarrier",
    "Damping",
    "GoalAttractor",
    "LearnedGoalRMP",
    "MaskedRMP",
    "ObstacleAwareResidualGoalRMP",
    "ResidualGoalRMP",
    "RowBarrier",
    "VelocityCap",
    "diagonal_metric",
    "goal_attractor_rmp",
]


def diagonal_metric(values: torch.Tensor) -> torch.Tensor:
    """``(B, m)`` metric values on independent coordinates -> diagonal metric ``(B, m, m)``."""
    return torch.diag_embed(values)


class CollisionBarrier(nn.Module):
    """Barrier-type collision avoidance RMP on distances ``z = ||x - o|| - r`` (paper Appendix D.1.1).

    Each coordinate of ``z (B, m)`` is an independent distance, so the metric is diagonal::

        m(zd) = epsilon + 2 min(0, zd) zd
        M = m / z^4
        a = 4 alpha / (z^2 m) + 2 (epsilon + min(0, zd) zd) zd^2 / (m z)

    The metric grows without bound as ``z -> 0`` while the robot approaches (``zd < 0``), which
    is what keeps the combined policy out of the obstacle. Numerical guards, all documented
    constants: ``z`` is clamped to ``>= min_distance`` (so ``z <= 0``, inside the obstacle, gives
    the strongest push out, never NaN), ``zd`` to ``[-max_speed, max_speed]``, and the outputs to
    ``M <= max_metric`` and ``|a| <= max_acceleration``.

    With ``lookahead = h > 0`` the formulas read the clearance left after ``h`` seconds at the
    current approach speed, ``z + h min(0, zd)``, instead of ``z``: the barrier acts as if the
    obstacle were that much nearer. In a discrete-time env (explicit Euler, ``x' = x + xd dt``) an
    action changes the position only one step later, so a robot at 11 m/s with a 0.1 s step is
    past a continuous-time barrier before it brakes (docs/learning.md); ``h = dt`` brakes a step
    earlier. ``h = 0`` (the default) is the paper's barrier, to the last bit.

    The paper's barrier has no damping: its curvature term ``2 (...) zd^2 / (m z)`` pushes away
    also while the robot leaves (``zd > 0``), and the leaving flow conserves ``epsilon zd^2 / z^4``,
    so ``zd`` grows as ``z^2`` until the other RMPs' metrics take over (about 1 m from the obstacle
    with the paper's damping metric 0.1). A robot that leaves a narrow gap slowly is launched at
    15-20 m/s (docs/learning.md). With ``coast_when_leaving=True`` that term reads ``min(0, zd)^2``
    instead of ``zd^2``: approaching is unchanged, and a leaving robot coasts. ``False`` (the
    default) is the paper's barrier.

    With ``length_scale = s`` the formulas read distances in units of ``s`` metres: the barrier is
    the RMP above on ``z / s``, pulled back to ``z`` (metric ``M(z / s, zd / s) / s^2``, force
    ``f(z / s, zd / s) / s``; the guards, ``lookahead`` included, act on the scaled distance). It
    is the paper's barrier for a world ``1 / s`` times bigger. Why: the paper sized it for the point
    robot's 1 m obstacles, where its metric ``0.2 / z^4`` is 0.2 at 1 m; on the planar arm's
    5–10 cm obstacles it is 2,000 at 10 cm, twenty times the end effector's, so a link 10–15 cm
    from an obstacle outweighs the goal (docs/learning.md, section 8). ``s = 1`` (the default) is
    the paper's barrier, to the last bit.

    :param epsilon: metric floor (paper: 0.2).
    :param alpha: potential gain (paper: 1e-5, which gives the ``4e-5`` of the formula).
    :param min_distance: smallest distance used in the formulas.
    :param max_speed: largest approach or leave speed used in the formulas.
    :param max_metric: clip value of ``M``.
    :param max_acceleration: clip value of ``|a|``.
    :param lookahead: seconds of approach at the current speed the barrier anticipates (>= 0).
    :param coast_when_leaving: drop the curvature term's push while the robot leaves the obstacle.
    :param length_scale: metres per unit of distance in the formulas (> 0).
    """

    def __init__(
        self,
        epsilon: float = 0.2,
        alpha: float = 1e-5,
        min_distance: float = 1e-3,
        max_speed: float = 1e3,
        max_metric: float = 1e10,
        max_acceleration: float = 1e10,
        lookahead: float = 0.0,
        coast_when_leaving: bool = False,
        length_scale: float = 1.0,
    ) -> None:
        super().__init__()
        if epsilon <= 0 or alpha < 0 or min_distance <= 0 or max_speed <= 0 or not lookahead >= 0:
            raise ValueError(
                "CollisionBarrier needs epsilon > 0, alpha >= 0, min_distance > 0, max_speed > 0 and lookahead >= 0, got "
                f"epsilon={epsilon}, alpha={alpha}, min_distance={min_distance}, max_speed={max_speed}, lookahead={lookahead}"
            )
        if not (isinstance(length_scale, (int, float)) and math.isfinite(length_scale) and length_scale > 0):
            raise ValueError(f"CollisionBarrier needs length_scale > 0 (metres), got {length_scale!r}")
        self.length_scale = float(length_scale)
        self.lookahead = lookahead
        self.coast_when_leaving = coast_when_leaving
        self.epsilon = epsilon
        self.alpha = alpha
        self.min_distance = min_distance
        self.max_speed = max_speed
        self.max_metric = max_metric
        self.max_acceleration = max_acceleration

    def forward(self, z: torch.Tensor, zd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:param z: distances ``(B, m)``. :param zd: their rates ``(B, m)``. :return: ``M (B, m, m)``, ``f (B, m)``."""
        metric, force = self.diagonal_rmp(z, zd)
        return diagonal_metric(metric), force

    def diagonal_rmp(self, z: torch.Tensor, zd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`forward` with the metric as its diagonal ``(B, m)`` (what the solver calls)."""
        scale = self.length_scale
        if scale != 1.0:  # the paper's barrier takes the unscaled path, bit for bit
            metric, force = self._unit_rmp(z / scale, zd / scale, self.lookahead)
            return metric / scale**2, force / scale
        return self._unit_rmp(z, zd, self.lookahead)

    def per_row(self, length_scale: torch.Tensor, lookahead: torch.Tensor) -> RowBarrier:
        """This barrier with its ``length_scale`` and ``lookahead`` set per row (each ``(B, 1)``),
        its other settings kept: one leaf for a batch whose rows run differently tuned barriers."""
        return RowBarrier(self, length_scale, lookahead)

    def _unit_rmp(
        self, z: torch.Tensor, zd: torch.Tensor, lookahead: float | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The formulas of the class docstring on distances in their own units (``lookahead``: a
        float, or ``(B, 1)`` per row)."""
        speed = zd.clamp(-self.max_speed, self.max_speed)
        approach = speed.clamp(max=0.0)  # min(0, zd)
        anticipates = isinstance(lookahead, torch.Tensor) or lookahead
        distance = (z + lookahead * approach if anticipates else z).clamp(min=self.min_distance)
        gain = self.epsilon + approach * speed  # epsilon + min(0, zd) zd
        metric_gain = self.epsilon + 2.0 * approach * speed  # >= epsilon > 0
        metric = (metric_gain / distance**4).clamp(max=self.max_metric)
        rate = approach if self.coast_when_leaving else speed  # the curvature term's; coasting: no push while leaving
        acceleration = 4.0 * self.alpha / (distance**2 * metric_gain) + 2.0 * gain * rate**2 / (metric_gain * distance)
        acceleration = acceleration.clamp(-self.max_acceleration, self.max_acceleration)
        return metric, metric * acceleration


class RowBarrier:
    """A :class:`CollisionBarrier` whose ``length_scale`` and ``lookahead`` are set per row, ``(B, 1)``
    each (:meth:`CollisionBarrier.per_row`): a row gets what the barrier with its row's settings gives,
    to round-off, so a batch of tasks that run differently tuned barriers takes one solve."""

    def __init__(self, barrier: CollisionBarrier, length_scale: torch.Tensor, lookahead: torch.Tensor) -> None:
        if length_scale.dim() != 2 or length_scale.shape[1] != 1 or lookahead.shape != length_scale.shape:
            raise ValueError(
                "RowBarrier needs length_scale and lookahead of shape (B, 1), got "
                f"{tuple(length_scale.shape)} and {tuple(lookahead.shape)}"
            )
        self.barrier, self.length_scale, self.lookahead = barrier, length_scale, lookahead

    def __call__(self, z: torch.Tensor, zd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:param z: distances ``(B, m)``. :param zd: ``(B, m)``. :return: ``M (B, m, m)``, ``f (B, m)``."""
        metric, force = self.diagonal_rmp(z, zd)
        return diagonal_metric(metric), force

    def diagonal_rmp(self, z: torch.Tensor, zd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`CollisionBarrier.diagonal_rmp` with each row's settings."""
        scale = self.length_scale.to(z.dtype)
        metric, force = self.barrier._unit_rmp(z / scale, zd / scale, self.lookahead.to(z.dtype))
        return metric / scale**2, force / scale


class Damping(nn.Module):
    """Damping RMP ``M = mass I``, ``a = -gain xd`` (paper Appendix D.1.1: mass 0.1, gain 1).

    It keeps the root metric positive definite, so the resolve step is well conditioned.
    """

    def __init__(self, mass: float = 0.1, gain: float = 1.0) -> None:
        super().__init__()
        if mass < 0:
            raise ValueError(f"mass must be >= 0, got {mass}")
        self.mass = mass
        self.gain = gain

    def forward(self, x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:param x: ``(B, m)``. :param xd: ``(B, m)``. :return: ``M (B, m, m)``, ``f (B, m)``."""
        metric = self.mass * torch.eye(x.shape[1], dtype=x.dtype, device=x.device).expand(x.shape[0], -1, -1)
        return metric, -self.mass * self.gain * xd

    def diagonal_rmp(self, x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`forward` with the metric as its diagonal ``(B, m)`` (what the solver calls)."""
        return torch.full_like(xd, self.mass), -self.mass * self.gain * xd


class VelocityCap(nn.Module):
    """Brakes coordinates that move faster than ``soft_speed``, before they hit a hard speed limit.

    Per coordinate, with the excess ``e = max(0, |xd| - soft_speed)`` and ``s = e / (max_speed -
    soft_speed)``::

        M = diag(mass s^2)        a = -gain sign(xd) e        (e clamped at 10 (max_speed - soft_speed))

    Below ``soft_speed`` the metric is 0, so the RMP has no say in slow motions (a constant metric
    would act as extra inertia on every motion); it grows to ``mass`` at ``max_speed`` and on
    beyond, so at the limit it outweighs goal RMPs that would push further. For the planar arm it
    sits in joint space next to :class:`Damping`: the env clips joint speeds at 1 rad/s, and
    without this leaf the policy asks for accelerations the clip then discards, among them the
    ones a barrier needs to turn the arm away from an obstacle. The default ``mass`` of 100 is
    measured (docs/policies.md, ``python -m sb3_rmp2.bench.arm_safety``): deterministic arm
    policies with random learned weights collided in 70 of 2000 episodes without the leaf, 32 with
    ``mass=1``, 15 with 10, none with 100.

    :param max_speed: the hard limit (the arm env's ``max_joint_speed``).
    :param soft_speed: where braking starts, ``0 <= soft_speed < max_speed``.
    :param mass: metric at ``max_speed``.
    :param gain: deceleration per unit of excess speed.
    """

    def __init__(self, max_speed: float = 1.0, soft_speed: float = 0.7, mass: float = 100.0, gain: float = 10.0) -> None:
        super().__init__()
        if not 0 <= soft_speed < max_speed or mass < 0 or gain < 0:
            raise ValueError(
                "VelocityCap needs 0 <= soft_speed < max_speed, mass >= 0 and gain >= 0, got "
                f"max_speed={max_speed}, soft_speed={soft_speed}, mass={mass}, gain={gain}"
            )
        self.max_speed, self.soft_speed, self.mass, self.gain = max_speed, soft_speed, mass, gain
        # Derived once here: arithmetic on these floats inside forward made torch.compile's guards
        # fail on the frame that created them (torch 2.13, "Guard failed on the same frame").
        self.band = max_speed - soft_speed
        self.max_excess = 10.0 * self.band  # 10 bands: far past any real limit, and M, f stay finite

    def forward(self, x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:param x: ``(B, m)`` (unused). :param xd: ``(B, m)``. :return: ``M (B, m, m)``, ``f (B, m)``."""
        weight, force = self.diagonal_rmp(x, xd)
        return diagonal_metric(weight), force

    def diagonal_rmp(self, x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`forward` with the metric as its diagonal ``(B, m)`` (what the solver calls)."""
        excess = (xd.abs() - self.soft_speed).clamp(min=0.0, max=self.max_excess)
        weight = self.mass * (excess / self.band) ** 2
        return weight, -weight * self.gain * torch.sign(xd) * excess


Setting = float | torch.Tensor  # a float, or (B, 1): one value per row


def goal_attractor_rmp(
    x: torch.Tensor, xd: torch.Tensor, w_u: Setting, w_l: Setting, sigma: Setting, alpha: Setting, eta: Setting, gain: Setting
) -> tuple[torch.Tensor, torch.Tensor]:
    """:class:`GoalAttractor`'s formulas on the offset ``x (B, m)`` and ``xd (B, m)``; each setting a
    float or ``(B, 1)``, so one call serves rows tuned differently. :return: ``M (B, m, m)``, ``f (B, m)``."""
    squared_norm = (x * x).sum(dim=1, keepdim=True)
    tiny = torch.finfo(x.dtype).tiny
    norm = squared_norm.clamp(min=tiny).sqrt()
    beta = torch.exp(-squared_norm / (2.0 * sigma**2))
    weight = (w_u - w_l) * beta + w_l
    # tanh(alpha n) / n -> alpha as n -> 0: the pull is smooth through the goal.
    pull = gain * weight * torch.tanh(alpha * norm) / norm * x
    weight_gradient = -beta * (w_u - w_l) / sigma**2 * x
    curvature = (xd * weight_gradient).sum(dim=1, keepdim=True) * xd - 0.5 * (xd * xd).sum(
        dim=1, keepdim=True
    ) * weight_gradient
    metric = weight.unsqueeze(-1) * torch.eye(x.shape[1], dtype=x.dtype, device=x.device)
    return metric, -pull - eta * weight * xd - curvature


class GoalAttractor(nn.Module):
    """RMPflow's goal attractor (Cheng et al. 2018, Sec. 5.1) on the goal offset ``x = y - g``.

    ``M = w(x) I`` with ``w = (w_u - w_l) exp(-|x|^2 / (2 sigma^2)) + w_l``, heavier near the goal;
    ``f = -gain w tanh(alpha |x|) x / |x| - eta w xd - xi``, a soft-normalised pull, damping, and
    the curvature term ``xi = (xd . grad w) xd - |xd|^2 grad w / 2`` of the position-dependent metric.
    """

    def __init__(
        self,
        w_u: float = 10.0,
        w_l: float = 1.0,
        sigma: float = 1.0,
        alpha: float = 1.0,
        eta: float = 2.0,
        gain: float = 1.0,
    ) -> None:
        super().__init__()
        if not (w_u >= w_l > 0 and sigma > 0 and alpha > 0):
            raise ValueError(
                f"GoalAttractor needs w_u >= w_l > 0, sigma > 0, alpha > 0, got w_u={w_u}, w_l={w_l}, "
                f"sigma={sigma}, alpha={alpha}"
            )
        self.w_u, self.w_l, self.sigma, self.alpha, self.eta, self.gain = w_u, w_l, sigma, alpha, eta, gain

    def forward(self, x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:param x: goal offset ``(B, m)``. :param xd: ``(B, m)``. :return: ``M (B, m, m)``, ``f (B, m)``."""
        return goal_attractor_rmp(x, xd, self.w_u, self.w_l, self.sigma, self.alpha, self.eta, self.gain)

    def bind(self, goal: torch.Tensor) -> LeafRMP:
        """The leaf RMP on the position ``y`` for goals ``(B, m)``: this attractor on ``y - g``
        (the offset's Jacobian is the identity, so the same leaf on ``y``)."""
        return lambda y, yd: self(y - goal, yd)

    def target(
        self,
        x: torch.Tensor,
        goal: torch.Tensor,
        centers: torch.Tensor,
        radii: torch.Tensor,
        active: torch.Tensor,
        xd: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Where it pulls from ``x (B, m)`` moving at ``xd`` among obstacles (``centers (B, K, m)``,
        ``radii``, ``active (B, K)``): the goal ``(B, m)`` itself (a :class:`DetourAttractor` moves it)."""
        return goal


class DetourAttractor(GoalAttractor):
    """RMPflow's :class:`GoalAttractor` pulling towards :func:`~sb3_rmp2.rmp.detour.detour_goal`
    instead of the goal: where obstacles nearer than the goal hide it, towards the edge of what
    they hide on the side the robot is moving to, so a robot is led around a pocket between two
    obstacles instead of into it.

    Bound to a scene (:meth:`bind_scene`) it detours; bound to a goal alone (:meth:`bind`) it is
    the plain attractor. The metric is the attractor's (``w I``, positive definite); the barriers
    are unchanged.

    :param margin: clearance (m) added to every obstacle's radius when the edge is found.
    :param kwargs: arguments of :class:`GoalAttractor`.
    """

    def __init__(self, margin: float = 0.15, **kwargs) -> None:
        if not margin >= 0:
            raise ValueError(f"margin must be a clearance >= 0 (m), got {margin!r}")
        super().__init__(**kwargs)
        self.margin = margin

    def target(self, x, goal, centers, radii, active, xd=None) -> torch.Tensor:
        """Where it pulls ``(B, 2)`` from ``x`` moving at ``xd``: :func:`~sb3_rmp2.rmp.detour.detour_goal`."""
        return detour_goal(x, goal, centers, radii, active, self.margin, xd)

    def bind_scene(self, goal: torch.Tensor, centers: torch.Tensor, radii: torch.Tensor, active: torch.Tensor) -> LeafRMP:
        """The leaf RMP on the position for goals ``(B, 2)`` among obstacles (``centers (B, K, 2)``,
        ``radii``, ``active (B, K)``)."""
        return lambda x, xd: self(x - self.target(x, goal, centers, radii, active, xd), xd)


def _mlp(in_features: int, hidden_sizes: Sequence[int], out_features: int, activation: type[nn.Module]) -> nn.Sequential:
    layers: list[nn.Module] = []
    width = in_features
    for size in hidden_sizes:
        layers += [nn.Linear(width, size), activation()]
        width = size
    layers.append(nn.Linear(width, out_features))
    return nn.Sequential(*layers)


LEARNED_GOAL_INPUTS = ("position_and_goal", "offset")
LEARNED_GOAL_INITS = ("torch", "glorot")


class LearnedGoalRMP(nn.Module):
    """The learned goal-reaching RMP of the paper (Appendix D.1.1), and the knobs that make it learn.

    A metric net and an acceleration net, each an MLP (paper: 2 hidden layers of 32, elu). The
    metric net's output passes ``tanh`` and is reshaped to ``A (m, m)``;
    ``M = (A + c I)(A + c I)^T`` with ``c = metric_offset`` is positive semi-definite with
    eigenvalues ``<= (m + c)^2`` whatever the weights, which is what lets a barrier RMP dominate
    it near an obstacle. ``f = M a``.

    With the paper's settings (``inputs="position_and_goal"``, ``metric_offset=0``,
    ``output_scale=1``) the nets read ``[x, xd, g]`` and start with ``M`` of eigenvalues ~0.01–0.3,
    the size of the damping RMP's 0.1: the goal acceleration is damped away and learning crawls
    (docs/learning.md). ``inputs="offset"`` reads ``[x - g, xd]`` (a goal RMP that does not depend
    on where the goal is, only on how far it is), ``metric_offset=1`` starts ``M`` near ``I``, ten
    times the damping, and ``output_scale`` scales the initial weights of both output layers (the
    official code's 0.1).

    Deviation from the paper, on by default: the acceleration is soft-bounded,
    ``a = max_acceleration * tanh(a_raw / max_acceleration)``, so the goal force ``|f|`` is bounded
    whatever the weights (the paper's linear output: ``max_acceleration=None``).

    :param dim: task-space dimension ``m``.
    :param context_dim: dimension of the goal ``g`` passed to :meth:`forward`.
    :param hidden_sizes: hidden layer widths of both nets.
    :param activation: activation class of the hidden layers.
    :param max_acceleration: soft bound of the acceleration, or ``None``.
    :param inputs: ``"position_and_goal"`` (the paper's ``[x, xd, g]``) or ``"offset"`` (``[x - g, xd]``).
    :param metric_offset: ``c`` of the metric, ``>= 0``.
    :param output_scale: multiplies the initial weights and biases of both output layers, ``>= 0``.
    :param zero_at_goal: with ``inputs="offset"``, subtract the acceleration net's output at
        ``x = g, xd = 0``, so the goal at rest is an equilibrium whatever the weights.
    :param init: ``"torch"`` (PyTorch's default initialisation) or ``"glorot"`` (Glorot-uniform
        weights and zero biases, the TensorFlow default the paper's code used).
    :param extra_features: width of the per-sample features a subclass appends to the inputs
        (``extra`` of :meth:`metric_and_acceleration`; the obstacles of
        :class:`ObstacleAwareResidualGoalRMP`).
    """

    def __init__(
        self,
        dim: int = 2,
        context_dim: int = 2,
        hidden_sizes: Sequence[int] = (32, 32),
        activation: type[nn.Module] = nn.ELU,
        max_acceleration: float | None = 10.0,
        inputs: str = "position_and_goal",
        metric_offset: float = 0.0,
        output_scale: float = 1.0,
        zero_at_goal: bool = False,
        init: str = "torch",
        extra_features: int = 0,
    ) -> None:
        super().__init__()
        if dim < 1 or context_dim < 0:
            raise ValueError(f"dim must be >= 1 and context_dim >= 0, got dim={dim}, context_dim={context_dim}")
        if max_acceleration is not None and max_acceleration <= 0:
            raise ValueError(f"max_acceleration must be > 0 or None, got {max_acceleration}")
        if inputs not in LEARNED_GOAL_INPUTS:
            raise ValueError(f"inputs must be one of {LEARNED_GOAL_INPUTS}, got {inputs!r}")
        if inputs == "offset" and context_dim != dim:
            raise ValueError(f"inputs='offset' needs a goal of the task space's width {dim}, got context_dim={context_dim}")
        if zero_at_goal and inputs != "offset":
            raise ValueError("zero_at_goal=True needs inputs='offset' (the goal at rest is x - g = 0, xd = 0)")
        if init not in LEARNED_GOAL_INITS:
            raise ValueError(f"init must be one of {LEARNED_GOAL_INITS}, got {init!r}")
        if metric_offset < 0 or output_scale < 0:
            raise ValueError(f"metric_offset and output_scale must be >= 0, got {metric_offset} and {output_scale}")
        if extra_features < 0:
            raise ValueError(f"extra_features must be >= 0, got {extra_features}")
        self.dim = dim
        self.context_dim = context_dim
        self.max_acceleration = max_acceleration
        self.inputs = inputs
        self.metric_offset = metric_offset
        self.zero_at_goal = zero_at_goal
        self.extra_features = extra_features
        in_features = 2 * dim + (context_dim if inputs == "position_and_goal" else 0) + extra_features
        self.metric_net = _mlp(in_features, hidden_sizes, dim * dim, activation)
        self.acceleration_net = _mlp(in_features, hidden_sizes, dim, activation)
        with torch.no_grad():
            for net in (self.metric_net, self.acceleration_net):
                if init == "glorot":
                    for layer in net:
                        if isinstance(layer, nn.Linear):
                            nn.init.xavier_uniform_(layer.weight)
                            nn.init.zeros_(layer.bias)
                net[-1].weight.mul_(output_scale)
                net[-1].bias.mul_(output_scale)

    def forward(
        self, x: torch.Tensor, xd: torch.Tensor, goal: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:param x: ``(B, m)``. :param xd: ``(B, m)``. :param goal: ``(B, context_dim)``.

        :return: ``M (B, m, m)``, ``f (B, m)``.
        """
        metric, acceleration = self.metric_and_acceleration(x, xd, goal)
        return metric, torch.einsum("bmn,bn->bm", metric, acceleration)

    def bind(self, goal: torch.Tensor) -> LeafRMP:
        """The leaf RMP on the position ``x`` for goals ``(B, context_dim)``: the paper's inputs."""
        return lambda x, xd: self(x, xd, goal)

    def metric_and_acceleration(
        self, x: torch.Tensor, xd: torch.Tensor, goal: torch.Tensor | None = None, extra: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The RMP in canonical form: ``M (B, m, m)`` and the acceleration ``a (B, m)``;
        ``extra (B, extra_features)`` is appended to the nets' inputs (``None``: zeros, which for
        :class:`ObstacleAwareResidualGoalRMP` means no obstacles)."""
        if self.inputs == "offset":
            if goal is None or goal.shape != x.shape:
                raise ValueError(f"LearnedGoalRMP(inputs='offset') needs a goal of x's shape {tuple(x.shape)}")
            parts = [x - goal, xd]
        else:
            parts = [x, xd] if goal is None else [x, xd, goal]
        if self.extra_features:
            if extra is None:
                extra = torch.zeros(x.shape[0], self.extra_features, dtype=x.dtype, device=x.device)
            if extra.shape != (x.shape[0], self.extra_features):
                raise ValueError(f"extra must have shape ({x.shape[0]}, {self.extra_features}), got {tuple(extra.shape)}")
            parts.append(extra)
        features = torch.cat(parts, dim=1)
        expected = 2 * self.dim + (self.context_dim if self.inputs == "position_and_goal" else 0) + self.extra_features
        if features.shape[1] != expected:
            raise ValueError(
                f"LearnedGoalRMP expects x, xd of width {self.dim} and goal of width {self.context_dim}, "
                f"got inputs of total width {features.shape[1]}"
            )
        # The networks run in their weights' dtype (float32 under SB3) even when the solver works
        # in float64 (RMPGraph.solve_in_float64); M and f come back in the inputs' dtype.
        features = features.to(self.metric_net[0].weight.dtype)
        factor = torch.tanh(self.metric_net(features)).view(-1, self.dim, self.dim).to(x.dtype)
        if self.metric_offset:
            factor = factor + self.metric_offset * torch.eye(self.dim, dtype=x.dtype, device=x.device)
        metric = factor @ factor.transpose(1, 2)
        acceleration = self.acceleration_net(features)
        if self.zero_at_goal:
            acceleration = acceleration - self.acceleration_net(torch.zeros_like(features[:1]))
        acceleration = acceleration.to(x.dtype)
        if self.max_acceleration is not None:
            acceleration = self.max_acceleration * torch.tanh(acceleration / self.max_acceleration)
        return metric, acceleration


class ResidualGoalRMP(LearnedGoalRMP):
    """A learned goal RMP that starts as a hand-specified one and corrects it: RMPflow's
    :class:`GoalAttractor` on ``x - g`` (the prior, ``M_p``, ``a_p``) plus a learned metric ``M_l``
    and a learned residual acceleration ``a_l`` (the nets of :class:`LearnedGoalRMP`)::

        M = M_p + s M_l,    a = a_p + s a_l,    f = M a

    With the default ``output_scale=0.1`` the learned outputs start near zero, so the policy starts
    at the prior; the residual acceleration acts with the prior's full weight from the first
    iteration (its policy gradient is not damped by a small learned metric, as it is when the
    learned RMP is a separate leaf beside the prior), and ``a_l`` up to ``max_acceleration`` per
    axis can cancel the prior's damping. The metric stays bounded (the prior's ``w_u`` plus
    ``(m + c)^2``), so the barriers still dominate it near obstacles.

    ``s = 1`` unless ``yield_within`` is set: then, bound to a scene (:meth:`bind_scene`), the
    learned part yields to the prior near obstacles, ``s = smoothstep(z / yield_within)`` for the
    clearance ``z`` of the goal leaf's point (the point robot; an arm's end effector) to the
    nearest obstacle surface (0 at the surface, 1 from ``yield_within`` metres on). A residual
    trained among the training tasks' obstacles learns to press on towards the goal; against the
    larger obstacles out of distribution that held the robot on their surface, where the prior
    slides around them (docs/learning.md, section 4).

    With ``detour_margin`` set the prior is a :class:`DetourAttractor`: bound to a scene it pulls
    past the obstacles that hide the goal (the learned nets still read the offset to the goal
    itself).

    :param prior_kwargs: arguments of the :class:`GoalAttractor` prior (e.g. ``gain``).
    :param yield_within: clearance (m, > 0) from which the learned part acts fully, or ``None``.
    :param detour_margin: the :class:`DetourAttractor` prior's ``margin`` (m, >= 0), or ``None``
        for the plain attractor.
    :param kwargs: arguments of :class:`LearnedGoalRMP` (defaults here: ``inputs="offset"``,
        ``output_scale=0.1``).
    """

    def __init__(
        self,
        prior_kwargs: dict | None = None,
        yield_within: float | None = None,
        detour_margin: float | None = None,
        **kwargs,
    ) -> None:
        if yield_within is not None and not yield_within > 0:
            raise ValueError(f"yield_within must be a clearance > 0 (m) or None, got {yield_within!r}")
        super().__init__(**{"inputs": "offset", "output_scale": 0.1, **kwargs})
        if detour_margin is None:
            self.prior = GoalAttractor(**(prior_kwargs or {}))
        else:
            self.prior = DetourAttractor(margin=detour_margin, **(prior_kwargs or {}))
        self.yield_within = yield_within

    def forward(
        self,
        x: torch.Tensor,
        xd: torch.Tensor,
        goal: torch.Tensor | None = None,
        extra: torch.Tensor | None = None,
        learned_weight: torch.Tensor | None = None,
        prior_goal: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:param x: ``(B, m)``. :param xd: ``(B, m)``. :param goal: ``(B, m)``. :param extra: see
        :meth:`metric_and_acceleration`. :param learned_weight: ``s (B, 1)`` in ``[0, 1]``, or ``None``
        for 1. :param prior_goal: where the prior pulls ``(B, m)`` (its ``target``: a detour), or
        ``None`` for ``goal``. :return: ``M (B, m, m)``, ``f (B, m)``."""
        learned_metric, residual = self.metric_and_acceleration(x, xd, goal, extra)
        if learned_weight is not None:
            learned_metric = learned_weight.unsqueeze(2) * learned_metric
            residual = learned_weight * residual
        prior_metric, prior_force = self.prior(x - (goal if prior_goal is None else prior_goal), xd)
        prior_acceleration = prior_force / prior_metric.diagonal(dim1=1, dim2=2)  # M_p = w I
        metric = prior_metric + learned_metric
        return metric, torch.einsum("bmn,bn->bm", metric, prior_acceleration + residual)

    def learned_weight(
        self, x: torch.Tensor, centers: torch.Tensor, radii: torch.Tensor, active: torch.Tensor
    ) -> torch.Tensor | None:
        """``s (B, 1)`` of the class docstring for ``x (B, m)`` among obstacles (``centers (B, K, m)``,
        ``radii (B, K)``, ``active (B, K)``); ``None`` (``s = 1``) without ``yield_within``."""
        if self.yield_within is None:
            return None
        return self._weight_of(distance_to_circles(x, centers, radii), active)

    def _weight_of(self, clearance: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
        """:meth:`learned_weight` from the clearances ``(B, K)`` to the obstacle surfaces (``yield_within`` set)."""
        # Empty slots, and an env without obstacle slots (K = 0), read as yield_within: s = 1.
        far = clearance.new_full((clearance.shape[0], 1), self.yield_within)
        nearest = torch.cat([torch.where(active, clearance, far), far], dim=1).amin(dim=1, keepdim=True)
        fraction = (nearest / self.yield_within).clamp(0.0, 1.0)
        return fraction * fraction * (3.0 - 2.0 * fraction)

    def bind_scene(
        self,
        goal: torch.Tensor,
        centers: torch.Tensor,
        radii: torch.Tensor,
        active: torch.Tensor,
        row_weight: torch.Tensor | None = None,
    ) -> LeafRMP:
        """The leaf RMP on the position ``x`` for goals ``(B, m)`` among obstacles (``centers
        (B, K, m)``, ``radii (B, K)``, ``active (B, K)`` bool); with ``yield_within``, the learned
        part yields near them. ``row_weight (B, 1)``, if given, scales the learned part per row
        too (0: that row runs the prior alone, as a planned graph's prior candidates do)."""

        def leaf(x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            weight = _times_row_weight(self.learned_weight(x, centers, radii, active), row_weight, x.dtype)
            return self(x, xd, goal, None, weight, self.prior.target(x, goal, centers, radii, active, xd))

        return leaf


def _times_row_weight(weight: torch.Tensor | None, row_weight: torch.Tensor | None, dtype: torch.dtype) -> torch.Tensor | None:
    """A residual's learned weight ``s (B, 1)`` (``None``: 1) times a per-row weight (``None``: 1)."""
    if row_weight is None:
        return weight
    return row_weight.to(dtype) if weight is None else weight * row_weight.to(dtype)


class ObstacleAwareResidualGoalRMP(ResidualGoalRMP):
    """A :class:`ResidualGoalRMP` whose nets also read the obstacles, so that the residual could
    steer around one before the barriers brake the robot in front of it.

    Per obstacle slot, nearest surface first (the slots' order in an observation is arbitrary),
    the nets read the offset to its centre ``c - x (m)``, the surface distance ``|c - x| - r`` and
    1; an empty slot reads zeros. With every slot empty (or :meth:`bind` without obstacles) this is
    a :class:`ResidualGoalRMP` with more inputs. On the point-reach validation tasks it learned no
    better than the plain residual (docs/learning.md, section 4).

    :param max_obstacles: obstacle slots ``K`` the nets read (the env's ``max_obstacles``).
    :param prior_kwargs: arguments of the :class:`GoalAttractor` prior.
    :param kwargs: arguments of :class:`ResidualGoalRMP` and :class:`LearnedGoalRMP`.
    """

    def __init__(self, max_obstacles: int = 3, prior_kwargs: dict | None = None, **kwargs) -> None:
        if isinstance(max_obstacles, bool) or not isinstance(max_obstacles, int) or max_obstacles < 1:
            raise ValueError(f"max_obstacles must be an integer >= 1, got {max_obstacles!r}")
        dim = kwargs.get("dim", 2)
        super().__init__(prior_kwargs, extra_features=max_obstacles * (dim + 2), **kwargs)
        self.max_obstacles = max_obstacles

    def obstacle_features(
        self, x: torch.Tensor, centers: torch.Tensor, radii: torch.Tensor, active: torch.Tensor
    ) -> torch.Tensor:
        """:param x: ``(B, m)``. :param centers: ``(B, K, m)``. :param radii: ``(B, K)``. :param active:
        ``(B, K)`` bool. :return: ``(B, K (m + 2))``: per slot, nearest surface first, ``[c - x, |c - x| - r, 1]``,
        zeros for an empty slot."""
        return self._features_of(centers - x.unsqueeze(1), distance_to_circles(x, centers, radii), active)

    def _features_of(self, offsets: torch.Tensor, clearance: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
        """:meth:`obstacle_features` from the offsets ``c - x (B, K, m)`` and clearances ``(B, K)``."""
        if offsets.shape[1] != self.max_obstacles:
            raise ValueError(f"centers must have {self.max_obstacles} obstacle slots (max_obstacles), got {offsets.shape[1]}")
        # Empty slots last; their sort key is finite, so the order is defined whatever the radii.
        order = torch.where(active, clearance, clearance.detach().abs().amax() + 1.0).argsort(dim=1)
        per_slot = torch.cat([offsets, clearance.unsqueeze(2), torch.ones_like(clearance).unsqueeze(2)], dim=2)
        per_slot = per_slot.gather(1, order.unsqueeze(2).expand_as(per_slot))
        sorted_active = active.gather(1, order).unsqueeze(2)
        return torch.where(sorted_active, per_slot, per_slot.new_zeros(())).flatten(1)

    def bind_scene(
        self,
        goal: torch.Tensor,
        centers: torch.Tensor,
        radii: torch.Tensor,
        active: torch.Tensor,
        row_weight: torch.Tensor | None = None,
    ) -> LeafRMP:
        """As :meth:`ResidualGoalRMP.bind_scene`, the nets reading the obstacles."""

        def leaf(x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            clearance = distance_to_circles(x, centers, radii)  # once, for the features and the yield
            features = self._features_of(centers - x.unsqueeze(1), clearance, active)
            weight = None if self.yield_within is None else self._weight_of(clearance, active)
            weight = _times_row_weight(weight, row_weight, x.dtype)
            return self(x, xd, goal, features, weight, self.prior.target(x, goal, centers, radii, active, xd))

        return leaf


class MaskedRMP:
    """A leaf RMP switched off where ``active`` is False: there it returns ``M = 0``, ``f = 0``.

    ``torch.where`` (not a product) keeps switched-off samples exactly zero even if the wrapped
    RMP produced a non-finite value there.

    :param rmp: the leaf RMP.
    :param active: ``(B,)`` bool, or ``(B, m)`` bool to switch coordinates of a diagonal RMP.
    """

    def __init__(self, rmp: LeafRMP, active: torch.Tensor) -> None:
        self.rmp = rmp
        self.active = active
        if hasattr(rmp, "diagonal_rmp"):  # a diagonal leaf stays one when masked
            self.diagonal_rmp = self._masked_diagonal_rmp

    def _coordinates_active(self, force: torch.Tensor) -> torch.Tensor:
        return self.active if self.active.dim() == 2 else self.active.unsqueeze(1).expand_as(force)

    def __call__(self, x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        metric, force = self.rmp(x, xd)
        active = self._coordinates_active(force)
        both = active.unsqueeze(2) & active.unsqueeze(1)  # (B, m, m): row and column active
        zero = torch.zeros((), dtype=force.dtype, device=force.device)
        return torch.where(both, metric, zero), torch.where(active, force, zero)

    def _masked_diagonal_rmp(self, x: torch.Tensor, xd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The masked RMP with its metric as the diagonal ``(B, m)``, for a wrapped diagonal leaf."""
        metric, force = self.rmp.diagonal_rmp(x, xd)
        active = self._coordinates_active(force)
        zero = torch.zeros((), dtype=force.dtype, device=force.device)
        return torch.where(active, metric, zero), torch.where(active, force, zero)
