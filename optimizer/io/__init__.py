"""Result folders on disk: written whole or not at all, never over foreign files.

- :mod:`optimizer.io.output`: staged result folders (:func:`write_result`,
  :func:`write_folder`, :func:`staged`).
- :mod:`optimizer.io.files`: the permissions of what is written atomically.

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "write_result": "optimizer.io.output",
    "write_folder": "optimizer.io.output",
    "staged": "optimizer.io.output",
    "check_out": "optimizer.io.output",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
