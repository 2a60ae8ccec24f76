"""The smooth closed-form paths: circle arc, sinusoid, natural cubic spline (docs/physics.md §3).

- ``arc``: ``p(s) = c + r (cos theta, sin theta)`` with ``theta = theta_from + sigma s / r``
  (thesis Eq. 2.15); s is the arc length [m] in either sense, ``|p''| = 1/r``;
- ``sinusoid``: ``z = z0 + A sin(2 pi x / lambda + phi)`` over ``x in [a, b]`` with
  ``s = x - a``, so ``p' = (1, h')``, ``|p'| >= 1``; its arc length in closed form through
  the incomplete elliptic integral of the second kind;
- ``spline``: a natural C2 cubic through points (``p'' = 0`` at both ends), s the cumulative
  chord length [m], not the arc length; regular only if ``p'`` never vanishes, checked on
  construction.

Each gives ``p, p', p''`` in numpy and as CasADi expressions of the same curve.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from models.errors import PathError, ProblemError
from models.paths.base import (
    _TWO_PI,
    S_TOL,
    Path,
    Triple,
    _const,
    _no_top_error,
    _pair,
    _piecewise,
    _points,
    _project_arcs,
    _real,
)

# ---------------------------------------------------------------------------
# Circular arc
# ---------------------------------------------------------------------------


class CircularArc(Path):
    """A circle arc from angle ``from`` to angle ``to`` (docs/physics.md §3, thesis Eq. 2.15).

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
    """``z = z0 + A sin(2 pi x / lambda + phi)`` over ``x in [a, b]`` (docs/physics.md §3).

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
    (docs/physics.md §3).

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
