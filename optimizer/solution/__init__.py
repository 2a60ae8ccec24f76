"""The one result type of every solver (SOLUTION_SCHEMA.md, SPEC section 12).

- :mod:`optimizer.solution.core`: :class:`Solution` (path, contacts, samples, transitions,
  objective, solve info; ``solution.json`` read and written), its :class:`Status` and the
  physics re-check every answer passes, :class:`CheckReport` (balance, cones, tension,
  kinematics), with :class:`Samples` and :class:`Violation`.

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "Solution": "optimizer.solution.core",
    "Status": "optimizer.solution.core",
    "CheckReport": "optimizer.solution.core",
    "Samples": "optimizer.solution.core",
    "Violation": "optimizer.solution.core",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
