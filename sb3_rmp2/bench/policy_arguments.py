"""The policy a bench script runs, from its command line: a saved ``model.zip`` of train.py's runs,
or an untrained RMP² policy of a named graph (``--graph NAME [--graph-kwargs JSON]``), for one env's
robot. Shared by ``bench.point_reach_failures``, ``bench.point_training_collisions`` and
``bench.arm_ceiling``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_policy_arguments", "policy_or_model", "untrained_policy"]


def untrained_policy(graph: str, graph_kwargs: dict, log_std_init: float = 0.0, env_id: str = "sb3_rmp2/PointReach-v0"):
    """An RMP² policy for ``env_id`` (point reach by default) of the named ``graph``, ``graph_kwargs``
    replacing its entries, in evaluation mode (its stochastic actions have the acceleration noise
    ``exp(log_std_init)``)."""
    import gymnasium as gym

    import sb3_rmp2  # noqa: F401  (registers the envs)
    from sb3_rmp2.policies import RMP2Policy

    env = gym.make(env_id)
    space = env.observation_space, env.action_space
    policy = RMP2Policy(*space, lambda _: 0.0, graph=graph, graph_kwargs=graph_kwargs, log_std_init=log_std_init)
    policy.set_training_mode(False)
    return policy


def add_policy_arguments(parser: argparse.ArgumentParser) -> None:
    """The policy a bench runs: a ``model.zip`` or ``--graph NAME [--graph-kwargs JSON]``."""
    parser.add_argument("model", nargs="?", help="a model.zip of train.py's runs")
    parser.add_argument("--graph", help="instead of a model: an untrained policy of this named graph (e.g. attractor)")
    parser.add_argument("--graph-kwargs", default="{}", help="JSON object replacing the named graph's entries (with --graph)")


def policy_or_model(
    parser: argparse.ArgumentParser,
    arguments: argparse.Namespace,
    log_std_init: float = 0.0,
    env_id: str = "sb3_rmp2/PointReach-v0",
):
    """What :func:`add_policy_arguments` named: the untrained policy of ``--graph`` (acceleration
    noise ``exp(log_std_init)``), or a model saved from ``env_id``'s robot (point reach by default);
    a bad choice is ``parser.error``."""
    from sb3_rmp2.training import json_object, load_run_model, saved_run_config

    if (arguments.model is None) == (arguments.graph is None):
        parser.error("pass either a model.zip or --graph NAME")
    if arguments.graph is not None:
        try:
            graph_kwargs = json_object(arguments.graph_kwargs, "--graph-kwargs")
            return untrained_policy(arguments.graph, graph_kwargs, log_std_init=log_std_init, env_id=env_id)
        except ValueError as error:  # an unknown --graph or a malformed --graph-kwargs
            parser.error(f"--graph / --graph-kwargs: {error}")
    env = (saved_run_config(arguments.model) or {}).get("env", env_id)
    robot = env_id.rsplit("-v", 1)[0]  # sb3_rmp2/PointReach: its OOD variant too
    if not env.startswith(robot):
        parser.error(f"model: needs a model of {robot}, {arguments.model} was trained on {env}")
    return load_run_model(arguments.model)
