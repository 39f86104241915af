"""The settings of a graph's modules, saved with its parameters so that a loaded policy is the saved one.

SB3 saves a policy as its constructor keywords and its ``state_dict``; loading builds the policy
again with *today's* defaults and copies the parameters in. For an RMP² graph that is not enough:
most of what determines its actions is not a parameter (a barrier's gain and lookahead, the
tuned prior's gains, the residual's yield distance, action scales), and a changed default would
silently change every saved policy (issue 32). :class:`sb3_rmp2.rmp.graph.RMPGraph` therefore
puts the record of :func:`module_settings` into its ``state_dict`` (``get_extra_state``), and
loading restores it (:func:`restore_module_settings`) over whatever today's constructor chose.

A setting is every public attribute of every submodule whose value is plain data: numbers,
strings, booleans, ``None``, tensors that are not parameters or buffers, frozen dataclasses of
those (specs), and tuples, lists and dicts of them. The record holds only such data, so
``torch.load(weights_only=True)``, which SB3 uses, reads it.
"""

from __future__ import annotations

import dataclasses
import importlib
import warnings
from typing import Any

import torch
from torch import nn

__all__ = ["SETTINGS_FORMAT", "SavedSettingsError", "module_settings", "restore_module_settings"]

SETTINGS_FORMAT = 1
_DATACLASS = "__dataclass__"
_UNRECORDED = object()


class SavedSettingsError(ValueError):
    """A saved graph's settings cannot be restored by this version of the code."""


def _plain(value: Any) -> Any:
    """``value`` as plain data, or :data:`_UNRECORDED` for what is not (modules, callables, objects)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, torch.Tensor):
        return value.detach().clone()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {item.name: _plain(getattr(value, item.name)) for item in dataclasses.fields(value)}
        if any(field is _UNRECORDED for field in fields.values()):
            return _UNRECORDED
        return {_DATACLASS: f"{type(value).__module__}:{type(value).__qualname__}", **fields}
    if isinstance(value, (tuple, list)):
        items = [_plain(item) for item in value]
        return _UNRECORDED if any(item is _UNRECORDED for item in items) else type(value)(items)
    if isinstance(value, dict) and all(isinstance(key, str) for key in value):
        items = {key: _plain(item) for key, item in value.items()}
        return _UNRECORDED if any(item is _UNRECORDED for item in items.values()) else items
    return _UNRECORDED


def _rebuilt(saved: Any) -> Any:
    """The value of a plain record (dataclasses built again from their class path)."""
    if isinstance(saved, dict) and _DATACLASS in saved:
        module_name, _, qualname = saved[_DATACLASS].partition(":")
        cls: Any = importlib.import_module(module_name)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        return cls(**{key: _rebuilt(item) for key, item in saved.items() if key != _DATACLASS})
    if isinstance(saved, dict):
        return {key: _rebuilt(item) for key, item in saved.items()}
    if isinstance(saved, (tuple, list)):
        return type(saved)(_rebuilt(item) for item in saved)
    return saved.clone() if isinstance(saved, torch.Tensor) else saved


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        return isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor) and a.shape == b.shape and torch.equal(a, b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[key], b[key]) for key in a)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def _settings(module: nn.Module, skip: tuple[str, ...]) -> dict[str, Any]:
    settings = {}
    for name, value in vars(module).items():
        if name.startswith("_") or name == "training" or name in skip:
            continue
        plain = _plain(value)
        if plain is not _UNRECORDED:
            settings[name] = plain
    return settings


def _class_path(module: nn.Module) -> str:
    return f"{type(module).__module__}:{type(module).__qualname__}"


def module_settings(root: nn.Module, version: str, runtime: tuple[str, ...] = ()) -> dict[str, Any]:
    """The record of every submodule's settings: ``{"format", "version", "modules": {path:
    {"class": "module:Qualname", "settings": {name: value}}}}``; ``runtime`` names attributes of
    ``root`` that say how to compute rather than what (a backend) or what happened in this process
    (timings, a compile that failed), and are left out."""
    modules = {
        path: {"class": _class_path(module), "settings": _settings(module, runtime if module is root else ())}
        for path, module in root.named_modules()
    }
    return {"format": SETTINGS_FORMAT, "version": version, "modules": modules}


def restore_module_settings(root: nn.Module, record: dict[str, Any], version: str, runtime: tuple[str, ...] = ()) -> list[str]:
    """Set every saved setting on ``root``'s modules; return the ``path.name`` of each one whose
    value today's constructor had chosen differently.

    :raises SavedSettingsError: the module tree differs (a module missing, added or of another
        class) or a saved setting is no attribute of today's module (an argument that no longer
        exists); the message names it and the version that saved it.
    """
    saved_by = record.get("version", "an unknown version")
    where = f"(saved by sb3_rmp2 {saved_by}, this is {version})"
    if record.get("format") != SETTINGS_FORMAT:
        found = record.get("format")
        raise SavedSettingsError(f"the saved graph's settings have format {found!r}, not {SETTINGS_FORMAT} {where}")
    modules = dict(root.named_modules())
    saved_modules = record["modules"]
    for path in sorted(set(modules) ^ set(saved_modules)):
        state = "is not in today's graph" if path in saved_modules else "was not in the saved graph"
        raise SavedSettingsError(f"the module {path or '<graph>'!r} {state} {where}")
    changed, added = [], []
    for path, saved in saved_modules.items():
        module = modules[path]
        today_class = _class_path(module)
        if saved["class"] != today_class:
            label = path or "<graph>"
            raise SavedSettingsError(f"the module {label!r} was a {saved['class']}, today's is a {today_class} {where}")
        for name, value in saved["settings"].items():
            if name not in vars(module):
                raise SavedSettingsError(
                    f"the saved setting {path + '.' if path else ''}{name} = {value!r} is no attribute of today's "
                    f"{type(module).__name__} {where}"
                )
            current = _plain(vars(module)[name])
            if not _same(current, value):
                setattr(module, name, _rebuilt(value))
                changed.append(f"{path + '.' if path else ''}{name}")
        today = _settings(module, runtime if module is root else ())
        added += [f"{path + '.' if path else ''}{name}" for name in today if name not in saved["settings"]]
    if saved_by != version:
        new = f"; settings new since, at today's defaults: {', '.join(added)}" if added else ""
        warnings.warn(f"loading an RMP² graph {where}: its saved settings are restored{new}", stacklevel=3)
    return changed
