"""``sb3_rmp2.envs`` in a checkout that lost the ``sb3_rmp2/envs`` link.

The repository keeps the envs at its top (``envs/``) and links ``sb3_rmp2/envs`` to them, so a
checkout, an editable install and the wheel all import them as ``sb3_rmp2.envs``. A checkout
made without symlinks (Git's default on Windows) has a small text file in the link's place; then
this finder maps ``sb3_rmp2.envs`` to the top-level folder itself. Where the link (or the wheel's
real folder) is there, it is never installed.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from pathlib import Path

__all__ = ["find_envs_where_the_link_is_missing"]

_PACKAGE = Path(__file__).resolve().parent
_TOP_LEVEL_ENVS = _PACKAGE.parent / "envs"


class _TopLevelEnvsFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname != "sb3_rmp2.envs":
            return None  # its submodules are found on the package's __path__, the top-level folder
        return importlib.util.spec_from_file_location(
            fullname, _TOP_LEVEL_ENVS / "__init__.py", submodule_search_locations=[str(_TOP_LEVEL_ENVS)]
        )


def find_envs_where_the_link_is_missing() -> bool:
    """Install the finder if ``sb3_rmp2/envs`` is not a package but the checkout's ``envs/`` is.

    :returns: whether it was installed.
    """
    if (_PACKAGE / "envs" / "__init__.py").is_file() or not (_TOP_LEVEL_ENVS / "__init__.py").is_file():
        return False
    if not any(isinstance(finder, _TopLevelEnvsFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, _TopLevelEnvsFinder())
    return True
