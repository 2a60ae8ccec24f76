"""How work runs: worker pools, Ctrl-C, and loops compiled when it pays.

- :mod:`optimizer.runtime.executor`: many independent tasks, in process, on a local pool or on
  Dask (:func:`run_tasks`).
- :mod:`optimizer.runtime.interrupt`: Ctrl-C stops promptly, whatever is running.
- :mod:`optimizer.runtime.tiered`: inner loops run as Python until compiling them (numba)
  pays (:class:`TieredKernels`).

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "run_tasks": "optimizer.runtime.executor",
    "TieredKernels": "optimizer.runtime.tiered",
    "KernelSet": "optimizer.runtime.tiered",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
