"""The thesis's recursion baseline: phase curves integrated and joined (docs/physics.md §5).

- :mod:`optimizer.recursion.plan`: the planners (``plan``, :func:`plan_walking`,
  :func:`plan_leap`, :func:`plan_prescribed`) and their :class:`RecursionPlan`.
- :mod:`optimizer.recursion.rules`: what the integrator asks at each state (the moment
  along the path, the single- and two-contact acceleration rules, speed caps).
- :mod:`optimizer.recursion.assembly`: curves cut, joined, sampled and checked into a Solution.
- :mod:`optimizer.recursion.phase_curve`: integration of s_ddot = u(s, s_dot) into a
  :class:`PhaseCurve` (thesis Eqs. 2.22-2.23).
- :mod:`optimizer.recursion.transitions`: where neighbouring phase curves meet
  (:func:`find_transition`, :class:`Transition`).

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "RecursionPlan": "optimizer.recursion.plan",
    "PlanningError": "models.errors",
    "plan_walking": "optimizer.recursion.plan",
    "plan_leap": "optimizer.recursion.plan",
    "plan_prescribed": "optimizer.recursion.plan",
    "PhaseCurve": "optimizer.recursion.phase_curve",
    "integrate": "optimizer.recursion.phase_curve",
    "Transition": "optimizer.recursion.transitions",
    "NoTransitionError": "models.errors",
    "find_transition": "optimizer.recursion.transitions",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
