"""Run a function right after a module is first imported (or now, if it already is).

``import sb3_rmp2`` must stay cheap and torch-only (``from sb3_rmp2 import rmp2`` loads no SB3 or
Gymnasium), yet ``PPO("RMP2Policy", ...)`` and ``gym.make("sb3_rmp2/...")`` must work after it
in whatever order a user imports things. So the registrations wait for their libraries: a finder
at the front of ``sys.meta_path`` wraps the loader of each awaited module and calls the
callbacks once the module's body has run.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from collections.abc import Callable

__all__ = ["when_imported"]


class _CallbacksAfterLoading(importlib.abc.Loader):
    def __init__(self, loader: importlib.abc.Loader, callbacks: list[Callable[[], None]]) -> None:
        self.loader = loader
        self.callbacks = callbacks

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module) -> None:
        module.__loader__ = module.__spec__.loader = self.loader  # the module keeps its own loader
        self.loader.exec_module(module)
        for callback in self.callbacks:
            callback()

    def __getattr__(self, name: str):
        return getattr(self.loader, name)


class _PostImportFinder(importlib.abc.MetaPathFinder):
    def __init__(self) -> None:
        self.waiting: dict[str, list[Callable[[], None]]] = {}

    def find_spec(self, fullname, path, target=None):
        if fullname not in self.waiting:
            return None
        callbacks = self.waiting.pop(fullname)
        spec = importlib.util.find_spec(fullname) if "." not in fullname else None  # top-level modules only
        if spec is None or spec.loader is None:
            return None
        spec.loader = _CallbacksAfterLoading(spec.loader, callbacks)
        return spec


_FINDER = _PostImportFinder()


def when_imported(module_name: str, callback: Callable[[], None]) -> None:
    """Call ``callback()`` once the top-level module ``module_name`` is imported: now if it is
    already, else right after its first import completes."""
    if module_name in sys.modules:
        callback()
        return
    if _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)
    _FINDER.waiting.setdefault(module_name, []).append(callback)
