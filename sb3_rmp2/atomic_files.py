"""Files written whole or not at all: through a temporary file beside the target and ``os.replace``,
so a crash (or a kill) leaves the old file intact. Checkpoints, run summaries, evaluation histories,
the executors' results and the robot files the self-collision tool writes go through these.

No SB3 import: ``atomic_save`` calls the model's own ``save``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_save", "atomic_savez", "atomic_write_bytes", "atomic_write_json"]


def atomic_save(model, path: Path) -> None:
    """``model.save(path)`` through a temporary file and ``os.replace``: a crash leaves the old file intact."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    model.save(temporary)
    os.replace(temporary, path)


def atomic_write_bytes(data: bytes, path: Path) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_bytes(data)
    os.replace(temporary, path)


def atomic_write_json(data: dict[str, Any], path: Path) -> None:
    atomic_write_bytes(json.dumps(data, indent=2, default=str).encode(), path)


def atomic_savez(path: Path, **arrays: np.ndarray) -> None:
    """``np.savez(path, **arrays)`` through a temporary file and ``os.replace``."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp.npz")
    np.savez(temporary, **arrays)
    os.replace(temporary, path)
