"""Closed-loop episodes of a URDF arm's graph from given states, simulated by PyBullet as the env does.

:class:`~sb3_rmp2.robots.rollout_selection.RolloutSelector` asks whether a candidate's episode from a
task's start reaches the goal. For a URDF arm (:mod:`sb3_rmp2.robots.urdf_arm`) the answer comes from
the env itself: one :class:`~sb3_rmp2.envs.urdf_reach.URDFReachEnv` of the spec's robot file per row,
started on the task read off the observation (:meth:`~sb3_rmp2.envs.urdf_reach.URDFReachEnv.start_task`)
and stepped with the graph's deterministic action on the float32 observation it hands out. The
observation holds the arm's whole state and scene, so this is the model a planner of this task has;
what it does not hold is the simulator's contact cache, so a rollout can drift from the real
episode by PyBullet's warm-start round-off (about 1e-5 rad within 6 steps, envs/urdf_reach.py).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from sb3_rmp2.robots.rollout_selection import RolloutOutcome

__all__ = ["simulate_urdf_arm"]

_ENVS: dict[tuple, list] = {}
"""Per process, the PyBullet envs rollouts run in, by robot file and task; never pickled with a
graph (a PyBullet client cannot be)."""


def _rollout_envs(spec, count: int) -> list:
    """At least ``count`` envs of ``spec``'s robot file and ``[task]``, made on first use."""
    from sb3_rmp2.envs.urdf_reach import URDFReachEnv

    robot = spec.robot
    task = dict(robot.task)
    key = (robot, spec.max_obstacles)
    envs = _ENVS.setdefault(key, [])
    while len(envs) < count:
        envs.append(URDFReachEnv(robot, **{**task, "max_obstacles": spec.max_obstacles}))
    return envs


def simulate_urdf_arm(act: Callable[[torch.Tensor], torch.Tensor], spec, observation: torch.Tensor) -> RolloutOutcome:
    """Roll the policy ``act`` out for the task's ``horizon`` steps from each row's state.

    :param act: the deterministic policy, observation ``(B, n_obs)`` -> action ``(B, d)``; called on
        all ``B`` rows every step (a row whose episode ended on a collision keeps its last observation).
    :param spec: the env's ``URDFReachSpec`` (the observation's layout and the robot file).
    :param observation: ``(B, n_obs)`` in the env's layout: the start states.
    :return: each row's success at its last step, whether it collided (which ends its episode),
        and its return.
    """
    start = observation.detach().to("cpu", torch.float64).numpy()
    batch = len(start)
    envs = _rollout_envs(spec, batch)[:batch]
    centers, radii = np.asarray(spec.obstacle_centers(start)), np.asarray(spec.obstacle_radii(start))
    states = np.stack(
        [
            env.start_task(row[spec.configuration], row[spec.velocity], row[spec.goal], centers[i], radii[i])
            for i, (env, row) in enumerate(zip(envs, start, strict=True))
        ]
    )
    collided, success = np.zeros(batch, dtype=bool), np.zeros(batch, dtype=bool)
    returns, running = np.zeros(batch), np.ones(batch, dtype=bool)
    with torch.no_grad():
        for _ in range(envs[0].config.horizon if batch else 0):
            actions = act(torch.as_tensor(states, device=observation.device)).to("cpu", torch.float64).numpy()
            for i in np.flatnonzero(running):
                states[i], reward, terminated, truncated, info = envs[i].step(actions[i])
                returns[i] += reward
                collided[i] |= info["collision"]
                success[i] = info["is_success"] and not info["collision"]
                running[i] = not (terminated or truncated)
            if not running.any():
                break
    return RolloutOutcome(torch.as_tensor(success), torch.as_tensor(collided), torch.as_tensor(returns))
