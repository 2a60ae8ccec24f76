"""Programs on a fixed geometry: path, contacts and switch points given (docs/physics.md §8).

- :mod:`optimizer.fixed_geometry.grid`: s discretised along the path (:class:`FixedGrid`,
  :func:`build_grid`), read by every program below.
- :mod:`optimizer.fixed_geometry.programs`: the LP/QP over the grid (:func:`solve_fixed_geometry`,
  :func:`solve_on_grid`, :func:`lp_feasible`, :func:`max_margin`); its rows and answer read
  back in :mod:`optimizer.fixed_geometry.lp`, its qpsolvers backends in
  :mod:`optimizer.fixed_geometry.backends`.
- :mod:`optimizer.fixed_geometry.convex`: exact effort and time as second-order cone
  programs (:class:`ConvexProgram`).
- :mod:`optimizer.fixed_geometry.band`: the feasible phase-plane band (:func:`feasible_band`);
  its inner loops, Python or compiled, in :mod:`optimizer.fixed_geometry.band_kernels`.
- :mod:`optimizer.fixed_geometry.tension`: closed-form tension and acceleration intervals
  (:func:`tension_interval`, :func:`eliminate_tension`).
- :mod:`optimizer.fixed_geometry.motion`: a prescribed motion, only the tensions free: its
  tension interval over time, its margins as lines in a tension scale (the sweeps' engine),
  its tension QP.
- :mod:`optimizer.fixed_geometry.screen`: where no motion can hold, before any program
  (:func:`dead_places`, :func:`feasibility_map`): read by the search and the recursion.

The names below are imported on first use (:mod:`optimizer._faces`).
"""

from __future__ import annotations

from optimizer._faces import lazy_exports

#: name -> the module it comes from
_EXPORTS = {
    "FixedGrid": "optimizer.fixed_geometry.grid",
    "build_grid": "optimizer.fixed_geometry.grid",
    "solve_fixed_geometry": "optimizer.fixed_geometry.programs",
    "solve_on_grid": "optimizer.fixed_geometry.programs",
    "lp_feasible": "optimizer.fixed_geometry.programs",
    "max_margin": "optimizer.fixed_geometry.programs",
    "ConvexProgram": "optimizer.fixed_geometry.convex",
    "ConvexResult": "optimizer.fixed_geometry.convex",
    "Band": "optimizer.fixed_geometry.band",
    "feasible_band": "optimizer.fixed_geometry.band",
    "tension_interval": "optimizer.fixed_geometry.tension",
    "eliminate_tension": "optimizer.fixed_geometry.tension",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
