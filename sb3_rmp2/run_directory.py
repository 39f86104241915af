"""A run's directory: refuse to clobber it, prepare it, resume from its checkpoint with each
logged iteration kept exactly once."""

from __future__ import annotations

import csv
import json
import os
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rmp2.atomic_files import atomic_savez, atomic_write_bytes

__all__ = [
    "RunDirectoryError",
    "check_run_directory",
    "keep_logged_iterations_up_to",
    "load_checkpoint",
    "load_checkpoint_state",
    "prepare_run_directory",
    "run_directory",
]


class RunDirectoryError(ValueError):
    """A run directory holds a run that the command would overwrite, or a damaged checkpoint."""


def run_directory(out: str | Path, name: str, seed: int) -> Path:
    """``<out>/<name>-seed<seed>``, e.g. ``runs/default/npg-rmp2-seed0``."""
    return Path(out) / f"{name}-seed{seed}"


def check_run_directory(directory: Path, resume: bool, overwrite: bool) -> None:
    """Refuse to train into a directory that holds a run, unless ``resume`` or ``overwrite``."""
    if resume or overwrite or not directory.is_dir() or not any(directory.iterdir()):
        return
    raise RunDirectoryError(
        f"{directory} already holds a run: pass --resume to continue it, --overwrite to replace it, or another --out"
    )


def prepare_run_directory(directory: Path, resume: bool, overwrite: bool) -> Path | None:
    """Make the run's directory ready; return the checkpoint to resume from, or None for a fresh run.

    ``overwrite`` deletes the directory; ``resume`` without a checkpoint starts afresh in an
    emptied directory, so a fresh run never reads another run's logs.
    """
    checkpoint = directory / "checkpoint.zip"
    if resume and checkpoint.exists():
        return checkpoint
    check_run_directory(directory, resume, overwrite)
    if directory.exists():
        if resume:
            print(f"{directory}: no checkpoint.zip to resume from, starting afresh", flush=True)
        shutil.rmtree(directory)
    directory.mkdir(parents=True)
    return None


def load_checkpoint(algorithm: type, checkpoint: Path, env, device: str):
    """``algorithm.load(checkpoint)``; a damaged file is reported as such, with its path."""
    try:
        return algorithm.load(checkpoint, env=env, device=device)
    except (zipfile.BadZipFile, ValueError, KeyError, EOFError, RuntimeError) as error:
        raise RunDirectoryError(
            f"checkpoint {checkpoint} is damaged ({type(error).__name__}: {error}); pass --overwrite to start this run afresh"
        ) from error


def load_checkpoint_state(checkpoint: Path) -> dict[str, Any]:
    """What a resume continues from: the checkpoint's ``num_timesteps`` (read from the zip itself),
    the episodes each monitor file had logged and the training collision totals (from
    ``checkpoint.json``; None if that file belongs to another checkpoint, as after a crash between
    writing the two)."""
    try:
        with zipfile.ZipFile(checkpoint) as archive:
            timesteps = int(json.loads(archive.read("data"))["num_timesteps"])
    except (zipfile.BadZipFile, KeyError, ValueError) as error:
        raise RunDirectoryError(
            f"checkpoint {checkpoint} is damaged ({type(error).__name__}: {error}); pass --overwrite to start this run afresh"
        ) from error
    state_path = checkpoint.with_suffix(".json")
    state = json.loads(state_path.read_text()) if state_path.exists() else {}
    matches = state.get("num_timesteps") == timesteps
    return {
        "num_timesteps": timesteps,
        "monitor_rows": state.get("monitor_rows") if matches else None,
        "training_totals": state.get("training_totals") if matches else None,
    }


def keep_logged_iterations_up_to(directory: Path, state: dict[str, Any]) -> None:
    """Before a resume from a checkpoint (``state``: :func:`load_checkpoint_state`), drop what was
    logged after it, which the resumed run logs again, and start new log segments:

    - ``progress*.csv``: rows with ``time/total_timesteps`` past the checkpoint; ``progress.csv``
      moves to ``progress.<k>.csv`` (SB3's CSV logger overwrites it);
    - ``*monitor.csv``: episodes past the recorded count (without one: past the checkpoint's
      timesteps, counting episode lengths); the current files move to ``resumed<k>-<name>``
      (RL Zoo's ``load_results`` reads every ``*monitor.csv`` and orders rows by time);
    - ``evaluations.npz``: evaluations past the checkpoint.

    Files are rewritten through a temporary file and ``os.replace``, so an interruption loses nothing.
    """
    timesteps = state["num_timesteps"]
    segments = sorted(directory.glob("progress*.csv"))
    for path in segments:
        with open(path, newline="") as handle:
            reader = csv.DictReader(handle)
            columns, rows = reader.fieldnames or [], list(reader)
        kept = [row for row in rows if float(row.get("time/total_timesteps") or 0) <= timesteps]
        if len(kept) < len(rows):
            temporary = path.with_name(path.name + ".tmp")
            with open(temporary, "w", newline="") as handle:
                writer = csv.DictWriter(handle, columns)
                writer.writeheader()
                writer.writerows(kept)
            os.replace(temporary, path)
    current = directory / "progress.csv"
    if current.exists():
        current.rename(directory / f"progress.{len(segments)}.csv")

    monitors = sorted(directory.glob("*monitor.csv"))
    current_monitors = [path for path in monitors if not path.name.startswith("resumed")]
    resumes = 1 + len({path.name.split("-", 1)[0] for path in monitors if path.name.startswith("resumed")})
    for path in monitors:
        header, columns, *rows = path.read_text().splitlines()
        recorded = (state.get("monitor_rows") or {}).get(path.name)
        if recorded is None:  # keep the episodes that fit in the checkpoint's timesteps
            per_file = timesteps / max(1, len(current_monitors))
            lengths = np.cumsum([int(row.split(",")[1]) for row in rows]) if rows else np.array([])
            recorded = int(np.searchsorted(lengths, per_file, side="right"))
        if recorded < len(rows):
            atomic_write_bytes(("\n".join([header, columns, *rows[:recorded]]) + "\n").encode(), path)
    for path in current_monitors:
        path.rename(directory / f"resumed{resumes}-{path.name}")

    history = directory / "evaluations.npz"
    if history.exists():
        with np.load(history) as saved:
            arrays = {key: saved[key] for key in saved.files}
        kept = arrays["timesteps"] <= timesteps
        if not kept.all():
            atomic_savez(history, **{key: value[kept] for key, value in arrays.items()})
