"""Polylines and rounded polylines (docs/physics.md §3, thesis Eq. 2.11), parametrised by arc length [m].

- ``polyline``: straight segments through vertices; ``p'' = 0`` and the tangent jumps at
  every vertex that turns. Those vertices are its :class:`Corner` list (arc length, vertex,
  unit tangents in and out, signed turn [deg]), where a solver applies the problem's corner
  rule (docs/physics.md §10.3); a polyline gives no CasADi expression, since no smooth
  expression has that jump.
- ``rounded``: the same vertices with every turning corner replaced by a circular blend of
  one radius r [m] tangent to both segments (its :class:`Blend` list): C1, ``|p''| = 1/r``
  on the blends and 0 on the straight parts, so that the collocation NLP can move across.

Both find their tops (peaks and plateaus of z) from the vertices (:func:`_polyline_tops`)
and their closest points by exact projection on their straight and circular pieces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from models.errors import PathError, ProblemError
from models.paths.base import (
    _STRAIGHT,
    _TWO_PI,
    _ZERO_LENGTH,
    Path,
    Triple,
    _const,
    _corner_rule,
    _cross,
    _no_top_error,
    _piecewise,
    _points,
    _project_arcs,
    _project_lines,
    _real,
)

# ---------------------------------------------------------------------------
# Polyline
# ---------------------------------------------------------------------------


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


@dataclass(frozen=True)
class Corner:
    """A corner of a polyline, where the velocity direction jumps (docs/physics.md §3, §10.3).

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
    """Straight segments through vertices, parametrised by arc length (docs/physics.md §3,
    thesis Eq. 2.11).

    At a vertex, :meth:`evaluate` uses the outgoing segment (right-continuous) and the
    last segment at ``s_max``; ``p'' = 0`` everywhere. A path with corners needs a
    corner rule (docs/physics.md §10.3) before any solver moves on it.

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
        """Refused: a polyline's tangent jumps at its corners (docs/physics.md §9, §10.3)."""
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
    """A polyline whose corners are replaced by circular blends of one radius (docs/physics.md §3).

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
