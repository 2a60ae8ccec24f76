"""A path from its ``[path]`` table (PROBLEM_FORMAT.md), the inverse of :meth:`Path.to_dict`.

The table's ``kind`` names one of :data:`~models.paths.base.PATH_KINDS`; each kind takes its
required and optional keys (:data:`_KEYS`), and an unknown, missing or bad key is a
:class:`~models.errors.ProblemError` naming the dotted field (``path.corner_radius``) and
the rule, so that a problem file reports the key at fault. The values are checked by the
constructors of :mod:`models.paths.polylines` and :mod:`models.paths.curves`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from models.errors import ProblemError
from models.paths.base import PATH_KINDS, Path
from models.paths.curves import CircularArc, CubicSpline, Sinusoid
from models.paths.polylines import Polyline, RoundedPolyline

# kind -> (required keys, optional keys)
_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "polyline": (("points",), ("corner_rule",)),
    "rounded": (("points", "corner_radius"), ()),
    "arc": (("center", "radius", "angles_deg"), ()),
    "sinusoid": (("x_range", "z0", "amplitude", "wavelength"), ("phase_deg",)),
    "spline": (("points",), ()),
}


def path_from_dict(d: Mapping[str, Any], field: str = "path") -> Path:
    """Build a path from its ``[path]`` table (PROBLEM_FORMAT.md); inverse of ``to_dict``.

    Parameters
    ----------
    d: the table: ``kind`` and that kind's keys.
    field: dotted name of the table, used in every error.

    Raises
    ------
    ProblemError
        ``(f"{field}.<key>", rule)`` for an unknown, missing or bad key.
    """
    if not isinstance(d, Mapping):
        raise ProblemError(field, f"must be a table, got {type(d).__name__}")
    if "kind" not in d:
        raise ProblemError(f"{field}.kind", f"is missing; give one of {', '.join(PATH_KINDS)}")
    kind = d["kind"]
    if kind not in PATH_KINDS:
        raise ProblemError(f"{field}.kind", f"must be one of {', '.join(PATH_KINDS)}, got {kind!r}")
    required, optional = _KEYS[kind]
    allowed = ("kind",) + required + optional
    for key in d:
        if key not in allowed:
            hint = (
                " (corner_rule applies to kind = 'polyline' only)"
                if key == "corner_rule"
                else f" (kind = {kind!r} takes {', '.join(required + optional)})"
            )
            raise ProblemError(f"{field}.{key}", f"is not a key of a {kind} path{hint}")
    for key in required:
        if key not in d:
            raise ProblemError(f"{field}.{key}", f"is missing (required for kind = {kind!r})")
    if kind == "polyline":
        return Polyline(d["points"], d.get("corner_rule"), field=field)
    if kind == "rounded":
        return RoundedPolyline(d["points"], d["corner_radius"], field=field)
    if kind == "arc":
        return CircularArc(d["center"], d["radius"], d["angles_deg"], field=field)
    if kind == "sinusoid":
        return Sinusoid(
            d["x_range"], d["z0"], d["amplitude"], d["wavelength"], d.get("phase_deg", 0.0), field=field
        )
    return CubicSpline(d["points"], field=field)
