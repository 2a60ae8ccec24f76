"""The prescribed moment about the CoM, m_y(s) or m_y(t) (docs/physics.md §2, sign of T2.10).

A problem's ``[moment]`` (PROBLEM_FORMAT.md) is what the body's segments add to the point
mass: ``m_y = sum_i (c_i - p) x f_i`` [N m], the rate of change of the angular momentum
about the CoM, entering the single-contact moment balance (docs/physics.md §4) and the
Multi-Contact Matrix (§6). It is

- ``constant``: ``m_y = value`` everywhere;
- ``table``: the C2 cubic spline (scipy's ``CubicSpline``, not-a-knot ends) through
  ``(at_k, value_k)``, over the path parameter s [m] (``over = "s"``) or time t [s]
  (``over = "t"``).

:func:`moment_about_com` is the one lookup every solver makes: numbers in, numbers out, or
CasADi symbols in, the same spline as a piecewise-cubic CasADi expression out.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from models.errors import SolverError
from models.single_contact import is_symbolic

#: The kinds of a ``[moment]`` (PROBLEM_FORMAT.md).
MOMENT_KINDS = ("constant", "table")


def needs_time(moment: Any) -> bool:
    """Whether the moment is a table over time, so that a lookup needs t [s] (a constant,
    or a table over s, needs none)."""
    return moment is not None and moment.kind == "table" and moment.over == "t"


@lru_cache(maxsize=64)
def table_spline(at: tuple[float, ...], value: tuple[float, ...]) -> Any:
    """The spline of a ``[moment]`` table: scipy's C2 ``CubicSpline`` (not-a-knot ends)
    through ``(at_k, value_k)``, the one the problem's ``value_at`` evaluates and
    :func:`moment_about_com` writes as a CasADi expression (one per table: cached)."""
    from scipy.interpolate import CubicSpline  # imported where used: scipy costs a problem load time

    return CubicSpline(np.asarray(at, float), np.asarray(value, float))


def _piecewise_cubic(breaks: np.ndarray, coeffs: np.ndarray, x: Any) -> Any:
    """A piecewise cubic (pieces in ``coeffs`` (4, K), highest power first, as scipy's
    ``PPoly``) as a CasADi expression of ``x``; the end pieces extrapolate."""
    def piece(k: int) -> Any:
        d = x - float(breaks[k])
        c3, c2, c1, c0 = (float(coeffs[j, k]) for j in range(4))
        return ((c3 * d + c2) * d + c1) * d + c0

    expr = piece(coeffs.shape[1] - 1)
    for k in range(coeffs.shape[1] - 2, -1, -1):
        expr = ca.if_else(x < float(breaks[k + 1]), piece(k), expr)
    return expr


def moment_about_com(moment: Any, s: Any, t: Any = None, *, clip: bool = False) -> Any:
    """m_y [N m] of a problem's ``[moment]`` at path parameters ``s`` [m] and times ``t`` [s].

    Parameters
    ----------
    moment: the problem's moment (``problem.moment``: ``kind``, ``over``, ``at``, ``value``
        and its ``value_at``), or None for a point mass (m_y = 0).
    s: [m], scalar or array, or a CasADi symbol.
    t: [s], like ``s``; needed only by a table over time (:func:`needs_time`).
    clip: hold a table's end values outside its knots instead of refusing there (an
        optimizer's iterates and guesses may sit a hair outside).

    Returns
    -------
    Numbers shaped like the argument the moment is over (``s`` for a constant), or, where
    ``s`` or ``t`` is a CasADi symbol, the same spline as a CasADi expression (a float for
    a constant or no moment; outside the knots the end pieces extrapolate).

    Raises
    ------
    ProblemError: a table asked outside its knots (``clip`` False) or at non-finite values.
    SolverError: a table over time asked without ``t``.
    """
    if is_symbolic(s, t):
        if moment is None:
            return 0.0
        if moment.kind == "constant":
            return float(moment.value)
        x = t if moment.over == "t" else s
        if x is None:
            raise SolverError("the moment is a table over t: its lookup needs times")
        spline = table_spline(tuple(moment.at), tuple(moment.value))
        return _piecewise_cubic(np.asarray(spline.x), np.asarray(spline.c), x)
    if moment is None:
        return np.zeros(np.shape(s))
    if moment.kind == "constant":
        return np.full(np.shape(s), float(moment.value))
    x = t if moment.over == "t" else s
    if x is None:
        raise SolverError("the moment is a table over t: its lookup needs times")
    if clip:
        x = np.clip(x, float(moment.at[0]), float(moment.at[-1]))
    return np.asarray(moment.value_at(x), dtype=float)


__all__ = ["MOMENT_KINDS", "moment_about_com", "needs_time", "table_spline"]
