"""Runs on disk, read back: the model of a run directory (its algorithm from the ``config.json``
train.py wrote beside it, checked against the env it names), its env and its evaluation suite."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sb3_rmp2.run_config import ALGORITHMS, json_object
from sb3_rmp2.run_evaluation import evaluation_suite
from sb3_rmp2.run_factories import algorithm_class
from sb3_rmp2.run_inputs import check_model_file, check_model_fits_env, read_run_config

__all__ = ["load_run_model", "saved_run_config", "saved_run_env", "saved_run_evaluation_suite"]


def saved_run_config(model_path: Path) -> dict[str, Any] | None:
    """The ``config.json`` that train.py wrote beside a saved model, or None."""
    return read_run_config(model_path)


def load_run_model(model_path: Path, algorithm: str | None = None):
    """Load a saved model; the algorithm comes from the config.json train.py writes beside it.
    A file that is no model archive, a config.json that is not train.py's, or a model that does
    not fit the env its config.json names is refused in one line naming the file."""
    model_path = Path(model_path)
    check_model_file(model_path)
    saved = saved_run_config(model_path)
    if algorithm is None:
        if saved is None:
            raise FileNotFoundError(
                f"{model_path.parent / 'config.json'} not found: pass --algorithm for a model train.py did not write"
            )
        algorithm = saved.get("algorithm")
        where = f"{model_path.parent / 'config.json'}: algorithm"
    else:
        where = "--algorithm"
    if algorithm not in ALGORITHMS:
        raise ValueError(f"{where} must be one of {ALGORITHMS}, got {algorithm!r}")
    try:
        model = algorithm_class(algorithm).load(model_path, device="cpu")
    except (KeyError, ValueError, RuntimeError, EOFError) as error:  # an archive of another algorithm or version
        raise ValueError(f"{model_path} does not load as a {algorithm} model: {type(error).__name__}: {error}") from None
    if saved is not None and "env" in saved:
        check_model_fits_env(model, *saved_run_env(model_path), model_path)
    return model


def saved_run_env(model_path: Path) -> tuple[str, dict[str, Any]]:
    """The env id and env arguments of a saved run, from its config.json (point reach without
    arguments if it names none; older config.json files hold the arguments as JSON text)."""
    saved = saved_run_config(model_path) or {}
    env_kwargs = saved.get("env_kwargs") or {}
    if isinstance(env_kwargs, str):
        env_kwargs = json_object(env_kwargs, "config.json: env_kwargs")
    return saved.get("env", "sb3_rmp2/PointReach-v0"), env_kwargs


def saved_run_evaluation_suite(model_path: Path) -> dict[str, Any]:
    """The evaluation suite of a saved run: its env and env arguments from config.json (point reach if none)."""
    return evaluation_suite(*saved_run_env(model_path))
