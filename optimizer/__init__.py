"""Everything that solves, and its one entry point.

    import optimizer, problems
    solution = optimizer.solve(problems.load("leap"), "nlp")

- :func:`solve` (:mod:`optimizer.api`): a problem through a named solver, re-checked once;
  :class:`Solution` (:mod:`optimizer.solution`) the answer, its check and its JSON file.
- :data:`SOLVERS` (:mod:`optimizer.solvers`): the solvers by name, one protocol
  (:class:`Solver`), one frozen options class each: :class:`NlpOptions` (the collocation
  NLP, :mod:`optimizer.nlp`), :class:`RecursionOptions` (the thesis's phase-curve
  recursion, :mod:`optimizer.recursion`), :class:`QpOptions` (the fixed-geometry LP and
  cone programs, :mod:`optimizer.fixed_geometry`, :mod:`optimizer.convex`).
- Studies: :mod:`optimizer.sweep` (feasibility maps), :mod:`optimizer.moments` (moments
  about the CoM), :mod:`optimizer.compare` (solvers side by side).
- Figures and files: :mod:`optimizer.plots`, :mod:`optimizer.page`, :mod:`optimizer.output`;
  the command line: :mod:`optimizer.cli`.

The names here are imported on first use, so that ``import optimizer.cli`` (and every
figure worker) loads no solver it does not run.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from optimizer.api import solve
    from optimizer.nlp import NlpOptions
    from optimizer.solution import CheckReport, Solution, Status
    from optimizer.solvers import SOLVERS, QpOptions, RecursionOptions, Solver

#: name -> the module it comes from
_EXPORTS = {
    "solve": "optimizer.api",
    "Solution": "optimizer.solution", "Status": "optimizer.solution", "CheckReport": "optimizer.solution",
    "SOLVERS": "optimizer.solvers", "Solver": "optimizer.solvers",
    "RecursionOptions": "optimizer.solvers", "QpOptions": "optimizer.solvers",
    "NlpOptions": "optimizer.nlp",
}

__all__ = ["SOLVERS", "CheckReport", "NlpOptions", "QpOptions", "RecursionOptions", "Solution", "Solver", "Status",
           "solve"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'optimizer' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
