"""Everything that solves, and its one entry point.

    import optimizer, problems
    solution = optimizer.solve(problems.load("leap"), "nlp")

- :func:`solve` (:mod:`optimizer.api`): a problem through a named solver, re-checked once;
  :class:`Solution` (:mod:`optimizer.solution`) the answer, its check and its JSON file.
- :data:`SOLVERS` (:mod:`optimizer.solvers`): the solvers by name, one protocol
  (:class:`Solver`), one frozen options class each: :class:`NlpOptions` (the collocation
  NLP, :mod:`optimizer.nlp`), :class:`RecursionOptions` (the thesis's phase-curve
  recursion, :mod:`optimizer.recursion`), :class:`QpOptions` (the LP and cone programs on
  a fixed geometry, :mod:`optimizer.fixed_geometry`); :mod:`optimizer.search` chooses the
  switch points and placements they start from.
- :mod:`optimizer.studies`: feasibility maps (sweep), moments about the CoM, solvers side
  by side (compare).
- :mod:`optimizer.figures` (plots, animation, the report page), :mod:`optimizer.io`
  (result folders), :mod:`optimizer.runtime` (worker pools, Ctrl-C, compiled loops), and
  the command line :mod:`optimizer.cli`.

Each package's ``__init__`` is its face: a docstring of what lives there and the names it
exports. The names are imported on first use (:mod:`optimizer._faces`), so that
``import optimizer.cli`` (and every figure worker) loads no solver it does not run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from optimizer._faces import lazy_exports

if TYPE_CHECKING:
    from optimizer.api import solve
    from optimizer.nlp.options import NlpOptions
    from optimizer.solution import CheckReport, Solution, Status
    from optimizer.solvers import SOLVERS, QpOptions, RecursionOptions, Solver

#: name -> the module it comes from
_EXPORTS = {
    "solve": "optimizer.api",
    "Solution": "optimizer.solution", "Status": "optimizer.solution",
    "CheckReport": "optimizer.solution",
    "SOLVERS": "optimizer.solvers", "Solver": "optimizer.solvers",
    "RecursionOptions": "optimizer.solvers", "QpOptions": "optimizer.solvers",
    "NlpOptions": "optimizer.nlp.options",
}

__all__ = ["SOLVERS", "CheckReport", "NlpOptions", "QpOptions", "RecursionOptions", "Solution", "Solver", "Status",
           "solve"]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
