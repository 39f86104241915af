"""Closed-loop episodes of a planar-arm graph from given states, on the env's own dynamics.

:class:`~sb3_rmp2.robots.rollout_selection.RolloutSelector` asks, for each candidate graph,
whether its episode from a task's start reaches the goal. :func:`simulate_planar_arm` answers
with :func:`sb3_rmp2.envs.planar_arm_core.step_tasks`, the step the env itself takes (dynamics,
the collision check at every sub-frame, the reward), driven by the graph's deterministic action
on the float32 observation the env would hand a policy: the model a planner of this task has,
since the observation holds the arm's whole state and scene.
"""

from __future__ import annotations

import numpy as np
import torch

from sb3_rmp2.robots.rollout_selection import RolloutOutcome

__all__ = ["rollout_env_config", "simulate_planar_arm"]


def simulate_planar_arm(act, spec, observation: torch.Tensor, config) -> RolloutOutcome:
    """Roll the policy ``act`` out for ``config.horizon`` steps from each row's state.

    :param act: the deterministic policy, observation ``(B, n_obs)`` -> action ``(B, n)`` (an arm
        graph, or a planned graph's rows each as a given candidate).
    :param spec: the env's ``PlanarArmSpec`` (the observation's layout).
    :param observation: ``(B, n_obs)`` in the env's layout: the start states.
    :param config: the env's ``PlanarArmConfig`` (its dynamics, horizon, penalty and tolerance).
    :return: each row's success at the last step, whether any step collided, and its return.
    """
    from sb3_rmp2.envs.planar_arm_core import ArmTasks, observe, step_tasks

    start = observation.detach().to("cpu", torch.float64).numpy()
    tasks = ArmTasks(
        q=start[:, spec.configuration].copy(),
        qd=start[:, spec.velocity].copy(),
        goal=start[:, spec.goal].copy(),
        centers=np.asarray(spec.obstacle_centers(start)).copy(),
        radii=np.asarray(spec.obstacle_radii(start)).copy(),
    )
    batch = len(start)
    collided, returns = np.zeros(batch, dtype=bool), np.zeros(batch)
    success = np.zeros(batch, dtype=bool)
    with torch.no_grad():
        for _ in range(config.horizon):
            state = torch.as_tensor(observe(tasks), device=observation.device)  # float32, as the env hands it out
            action = act(state).to("cpu", torch.float32).numpy()
            transition = step_tasks(tasks, action, config)
            collided |= transition.collision
            returns += transition.reward
            success = transition.is_success
    return RolloutOutcome(torch.as_tensor(success), torch.as_tensor(collided), torch.as_tensor(returns))


def rollout_env_config(spec, overrides: dict | None = None):
    """The ``PlanarArmConfig`` of the env whose episodes :func:`simulate_planar_arm` plays: the
    spec's arm (links, joint speed limit, acceleration per unit of action, obstacle slots) and
    the env's defaults, with ``overrides`` (its fields) on top.

    :raises ValueError: ``overrides`` is not a dict, or names what the spec fixes.
    """
    from sb3_rmp2.envs.planar_arm_core import PlanarArmConfig

    fixed = dict(
        n_links=spec.n_links,
        link_length=spec.link_length,
        max_joint_speed=spec.max_joint_speed,
        max_joint_acceleration=spec.action_scale,
        max_obstacles=spec.max_obstacles,
    )
    overrides = {} if overrides is None else overrides
    if not isinstance(overrides, dict) or set(overrides) & set(fixed):
        raise ValueError(
            f"rollout_config must be a dict of PlanarArmConfig fields other than {sorted(fixed)} "
            f"(the spec fixes those), got {overrides!r}"
        )
    return PlanarArmConfig(**fixed, **overrides)
