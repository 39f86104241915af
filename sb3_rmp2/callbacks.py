"""Training callbacks: collision statistics of the rollouts, atomic checkpoints, and the
evaluation history RL Zoo's plots read (``evaluations.npz``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_rmp2.atomic_files import atomic_save, atomic_savez, atomic_write_bytes, atomic_write_json

__all__ = [
    "AtomicCheckpointCallback",
    "CollisionStatsCallback",
    "EvaluationHistoryCallback",
    "monitor_rows",
]


def monitor_rows(directory: Path) -> dict[str, int]:
    """Episodes logged so far in each of the run's ``*monitor.csv`` files (SB3's monitors flush
    every row), by file name; the two header lines are not counted."""
    return {path.name: max(0, len(path.read_text().splitlines()) - 2) for path in sorted(Path(directory).glob("*monitor.csv"))}


class CollisionStatsCallback(BaseCallback):
    """Logs how safe exploration is: per rollout, ``rollout/collision_episode_rate`` (finished
    episodes with at least one collision) and ``rollout/collision_steps`` (colliding steps per
    env step), from the envs' ``info["collision"]``. Also keeps running totals.

    :param totals: the totals to continue from (:meth:`totals` of the run a resume continues).
    """

    def __init__(self, totals: dict[str, int] | None = None) -> None:
        super().__init__()
        totals = totals or {}
        self.total_collision_steps = int(totals.get("collision_steps", 0))
        self.total_collided_episodes = int(totals.get("collided_episodes", 0))
        self.total_episodes = int(totals.get("episodes", 0))

    def totals(self) -> dict[str, int]:
        """The running totals, as ``totals`` takes them."""
        return dict(
            collision_steps=self.total_collision_steps,
            collided_episodes=self.total_collided_episodes,
            episodes=self.total_episodes,
        )

    def _on_training_start(self) -> None:
        self._collided = np.zeros(self.training_env.num_envs, dtype=bool)

    def _on_rollout_start(self) -> None:
        self._steps = self._collision_steps = self._episodes = self._collided_episodes = 0

    def _on_step(self) -> bool:
        collisions = np.array([info.get("collision", False) for info in self.locals["infos"]])
        dones = self.locals["dones"]
        self._collided |= collisions
        self._steps += len(collisions)
        self._collision_steps += int(collisions.sum())
        self._episodes += int(dones.sum())
        self._collided_episodes += int((self._collided & dones).sum())
        self._collided[dones] = False
        return True

    def _on_rollout_end(self) -> None:
        self.total_collision_steps += self._collision_steps
        self.total_collided_episodes += self._collided_episodes
        self.total_episodes += self._episodes
        self.logger.record("rollout/collision_steps", self._collision_steps / max(self._steps, 1))
        if self._episodes:
            self.logger.record("rollout/collision_episode_rate", self._collided_episodes / self._episodes)
        self.logger.record("rollout/total_collided_episodes", self.total_collided_episodes)


class AtomicCheckpointCallback(BaseCallback):
    """Saves ``checkpoint.zip`` (atomically) every ``every`` iterations, with ``checkpoint.json``
    holding the timestep count, so ``--resume`` can continue from it.

    :param training_totals: returns the run's statistics to keep with the checkpoint (the
        collision totals of :class:`CollisionStatsCallback`), so a resumed run continues them.
    """

    def __init__(self, directory: Path, every: int = 10, training_totals=None) -> None:
        super().__init__()
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.directory = Path(directory)
        self.every = every
        self.training_totals = training_totals
        self._iterations = 0

    def _on_rollout_start(self) -> None:
        # Called before each rollout, i.e. after the previous iteration's update.
        if self._iterations and self._iterations % self.every == 0:
            self.save()
        self._iterations += 1

    def _on_step(self) -> bool:
        return True

    def save(self) -> Path:
        """Save ``checkpoint.zip``, then what SB3's file leaves out for an exact resume
        (``checkpoint_state.pkl``, :mod:`sb3_rmp2.resume_state`), then ``checkpoint.json``: its
        timesteps and the episodes the monitors had logged, so a resume drops what comes after
        (see ``keep_logged_iterations_up_to``)."""
        import pickle

        from sb3_rmp2.resume_state import STATE_FILE, capture_resume_state

        path = self.directory / "checkpoint.zip"
        atomic_save(self.model, path)
        atomic_write_bytes(pickle.dumps(capture_resume_state(self.model)), self.directory / STATE_FILE)
        state = {"num_timesteps": self.model.num_timesteps, "monitor_rows": monitor_rows(self.directory)}
        if self.training_totals is not None:
            state["training_totals"] = self.training_totals()
        atomic_write_json(state, self.directory / "checkpoint.json")
        return path


class EvaluationHistoryCallback(BaseCallback):
    """Evaluates the deterministic policy every ``every`` iterations and after the last one, and
    writes the history as SB3's ``EvalCallback`` does (``evaluations.npz``: ``timesteps`` (n,),
    ``results`` and ``ep_lengths`` (n, episodes)), which ``rl_zoo3.plots.all_plots`` reads.

    :param evaluate: ``evaluate(model, episodes=, seed=)`` -> :class:`sb3_rmp2.evaluation.Evaluation`.
    :param path: where ``evaluations.npz`` goes; entries already there (a resumed run, trimmed to
        its checkpoint) are kept.
    """

    def __init__(self, evaluate, path: Path, every: int, episodes: int, seed: int) -> None:
        super().__init__()
        if every < 1 or episodes < 1:
            raise ValueError(f"every and episodes must be >= 1, got {every} and {episodes}")
        self.evaluate, self.path, self.every, self.episodes, self.seed = evaluate, Path(path), every, episodes, seed
        self._iterations = 0
        self.timesteps, self.results, self.lengths = [], [], []
        if self.path.exists():
            with np.load(self.path) as saved:
                self.timesteps, self.results, self.lengths = (
                    list(saved[key]) for key in ("timesteps", "results", "ep_lengths")
                )

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # Called before each rollout, i.e. after the previous iteration's update.
        if self._iterations and self._iterations % self.every == 0:
            self.record()
        self._iterations += 1

    def _on_training_end(self) -> None:
        if not self.timesteps or self.timesteps[-1] != self.model.num_timesteps:
            self.record()

    def record(self) -> None:
        evaluation = self.evaluate(self.model, episodes=self.episodes, seed=self.seed)
        self.timesteps.append(self.model.num_timesteps)
        self.results.append(np.asarray(evaluation.episode_returns))
        self.lengths.append(np.asarray(evaluation.episode_lengths))
        self.logger.record("eval/mean_reward", float(np.mean(evaluation.episode_returns)))
        self.logger.record("eval/success_rate", evaluation.success_rate)
        atomic_savez(
            self.path, timesteps=np.array(self.timesteps), results=np.array(self.results), ep_lengths=np.array(self.lengths)
        )
