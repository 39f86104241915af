"""RMP2Policy: an SB3 actor-critic policy whose Gaussian mean is an RMP² graph.

``import sb3_rmp2`` adds the alias ``"RMP2Policy"`` to PPO, A2C and (when sb3-contrib is
installed) TRPO; NPG has it built in. The dotted path ``sb3_rmp2.policies.RMP2Policy`` is stable.
"""

from __future__ import annotations

import inspect
import math
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_rmp2.envs.spec import DEFAULT_SPEC, ReachingSpec
from sb3_rmp2.rmp.graph import RMPGraph
from sb3_rmp2.robots import UnknownRobotError, robot_for_spec
from sb3_rmp2.value_features import value_features_module

__all__ = ["MLP_BASELINE_KWARGS", "RMP2Policy", "mlp_baseline_kwargs", "register_policy_aliases", "resolve_graph"]

DEFAULT_VALUE_NET = (256, 128)


class RMP2Policy(ActorCriticPolicy):
    """Actor-critic policy with an RMP² mean action (Li, Cheng et al. 2020, Sec. 4 and Appendix D.1.1).

    Paper: https://arxiv.org/abs/2011.05192

    The Gaussian's mean is ``graph(observation)``: an :class:`sb3_rmp2.rmp.graph.RMPGraph` that
    builds the task map and leaf RMPs from the raw observation and solves them with
    :func:`sb3_rmp2.rmp2`. Which graph: the robot registered (:mod:`sb3_rmp2.robots`) for the
    spec the env publishes on its observation space, so ``PPO("RMP2Policy", env)`` needs no
    ``policy_kwargs`` on any registered robot's env; ``graph`` names one of the robot's
    configurations, ``graph_class`` replaces the robot's graph. Trained parameters: the graph's
    (by default the goal RMP's learned residual) and a state-independent log standard deviation.
    The value function is a separate MLP on the flattened observation. Orthogonal initialisation, if on,
    touches the value function only: the RMP networks keep their own initialisation.

    :param observation_space: a flat ``Box``.
    :param action_space: a ``Box`` of the graph's action size.
    :param lr_schedule: learning-rate schedule.
    :param graph: a named configuration of the env's robot (None: the robot's ``default_graph``,
        ``"residual"`` for the shipped robots, a learned residual on the robot's tuned prior;
        ``"paper"``: the paper's policy class, the learned goal RMP from scratch; ``"attractor"``;
        see ``sb3_rmp2.robots.ROBOTS``).
    :param graph_class: an :class:`RMPGraph` subclass instead of the robot's graph (it gets the
        env's spec as ``spec`` if it takes one and ``graph_kwargs`` has none).
    :param graph_kwargs: keyword arguments of the graph, on top of the named configuration
        (for the shipped graphs: ``goal_rmp``, ``goal_rmp_kwargs``, ``barrier_kwargs``,
        ``damping_kwargs``, ``backend``, ...).
    :param net_arch: ``dict(pi=[], vf=[...])``; the value net's hidden sizes (default 256, 128).
        ``pi`` must stay empty: the mean comes from the graph.
    :param activation_fn: the value net's activation (default tanh).
    :param log_std_init: initial log standard deviation of the *acceleration* (the paper's RMP
        run: 0.0); stored as ``log_std_init - log(graph.action_scale)`` in action units.
    :param ortho_init: orthogonal initialisation of the value net.
    :param value_features: what the value net reads: ``"observation"`` (the flattened observation,
        the paper's critic) or ``"relative"`` (goal- and obstacle-relative features of the point
        robot or the planar arm, :mod:`sb3_rmp2.value_features`: a better value fit).
    :param kwargs: the remaining arguments of ``ActorCriticPolicy`` (optimizer, ...).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        graph: str | None = None,
        graph_class: type[RMPGraph] | None = None,
        graph_kwargs: dict[str, Any] | None = None,
        net_arch: dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        log_std_init: float = 0.0,
        ortho_init: bool = True,
        value_features: str = "observation",
        **kwargs: Any,
    ) -> None:
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(f"RMP2Policy needs a flat Box observation space, got {observation_space}")
        if not isinstance(action_space, spaces.Box):
            raise ValueError(f"RMP2Policy needs a Box action space, got {action_space}")
        if kwargs.get("use_sde"):
            raise ValueError("RMP2Policy supports a diagonal Gaussian only: use_sde must be False")
        if kwargs.get("features_extractor_class", FlattenExtractor) is not FlattenExtractor:
            raise ValueError("RMP2Policy reads raw observations: features_extractor_class must be FlattenExtractor")
        if net_arch is None:
            net_arch = dict(pi=[], vf=list(DEFAULT_VALUE_NET))
        if not isinstance(net_arch, dict) or net_arch.get("pi", []) != [] or "vf" not in net_arch:
            raise ValueError(f"net_arch must be dict(pi=[], vf=[hidden sizes]) for RMP2Policy, got {net_arch!r}")
        self.graph_class, self.graph_kwargs = resolve_graph(observation_space, graph, graph_class, graph_kwargs)
        # The robot's named configuration this policy builds (None: a graph_class of the user's).
        # Recorded in the graph's saved settings: a model saved with the default graph loads as
        # that configuration even after the default changed (see load_state_dict).
        self.configuration = (
            None if graph_class is not None else graph or robot_for_spec(observation_space.task_spec).default_graph
        )
        self._configuration_named = graph is not None or graph_class is not None
        self._given_graph_kwargs = dict(graph_kwargs or {})
        self.value_features = value_features  # read by _build, which super().__init__ calls
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=dict(pi=[], vf=list(net_arch["vf"])),
            activation_fn=activation_fn,
            log_std_init=log_std_init,
            ortho_init=ortho_init,
            **kwargs,
        )

    def _make_graph(self) -> RMPGraph:
        """The graph of :attr:`graph_class` and :attr:`graph_kwargs`, checked against the spaces."""
        graph = self.graph_class(**self.graph_kwargs)
        graph.configuration = self.configuration
        if graph.observation_size != self.observation_space.shape[0]:
            raise ValueError(
                f"{self.graph_class.__name__} reads observations of size {graph.observation_size}, "
                f"but the observation space has shape {self.observation_space.shape}"
            )
        if (graph.action_size,) != self.action_space.shape:
            raise ValueError(
                f"{self.graph_class.__name__} outputs actions of size {graph.action_size}, "
                f"but the action space has shape {self.action_space.shape}"
            )
        return graph

    def _build(self, lr_schedule: Schedule) -> None:
        """SB3's ``_build`` with the RMP² graph as ``action_net`` and no re-initialisation of it."""
        graph = self._make_graph()
        assert isinstance(self.action_dist, DiagGaussianDistribution)
        self._build_mlp_extractor()
        features = value_features_module(self.value_features, getattr(self.observation_space, "task_spec", None))
        if features is not None:
            # SB3's value MLP, built for the features' width instead of the observation's.
            on_features = MlpExtractor(features.size, dict(pi=[], vf=self.net_arch["vf"]), self.activation_fn, self.device)
            self.mlp_extractor.value_net = nn.Sequential(features, on_features.value_net)
            self.mlp_extractor.latent_dim_vf = on_features.latent_dim_vf
        self.action_net = graph  # the Gaussian mean: latent_pi is the flattened observation
        log_std = self.log_std_init - math.log(graph.action_scale)
        self.log_std = nn.Parameter(torch.full((graph.action_size,), log_std), requires_grad=True)
        self.value_net = nn.Linear(self.mlp_extractor.latent_dim_vf, 1)
        if self.ortho_init:
            # SB3's gains, but never on action_net: it would overwrite the RMP networks' initialisation.
            self.mlp_extractor.value_net.apply(lambda module: self.init_weights(module, gain=math.sqrt(2)))
            self.value_net.apply(lambda module: self.init_weights(module, gain=1.0))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    @property
    def graph(self) -> RMPGraph:
        """The RMP² graph that gives the mean action."""
        return self.action_net

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        """Load parameters and saved settings; first, where this policy was built with its robot's
        default graph (none named) and the saved one was another configuration (the default has
        changed since: 0.2.0 built ``"paper"`` for every robot), rebuild the graph as the saved
        configuration, and the optimizer over its parameters. A configuration that was named is
        kept: the saved settings then refuse a graph of another structure, naming the module."""
        saved = saved_configuration(state_dict.get("action_net._extra_state"))
        if not self._configuration_named and saved is not None and saved != self.configuration:
            self.configuration = saved
            self.graph_class, self.graph_kwargs = resolve_graph(self.observation_space, saved, None, self._given_graph_kwargs)
            self.action_net = self._make_graph().to(self.device)
            learning_rate = self.optimizer.param_groups[0]["lr"]  # the saved optimizer state sets it again
            self.optimizer = self.optimizer_class(self.parameters(), lr=learning_rate, **self.optimizer_kwargs)
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(graph_class=self.graph_class, graph_kwargs=self.graph_kwargs, value_features=self.value_features)
        return data


DEFAULT_GRAPH_OF_0_2_0 = "paper"
"""What 0.2.0 built for every robot when no graph was named (its records do not say)."""


def saved_configuration(record: Any) -> str | None:
    """The named configuration a saved graph's settings record (``RMPGraph.get_extra_state``) was
    built as: recorded since 0.3.0; a 0.2.0 record without it was :data:`DEFAULT_GRAPH_OF_0_2_0`;
    None for anything else (a graph_class of the user's, no record)."""
    if not isinstance(record, dict) or not isinstance(record.get("modules"), dict):
        return None
    settings = record["modules"].get("", {}).get("settings", {})
    if "configuration" in settings:
        return settings["configuration"]
    return DEFAULT_GRAPH_OF_0_2_0 if record.get("version") == "0.2.0" else None


def resolve_graph(
    observation_space: spaces.Space,
    graph: str | None,
    graph_class: type[RMPGraph] | None,
    graph_kwargs: dict[str, Any] | None,
) -> tuple[type[RMPGraph], dict[str, Any]]:
    """The graph class and its full keyword arguments for a policy on ``observation_space``.

    Without ``graph_class``: the graph of the robot registered for the space's ``task_spec``, in
    its configuration ``graph``, with ``graph_kwargs`` on top. With ``graph_class``: that class
    with ``graph_kwargs``, plus the space's spec as ``spec`` if the class takes one.
    """
    graph_kwargs = dict(graph_kwargs or {})
    spec = getattr(observation_space, "task_spec", None)
    if graph_class is not None:
        if not (isinstance(graph_class, type) and issubclass(graph_class, RMPGraph)):
            raise TypeError(f"graph_class must be a subclass of RMPGraph, got {graph_class!r}")
        if graph is not None:
            raise ValueError(f"graph={graph!r} names a configuration of the env's robot: pass graph or graph_class, not both")
        takes_spec = "spec" in inspect.signature(graph_class.__init__).parameters
        if isinstance(spec, ReachingSpec) and takes_spec and "spec" not in graph_kwargs:
            graph_kwargs["spec"] = spec
        return graph_class, graph_kwargs
    if not isinstance(spec, ReachingSpec):
        raise ValueError(
            f"RMP2Policy finds its graph from the spec that sb3_rmp2's envs publish on their observation space, and "
            f"{observation_space} carries none (not one of our envs, or a wrapper replaced the space): pass "
            "policy_kwargs=dict(graph_class=<an RMPGraph subclass>, graph_kwargs=...)"
        )
    try:
        robot = robot_for_spec(spec)
    except UnknownRobotError as error:
        raise ValueError(f"{error}; or pass policy_kwargs=dict(graph_class=...)") from None
    return robot.graph_class, robot.graph_kwargs(spec, graph, **graph_kwargs)


def mlp_baseline_kwargs(action_scale: float = DEFAULT_SPEC.action_scale) -> dict[str, Any]:
    """``policy_kwargs`` of the paper's neural-net baseline (Appendix D.1.2) for ``"MlpPolicy"``: a
    64-64 tanh mean network, the value net of the RMP² policy, and the paper's initial standard
    deviation ``e`` of the acceleration, i.e. ``log(e / action_scale)`` in units of the normalised
    action (``action_scale``: the env's acceleration per unit of action, 50 point reach, 10 the arm)."""
    if action_scale <= 0:
        raise ValueError(f"action_scale must be > 0, got {action_scale}")
    return dict(
        net_arch=dict(pi=[64, 64], vf=[256, 128]),
        activation_fn=nn.Tanh,
        log_std_init=1.0 - math.log(action_scale),
    )


MLP_BASELINE_KWARGS: dict[str, Any] = mlp_baseline_kwargs()
"""The baseline's ``policy_kwargs`` on the point-reach envs, see :func:`mlp_baseline_kwargs`."""


def register_policy_aliases() -> None:
    """Add ``"RMP2Policy"`` to the policy aliases of PPO, A2C and sb3-contrib's TRPO.

    Idempotent; an alias an algorithm already defines is never replaced. Each class gets a new
    dict, so a ``policy_aliases`` inherited from a base class is not mutated.
    """
    from stable_baselines3 import A2C, PPO

    algorithms: list[type] = [PPO, A2C]
    try:
        from sb3_contrib import TRPO
    except ImportError:
        pass
    else:
        algorithms.append(TRPO)
    for algorithm in algorithms:
        if "RMP2Policy" not in algorithm.policy_aliases:
            algorithm.policy_aliases = {**algorithm.policy_aliases, "RMP2Policy": RMP2Policy}


# `from sb3_rmp2.policies import RMP2Policy` as a program's first import: the import hook that
# registers the aliases ran while this module was incomplete and left the work to it.
register_policy_aliases()
