"""Centre-of-mass paths (SPEC section 3).

A CoM path is a regular parametric curve ``p(s) = (x(s), z(s))``,
``s in [0, s_max]``, with ``p'(s) != 0`` and ``p''(s)`` available. Five kinds:

- ``polyline``: straight segments through vertices (thesis Eq. 2.11); s = arc length;
- ``rounded``: a polyline whose corners are circular blends; s = arc length of the
  blended curve;
- ``arc``: a circle arc between two angles (thesis Eq. 2.15); s = arc length;
- ``sinusoid``: ``z = z0 + A sin(2 pi x / lambda + phi)`` over an x range; s = x - a;
- ``spline``: a natural C2 cubic through points; s = cumulative chord length.

Every formula downstream (``a_com = p' u + p'' b``, SPEC section 3) holds for any
regular parameter, so only the three first kinds have ``|p'| = 1``
(:attr:`Path.s_is_arc_length`).

Queries check ``s``: a value outside ``[0, s_max]`` by more than :data:`S_TOL` is a
:class:`~models.errors.PathError` naming it and the range; within the tolerance it is
clipped. Construction checks the geometry and raises
:class:`~models.errors.ProblemError` with the dotted field (``path.corner_radius``)
so that a problem file reports the key at fault.

The smooth kinds also give CasADi expressions (:meth:`Path.symbolic`) of the very
same curve for the collocation NLP (SPEC section 9); a polyline refuses, since its
tangent jumps at the corners (SPEC section 10.3).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from models.errors import PathError, ProblemError

#: Tolerance [unit of s] within which a query outside ``[0, s_max]`` is clipped.
S_TOL = 1e-9
#: Tolerance [m] within which an ``x`` outside the path's x range is clipped.
X_TOL = 1e-9
#: The corner rules of SPEC section 10.3.
CORNER_RULES = ("keep_xdot", "keep_zdot", "leg_impulse")
#: The path kinds of PROBLEM_FORMAT.md, in the order of SPEC section 3.
PATH_KINDS = ("polyline", "rounded", "arc", "sinusoid", "spline")

# Below this length [m] a segment counts as zero; below this angle [rad] a vertex is straight.
_ZERO_LENGTH = 1e-12
_STRAIGHT = 1e-12
_TWO_PI = 2.0 * math.pi

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


# ---------------------------------------------------------------------------
# Input checks shared by the constructors and path_from_dict
# ---------------------------------------------------------------------------


def _real(value: Any, name: str) -> float:
    """A finite float from a number, else ProblemError(name, rule)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ProblemError(name, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ProblemError(name, f"must be finite, got {v}")
    return v


def _pair(value: Any, name: str) -> tuple[float, float]:
    """Two finite floats from a sequence of two numbers."""
    seq = value.tolist() if isinstance(value, np.ndarray) else value
    if isinstance(seq, (str, bytes, Mapping)) or not hasattr(seq, "__len__") or len(seq) != 2:
        raise ProblemError(name, f"must be a pair of numbers [a, b], got {value!r}")
    return _real(seq[0], name), _real(seq[1], name)


def _points(value: Any, name: str) -> np.ndarray:
    """Vertices (N, 2) [m]: N >= 2 finite pairs, no zero-length segment."""
    seq = value.tolist() if isinstance(value, np.ndarray) else value
    if isinstance(seq, (str, bytes, Mapping)) or not hasattr(seq, "__len__"):
        raise ProblemError(name, f"must be a list of [x, z] pairs, got {value!r}")
    if len(seq) < 2:
        raise ProblemError(name, f"needs at least 2 points, got {len(seq)}")
    rows = []
    for i, item in enumerate(seq):
        item_seq = item.tolist() if isinstance(item, np.ndarray) else item
        if (
            isinstance(item_seq, (str, bytes, Mapping))
            or not hasattr(item_seq, "__len__")
            or len(item_seq) != 2
        ):
            raise ProblemError(name, f"point {i} must be a pair [x, z], got {item!r}")
        rows.append((_real(item_seq[0], f"{name}[{i}]"), _real(item_seq[1], f"{name}[{i}]")))
    pts = np.array(rows, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    for j in np.flatnonzero(seg <= _ZERO_LENGTH):
        x, z = pts[j]
        raise ProblemError(
            name, f"segment {j}-{j + 1} has zero length: vertices {j} and {j + 1} are both at ({x:g}, {z:g})"
        )
    pts.setflags(write=False)
    return pts


def _corner_rule(value: Any, name: str) -> str | None:
    if value is None:
        return None
    if value not in CORNER_RULES:
        raise ProblemError(name, f"must be one of {', '.join(CORNER_RULES)}, got {value!r}")
    return str(value)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Planar cross product a_x b_z - a_z b_x, over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _as_casadi_scalar(s: Any) -> Any:
    if not isinstance(s, (ca.SX, ca.MX, ca.DM)):
        s = ca.DM(float(s))
    if s.shape != (1, 1):
        raise PathError(f"symbolic() takes a CasADi scalar, got shape {s.shape}")
    return s


def _const(values: np.ndarray) -> Any:
    return ca.DM([float(values[0]), float(values[1])])


def _piecewise(
    s: Any, breaks: np.ndarray, pieces: list[Triple | tuple[Any, Any, Any]]
) -> tuple[Any, Any, Any]:
    """Nested if_else: piece k on [breaks[k], breaks[k+1]) (right-continuous, like evaluate())."""
    p, dp, ddp = pieces[-1]
    for k in range(len(pieces) - 2, -1, -1):
        cond = s < float(breaks[k + 1])
        pk, dpk, ddpk = pieces[k]
        p = ca.if_else(cond, pk, p)
        dp = ca.if_else(cond, dpk, dp)
        ddp = ca.if_else(cond, ddpk, ddp)
    return p, dp, ddp


def _bracketed_newton(
    fun: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    lo: np.ndarray,
    hi: np.ndarray,
    tol: float,
    max_iter: int = 200,
) -> np.ndarray:
    """Roots of increasing functions, vectorised, with ``fun(lo) <= 0 <= fun(hi)``.

    Newton steps, replaced by bisection whenever a step leaves the bracket, so that
    convergence is guaranteed and quadratic near a simple root.
    """
    lo = lo.astype(float).copy()
    hi = hi.astype(float).copy()
    s = 0.5 * (lo + hi)
    for _ in range(max_iter):
        v, dv = fun(s)
        neg = v < 0.0
        lo = np.where(neg, s, lo)
        hi = np.where(neg, hi, s)
        with np.errstate(divide="ignore", invalid="ignore"):
            s_new = s - v / dv
        bad = ~(dv > 0.0) | ~(s_new >= lo) | ~(s_new <= hi)
        s_new = np.where(bad, 0.5 * (lo + hi), s_new)
        s_new = np.where(v == 0.0, s, s_new)
        done = (np.abs(s_new - s) <= tol) | (hi - lo <= tol)
        s = s_new
        if np.all(done):
            break
    return s


def _project_lines(
    q: np.ndarray, start: np.ndarray, direction: np.ndarray, length: np.ndarray, s0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of points q (N, 2) on P straight pieces: s (N, P), distance (N, P)."""
    rel = q[:, None, :] - start[None, :, :]
    u = np.clip(np.einsum("npk,pk->np", rel, direction), 0.0, length[None, :])
    foot = start[None, :, :] + u[..., None] * direction[None, :, :]
    return s0[None, :] + u, np.linalg.norm(q[:, None, :] - foot, axis=2)


def _project_arcs(
    q: np.ndarray,
    center: np.ndarray,
    radius: np.ndarray,
    phi0: np.ndarray,
    sense: np.ndarray,
    sweep: np.ndarray,
    s0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of q (N, 2) on P circle arcs ``phi = phi0 + sense (s - s0) / r``."""
    rel = q[:, None, :] - center[None, :, :]
    rho = np.hypot(rel[..., 0], rel[..., 1])
    psi = np.arctan2(rel[..., 1], rel[..., 0])
    delta = np.mod(sense[None, :] * (psi - phi0[None, :]), _TWO_PI)
    inside = delta <= sweep[None, :]
    s_in = s0[None, :] + radius[None, :] * delta
    d_in = np.abs(rho - radius[None, :])
    phi1 = phi0 + sense * sweep
    end0 = center + radius[:, None] * np.stack([np.cos(phi0), np.sin(phi0)], axis=1)
    end1 = center + radius[:, None] * np.stack([np.cos(phi1), np.sin(phi1)], axis=1)
    d0 = np.linalg.norm(q[:, None, :] - end0[None], axis=2)
    d1 = np.linalg.norm(q[:, None, :] - end1[None], axis=2)
    s_end = np.where(d0 <= d1, s0[None, :], (s0 + radius * sweep)[None, :])
    d_end = np.minimum(d0, d1)
    return np.where(inside, s_in, s_end), np.where(inside, d_in, d_end)


def _polyline_tops(points: np.ndarray) -> list[tuple[str, int]]:
    """Tops of a polyline by vertex: ``("peak", i)`` or ``("plateau", i)`` (first vertex of a
    horizontal run that is a local maximum of z). A single end vertex is no top: p'_z != 0 there."""
    z = points[:, 1]
    n = len(z)
    tops: list[tuple[str, int]] = []
    i = 0
    while i < n:
        j = i
        while j + 1 < n and abs(z[j + 1] - z[i]) <= _ZERO_LENGTH:
            j += 1
        before_lower = i == 0 or z[i - 1] < z[i]
        after_lower = j == n - 1 or z[j + 1] < z[j]
        if before_lower and after_lower:
            if j > i:
                tops.append(("plateau", i))
            elif 0 < i < n - 1:
                tops.append(("peak", i))
        i = j + 1
    return tops


def _no_top_error(what: str) -> PathError:
    return PathError(
        f"{what} has no top: no point with p'_z = 0 that is a local maximum of z; give the apex by s"
    )


# ---------------------------------------------------------------------------
# The base class
# ---------------------------------------------------------------------------


class Path(abc.ABC):
    """A regular planar CoM path ``p(s) = (x(s), z(s))``, ``s in [0, s_max]`` (SPEC section 3).

    Attributes
    ----------
    kind: ``"polyline" | "rounded" | "arc" | "sinusoid" | "spline"``.
    s_max: [unit of s], end of the parameter range.
    is_smooth: False only for :class:`Polyline`, whose tangent jumps at corners.
    s_is_arc_length: True where ``|p'(s)| = 1`` (polyline, rounded, arc).
    """

    kind: ClassVar[str]
    is_smooth: ClassVar[bool] = True
    s_is_arc_length: ClassVar[bool] = True
    s_max: float

    # -- what each kind provides ------------------------------------------------

    @abc.abstractmethod
    def _evaluate(self, s: np.ndarray) -> Triple:
        """p, p', p'' (N, 2) each for s (N,) already inside [0, s_max]."""

    def _symbolic(self, s: Any) -> tuple[Any, Any, Any]:
        raise NotImplementedError

    @abc.abstractmethod
    def _breaks(self) -> np.ndarray:
        """Parameter values where the expression changes (piece ends), including 0 and s_max."""

    @abc.abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The ``[path]`` table of PROBLEM_FORMAT.md for this path (JSON-serialisable)."""

    @property
    @abc.abstractmethod
    def x_is_monotone(self) -> bool:
        """True where x is strictly monotone along the whole path."""

    @abc.abstractmethod
    def highest_s(self) -> float:
        """Parameter [unit of s] of the top of the path (SPEC section 3, apex ``highest``).

        The highest point where ``p'_z = 0`` and z has a local maximum (the first one
        along s if several are equally high, and the start of a flat top); for a
        polyline, the peak vertex. Raises :class:`PathError` if the path has none.
        """

    def breakpoints(self) -> np.ndarray:
        """Parameter values [unit of s] where the formula changes, 0 and s_max included.

        A polyline's corners (p' jumps), a rounded polyline's blend ends (p'' jumps),
        spline knots (the third derivative jumps). A grid meant to resolve the path's
        pieces puts nodes here.
        """
        return np.array(self._breaks(), dtype=float)

    # -- checks --------------------------------------------------------------------

    def _check_s(self, s: Any) -> tuple[np.ndarray, bool]:
        arr = np.asarray(s, dtype=float)
        scalar = arr.ndim == 0
        if arr.ndim > 1:
            raise PathError(f"s must be a scalar or a 1-D array, got shape {arr.shape}")
        flat = arr.reshape(-1)
        bad = np.flatnonzero(~np.isfinite(flat))
        if bad.size:
            k = int(bad[0])
            where = "" if scalar else f" (index {k})"
            raise PathError(f"s = {flat[k]} is not finite{where} on the {self.kind} path")
        out = np.flatnonzero((flat < -S_TOL) | (flat > self.s_max + S_TOL))
        if out.size:
            k = int(out[0])
            where = "" if scalar else f" (index {k})"
            raise PathError(
                f"s = {float(flat[k])!r}{where} is outside the {self.kind} path's range [0, {self.s_max!r}]"
            )
        return np.clip(flat, 0.0, self.s_max), scalar

    def _check_scalar_s(self, s: Any, name: str = "s") -> float:
        arr, scalar = self._check_s(s)
        if not scalar:
            raise PathError(f"{name} must be a scalar, got an array of shape {np.shape(s)}")
        return float(arr[0])

    # -- evaluation ----------------------------------------------------------------

    def evaluate(self, s: Any) -> Triple:
        """Position, tangent and second derivative of the path (SPEC section 3).

        Parameters
        ----------
        s: [unit of s], scalar or (N,), inside ``[0, s_max]`` (clipped within :data:`S_TOL`).

        Returns
        -------
        p: [m], (2,) or (N, 2).
        dp: [m/unit of s], ``p'(s)``, same shape.
        ddp: [m/unit of s^2], ``p''(s)``, same shape.
        """
        arr, scalar = self._check_s(s)
        p, dp, ddp = self._evaluate(arr)
        if scalar:
            return p[0], dp[0], ddp[0]
        return p, dp, ddp

    def position(self, s: Any) -> np.ndarray:
        """``p(s)`` [m], (2,) or (N, 2); see :meth:`evaluate`."""
        return self.evaluate(s)[0]

    def tangent(self, s: Any) -> np.ndarray:
        """``p'(s)`` [m/unit of s], (2,) or (N, 2); not normalised (see :meth:`evaluate`)."""
        return self.evaluate(s)[1]

    def second_derivative(self, s: Any) -> np.ndarray:
        """``p''(s)`` [m/unit of s^2], (2,) or (N, 2); see :meth:`evaluate`."""
        return self.evaluate(s)[2]

    def sdot_from_speed(self, s: Any, speed: Any) -> Any:
        """The path speed ``s_dot = |v| / |p'(s)|`` [unit of s / s] that moves the CoM at
        ``speed`` |v| [m/s] at ``s`` (SPEC section 3: ``v = p'(s) s_dot``); ``s`` and
        ``speed`` scalars (a float back) or broadcastable arrays.

        At a polyline vertex ``p'`` is the outgoing segment's (as :meth:`evaluate`).
        """
        dp = np.asarray(self.evaluate(s)[1], dtype=float)
        out = np.asarray(speed, dtype=float) / np.hypot(dp[..., 0], dp[..., 1])
        return float(out) if out.ndim == 0 else out

    def symbolic(self, s: Any) -> tuple[Any, Any, Any]:
        """p, p', p'' as CasADi 2x1 expressions of a scalar ``s`` (SX, MX or DM).

        The expression is the same curve as :meth:`evaluate` (piecewise ones through
        ``if_else``); outside ``[0, s_max]`` it extrapolates the end pieces, since a
        symbol cannot be range-checked.
        """
        return self._symbolic(_as_casadi_scalar(s))

    # -- lengths ---------------------------------------------------------------------

    @property
    def length(self) -> float:
        """Arc length of the whole path [m]."""
        return self.arc_length(0.0, self.s_max)

    def arc_length(self, s0: float, s1: float) -> float:
        """Arc length [m] from ``s0`` to ``s1``, i.e. the integral of ``|p'|``; negative if s1 < s0."""
        a = self._check_scalar_s(s0, "s0")
        b = self._check_scalar_s(s1, "s1")
        if b < a:
            return -self._arc_length(b, a)
        return self._arc_length(a, b)

    def _arc_length(self, a: float, b: float) -> float:
        if self.s_is_arc_length:
            return b - a
        breaks = self._breaks()
        knots = np.concatenate([[a], breaks[(breaks > a) & (breaks < b)], [b]])

        def speed(t: float) -> float:
            return float(np.hypot(*self._evaluate(np.array([t]))[1][0]))

        from scipy import integrate  # imported here: it costs start-up time on every run

        total = 0.0
        for lo, hi in zip(knots[:-1], knots[1:], strict=True):
            value, _ = integrate.quad(speed, lo, hi, epsabs=1e-13, epsrel=1e-12, limit=200)
            total += value
        return total

    # -- x as a parameter ------------------------------------------------------------------

    def s_from_x(self, x: Any) -> float | np.ndarray:
        """Parameter [unit of s] where the path has abscissa ``x`` [m] (scalar or (N,)).

        Only on a path where x is strictly monotone (SPEC section 3); ``x`` must lie in
        the path's x range (clipped within :data:`X_TOL`). Raises :class:`PathError`.
        """
        if not self.x_is_monotone:
            raise PathError(f"x is not monotone on this path; give s (kind = {self.kind!r})")
        arr = np.asarray(x, dtype=float)
        scalar = arr.ndim == 0
        flat = arr.reshape(-1)
        bad = np.flatnonzero(~np.isfinite(flat))
        if bad.size:
            raise PathError(f"x = {flat[int(bad[0])]} is not finite")
        x_ends = self._evaluate(np.array([0.0, self.s_max]))[0][:, 0]
        x_lo, x_hi = float(x_ends.min()), float(x_ends.max())
        out = np.flatnonzero((flat < x_lo - X_TOL) | (flat > x_hi + X_TOL))
        if out.size:
            raise PathError(
                f"x = {float(flat[int(out[0])])!r} is outside the path's x range [{x_lo!r}, {x_hi!r}]"
            )
        s = self._s_from_x(np.clip(flat, x_lo, x_hi))
        s = np.clip(s, 0.0, self.s_max)
        return float(s[0]) if scalar else s.reshape(arr.shape)

    def _grid(self, per_piece: int) -> np.ndarray:
        """Sorted samples of s with every break included and ``per_piece`` intervals per piece."""
        breaks = self._breaks()
        parts = [np.linspace(a, b, per_piece + 1)[:-1] for a, b in zip(breaks[:-1], breaks[1:], strict=True)]
        return np.concatenate(parts + [[self.s_max]])

    def _s_from_x(self, x: np.ndarray) -> np.ndarray:
        grid = self._grid(8)
        xg = self._evaluate(grid)[0][:, 0]
        sense = 1.0 if xg[-1] > xg[0] else -1.0
        k = np.clip(np.searchsorted(sense * xg, sense * x, side="right") - 1, 0, len(grid) - 2)

        def fun(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            p, dp, _ = self._evaluate(s)
            return sense * (p[:, 0] - x), sense * dp[:, 0]

        return _bracketed_newton(fun, grid[k], grid[k + 1], tol=1e-15 * max(1.0, self.s_max))

    # -- closest points ----------------------------------------------------------------------

    def closest_s(self, points: Any) -> tuple[np.ndarray, np.ndarray]:
        """Parameter and distance of the point of the path closest to each point.

        Parameters
        ----------
        points: [m], (N, 2) or (2,).

        Returns
        -------
        s: [unit of s], (N,) (a float for one point (2,)).
        distance: [m], (N,) (a float for one point), accurate to about 1e-12 m for points
            on the path.
        """
        q = np.asarray(points, dtype=float)
        single = q.shape == (2,)
        q = q.reshape(1, 2) if single else q
        if q.ndim != 2 or q.shape[1] != 2:
            raise PathError(f"points must have shape (N, 2), got {np.shape(points)}")
        bad = np.flatnonzero(~np.all(np.isfinite(q), axis=1))
        if bad.size:
            raise PathError(f"point {int(bad[0])} is not finite: {q[int(bad[0])].tolist()}")
        s, d = self._closest(q)
        if single:
            return float(s[0]), float(d[0])
        return s, d

    def _closest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Generic closest point: stationary points of the squared distance, bracketed on a grid
        and refined by Newton, compared with the two ends."""
        grid = self._grid(self._closest_per_piece())
        pg, dpg, _ = self._evaluate(grid)
        # g(s) = (p(s) - q) . p'(s) is the half-derivative of the squared distance.
        g = np.sum(pg * dpg, axis=1)[None, :] - q @ dpg.T
        idx, k = np.nonzero((g[:, :-1] < 0.0) & (g[:, 1:] >= 0.0))
        n = len(q)
        cand_idx = [np.arange(n), np.arange(n)]
        cand_s = [np.zeros(n), np.full(n, self.s_max)]
        if idx.size:
            qi = q[idx]

            def fun(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                p, dp, ddp = self._evaluate(s)
                rel = p - qi
                return np.sum(rel * dp, axis=1), np.sum(dp * dp, axis=1) + np.sum(rel * ddp, axis=1)

            roots = _bracketed_newton(fun, grid[k], grid[k + 1], tol=1e-15 * max(1.0, self.s_max))
            cand_idx.append(idx)
            cand_s.append(roots)
        all_idx = np.concatenate(cand_idx)
        all_s = np.concatenate(cand_s)
        all_d = np.linalg.norm(self._evaluate(all_s)[0] - q[all_idx], axis=1)
        order = np.lexsort((all_d, all_idx))
        first = order[np.searchsorted(all_idx[order], np.arange(n))]
        return all_s[first], all_d[first]

    def _closest_per_piece(self) -> int:
        return 16

    # -- plotting ----------------------------------------------------------------------------

    def sample(self, n: int) -> np.ndarray:
        """``n`` points (n, 2) [m] evenly spaced in s, for plotting (n >= 2)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise PathError(f"sample() needs an integer n >= 2, got {n!r}")
        return self._evaluate(np.linspace(0.0, self.s_max, int(n)))[0]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.to_dict()})"


# ---------------------------------------------------------------------------
# Polyline
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Corner:
    """A corner of a polyline, where the velocity direction jumps (SPEC sections 3, 10.3).

    Attributes
    ----------
    index: vertex index in the polyline's points.
    s: [m], arc length of the vertex.
    vertex: [m], (2,), the vertex.
    t_in: (2,), unit tangent of the incoming segment.
    t_out: (2,), unit tangent of the outgoing segment.
    turn_deg: [deg], signed angle from ``t_in`` to ``t_out`` in (-180, 180], positive
        counterclockwise as drawn (x right, z up): the change of velocity direction.
    """

    index: int
    s: float
    vertex: np.ndarray
    t_in: np.ndarray
    t_out: np.ndarray
    turn_deg: float


class Polyline(Path):
    """Straight segments through vertices, parametrised by arc length (SPEC section 3,
    thesis Eq. 2.11).

    At a vertex, :meth:`evaluate` uses the outgoing segment (right-continuous) and the
    last segment at ``s_max``; ``p'' = 0`` everywhere. A path with corners needs a
    corner rule (SPEC section 10.3) before any solver moves on it.

    Parameters
    ----------
    points: [m], (N, 2), N >= 2 vertices (x, z), no two consecutive equal.
    corner_rule: ``"keep_xdot" | "keep_zdot" | "leg_impulse"`` or None.
    field: dotted name used in error messages (``"path"`` in a problem file).
    """

    kind = "polyline"
    is_smooth = False

    def __init__(self, points: Any, corner_rule: str | None = None, *, field: str = "path") -> None:
        self.points = _points(points, f"{field}.points")
        self.corner_rule = _corner_rule(corner_rule, f"{field}.corner_rule")
        seg = np.diff(self.points, axis=0)
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._seg_dir = seg / self._seg_len[:, None]
        self.vertices_s = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        self.vertices_s.setflags(write=False)
        self.s_max = float(self.vertices_s[-1])

    def segment_index(self, s: Any) -> int | np.ndarray:
        """Index of the segment holding ``s`` (outgoing segment at a vertex, last at s_max)."""
        arr, scalar = self._check_s(s)
        k = self._segment_index(arr)
        return int(k[0]) if scalar else k

    def _segment_index(self, s: np.ndarray) -> np.ndarray:
        k = np.searchsorted(self.vertices_s, s, side="right") - 1
        return np.clip(k, 0, len(self._seg_len) - 1)

    def corners(self) -> list[Corner]:
        """Interior vertices where the direction changes (straight vertices are left out)."""
        cached = self.__dict__.get("_corners")
        if cached is None:  # the vertices are fixed: found once (a recursion plan asks a few dozen times)
            cached = self.__dict__["_corners"] = tuple(self._find_corners())
        return [Corner(c.index, c.s, c.vertex.copy(), c.t_in.copy(), c.t_out.copy(), c.turn_deg) for c in cached]

    def _find_corners(self) -> list[Corner]:
        out = []
        for i in range(1, len(self.points) - 1):
            t_in, t_out = self._seg_dir[i - 1], self._seg_dir[i]
            turn = math.atan2(float(_cross(t_in, t_out)), float(np.dot(t_in, t_out)))
            if abs(turn) <= _STRAIGHT:
                continue
            out.append(
                Corner(
                    index=i,
                    s=float(self.vertices_s[i]),
                    vertex=self.points[i].copy(),
                    t_in=t_in.copy(),
                    t_out=t_out.copy(),
                    turn_deg=math.degrees(turn),
                )
            )
        return out

    def _evaluate(self, s: np.ndarray) -> Triple:
        k = self._segment_index(s)
        dp = self._seg_dir[k]
        p = self.points[k] + dp * (s - self.vertices_s[k])[:, None]
        return p, dp.copy(), np.zeros_like(p)

    def symbolic(self, s: Any) -> tuple[Any, Any, Any]:
        """Refused: a polyline's tangent jumps at its corners (SPEC sections 9, 10.3)."""
        raise PathError(
            "a polyline has corners where p' jumps, so it has no smooth symbolic form; "
            'use kind = "rounded" (corner_radius = ...) for the optimizer, or declare a '
            "corner_rule and treat the corners apart"
        )

    def _breaks(self) -> np.ndarray:
        return np.asarray(self.vertices_s)

    @property
    def x_is_monotone(self) -> bool:
        dx = np.diff(self.points[:, 0])
        return bool(np.all(dx > 0) or np.all(dx < 0))

    def _s_from_x(self, x: np.ndarray) -> np.ndarray:
        xs = self.points[:, 0]
        if xs[-1] < xs[0]:
            return np.interp(-x, -xs, self.vertices_s)
        return np.interp(x, xs, self.vertices_s)

    def highest_s(self) -> float:
        """Arc length [m] of the peak vertex (the highest one if several); see :meth:`Path.highest_s`."""
        tops = _polyline_tops(self.points)
        if not tops:
            raise _no_top_error("this polyline")
        best = max(tops, key=lambda t: (self.points[t[1], 1], -t[1]))
        return float(self.vertices_s[best[1]])

    def _closest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s, d = _project_lines(q, self.points[:-1], self._seg_dir, self._seg_len, self.vertices_s[:-1])
        k = np.argmin(d, axis=1)
        rows = np.arange(len(q))
        return s[rows, k], d[rows, k]

    @property
    def length(self) -> float:
        """Arc length [m], the sum of the segment lengths."""
        return self.s_max

    def sample(self, n: int) -> np.ndarray:
        """``n`` points (n, 2) [m] for plotting; every vertex is among them when n >= N."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise PathError(f"sample() needs an integer n >= 2, got {n!r}")
        n_vert = len(self.points)
        if n < n_vert:
            return self._evaluate(np.linspace(0.0, self.s_max, int(n)))[0]
        # Share the n - N extra points among segments by length (largest remainder).
        extra = n - n_vert
        share = extra * self._seg_len / self.s_max
        count = np.floor(share).astype(int)
        rest = extra - int(count.sum())
        count[np.argsort(-(share - count))[:rest]] += 1
        parts = []
        for j, c in enumerate(count):
            parts.append(np.linspace(self.vertices_s[j], self.vertices_s[j + 1], c + 2)[:-1])
        s = np.concatenate(parts + [[self.s_max]])
        p = self._evaluate(s)[0]
        p[np.searchsorted(s, self.vertices_s)] = self.points  # exact vertices, no round-off
        return p

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "points": self.points.tolist()}
        if self.corner_rule is not None:
            d["corner_rule"] = self.corner_rule
        return d


# ---------------------------------------------------------------------------
# Rounded polyline
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Blend:
    """The circular blend that rounds one vertex of a :class:`RoundedPolyline`.

    Attributes
    ----------
    index: vertex index in the underlying points.
    s_start, s_end: [m], arc length where the blend begins and ends.
    center: [m], (2,), centre of the blend circle.
    turn_deg: [deg], signed turn of the vertex (positive counterclockwise).
    """

    index: int
    s_start: float
    s_end: float
    center: np.ndarray
    turn_deg: float


class RoundedPolyline(Path):
    """A polyline whose corners are replaced by circular blends of one radius (SPEC section 3).

    Each interior corner of turn ``theta`` gets a circle of radius ``r`` tangent to both
    segments, touching them ``r tan(|theta| / 2)`` from the vertex; s is the arc length
    of the rounded curve, which is tangent-continuous (C1), with ``|p''| = 1/r`` on the
    blends and 0 on the straight parts. A straight vertex needs no blend.

    Parameters
    ----------
    points: [m], (N, 2), vertices of the underlying polyline.
    corner_radius: [m], > 0; at each segment the two tangent lengths must fit.
    field: dotted name used in error messages.
    """

    kind = "rounded"

    def __init__(self, points: Any, corner_radius: float, *, field: str = "path") -> None:
        self.points = _points(points, f"{field}.points")
        r = _real(corner_radius, f"{field}.corner_radius")
        if r <= 0:
            raise ProblemError(f"{field}.corner_radius", f"must be > 0, got {r:g}")
        self.corner_radius = r
        pts = self.points
        seg = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        seg_dir = seg / seg_len[:, None]
        n = len(pts)
        turn = np.zeros(n)
        for i in range(1, n - 1):
            turn[i] = math.atan2(
                float(_cross(seg_dir[i - 1], seg_dir[i])), float(np.dot(seg_dir[i - 1], seg_dir[i]))
            )
            if abs(turn[i]) >= math.pi - 1e-9:
                raise ProblemError(
                    f"{field}.points",
                    f"turn back on themselves at vertex {i} (180 degrees); no blend can round it",
                )
        blended = np.abs(turn) > _STRAIGHT
        tangent_len = np.where(blended, r * np.tan(np.abs(turn) / 2.0), 0.0)
        for j in range(n - 1):
            need = tangent_len[j] + tangent_len[j + 1]
            if need > seg_len[j] * (1.0 + 1e-12):
                v = j if tangent_len[j] >= tangent_len[j + 1] else j + 1
                raise ProblemError(
                    f"{field}.corner_radius",
                    f"{r:g} does not fit at vertex {v}: needs {need:.3g} m of segment, "
                    f"has {seg_len[j]:.3g} m (segment {j}-{j + 1})",
                )
        self._build_pieces(seg_len, seg_dir, turn, blended, tangent_len)

    def _build_pieces(
        self,
        seg_len: np.ndarray,
        seg_dir: np.ndarray,
        turn: np.ndarray,
        blended: np.ndarray,
        tangent_len: np.ndarray,
    ) -> None:
        r = self.corner_radius
        pts = self.points
        is_arc, start, direction, center, phi0, sense, sweep, lengths = [], [], [], [], [], [], [], []
        blends: list[tuple[int, int, np.ndarray]] = []

        def add(
            arc: bool, a: np.ndarray, t: np.ndarray, c: np.ndarray, f0: float, sg: float, sw: float, ln: float
        ):
            is_arc.append(arc)
            start.append(a)
            direction.append(t)
            center.append(c)
            phi0.append(f0)
            sense.append(sg)
            sweep.append(sw)
            lengths.append(ln)

        zero2 = np.zeros(2)
        for j in range(len(seg_len)):
            a = pts[j] + tangent_len[j] * seg_dir[j]
            line_len = max(seg_len[j] - tangent_len[j] - tangent_len[j + 1], 0.0)
            if line_len > _ZERO_LENGTH:
                add(False, a, seg_dir[j], zero2, 0.0, 1.0, 0.0, line_len)
            v = j + 1
            if v < len(pts) - 1 and blended[v]:
                sg = 1.0 if turn[v] > 0 else -1.0
                t_in = seg_dir[j]
                touch = pts[v] - tangent_len[v] * t_in
                c = touch + sg * r * np.array([-t_in[1], t_in[0]])
                f0 = math.atan2(touch[1] - c[1], touch[0] - c[0])
                blends.append((v, len(is_arc), c))
                add(True, touch, t_in, c, f0, sg, abs(turn[v]), r * abs(turn[v]))
        self._is_arc = np.array(is_arc)
        self._start = np.array(start)
        self._dir = np.array(direction)
        self._center = np.array(center)
        self._phi0 = np.array(phi0)
        self._sense = np.array(sense)
        self._sweep = np.array(sweep)
        self._len = np.array(lengths)
        self._s0 = np.concatenate([[0.0], np.cumsum(self._len)])
        self.s_max = float(self._s0[-1])
        self._blends = [
            Blend(v, float(self._s0[k]), float(self._s0[k + 1]), c, math.degrees(turn[v]))
            for v, k, c in blends
        ]
        self._blend_piece = {v: k for v, k, _ in blends}

    def blends(self) -> list[Blend]:
        """The circular blends, in order along the path."""
        return list(self._blends)

    def _piece(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self._len) - 1)

    def _evaluate(self, s: np.ndarray) -> Triple:
        k = self._piece(s)
        u = (s - self._s0[k])[:, None]
        r = self.corner_radius
        phi = self._phi0[k] + self._sense[k] * u[:, 0] / r
        e = np.stack([np.cos(phi), np.sin(phi)], axis=1)
        arc = self._is_arc[k][:, None]
        p = np.where(arc, self._center[k] + r * e, self._start[k] + self._dir[k] * u)
        dp = np.where(arc, self._sense[k][:, None] * np.stack([-e[:, 1], e[:, 0]], axis=1), self._dir[k])
        ddp = np.where(arc, -e / r, 0.0)
        return p, dp, ddp

    def _symbolic(self, s: Any) -> tuple[Any, Any, Any]:
        r = self.corner_radius
        pieces = []
        for k in range(len(self._len)):
            u = s - float(self._s0[k])
            if self._is_arc[k]:
                phi = float(self._phi0[k]) + float(self._sense[k]) * u / r
                cx, cz = (float(v) for v in self._center[k])
                e = ca.vertcat(ca.cos(phi), ca.sin(phi))
                pieces.append(
                    (
                        ca.vertcat(cx + r * ca.cos(phi), cz + r * ca.sin(phi)),
                        float(self._sense[k]) * ca.vertcat(-ca.sin(phi), ca.cos(phi)),
                        -e / r,
                    )
                )
            else:
                (ax, az), (tx, tz) = self._start[k], self._dir[k]
                pieces.append(
                    (
                        ca.vertcat(float(ax) + float(tx) * u, float(az) + float(tz) * u),
                        _const(self._dir[k]),
                        ca.DM.zeros(2),
                    )
                )
        return _piecewise(s, self._s0, pieces)

    def _breaks(self) -> np.ndarray:
        return self._s0.copy()

    @property
    def x_is_monotone(self) -> bool:
        # A blend turns by less than 180 degrees from t_in to t_out, so its tangent keeps the
        # sign of x' when both segments share it: the underlying polyline decides.
        dx = np.diff(self.points[:, 0])
        return bool(np.all(dx > 0) or np.all(dx < 0))

    def highest_s(self) -> float:
        """Top of the rounded curve: the horizontal-tangent point of the blend at a peak
        vertex, or the start of a flat top; see :meth:`Path.highest_s`."""
        blend_at = {b.index: (self._blend_piece[b.index], b) for b in self._blends}
        candidates = []
        for what, i in _polyline_tops(self.points):
            if what == "plateau" and i == 0:
                candidates.append(0.0)
            elif i not in blend_at:
                # Only a vertex straight to within _STRAIGHT can be a top without a blend.
                candidates.append(float(self._closest(self.points[i : i + 1])[0][0]))
            elif what == "plateau":
                candidates.append(blend_at[i][1].s_end)
            else:
                k, b = blend_at[i]
                # A peak turns clockwise (sense -1); the top of its circle is at phi = pi/2.
                delta = float(np.mod(self._sense[k] * (math.pi / 2 - self._phi0[k]), _TWO_PI))
                if delta > _TWO_PI - 1e-12:
                    delta = 0.0
                candidates.append(min(b.s_start + self.corner_radius * min(delta, self._sweep[k]), b.s_end))
        if not candidates:
            raise _no_top_error("this rounded polyline")
        s = np.array(candidates)
        z = self._evaluate(s)[0][:, 1]
        return float(s[np.lexsort((s, -z))[0]])

    def _closest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        arc = self._is_arc
        s_all = np.empty((len(q), len(self._len)))
        d_all = np.empty_like(s_all)
        if np.any(~arc):
            s_l, d_l = _project_lines(
                q, self._start[~arc], self._dir[~arc], self._len[~arc], self._s0[:-1][~arc]
            )
            s_all[:, ~arc], d_all[:, ~arc] = s_l, d_l
        if np.any(arc):
            s_a, d_a = _project_arcs(
                q,
                self._center[arc],
                np.full(int(arc.sum()), self.corner_radius),
                self._phi0[arc],
                self._sense[arc],
                self._sweep[arc],
                self._s0[:-1][arc],
            )
            s_all[:, arc], d_all[:, arc] = s_a, d_a
        k = np.argmin(d_all, axis=1)
        rows = np.arange(len(q))
        return s_all[rows, k], d_all[rows, k]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "points": self.points.tolist(), "corner_radius": self.corner_radius}


# ---------------------------------------------------------------------------
# Circular arc
# ---------------------------------------------------------------------------


class CircularArc(Path):
    """A circle arc from angle ``from`` to angle ``to`` (SPEC section 3, thesis Eq. 2.15).

    ``p(s) = c + r (cos theta, sin theta)``, ``theta = theta_from + sigma s / r``,
    ``sigma = sign(to - from)``: s is the arc length from ``from`` towards ``to``, in
    either sense. Angles are measured from +x towards +z.

    Parameters
    ----------
    center: [m], (2,), centre (x, z).
    radius: [m], > 0.
    angles_deg: [deg], (from, to), different.
    field: dotted name used in error messages.
    """

    kind = "arc"

    def __init__(self, center: Any, radius: float, angles_deg: Any, *, field: str = "path") -> None:
        self.center = np.array(_pair(center, f"{field}.center"))
        self.center.setflags(write=False)
        self.radius = _real(radius, f"{field}.radius")
        if self.radius <= 0:
            raise ProblemError(f"{field}.radius", f"must be > 0, got {self.radius:g}")
        a, b = _pair(angles_deg, f"{field}.angles_deg")
        if a == b:
            raise ProblemError(f"{field}.angles_deg", f"must be two different angles, got [{a:g}, {b:g}]")
        self.angles_deg = (a, b)
        self._theta0 = math.radians(a)
        self._theta1 = math.radians(b)
        self._sense = 1.0 if b > a else -1.0
        self._sweep = abs(self._theta1 - self._theta0)
        self.s_max = self.radius * self._sweep

    def _evaluate(self, s: np.ndarray) -> Triple:
        theta = self._theta0 + self._sense * s / self.radius
        e = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        p = self.center + self.radius * e
        dp = self._sense * np.stack([-e[:, 1], e[:, 0]], axis=1)
        return p, dp, -e / self.radius

    def _symbolic(self, s: Any) -> tuple[Any, Any, Any]:
        theta = self._theta0 + self._sense * s / self.radius
        c, sn = ca.cos(theta), ca.sin(theta)
        cx, cz = float(self.center[0]), float(self.center[1])
        return (
            ca.vertcat(cx + self.radius * c, cz + self.radius * sn),
            self._sense * ca.vertcat(-sn, c),
            -ca.vertcat(c, sn) / self.radius,
        )

    def _breaks(self) -> np.ndarray:
        return np.array([0.0, self.s_max])

    @property
    def length(self) -> float:
        """Arc length [m], ``r |theta_to - theta_from|``."""
        return self.s_max

    @property
    def x_is_monotone(self) -> bool:
        # x' = -sigma sin(theta): strictly monotone unless a multiple of pi lies inside the range.
        lo, hi = sorted((self._theta0, self._theta1))
        next_multiple = (math.floor(lo / math.pi + 1e-12) + 1) * math.pi
        return next_multiple >= hi - 1e-12

    def _s_from_x(self, x: np.ndarray) -> np.ndarray:
        lo = min(self._theta0, self._theta1)
        k = math.floor(lo / math.pi + 1e-12)
        # On [k pi, (k + 1) pi], cos(theta) = (-1)^k cos(theta - k pi) with theta - k pi in [0, pi].
        ratio = np.clip((-1.0) ** k * (x - self.center[0]) / self.radius, -1.0, 1.0)
        theta = k * math.pi + np.arccos(ratio)
        return self._sense * (theta - self._theta0) * self.radius

    def highest_s(self) -> float:
        """Arc length [m] to the top of the circle (theta = 90 deg mod 360) if the arc passes it."""
        delta = math.fmod(self._sense * (math.pi / 2 - self._theta0), _TWO_PI)
        delta = delta + _TWO_PI if delta < 0 else delta
        if delta > _TWO_PI - 1e-12:
            delta = 0.0
        if self.radius * delta > self.s_max + S_TOL:
            a, b = self.angles_deg
            raise PathError(
                f"the arc from {a:g} to {b:g} degrees does not pass the top of its circle (90 degrees), "
                "so it has no point with p'_z = 0 at a maximum of z; give the apex by s"
            )
        return min(self.radius * delta, self.s_max)

    def _closest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s, d = _project_arcs(
            q,
            self.center[None, :],
            np.array([self.radius]),
            np.array([self._theta0]),
            np.array([self._sense]),
            np.array([self._sweep]),
            np.array([0.0]),
        )
        return s[:, 0], d[:, 0]

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "center": [float(v) for v in self.center],
            "radius": self.radius,
            "angles_deg": [self.angles_deg[0], self.angles_deg[1]],
        }


# ---------------------------------------------------------------------------
# Sinusoid
# ---------------------------------------------------------------------------


class Sinusoid(Path):
    """``z = z0 + A sin(2 pi x / lambda + phi)`` over ``x in [a, b]`` (SPEC section 3).

    The parameter is ``s = x - a`` (``s_max = b - a``), so ``p' = (1, h')`` and
    ``p'' = (0, h'')`` as in the thesis's ``z = h(x)`` form; ``|p'| >= 1``. The arc
    length has a closed form through the incomplete elliptic integral of the second kind.

    Parameters
    ----------
    x_range: [m], (a, b), b > a.
    z0: [m], mean height.
    amplitude: [m], A (any sign; 0 gives a horizontal line).
    wavelength: [m], lambda > 0.
    phase_deg: [deg], phi.
    field: dotted name used in error messages.
    """

    kind = "sinusoid"
    s_is_arc_length = False

    def __init__(
        self,
        x_range: Any,
        z0: float,
        amplitude: float,
        wavelength: float,
        phase_deg: float = 0.0,
        *,
        field: str = "path",
    ) -> None:
        a, b = _pair(x_range, f"{field}.x_range")
        if not b > a:
            raise ProblemError(f"{field}.x_range", f"needs b > a, got [{a:g}, {b:g}]")
        self.x_range = (a, b)
        self.z0 = _real(z0, f"{field}.z0")
        self.amplitude = _real(amplitude, f"{field}.amplitude")
        self.wavelength = _real(wavelength, f"{field}.wavelength")
        if self.wavelength <= 0:
            raise ProblemError(f"{field}.wavelength", f"must be > 0, got {self.wavelength:g}")
        self.phase_deg = _real(phase_deg, f"{field}.phase_deg")
        self._k = _TWO_PI / self.wavelength
        self._phi = math.radians(self.phase_deg)
        self.s_max = b - a

    def _evaluate(self, s: np.ndarray) -> Triple:
        x = self.x_range[0] + s
        arg = self._k * x + self._phi
        A, k = self.amplitude, self._k
        p = np.stack([x, self.z0 + A * np.sin(arg)], axis=1)
        dp = np.stack([np.ones_like(x), A * k * np.cos(arg)], axis=1)
        ddp = np.stack([np.zeros_like(x), -A * k * k * np.sin(arg)], axis=1)
        return p, dp, ddp

    def _symbolic(self, s: Any) -> tuple[Any, Any, Any]:
        x = self.x_range[0] + s
        arg = self._k * x + self._phi
        A, k = self.amplitude, self._k
        return (
            ca.vertcat(x, self.z0 + A * ca.sin(arg)),
            ca.vertcat(1.0 + 0.0 * s, A * k * ca.cos(arg)),
            ca.vertcat(0.0 * s, -A * k * k * ca.sin(arg)),
        )

    def _breaks(self) -> np.ndarray:
        return np.array([0.0, self.s_max])

    def _arc_length(self, s0: float, s1: float) -> float:
        # sqrt(1 + c^2 cos^2 u) = sqrt(1 + c^2) sqrt(1 - m sin^2 u), m = c^2 / (1 + c^2).
        c2 = (self.amplitude * self._k) ** 2
        m = c2 / (1.0 + c2)
        u0 = self._k * (self.x_range[0] + s0) + self._phi
        u1 = self._k * (self.x_range[0] + s1) + self._phi
        from scipy import special

        return float(math.sqrt(1.0 + c2) / self._k * (special.ellipeinc(u1, m) - special.ellipeinc(u0, m)))

    @property
    def x_is_monotone(self) -> bool:
        return True

    def _s_from_x(self, x: np.ndarray) -> np.ndarray:
        return x - self.x_range[0]

    def highest_s(self) -> float:
        """``s`` of the first crest ``2 pi x / lambda + phi = +-pi/2 (mod 2 pi)`` in the range."""
        if self.amplitude == 0.0:
            return 0.0  # a flat line: its top starts at the start
        target = math.pi / 2 if self.amplitude > 0 else -math.pi / 2
        a = self.x_range[0]
        # Smallest crest abscissa >= a (within S_TOL).
        n = math.ceil((self._k * (a - S_TOL) + self._phi - target) / _TWO_PI)
        x_top = (target + _TWO_PI * n - self._phi) / self._k
        if x_top > self.x_range[1] + S_TOL:
            raise _no_top_error(f"the sinusoid over x in [{a:g}, {self.x_range[1]:g}]")
        return float(np.clip(x_top - a, 0.0, self.s_max))

    def _closest_per_piece(self) -> int:
        return max(256, int(math.ceil(64 * self.s_max / self.wavelength)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "x_range": [self.x_range[0], self.x_range[1]],
            "z0": self.z0,
            "amplitude": self.amplitude,
            "wavelength": self.wavelength,
            "phase_deg": self.phase_deg,
        }


# ---------------------------------------------------------------------------
# Cubic spline
# ---------------------------------------------------------------------------


class CubicSpline(Path):
    """Natural C2 cubic spline through points, parametrised by cumulative chord length
    (SPEC section 3).

    On knot interval i, ``p(s) = sum_j c[j, i] (s - t_i)^(3 - j)`` with ``t`` the
    cumulative chord lengths and ``p'' = 0`` at both ends; ``s_max`` is the total chord,
    not the arc length (:attr:`length`). Two points give a straight segment.

    Parameters
    ----------
    points: [m], (N, 2), N >= 2, no two consecutive equal.
    field: dotted name used in error messages.
    """

    kind = "spline"
    s_is_arc_length = False

    def __init__(self, points: Any, *, field: str = "path") -> None:
        self.points = _points(points, f"{field}.points")
        chord = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.knots = np.concatenate([[0.0], np.cumsum(chord)])
        self.knots.setflags(write=False)
        self.s_max = float(self.knots[-1])
        from scipy.interpolate import CubicSpline as _ScipySpline  # here: a costly import at start-up

        spline = _ScipySpline(self.knots, self.points, axis=0, bc_type="natural")
        self._c = np.asarray(spline.c)  # (4, N - 1, 2), highest power first
        self._check_regular(field)

    def _check_regular(self, field: str) -> None:
        # A chord-length spline can develop a cusp (p' = 0) between wild points; s-dot = |v|/|p'|
        # would then blow up, so refuse it here rather than deep inside a solver.
        grid = self._grid(64)
        speed = np.linalg.norm(self._evaluate(grid)[1], axis=1)
        k = int(np.argmin(speed))
        if speed[k] < 1e-6:
            raise ProblemError(
                f"{field}.points",
                f"must give a regular spline, but p' = 0 near s = {grid[k]:.6g} (a cusp)",
            )

    def _piece(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.knots) - 2)

    def _evaluate(self, s: np.ndarray) -> Triple:
        k = self._piece(s)
        u = (s - self.knots[k])[:, None]
        c3, c2, c1, c0 = self._c[0][k], self._c[1][k], self._c[2][k], self._c[3][k]
        p = ((c3 * u + c2) * u + c1) * u + c0
        dp = (3.0 * c3 * u + 2.0 * c2) * u + c1
        ddp = 6.0 * c3 * u + 2.0 * c2
        return p, dp, ddp

    def _symbolic(self, s: Any) -> tuple[Any, Any, Any]:
        pieces = []
        for k in range(len(self.knots) - 1):
            u = s - float(self.knots[k])
            c3, c2, c1, c0 = (_const(self._c[j][k]) for j in range(4))
            pieces.append(
                (
                    ((c3 * u + c2) * u + c1) * u + c0,
                    (3.0 * c3 * u + 2.0 * c2) * u + c1,
                    6.0 * c3 * u + 2.0 * c2,
                )
            )
        return _piecewise(s, self.knots, pieces)

    def _breaks(self) -> np.ndarray:
        return np.asarray(self.knots).copy()

    def _derivative_extremes(self, axis: int) -> np.ndarray:
        """p'_axis at every knot and at every interior critical point of each quadratic piece."""
        values = [self._evaluate(np.asarray(self.knots))[1][:, axis]]
        for k in range(len(self.knots) - 1):
            c3, c2 = self._c[0][k][axis], self._c[1][k][axis]
            h = self.knots[k + 1] - self.knots[k]
            if c3 != 0.0:
                u = -c2 / (3.0 * c3)
                if 0.0 < u < h:
                    values.append(self._evaluate(np.array([self.knots[k] + u]))[1][:, axis])
        return np.concatenate(values)

    @property
    def x_is_monotone(self) -> bool:
        xs = self.points[:, 0]
        if not (np.all(np.diff(xs) > 0) or np.all(np.diff(xs) < 0)):
            return False
        # x' is quadratic per piece: its extremes are at the knots and the vertices.
        dx = self._derivative_extremes(0)
        tol = 1e-12 * float(np.max(np.abs(dx)))
        return bool(np.all(dx >= -tol) or np.all(dx <= tol))

    def highest_s(self) -> float:
        """Highest local maximum of z(s) with ``z' = 0`` (roots of each piece's quadratic z')."""
        candidates: list[float] = []
        for k in range(len(self.knots) - 1):
            a3, a2, a1 = 3.0 * self._c[0][k][1], 2.0 * self._c[1][k][1], self._c[2][k][1]
            h = self.knots[k + 1] - self.knots[k]
            roots = np.roots([a3, a2, a1]) if (a3 != 0.0 or a2 != 0.0) else np.array([])
            for u in roots:
                if abs(u.imag) > 1e-12 or not (-1e-12 <= u.real <= h + 1e-12):
                    continue
                u = min(max(u.real, 0.0), h)
                zdd = 6.0 * self._c[0][k][1] * u + 2.0 * self._c[1][k][1]
                if zdd < 0.0:
                    candidates.append(float(self.knots[k] + u))
        # A natural end has z'' = 0; it is a top only if z' vanishes there and z falls inwards.
        delta = 1e-6 * self.s_max
        for s_end, s_in in ((0.0, delta), (self.s_max, self.s_max - delta)):
            p, dp, _ = self._evaluate(np.array([s_end, s_in]))
            if abs(dp[0, 1]) <= 1e-12 * np.linalg.norm(dp[0]) and p[1, 1] <= p[0, 1]:
                candidates.append(s_end)
        if not candidates:
            raise _no_top_error("this spline")
        s = np.array(candidates)
        z = self._evaluate(s)[0][:, 1]
        return float(s[np.lexsort((s, -z))[0]])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "points": self.points.tolist()}


# ---------------------------------------------------------------------------
# From a [path] table
# ---------------------------------------------------------------------------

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
