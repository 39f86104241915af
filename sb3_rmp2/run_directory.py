"""A run's directory: refuse to clobber it, prepare it, resume from its checkpoint with each
logged iteration kept exactly once."""

from __future__ import annotations

import csv
import os
import shutil
import zipfile
from pathlib import Path

__all__ = [
    "RunDirectoryError",
    "check_run_directory",
    "keep_logged_iterations_up_to",
    "load_checkpoint",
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


def keep_logged_iterations_up_to(directory: Path, timesteps: int) -> None:
    """Before a resume: drop, from every ``progress*.csv`` segment, the rows logged after the
    checkpoint (``time/total_timesteps > timesteps``, which the resumed run logs again), then move
    ``progress.csv`` to ``progress.<k>.csv`` (SB3's CSV logger overwrites it). Segments are
    rewritten through a temporary file and ``os.replace``, so an interruption loses no row."""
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
