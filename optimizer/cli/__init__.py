"""The ``mcsynth`` command line (``python -m optimizer.cli`` runs it too).

- :mod:`optimizer.cli.main`: the parser and the verbs; ``main(argv)`` returns the exit
  status (0 done, 1 check failed, 2 bad input, 130 interrupted, 141 closed pipe).
- :mod:`optimizer.cli.compare`, :mod:`optimizer.cli.moments`, :mod:`optimizer.cli.sweep`: the
  arguments of the study verbs and what they print; the studies themselves are plain
  functions in :mod:`optimizer.studies`.
- :mod:`optimizer.cli.arguments`: argument types and groups the verbs share.
- :mod:`optimizer.cli.show`: the description ``mcsynth show`` prints (:func:`describe_problem`).

``main`` is not re-exported here: ``optimizer.cli.main`` names the module.

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "describe_problem": "optimizer.cli.show",
    "build_parser": "optimizer.cli.main",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
