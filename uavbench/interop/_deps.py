"""Import an optional MARL library, or fail with an error that names the extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["INTEROP_EXTRA", "MissingInteropDependency", "require"]

#: The pyproject extra that installs every library this sub-package talks to.
INTEROP_EXTRA = "interop"


class MissingInteropDependency(ModuleNotFoundError):
    """An optional library of `uavbench.interop` is not installed."""


def require(module: str, purpose: str) -> ModuleType:
    """Import `module` (e.g. "torchrl"), or raise `MissingInteropDependency` naming the extra."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        top = module.split(".")[0]
        if exc.name is not None and exc.name.split(".")[0] != top:
            raise  # the library is there but one of its own dependencies is broken: show that
        raise MissingInteropDependency(
            f"{purpose} needs {top!r}, which is not installed: pip install 'uavbench[{INTEROP_EXTRA}]'",
            name=top,
        ) from exc
