"""What every CoM path shares (docs/physics.md §3): the :class:`Path` interface, its checks and helpers.

A path is ``p(s) = (x(s), z(s))`` [m] over ``s in [0, s_max]``; a kind (the subclasses in
:mod:`models.paths.polylines` and :mod:`models.paths.curves`) gives ``p, p', p''`` at many s
(``_evaluate``) and, if smooth, as CasADi expressions (``_symbolic``). On that, :class:`Path`
builds what every caller asks: the check of s against ``[0, s_max]`` (clipped within
:data:`S_TOL`, else a :class:`~models.errors.PathError`), positions and derivatives, the
path-speed conversion ``s_dot = v / |p'(s)|`` (:meth:`Path.sdot_from_speed`), the arc
length [m] (the integral of ``|p'|``, by adaptive quadrature between the breakpoints unless
s is the arc length or a kind has it in closed form), the inverse ``s(x)`` and the closest
points ``s`` of given points (vectorised bracketed Newton, :func:`_bracketed_newton`; exact
projections on straight and circular pieces, :func:`_project_lines`, :func:`_project_arcs`),
the highest point, samples.

Also here: the tolerances, the corner rules and the path kinds of the problem format
(:data:`CORNER_RULES`, :data:`PATH_KINDS`), and the input checks every constructor shares
(:func:`_real`, :func:`_pair`, :func:`_points`, :func:`_corner_rule`: each raises a
:class:`~models.errors.ProblemError` naming its dotted field).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from models.errors import PathError, ProblemError

#: Tolerance [unit of s] within which a query outside ``[0, s_max]`` is clipped.
S_TOL = 1e-9
#: Tolerance [m] within which an ``x`` outside the path's x range is clipped.
X_TOL = 1e-9
#: The corner rules of docs/physics.md §10.3.
CORNER_RULES = ("keep_xdot", "keep_zdot", "leg_impulse")
#: The path kinds of PROBLEM_FORMAT.md, in the order of docs/physics.md §3.
PATH_KINDS = ("polyline", "rounded", "arc", "sinusoid", "spline")

# Below this length [m] a segment counts as zero; below this angle [rad] a vertex is straight.
_ZERO_LENGTH = 1e-12
_STRAIGHT = 1e-12
_TWO_PI = 2.0 * math.pi

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


# ---------------------------------------------------------------------------
# Input checks shared by the constructors and path_from_dict (models.paths.build)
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


def _no_top_error(what: str) -> PathError:
    return PathError(
        f"{what} has no top: no point with p'_z = 0 that is a local maximum of z; give the apex by s"
    )


# ---------------------------------------------------------------------------
# The base class
# ---------------------------------------------------------------------------


class Path(abc.ABC):
    """A regular planar CoM path ``p(s) = (x(s), z(s))``, ``s in [0, s_max]`` (docs/physics.md §3).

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
        """Parameter [unit of s] of the top of the path (docs/physics.md §3, apex ``highest``).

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
        """Position, tangent and second derivative of the path (docs/physics.md §3).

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
        ``speed`` |v| [m/s] at ``s`` (docs/physics.md §3: ``v = p'(s) s_dot``); ``s`` and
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

        Only on a path where x is strictly monotone (docs/physics.md §3); ``x`` must lie in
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














