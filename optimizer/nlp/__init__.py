"""The multi-phase direct-collocation NLP, in CasADi, solved by IPOPT (docs/physics.md §9).

- :mod:`optimizer.nlp.problem`: the mathematics of the program and the solve
  (:func:`solve_nlp`, :func:`solve_problem`: starts, dense rounds, the exploration of
  switches across corners).
- :mod:`optimizer.nlp.options`: :class:`NlpOptions` and the constants every stage shares.
- :mod:`optimizer.nlp.build`: :func:`build_nlp`, which writes the program; its named
  variable and constraint blocks are in :mod:`optimizer.nlp.blocks`, one node's physics
  as CasADi expressions in :mod:`optimizer.nlp.expressions`.
- :mod:`optimizer.nlp.program`: :class:`BuiltNlp`, the frozen record of what was built,
  and its IPOPT run state (:class:`~optimizer.nlp.program.IpoptRun`).
- :mod:`optimizer.nlp.evaluate`: reading a decision vector back (stage values, the dense
  states, the back-off of a row short between nodes).
- :mod:`optimizer.nlp.layout`: the stages (fixed contacts, one smooth path piece) and the
  starting points.
- :mod:`optimizer.nlp.trajectory`: motions sampled in time that guide the layout (warm
  starts, prescribed motions, the cold guess).
- :mod:`optimizer.nlp.result`: from a decision vector to a checked Solution.
- :mod:`optimizer.nlp.native_output`: what CasADi and IPOPT print, caught into our logger.

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "NlpOptions": "optimizer.nlp.options",
    "BuiltNlp": "optimizer.nlp.program",
    "build_nlp": "optimizer.nlp.build",
    "solve_nlp": "optimizer.nlp.problem",
    "solve_problem": "optimizer.nlp.problem",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
