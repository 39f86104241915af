"""Where an experiment's runs execute: a local process pool, or Ray (one machine or a cluster).

An experiment is a flat list of :class:`RunTask` (configurations × seeds × grid points);
:func:`run_tasks` runs them all, at most ``workers`` at a time locally or one CPU each on Ray,
shows each finished run, retries a run that raised once, and reports those that failed twice
(:class:`RunsFailedError`, after every other run finished). Each run returns its summary and the
files of its run directory, so the driver can aggregate runs that ran on another machine: the
driver writes those files where the run wrote them on its own node.

Ray core, not Ray Tune: a run already checkpoints, resumes and logs itself (docs/training.md), and
the grid is a flat list; Tune would add a second trial directory, checkpoint format and result
store around each run. Search with schedulers and samplers is RL Zoo + Optuna's job (``sb3_rmp2.zoo``).
"""

from __future__ import annotations

import os
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sb3_rmp2.atomic_files import atomic_write_bytes
from sb3_rmp2.training import MissingExtraError, TrainConfig

__all__ = ["EXECUTORS", "RunOutcome", "RunTask", "RunsFailedError", "check_ray_installed", "run_tasks", "train_task"]

EXECUTORS = ("process", "ray")
ATTEMPTS = 2
"""A run that raises is tried once more, then reported."""
RETURNED_FILES_LIMIT = 64 * 2**20
"""A run directory larger than this (bytes) is not sent back to the driver (its summary still is)."""


@dataclass(frozen=True)
class RunTask:
    """One run of an experiment: ``config`` trained with ``seed``, shown as ``label``."""

    label: str
    config: TrainConfig
    seed: int

    def __str__(self) -> str:
        return f"{self.label} seed {self.seed}"


@dataclass
class RunOutcome:
    """What a finished run sends back: its summary and its run directory's files (path -> bytes)."""

    summary: dict[str, Any]
    files: dict[str, bytes]


class RunsFailedError(RuntimeError):
    """Runs of an experiment failed on every attempt; the others finished and are on disk."""

    def __init__(self, failures: dict[str, str]) -> None:
        self.failures = failures
        lines = "\n".join(f"  {task}: {error.strip().splitlines()[-1]}" for task, error in failures.items())
        super().__init__(
            f"{len(failures)} run(s) failed {ATTEMPTS} times:\n{lines}\nre-run the same command to retry them"
            " (finished runs are skipped)"
        )


def train_task(task: RunTask) -> RunOutcome:
    """Train ``task`` in this process with one torch thread; return its summary and files."""
    import torch

    from sb3_rmp2.training import train_run

    torch.set_num_threads(1)
    summary = train_run(task.config, task.seed)
    return RunOutcome(summary, run_files(Path(summary["directory"])))


def run_files(directory: Path) -> dict[str, bytes]:
    """The files under ``directory`` (relative path -> contents), or none above the size limit."""
    paths = [path for path in directory.rglob("*") if path.is_file() and not path.name.endswith(".tmp")]
    if sum(path.stat().st_size for path in paths) > RETURNED_FILES_LIMIT:
        return {}
    return {str(path.relative_to(directory)): path.read_bytes() for path in paths}


def write_run_files(directory: Path, files: dict[str, bytes]) -> None:
    """Write a run's returned files on the driver, each atomically, skipping identical ones."""
    for name, contents in files.items():
        path = directory / name
        if path.exists() and path.read_bytes() == contents:
            continue  # the run ran on this machine (or shares its disk)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(contents, path)


def run_tasks(
    tasks: Sequence[RunTask],
    executor: str = "process",
    workers: int = 1,
    ray_address: str | None = None,
    train: Callable[[RunTask], RunOutcome] = train_task,
) -> list[dict[str, Any]]:
    """Run every task; return their summaries in the order of ``tasks``.

    :param executor: ``"process"``: a local pool of ``workers`` processes (``workers=1``: in this
        process); ``"ray"``: Ray tasks of one CPU each, on the cluster at ``ray_address`` (or
        ``RAY_ADDRESS``), else on a local Ray of ``workers`` CPUs started and stopped here.
    :param train: the function a worker runs (tests replace it).
    :raises RunsFailedError: after all tasks ended, if any failed on both attempts.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"--executor must be one of {EXECUTORS}, got {executor!r}")
    if not tasks:
        return []
    if executor == "ray":
        submit, shutdown = _ray_submitter(train, workers, ray_address)
    elif workers == 1:
        submit, shutdown = _inline_submitter(train), lambda: None
    else:
        pool = ProcessPoolExecutor(min(workers, len(tasks)))
        submit, shutdown = (lambda task: pool.submit(train, task)), pool.shutdown
    try:
        return _drive(tasks, submit)
    finally:
        shutdown()


def _drive(tasks: Sequence[RunTask], submit: Callable[[RunTask], Future]) -> list[dict[str, Any]]:
    """Submit every task, collect them as they finish (retrying a failure once), print progress."""
    start = time.perf_counter()
    pending = {submit(task): (index, 1) for index, task in enumerate(tasks)}
    summaries: list[dict[str, Any] | None] = [None] * len(tasks)
    failures: dict[str, str] = {}
    finished = 0
    while pending:
        done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for future in done:
            index, attempt = pending.pop(future)
            task = tasks[index]
            try:
                outcome = future.result()
            except Exception as error:  # the run raised (or its worker died): retry once, then report
                message = "".join(traceback.format_exception_only(type(error), error))
                if isinstance(error, MissingExtraError) or attempt >= ATTEMPTS:
                    failures[str(task)] = message
                    print(f"[{finished}/{len(tasks)}] {task} FAILED on attempt {attempt}: {message.strip()}", flush=True)
                else:
                    print(f"{task} failed on attempt {attempt} ({message.strip()}); retrying", flush=True)
                    pending[submit(task)] = (index, attempt + 1)
                continue
            write_run_files(Path(outcome.summary["directory"]), outcome.files)
            summaries[index] = outcome.summary
            finished += 1
            print(
                f"[{finished}/{len(tasks)}] {task} finished: {outcome.summary['iterations']} iterations in"
                f" {outcome.summary['wall_seconds']:.0f} s ({time.perf_counter() - start:.0f} s since the start)",
                flush=True,
            )
    if failures:
        raise RunsFailedError(failures)
    return [summary for summary in summaries if summary is not None]


def _inline_submitter(train: Callable[[RunTask], RunOutcome]) -> Callable[[RunTask], Future]:
    """Run each task now, in this process, as an already finished future."""

    def submit(task: RunTask) -> Future:
        future: Future = Future()
        try:
            future.set_result(train(task))
        except Exception as error:
            future.set_exception(error)
        return future

    return submit


def check_ray_installed():
    """The ``ray`` module, or a :class:`MissingExtraError` naming the extra."""
    try:
        import ray
    except ImportError:
        raise MissingExtraError("--executor ray needs Ray, which is not installed: pip install 'sb3_rmp2[ray]'") from None
    return ray


def _ray_submitter(
    train: Callable[[RunTask], RunOutcome], workers: int, address: str | None
) -> tuple[Callable[[RunTask], Future], Callable[[], None]]:
    """Ray tasks of one CPU each; a local Ray of ``workers`` CPUs unless an address is given."""
    ray = check_ray_installed()
    address = address or os.environ.get("RAY_ADDRESS")
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            # Ray starts its workers at niceness 15, below everything else on the machine; here the
            # runs are the work (beside CI's other tests they took 250 s instead of ~50 s).
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, _system_config={"worker_niceness": 0})
    # Ray retries a task whose worker process died (max_retries); a raised exception comes back
    # to _drive, which retries it once and reports it.
    remote = ray.remote(num_cpus=1, max_retries=1, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})(train)

    def submit(task: RunTask) -> Future:
        return remote.remote(task).future()

    def shutdown() -> None:
        if started_here:
            ray.shutdown()

    return submit, shutdown
