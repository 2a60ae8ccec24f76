"""The multi-phase direct-collocation NLP, in CasADi, solved by IPOPT (SPEC section 9).

- :mod:`optimizer.nlp.problem`: the program's variable and constraint blocks
  (:func:`build_nlp`, :class:`BuiltNlp`), its options (:class:`NlpOptions`) and the solve
  (:func:`solve_nlp`, :func:`solve_problem`).
- :mod:`optimizer.nlp.layout`: the stages (fixed contacts, one smooth path piece) and the
  starting points.
- :mod:`optimizer.nlp.result`: from a decision vector to a checked Solution.
- :mod:`optimizer.nlp.native_output`: what CasADi and IPOPT print, caught into our logger.

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "NlpOptions": "optimizer.nlp.problem",
    "BuiltNlp": "optimizer.nlp.problem",
    "build_nlp": "optimizer.nlp.problem",
    "solve_nlp": "optimizer.nlp.problem",
    "solve_problem": "optimizer.nlp.problem",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
