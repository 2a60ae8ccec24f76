"""The one result type of every solver (SOLUTION_SCHEMA.md, docs/physics.md §12).

- :mod:`optimizer.solution.record`: :class:`Solution` (path, contacts, phases, samples and
  the blocks below; ``solution.json`` read and written) and its :class:`Status`;
- :mod:`optimizer.solution.phases`: the typed blocks of the motion's course: :class:`Phase`,
  :class:`Transition` (:class:`Polyfit`), :class:`CornerImpulse`;
- :mod:`optimizer.solution.blocks`: the other typed blocks: :class:`Objective`,
  :class:`Metrics`, :class:`SolveInfo` with the :class:`SearchRecord` (:class:`SearchCell`,
  :class:`SearchMap`, :class:`Start`), :class:`Limits`, and the :class:`Failure` that names
  the constraint, contact and sample that broke;
- :mod:`optimizer.solution.samples`: :class:`Samples`, the time-ordered nodes of a motion;
- :mod:`optimizer.solution.check`: the physics re-check every answer passes (balance,
  cones, reach, tension, kinematics, phases, path), its tolerances and :data:`INVARIANTS`;
- :mod:`optimizer.solution.report`: what the check finds, :class:`CheckReport` and its
  :class:`Violation` s;
- :mod:`optimizer.solution.jsonform`: the file's JSON form (conversion, layout, reading
  checks, whole-or-nothing writes).

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "Solution": "optimizer.solution.record",
    "Status": "optimizer.solution.record",
    "Samples": "optimizer.solution.samples",
    "CheckReport": "optimizer.solution.report",
    "Violation": "optimizer.solution.report",
    "INVARIANTS": "optimizer.solution.check",
    "DENSE_INVARIANTS": "optimizer.solution.check",
    "Transition": "optimizer.solution.phases",
    "Polyfit": "optimizer.solution.phases",
    "CornerImpulse": "optimizer.solution.phases",
    "Phase": "optimizer.solution.phases",
    "Objective": "optimizer.solution.blocks",
    "Metrics": "optimizer.solution.blocks",
    "SolveInfo": "optimizer.solution.blocks",
    "SearchRecord": "optimizer.solution.blocks",
    "SearchCell": "optimizer.solution.blocks",
    "SearchMap": "optimizer.solution.blocks",
    "Start": "optimizer.solution.blocks",
    "Limits": "optimizer.solution.blocks",
    "Failure": "optimizer.solution.blocks",
    "SCHEMA": "optimizer.solution.jsonform",
    "SOLUTION_FILE": "optimizer.solution.jsonform",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
