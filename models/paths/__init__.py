"""Centre-of-mass paths (docs/physics.md §3).

A CoM path is a regular parametric curve ``p(s) = (x(s), z(s))``,
``s in [0, s_max]``, with ``p'(s) != 0`` and ``p''(s)`` available. Five kinds:

- ``polyline``: straight segments through vertices (thesis Eq. 2.11); s = arc length;
- ``rounded``: a polyline whose corners are circular blends; s = arc length of the
  blended curve;
- ``arc``: a circle arc between two angles (thesis Eq. 2.15); s = arc length;
- ``sinusoid``: ``z = z0 + A sin(2 pi x / lambda + phi)`` over an x range; s = x - a;
- ``spline``: a natural C2 cubic through points; s = cumulative chord length.

Every formula downstream (``a_com = p' u + p'' b``, docs/physics.md §3) holds for any
regular parameter, so only the three first kinds have ``|p'| = 1``
(:attr:`Path.s_is_arc_length`).

Queries check ``s``: a value outside ``[0, s_max]`` by more than :data:`S_TOL` is a
:class:`~models.errors.PathError` naming it and the range; within the tolerance it is
clipped. Construction checks the geometry and raises
:class:`~models.errors.ProblemError` with the dotted field (``path.corner_radius``)
so that a problem file reports the key at fault.

The smooth kinds also give CasADi expressions (:meth:`Path.symbolic`) of the very
same curve for the collocation NLP (docs/physics.md §9); a polyline refuses, since its
tangent jumps at the corners (docs/physics.md §10.3).

The package's modules:

- :mod:`models.paths.base`: the :class:`Path` interface (checks of s, evaluation, arc
  length, s from x, closest points, CasADi expressions), the tolerances, corner rules and
  kinds, the input checks every kind shares;
- :mod:`models.paths.polylines`: ``polyline`` with its :class:`Corner` list and
  ``rounded`` with its :class:`Blend` list;
- :mod:`models.paths.curves`: ``arc``, ``sinusoid`` and ``spline``;
- :mod:`models.paths.build`: a path from its ``[path]`` table (:func:`path_from_dict`).
"""

from __future__ import annotations

from models.paths.base import CORNER_RULES, PATH_KINDS, S_TOL, X_TOL, Path, Triple
from models.paths.build import path_from_dict
from models.paths.curves import CircularArc, CubicSpline, Sinusoid
from models.paths.polylines import Blend, Corner, Polyline, RoundedPolyline

__all__ = [
    "CORNER_RULES",
    "PATH_KINDS",
    "S_TOL",
    "X_TOL",
    "Blend",
    "CircularArc",
    "Corner",
    "CubicSpline",
    "Path",
    "Polyline",
    "RoundedPolyline",
    "Sinusoid",
    "Triple",
    "path_from_dict",
]
