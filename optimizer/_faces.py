"""Package faces whose names are imported on first use.

Each package of :mod:`optimizer` lists the names it exports and the module each comes
from; :func:`lazy_exports` gives the package the module-level ``__getattr__`` and
``__dir__`` (PEP 562) that import that module when a name is first read. Importing a
package therefore loads none of its modules, so ``import optimizer.cli`` and every
figure worker pay only for the solvers and libraries they use.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(package: str, exports: dict[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose ``exports`` map name -> module."""
    namespace = importlib.import_module(package).__dict__

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
