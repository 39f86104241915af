"""Evaluation of a policy on a reaching task: return, success and collisions, and trajectories."""

from __future__ import annotations

import contextlib
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from sb3_rmp2.envs import EVALUATION_TASKS
from sb3_rmp2.vec_env import ReachingVecEnv

__all__ = [
    "Evaluation",
    "Trajectory",
    "evaluate",
    "evaluate_episodes_on",
    "evaluate_on",
    "evaluate_planar_arm",
    "evaluate_point_reach",
]


@dataclass
class Trajectory:
    """One episode's path (of the point robot, or of the arm's end effector) and its task."""

    positions: np.ndarray  # (T + 1, 2)
    goal: np.ndarray  # (2,)
    centers: np.ndarray  # (K, 2)
    radii: np.ndarray  # (K,), negative for empty slots


@dataclass
class Evaluation:
    """Statistics over ``episodes`` deterministic episodes (full dt/10 collision check)."""

    variant: str
    episodes: int
    mean_return: float
    median_return: float
    success_rate: float
    """Fraction of episodes that end within the goal tolerance."""
    collision_rate: float
    """Fraction of episodes with at least one colliding step."""
    collision_steps: float
    """Colliding steps per episode."""
    final_distance: float
    """Mean distance to the goal at the end of the episode."""
    joint_limit_violation_rate: float | None = None
    """Fraction of episodes in which a joint left its limits (envs that report
    ``info["joint_limit_violation"]``, as the Panda's simulator does; None for the others)."""
    self_collision_rate: float | None = None
    """Fraction of episodes with two unjoined links of the arm in contact (envs that report
    ``info["self_collision"]``; None for the others)."""
    trajectories: list[Trajectory] = field(default_factory=list, repr=False)
    episode_returns: list[float] = field(default_factory=list, repr=False)
    episode_lengths: list[int] = field(default_factory=list, repr=False)
    episode_successes: list[bool] = field(default_factory=list, repr=False)
    """Per episode, in task order: did it end within the goal tolerance."""

    def summary(self) -> dict[str, Any]:
        """The statistics, without trajectories and per-episode lists (JSON-ready)."""
        data = asdict(self)
        for name in ("trajectories", "episode_returns", "episode_lengths", "episode_successes"):
            data.pop(name)
        return data


@contextlib.contextmanager
def _evaluating(model):
    """The model's RMP² graph (an RMP2Policy's ``action_net``) in :meth:`RMPGraph.evaluating`."""
    from sb3_rmp2.rmp.graph import RMPGraph

    graph = getattr(getattr(model, "policy", model), "action_net", None)
    with graph.evaluating() if isinstance(graph, RMPGraph) else contextlib.nullcontext():
        yield


def evaluate(
    model, env: ReachingVecEnv, seed: int = 0, keep_trajectories: int = 0, deterministic: bool = True, variant: str = ""
) -> Evaluation:
    """Run one episode per robot of a batched env (all at once, one horizon) and summarise them.

    :param model: anything with SB3's ``predict(observation, deterministic)`` (a model or a policy).
    :param env: the episodes: one per robot, ``env.num_envs`` of them.
    :param seed: seed of the episodes' tasks (robot ``i`` gets ``seed + i``).
    :param keep_trajectories: how many of the episodes' paths to return.
    :param variant: label stored in the result.
    """
    episodes = env.num_envs
    env.seed(seed)
    observations = env.reset()
    spec = env.task_spec
    kept = min(keep_trajectories, episodes)
    paths = [[position] for position in env.robot_positions(observations[:kept])]
    tasks = [
        (observations[i, spec.goal].copy(), spec.obstacle_centers(observations[i]), spec.obstacle_radii(observations[i]))
        for i in range(kept)
    ]
    returns = np.zeros(episodes)
    collision_steps = np.zeros(episodes)
    with _evaluating(model):
        for _ in range(env.max_episode_steps):
            actions, _ = model.predict(observations, deterministic=deterministic)
            observations, rewards, dones, infos = env.step(actions)
            returns += rewards
            collision_steps += [info["collision"] for info in infos]
            if kept:
                last = np.array([infos[i]["terminal_observation"] if dones[i] else observations[i] for i in range(kept)])
                for path, position in zip(paths, env.robot_positions(last), strict=True):
                    path.append(position)
    successes = [bool(info["is_success"]) for info in infos]
    return Evaluation(
        variant=variant,
        episodes=episodes,
        mean_return=float(returns.mean()),
        median_return=float(np.median(returns)),
        success_rate=float(np.mean(successes)),
        collision_rate=float(np.mean(collision_steps > 0)),
        collision_steps=float(collision_steps.mean()),
        final_distance=float(np.mean([info["distance_to_goal"] for info in infos])),
        trajectories=[Trajectory(np.array(path), *task) for path, task in zip(paths, tasks, strict=True)],
        episode_returns=returns.tolist(),
        episode_lengths=[env.max_episode_steps] * episodes,
        episode_successes=successes,
    )


def _check_episodes(episodes: int) -> None:
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")


def evaluate_on(
    env_id: str,
    model,
    episodes: int = 100,
    seed: int = 0,
    keep_trajectories: int = 0,
    deterministic: bool = True,
    label: str | None = None,
    **arguments: Any,
) -> Evaluation:
    """:func:`evaluate` on ``episodes`` tasks of the registered reaching env ``env_id`` (its native
    vec env, ``arguments`` on top of its registered ones); ``label`` names the result (default: the id)."""
    _check_episodes(episodes)
    env = ReachingVecEnv.from_id(env_id, episodes, **arguments)
    return evaluate(model, env, seed, keep_trajectories, deterministic, env_id if label is None else label)


@dataclass
class _Episode:
    """One episode of :func:`evaluate_episodes_on`, as it runs."""

    env: Any
    path: list[np.ndarray] | None
    total_return: float = 0.0
    length: int = 0
    collision_steps: int = 0
    violated: bool = False
    self_collided: bool = False
    running: bool = True
    info: dict[str, Any] = field(default_factory=dict)

    def trajectory(self) -> Trajectory:
        """The kept path (top view) and the task (the env keeps it after ``close``)."""
        env = self.env.unwrapped
        return Trajectory(np.array(self.path), env.goal[:2].copy(), env.centers[:, :2].copy(), env.radii.copy())


def _run_together(episodes: list[_Episode], observations: np.ndarray, model, deterministic: bool) -> None:
    """Step the episodes' envs with one batched policy call per step until each has ended."""
    with _evaluating(model):
        while any(episode.running for episode in episodes):
            actions, _ = model.predict(observations, deterministic=deterministic)
            for i, episode in enumerate(episodes):
                if not episode.running:
                    continue
                observations[i], reward, terminated, truncated, episode.info = episode.env.step(actions[i])
                episode.total_return += reward
                episode.length += 1
                episode.collision_steps += int(episode.info["collision"])
                episode.violated |= bool(episode.info.get("joint_limit_violation", False))
                episode.self_collided |= bool(episode.info.get("self_collision", False))
                if episode.path is not None:
                    episode.path.append(episode.env.unwrapped.end_effector_position()[:2])
                episode.running = not (terminated or truncated)


def evaluate_episodes_on(
    env_id: str,
    model,
    episodes: int = 100,
    seed: int = 0,
    keep_trajectories: int = 0,
    deterministic: bool = True,
    label: str | None = None,
    chunk: int = 16,
    **arguments: Any,
) -> Evaluation:
    """:func:`evaluate_on` for a simulator env that has no native vec env (the Panda): ``episodes``
    Gymnasium envs ``env_id`` (``arguments`` on top of its registered ones), reset with seeds
    ``seed``, ``seed + 1``, ...; ``chunk`` of them step together so the policy runs batched, and an
    episode's env stops at its end (a collision terminates).

    The env reports ``info["collision"]``, ``info["is_success"]`` and ``info["distance_to_goal"]``
    (and ``info["joint_limit_violation"]``, ``info["self_collision"]`` if it counts them); kept trajectories are the top view
    (x, y) of ``env.unwrapped.end_effector_position()``.
    """
    import gymnasium as gym

    _check_episodes(episodes)
    finished: list[_Episode] = []
    for first in range(0, episodes, chunk):
        envs = [gym.make(env_id, **arguments) for _ in range(min(chunk, episodes - first))]
        try:
            observations = np.stack([env.reset(seed=seed + first + i)[0] for i, env in enumerate(envs)])
            batch = [
                _Episode(env, [env.unwrapped.end_effector_position()[:2]] if first + i < keep_trajectories else None)
                for i, env in enumerate(envs)
            ]
            _run_together(batch, observations, model, deterministic)
            finished.extend(batch)
        finally:
            for env in envs:
                env.close()
    returns = [episode.total_return for episode in finished]
    successes = [bool(episode.info["is_success"]) for episode in finished]
    reports_limits = "joint_limit_violation" in finished[0].info
    reports_self_collisions = "self_collision" in finished[0].info
    return Evaluation(
        variant=env_id if label is None else label,
        episodes=episodes,
        mean_return=float(np.mean(returns)),
        median_return=float(np.median(returns)),
        success_rate=float(np.mean(successes)),
        collision_rate=float(np.mean([episode.collision_steps > 0 for episode in finished])),
        collision_steps=sum(episode.collision_steps for episode in finished) / episodes,
        final_distance=float(np.mean([episode.info["distance_to_goal"] for episode in finished])),
        joint_limit_violation_rate=float(np.mean([e.violated for e in finished])) if reports_limits else None,
        self_collision_rate=float(np.mean([e.self_collided for e in finished])) if reports_self_collisions else None,
        trajectories=[episode.trajectory() for episode in finished if episode.path is not None],
        episode_returns=[float(r) for r in returns],
        episode_lengths=[episode.length for episode in finished],
        episode_successes=successes,
    )


def evaluate_point_reach(
    model,
    variant: str = "train",
    episodes: int = 100,
    seed: int = 0,
    keep_trajectories: int = 0,
    deterministic: bool = True,
    **overrides: Any,
) -> Evaluation:
    """:func:`evaluate_on` point reach's evaluation task ``variant`` (``"train"`` or ``"ood"``, as
    ``EVALUATION_TASKS`` registers them: the full dt/10 collision check), ``overrides``: other
    fields of ``PointReachConfig``."""
    tasks = EVALUATION_TASKS["sb3_rmp2/PointReach-v0"]
    if variant not in tasks:
        raise ValueError(f"variant must be one of {sorted(tasks)}, got {variant!r}")
    env_id, arguments = tasks[variant]
    return evaluate_on(env_id, model, episodes, seed, keep_trajectories, deterministic, variant, **{**overrides, **arguments})


def evaluate_planar_arm(
    model, episodes: int = 100, seed: int = 0, keep_trajectories: int = 0, deterministic: bool = True, **overrides
) -> Evaluation:
    """:func:`evaluate_on` the planar arm's tasks (``overrides``: fields of ``PlanarArmConfig``);
    trajectories are the end effector's."""
    return evaluate_on(
        "sb3_rmp2/PlanarArmReach-v0", model, episodes, seed, keep_trajectories, deterministic, "arm", **overrides
    )
