"""Studies built on the solvers: many solves, compared or swept.

- :mod:`optimizer.studies.sweep`: feasibility maps over tension and problem fields
  (:func:`run_sweep`): what is swept in :mod:`optimizer.studies.sweep_spec` (:class:`SweepSpec`,
  :class:`Axis`), how a cell is keyed and evaluated in :mod:`optimizer.studies.sweep_cells`,
  the cells kept and exported by :mod:`optimizer.studies.sweep_store` (:func:`read_cells`).
- :mod:`optimizer.studies.moments`: moments about the CoM, thesis App. A-B
  (:func:`iterate_moments`, :func:`walking_study`), on the profiles and segment moments of
  :mod:`optimizer.studies.segment_moments` (:class:`MomentProfile`); App. C's constant
  tensions in :mod:`optimizer.studies.constant_tension` (:func:`tension_study`).
- :mod:`optimizer.studies.compare`: one problem through several solvers, side by side
  (:func:`compare`, in the module of the same name).

Plain functions and dataclasses: the command line that drives them (arguments, messages,
exit statuses) is :mod:`optimizer.cli`.

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "SweepSpec": "optimizer.studies.sweep_spec",
    "Axis": "optimizer.studies.sweep_spec",
    "run_sweep": "optimizer.studies.sweep",
    "SweepResult": "optimizer.studies.sweep",
    "read_cells": "optimizer.studies.sweep_store",
    "CellStore": "optimizer.studies.sweep_store",
    "iterate_moments": "optimizer.studies.moments",
    "walking_study": "optimizer.studies.moments",
    "tension_study": "optimizer.studies.constant_tension",
    "MomentProfile": "optimizer.studies.segment_moments",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
