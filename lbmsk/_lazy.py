"""Lazy public names for a package's ``__init__`` (PEP 562): ``import lbmsk.dynamics`` stays cheap,
and a name's module (Pinocchio, the optimisers, CasADi) loads on first use. The CLI's start-up
depends on this: `lbmsk --help` imports no package's heavy modules.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, names: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` exporting each name from its module
    (``{"Motion": "lbmsk.model.motion"}``); a resolved name is cached in the package's namespace."""

    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(importlib.import_module(package), name, value)
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(importlib.import_module(package)), *names})

    return __getattr__, __dir__
