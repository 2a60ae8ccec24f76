"""Figures and the report page (docs/physics.md §12): matplotlib, SVG, HTML.

- :mod:`optimizer.figures.plots`: the standard figures of a Solution
  (:func:`standard_figures`), drawn by worker processes in :mod:`optimizer.figures.drawing`
  (:class:`FigurePool`).
- :mod:`optimizer.figures.animation`: the motion as an animation and as page data.
- :mod:`optimizer.figures.page`: ``report.html``, self-contained, with the scripts and
  styles of ``page_assets/``.
- :mod:`optimizer.figures.sweep`: a sweep's figures, drawn from streamed cells.
- :mod:`optimizer.figures.poses`: poses of the segment model along a plan.
- :mod:`optimizer.figures.moments`: the figures of ``mcsynth moments`` (thesis App. A-C).

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "standard_figures": "optimizer.figures.plots",
    "FigurePool": "optimizer.figures.drawing",
    "write_animation": "optimizer.figures.animation",
    "Motion": "optimizer.figures.animation",
    "write_page": "optimizer.figures.page",
    "write_comparison_page": "optimizer.figures.page",
    "solution_poses": "optimizer.figures.poses",
    "PosePlan": "optimizer.figures.poses",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
