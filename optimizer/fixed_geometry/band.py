"""The feasible phase-plane band of a fixed geometry (docs/physics.md §8).

For every grid point, the interval of b = s_dot^2 (drawn as CoM speed) that is
both reachable from the start and controllable to the end, the tension free
within its limits: the exact set of states that some feasible motion of the
fixed-geometry LP passes through (:mod:`optimizer.fixed_geometry.programs`, same grid,
same dynamics ``b_{j+1} = rho_j b_j + 2 delta_j u_j``).

As in time-optimal path parameterisation by reachability analysis (TOPP-RA),
it takes one forward and one backward pass of small LPs. Here each stage is
solved in closed form:

1. per point, the tension is eliminated exactly (Fourier-Motzkin,
   :func:`optimizer.fixed_geometry.tension.eliminate_tension`): a row r with ``ct_r > 0`` bounds
   f_t from below, one with ``ct_q < 0`` from above, and a tension exists iff
   every pair leaves room, ``(ct_r a_q + |ct_q| a_r) / (ct_r + |ct_q|) >= 0`` with
   ``a = c0 + cu u + cb b + cm m``; with the rows free of the tension that leaves
   Q half-planes ``au u + ab b + a0 >= 0`` in (u, b), in body weights.
2. the feasible (u, b) set of a point is the box ``|u| <= u_box``,
   ``b_lo <= b <= b_hi`` clipped by its half-planes in turn (Sutherland-Hodgman),
   a convex polygon. A half-plane that holds at the corner of the polygon's
   bounding box lowest on its form ``au u + ab b`` holds at every vertex (rounding
   is monotone), so it is skipped without touching the vertices. On one contact u
   is fixed by b (docs/physics.md §4) and the "polygon" is a segment.
3. forward: ``L_{j+1} = {rho b + 2 delta u : (u, b) in P_j, b in L_j} & X_{j+1}``
   with ``X`` the polygons' b ranges; backward:
   ``K_j = {b : (u, b) in P_j, rho b + 2 delta u in K_{j+1}}``. Each is two more
   clips and a min/max over a handful of vertices.
4. the band is ``L_j & K_j``; for a 1-D state and convex stages it holds exactly
   the states of feasible motions.

The stages run in two tiers (:mod:`optimizer.runtime.tiered`; the loops in
:mod:`optimizer.fixed_geometry.band_kernels`): until the process has put
``COMPILE_AFTER_POINTS`` points through them, step 1 by ``eliminate_tension``, step 2
vectorised over all points (numpy) and the passes of step 3 as a plain Python loop
(about 30 us a point); from then on as loops compiled with numba (about 0.3 us a
point): step 1 straight from the rows for a phase whose rows keep their sides, a block
of points at a time (one constraint over the block's points per loop, so the divisions
run in SIMD lanes), steps 2 and 3 point by point with the polygons in one compact vertex
store. A caller that needs the sets only (:func:`sets_from_rows`) gets all three steps of
one two-contact phase in one compiled call, the polygons cut straight from each block's
constraints, without the stage arrays. Both tiers do the same floating-point operations
in the same order, so they agree to the bit. One band of a shipped problem costs less as
Python than loading the compiled loops would.

Start, end and apex speeds enter as bounds on b at their points; the speed cap
of the layer (``SPEED_CAP``) bounds b everywhere, so a band that touches the cap
means "at least that fast".
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from models.errors import SolverError
from models.force_rows import ForceRows
from optimizer.fixed_geometry.band_kernels import _KERNELS
from optimizer.fixed_geometry.grid import SPEED_CAP, build_grid
from optimizer.fixed_geometry.tension import EliminatedRows, _col, _limit_rows, eliminate_tension

if TYPE_CHECKING:
    from optimizer.fixed_geometry.grid import FixedGrid

logger = logging.getLogger(__name__)

#: [N per body weight] slack on a force half-plane when clipping: round-off, not physics.
FORCE_TOL = 1e-9
#: relative slack on b when clipping (keeps a degenerate set, a single b, alive).
B_TOL = 1e-12

_POLYGON, _SEGMENT, _EMPTY = 0, 1, 2


# ---------------------------------------------------------------------------
# the per-point polygons (vectorised) and the passes (a kernel, Python or compiled)


def _clip_all(x, y, m, cu, cb, c0, tol, cap):
    """:func:`_cut` of every polygon at once: row i of (x, y)[:, :m[i]] by the half-plane
    ``cu[i] x + cb[i] y + c0[i] >= -tol``; rows with ``cu = cb = 0`` or m = 0 are left alone.

    Same arithmetic, vertex order and capacity ``cap`` as :func:`_cut` (Sutherland-Hodgman),
    so the two agree to the last bit. The arrays are only as wide as the largest polygon.
    """
    n, width = x.shape
    rows = np.arange(n)
    last = np.maximum(m - 1, 0)
    valid = np.arange(width)[None, :] < m[:, None]
    # vertex j's predecessor: j - 1, and for j = 0 the last vertex
    px = np.concatenate([x[rows, last][:, None], x[:, :-1]], axis=1)
    py = np.concatenate([y[rows, last][:, None], y[:, :-1]], axis=1)
    qv = cu[:, None] * x + cb[:, None] * y + c0[:, None] + tol
    pv = np.concatenate([qv[rows, last][:, None], qv[:, :-1]], axis=1)
    q_in = qv >= 0.0
    cross = valid & (q_in != (pv >= 0.0))
    keep = valid & q_in
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(cross, pv / (pv - qv), 0.0)
    count = cross.astype(np.int64) + keep
    first = np.cumsum(count, axis=1) - count  # where vertex j's output starts
    total = count.sum(axis=1)
    cap = max(width, min(cap, int(total.max(initial=0))))
    out_x = np.zeros((n, cap))
    out_y = np.zeros((n, cap))
    r = np.broadcast_to(rows[:, None], x.shape)
    at = cross & (first < cap)
    out_x[r[at], first[at]] = (px + w * (x - px))[at]
    out_y[r[at], first[at]] = (py + w * (y - py))[at]
    second = first + cross
    at = keep & (second < cap)
    out_x[r[at], second[at]] = x[at]
    out_y[r[at], second[at]] = y[at]
    m_out = np.minimum(total, cap)
    active = (m > 0) & ~((cu == 0.0) & (cb == 0.0))
    if cap > width:
        x = np.pad(x, ((0, 0), (0, cap - width)))
        y = np.pad(y, ((0, 0), (0, cap - width)))
    return (np.where(active[:, None], out_x, x[:, :cap]), np.where(active[:, None], out_y, y[:, :cap]),
            np.where(active, m_out, m))


def _polygons(mode, au, ab, a0, ua, ub, b_lo, b_hi, u_box, ftol, btol, cap):
    """Per point, the feasible (u, b) polygon: vertices (vx, vy) (N, cap), counts nv (N,).

    Two contacts: the box ``|u| <= u_box``, ``b_lo <= b <= b_hi`` clipped by every
    half-plane in turn. One contact: the segment ``u = ua + ub b`` over the b range the
    half-planes leave. Empty (count 0) where nothing is feasible.
    """
    n, q = a0.shape
    vx = np.zeros((n, cap))
    vy = np.zeros((n, cap))
    nv = np.zeros(n, dtype=np.int64)
    live = (mode != _EMPTY) & ~(b_lo > b_hi)

    # one contact: u is fixed by b, the half-planes bound b
    seg = live & (mode == _SEGMENT)
    lo = b_lo - btol * (1.0 + np.abs(b_lo))
    hi = b_hi + btol * (1.0 + np.abs(b_hi))
    d = a0 + ftol
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.maximum(lo, np.max(np.where(ab > 0.0, -d / ab, -np.inf), axis=1, initial=-np.inf))
        hi = np.minimum(hi, np.min(np.where(ab < 0.0, d / -ab, np.inf), axis=1, initial=np.inf))
    never = np.any((ab == 0.0) & (d < 0.0), axis=1)
    seg &= ~never & ~(lo > hi)
    vx[seg, 0] = (ua + ub * lo)[seg]
    vy[seg, 0] = lo[seg]
    vx[seg, 1] = (ua + ub * hi)[seg]
    vy[seg, 1] = hi[seg]
    nv[seg] = 2

    # two contacts: clip the box
    poly = np.nonzero(live & (mode == _POLYGON))[0]
    if poly.size:
        x = np.zeros((poly.size, 4))
        y = np.zeros((poly.size, 4))
        x[:, [0, 3]], x[:, [1, 2]] = -u_box, u_box
        y[:, [0, 1]] = b_lo[poly, None]
        y[:, [2, 3]] = b_hi[poly, None]
        m = np.full(poly.size, 4, dtype=np.int64)
        for k in range(q):
            c1, c2, c3 = au[poly, k], ab[poly, k], a0[poly, k]
            m = np.where((c1 == 0.0) & (c2 == 0.0) & (c3 < -ftol), 0, m)  # 0 >= -c3 fails everywhere
            x, y, m = _clip_all(x, y, m, c1, c2, c3, ftol, cap)
        width = min(x.shape[1], cap)
        vx[poly, :width], vy[poly, :width], nv[poly] = x[:, :width], y[:, :width], np.minimum(m, cap)
    return vx, vy, nv


# ---------------------------------------------------------------------------
# stages from rows


@dataclass(frozen=True)
class Stages:
    """Per-point feasible (u, b) sets of a grid, ready for the passes.

    Attributes
    ----------
    mode: (N,) int8: 0 polygon (two contacts), 1 segment (one contact), 2 empty.
    au, ab, a0: (N, Q), half-planes ``au u + ab b + a0 >= 0`` in body weights.
    ua, ub: (N,), ``u = ua + ub b`` on one contact.
    b_lo, b_hi: (N,), bounds on b.
    """

    mode: np.ndarray
    au: np.ndarray
    ab: np.ndarray
    a0: np.ndarray
    ua: np.ndarray
    ub: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray


def _moment_column(moment: Any, n: int) -> np.ndarray:
    """The moment [N m] at each of n points (the checks of ``optimizer.fixed_geometry.tension._col``)."""
    if np.ndim(moment) == 0 and math.isfinite(moment):
        return np.full(n, float(moment))
    return _col(moment, n, "moment")


def _first_classes(kernels, rows: ForceRows, limits: tuple[float, float] | None) -> tuple[np.ndarray, int] | None:
    """:func:`_column_classes` of a two-contact phase and the number of constraints its
    elimination leaves (rows free of the tension, and pairs); None for one contact, no
    points, a coefficient that is not finite, or rows that leave no constraint."""
    if not rows.two_contacts or rows.ct.shape[0] == 0:
        return None
    cls = np.empty(rows.ct.shape[1] + (0 if limits is None else 2), dtype=np.int64)
    kernels["_column_classes"](rows.ct, limits is not None, cls)
    sides = cls.tolist()
    width = sides.count(2) + sides.count(0) * sides.count(1)
    if 3 in sides or width == 0:
        return None
    return cls, width


def stages_from_rows(
    rows: Sequence[ForceRows],
    moments: Sequence[Any],
    b_lo: np.ndarray,
    b_hi: np.ndarray,
    weight: float,
    limits: tuple[float, float] | None = None,
    blocked: np.ndarray | None = None,
) -> Stages:
    """Stack the eliminated rows of consecutive phases into one set of stages.

    Parameters
    ----------
    rows: each phase's rows, in grid order (their points concatenated make the grid).
    moments: [N m], per phase, scalar or (n_k,).
    b_lo, b_hi: (N,), bounds on b over the whole grid.
    weight: [N], body weight M g (scales the half-planes to body weights).
    limits: [N], tension limits.
    blocked: (N,) bool, points where nothing is feasible (a reach limit broken).
    """
    return _stages_from_rows(_KERNELS.select(0), rows, moments, b_lo, b_hi, weight, limits, blocked)


def _stages_from_rows(kernels, rows: Sequence[ForceRows], moments: Sequence[Any], b_lo: np.ndarray,
                      b_hi: np.ndarray, weight: float, limits: tuple[float, float] | None,
                      blocked: np.ndarray | None) -> Stages:
    """:func:`stages_from_rows` in the tier of ``kernels``."""
    weight = float(weight)
    if limits is not None and not float(limits[0]) <= float(limits[1]):
        _limit_rows(limits, 0)  # the message for limits the wrong way round
    # Compiled, a two-contact phase whose rows keep their sides is eliminated by _stage_rows
    # (the same arithmetic as eliminate_tension's, scaled); any other phase, and every phase
    # as Python, by eliminate_tension. _stage_rows takes the sides at the first point and
    # checks them at every other: where one changes, the phase goes to eliminate_tension and
    # the stack is made again.
    plan: list[tuple[np.ndarray, int] | EliminatedRows] = []
    for r, m in zip(rows, moments, strict=True):
        cls = _first_classes(kernels, r, limits) if kernels.compiled else None
        plan.append(cls if cls is not None else _scaled(eliminate_tension(r, m, limits), weight))
    sizes = [r.c0.shape[0] for r in rows]
    n = sum(sizes)
    lim_lo, lim_hi = (0.0, 0.0) if limits is None else (float(limits[0]), float(limits[1]))
    while True:
        q = max((e[1] if isinstance(e, tuple) else e.a0.shape[1] for e in plan), default=0)
        au, ab, a0 = np.empty((n, q)), np.empty((n, q)), np.empty((n, q))
        ua, ub = np.zeros(n), np.zeros(n)
        mode = np.zeros(n, dtype=np.int8)
        finite, k, again = True, 0, False
        for j, (r, m, e, n_i) in enumerate(zip(rows, moments, plan, sizes, strict=True)):
            if isinstance(e, tuple):
                code = kernels["_stage_rows"](r.c0, r.cu, r.cb, r.ct, r.cm, _moment_column(m, n_i), lim_lo, lim_hi,
                                              e[0], weight, au, ab, a0, k)
                if code == 2:
                    plan[j] = _scaled(eliminate_tension(r, m, limits), weight)
                    again = True
                    break
                finite &= code == 0
                k += n_i
                continue
            q_i = e.a0.shape[1]
            au[k : k + n_i, :q_i], ab[k : k + n_i, :q_i], a0[k : k + n_i, :q_i] = e.au, e.ab, e.a0
            au[k : k + n_i, q_i:] = 0.0  # 0 u + 0 b + 1 >= 0 beyond the phase's own constraints
            ab[k : k + n_i, q_i:] = 0.0
            a0[k : k + n_i, q_i:] = 1.0
            if e.single:
                mode[k : k + n_i] = _SEGMENT
                ua[k : k + n_i] = e.ua
                ub[k : k + n_i] = e.ub
            finite &= all(bool(np.isfinite(v).all()) for v in (e.au, e.ab, e.a0, e.ua, e.ub))
            k += n_i
        if not again:
            break
    if blocked is not None:
        mode[np.asarray(blocked, bool)] = _EMPTY
    if not finite:
        for name, arr in (("a0", a0), ("ab", ab), ("au", au), ("ua", ua), ("ub", ub)):
            if not np.all(np.isfinite(arr)):
                j = int(np.argmax(~np.isfinite(arr).reshape(n, -1).all(axis=1)))
                raise SolverError(f"band stage {j}: the coefficient {name} is not finite")
    return Stages(mode, au, ab, a0, ua, ub, np.asarray(b_lo, float), np.asarray(b_hi, float))


def _scaled(e: EliminatedRows, weight: float) -> EliminatedRows:
    """Eliminated rows in body weights."""
    return EliminatedRows(e.names, e.au / weight, e.ab / weight, e.a0 / weight, e.single, e.ua, e.ub)


def reachability(stages: Stages, delta: np.ndarray, ratio: np.ndarray | None = None,
                 offset: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Feasible, reachable and controllable sets of b at every point (docs/physics.md §8).

    Parameters
    ----------
    stages: from :func:`stages_from_rows`.
    delta: [m], (N-1,), s_{j+1} - s_j (0 across a switch).
    ratio: (N-1,), the b jump at corners (default ones).
    offset: (N-1,), added to b over each stage (default zeros): with it a stage is any
        affine step ``b_{j+1} = ratio_j b_j + 2 delta_j u_j + offset_j``.

    Returns
    -------
    (X, L, K), each (N, 2): feasible, reachable from the first point, and
    controllable to the last point; rows of NaN where empty.
    """
    n = stages.mode.shape[0]
    delta, ratio, offset = _steps(n, delta, ratio, offset)
    return _reach_stages(_KERNELS.select(n), stages, delta, ratio, offset)


def _steps(n: int, delta: Any, ratio: Any, offset: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """delta, ratio and offset of :func:`reachability` as contiguous (n - 1,) arrays."""
    delta = np.ascontiguousarray(delta, dtype=float)
    ratio = np.ones(n - 1) if ratio is None else np.ascontiguousarray(ratio, dtype=float)
    offset = np.zeros(n - 1) if offset is None else np.ascontiguousarray(offset, dtype=float)
    if delta.shape != (n - 1,) or ratio.shape != (n - 1,) or offset.shape != (n - 1,):
        raise SolverError(f"delta and ratio need shape ({n - 1},), got {delta.shape} and {ratio.shape}")
    return delta, ratio, offset


def _reach_stages(kernels, stages: Stages, delta: np.ndarray, ratio: np.ndarray,
                  offset: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`reachability` with its steps checked, in the tier of ``kernels``."""
    n = stages.mode.shape[0]
    if kernels.compiled:
        return kernels["_reach"](stages.mode, np.ascontiguousarray(stages.au), np.ascontiguousarray(stages.ab),
                                 np.ascontiguousarray(stages.a0), stages.ua, stages.ub, stages.b_lo, stages.b_hi,
                                 delta, ratio, offset, FORCE_TOL, B_TOL)
    # Python: the polygons vectorised (dense arrays, then the compact store), the passes a loop
    cap = 2 * (stages.a0.shape[1] + 4) + 4
    u_box = kernels["_u_box"](stages.b_hi, delta, stages.ua)
    dense_x, dense_y, count = _polygons(stages.mode, stages.au, stages.ab, stages.a0, stages.ua, stages.ub,
                                        stages.b_lo, stages.b_hi, u_box, FORCE_TOL, B_TOL, cap)
    held = np.arange(dense_x.shape[1])[None, :] < count[:, None]
    some = count > 0
    X = np.full((n, 2), np.nan)
    X[some, 0] = np.where(held, dense_y, np.inf).min(axis=1)[some]
    X[some, 1] = np.where(held, dense_y, -np.inf).max(axis=1)[some]
    start = np.cumsum(count) - count
    vx, vy = dense_x[held], dense_y[held]  # row after row: point i's vertices from start[i]
    L = np.full((n, 2), np.nan)
    K = np.full((n, 2), np.nan)
    if n:
        kernels["_passes_flat"](start, count, vx, vy, X, delta, ratio, offset, B_TOL, cap + 4, L, K)
    return X, L, K


def sets_from_rows(
    rows: Sequence[ForceRows],
    moments: Sequence[Any],
    b_lo: np.ndarray,
    b_hi: np.ndarray,
    weight: float,
    delta: np.ndarray,
    limits: tuple[float, float] | None = None,
    blocked: np.ndarray | None = None,
    ratio: np.ndarray | None = None,
    offset: np.ndarray | None = None,
) -> tuple[np.ndarray, ...]:
    """(X, L, K) of :func:`reachability` on the stages of :func:`stages_from_rows`, the
    same bits, for callers that need the sets only (parameters as those two take them).

    Compiled, one two-contact phase goes from its rows to the sets in one call
    (:func:`_band_rows`), without the stage arrays; any other phase, a phase whose rows
    change the side they bound the tension on, and the Python tier take the two calls.
    """
    n = sum(r.c0.shape[0] for r in rows)
    kernels = _KERNELS.select(n)
    if kernels.compiled and len(rows) == 1 and rows[0].two_contacts and n:
        r = rows[0]
        lim_lo, lim_hi = (0.0, 0.0) if limits is None else (float(limits[0]), float(limits[1]))
        if limits is not None and not lim_lo <= lim_hi:
            _limit_rows(limits, 0)  # the message for limits the wrong way round
        moment = _moment_column(moments[0], n)
        lo, hi = np.ascontiguousarray(b_lo, dtype=float), np.ascontiguousarray(b_hi, dtype=float)
        d, rho, off = _steps(n, delta, ratio, offset)
        shut = np.zeros(n, dtype=np.bool_) if blocked is None else np.ascontiguousarray(blocked, dtype=np.bool_)
        if lo.shape == hi.shape == shut.shape == (n,):
            out = np.full((3, n, 2), np.nan)
            code = kernels["_band_rows"](r.c0, r.cu, r.cb, r.ct, r.cm, moment, lim_lo, lim_hi, limits is not None,
                                         float(weight), shut, lo, hi, d, rho, off, FORCE_TOL, B_TOL, out)
            if code == 0:
                return out[0], out[1], out[2]
    stages = _stages_from_rows(kernels, rows, moments, b_lo, b_hi, weight, limits, blocked)
    return _reach_stages(kernels, stages, *_steps(n, delta, ratio, offset))


# ---------------------------------------------------------------------------
# the band of a grid / a problem


@dataclass(frozen=True)
class Band:
    """The feasible band on a grid.

    Attributes
    ----------
    s: [m], (N,); phase: (N,) int.
    b_lo, b_hi: (N,), band in b = s_dot^2 (NaN where empty).
    speed_lo, speed_hi: [m/s], (N,), the same as CoM speed.
    feasible, reachable, controllable: (N, 2), the sets X, L, K in b.
    """

    s: np.ndarray
    phase: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray
    speed_lo: np.ndarray
    speed_hi: np.ndarray
    feasible: np.ndarray
    reachable: np.ndarray
    controllable: np.ndarray

    @property
    def empty(self) -> bool:
        """True where no feasible motion exists at all."""
        return bool(np.isnan(self.b_lo).any())

    def contains(self, j: int, b: float, rel_tol: float = 1e-6) -> bool:
        """Whether state b at point j lies in the band (within rel_tol of its scale)."""
        lo, hi = self.b_lo[j], self.b_hi[j]
        if np.isnan(lo):
            return False
        tol = rel_tol * max(1.0, abs(hi))
        return bool(lo - tol <= b <= hi + tol)

    def to_dict(self) -> dict[str, Any]:
        """The SOLUTION_SCHEMA "band" block (null where the band is empty)."""
        fin = lambda v: [float(x) if math.isfinite(x) else None for x in v]  # noqa: E731
        return {"s": self.s.tolist(), "speed_lo": fin(self.speed_lo), "speed_hi": fin(self.speed_hi),
                "phase": [int(v) for v in self.phase]}


def band_from_sets(s, phase, speed_scale, X, L, K) -> Band:
    """Intersect reachable and controllable sets into a :class:`Band`."""
    lo = np.fmax(L[:, 0], K[:, 0])
    hi = np.fmin(L[:, 1], K[:, 1])
    bad = np.isnan(L[:, 0]) | np.isnan(K[:, 0]) | (lo > hi)
    lo = np.where(bad, np.nan, np.maximum(lo, 0.0))
    hi = np.where(bad, np.nan, np.maximum(hi, 0.0))
    return Band(np.asarray(s, float), np.asarray(phase, int), lo, hi, np.sqrt(lo) * speed_scale,
                np.sqrt(hi) * speed_scale, X, L, K)


def band_on_grid(grid: FixedGrid) -> Band:
    """The band on a fixed-geometry grid (the LP's own discretisation)."""
    weight = grid.problem.body.mass * grid.problem.body.gravity
    moments = [grid.moment[sl] for sl in grid.slices]
    blocked = None if grid.reach_margin is None else grid.reach_margin < -1e-6
    if all(r.two_contacts for r in grid.rows):  # no segment: ua = ub = 0 at every point
        ratio, offset = _grid_steps(grid, 0.0, 0.0)
        X, L, K = sets_from_rows(grid.rows, moments, grid.b_lo, grid.b_hi, weight, grid.delta, grid.tension_limits,
                                 blocked, ratio, offset)
    else:
        stages = stages_from_rows(grid.rows, moments, grid.b_lo, grid.b_hi, weight, grid.tension_limits, blocked)
        ratio, offset = _grid_steps(grid, stages.ua[:-1], stages.ub[:-1])
        X, L, K = reachability(stages, grid.delta, ratio, offset)
    return band_from_sets(grid.s, grid.phase, grid.speed_scale, X, L, K)


def _grid_steps(grid: FixedGrid, ua: Any, ub: Any) -> tuple[np.ndarray, np.ndarray | None]:
    """ratio and offset of the grid's stages (:func:`reachability`), given the one-contact
    segments ``u = ua + ub b`` of the stages' first points."""
    if grid.stage_map is None:
        return grid.ratio, None
    # The LP's exact one-contact steps b_{j+1} = phi b_j + gamma, written on the segment
    # u = ua + ub b as ratio b + 2 delta u + offset.
    phi, gamma = grid.stage_map[:, 0], grid.stage_map[:, 1]
    exact = np.isfinite(phi)
    ratio = np.where(exact, phi - 2.0 * grid.delta * ub, grid.ratio)
    offset = np.where(exact, gamma - 2.0 * grid.delta * ua, 0.0)
    return ratio, offset


def phase_band(
    rows: ForceRows,
    s: np.ndarray,
    speed_scale: np.ndarray,
    weight: float,
    moment: Any = 0.0,
    limits: tuple[float, float] | None = None,
    b_start: float | tuple[float, float] | None = None,
    b_end: float | tuple[float, float] | None = None,
    b_cap: float | np.ndarray | None = None,
) -> Band:
    """The band of one phase from its rows, for solvers that build their own grid.

    Parameters
    ----------
    rows: the phase's rows at the N points ``s``.
    s: [m], (N,), increasing.
    speed_scale: (N,), |p'(s)|.
    weight: [N], M g.
    moment: [N m], scalar or (N,).
    limits: [N], tension limits.
    b_start, b_end: b (or (lo, hi)) at the first / last point; None: free.
    b_cap: upper bound on b (default: the layer's speed cap).
    """
    s = np.asarray(s, float)
    scale = np.asarray(speed_scale, float)
    n = s.shape[0]
    b_hi = (SPEED_CAP / scale) ** 2 if b_cap is None else np.broadcast_to(np.asarray(b_cap, float), (n,)).copy()
    b_lo = np.zeros(n)
    for j, given in ((0, b_start), (n - 1, b_end)):
        if given is not None:
            lo, hi = (given, given) if np.ndim(given) == 0 else given
            b_lo[j], b_hi[j] = float(lo), float(hi)
    X, L, K = sets_from_rows([rows], [moment], b_lo, b_hi, weight, np.diff(s), limits)
    return band_from_sets(s, np.zeros(n, int), scale, X, L, K)


def feasible_band(
    problem: Any,
    grid_points: int | None = None,
    switch_s: Sequence[float] | None = None,
) -> dict[str, Any]:
    """The feasible band of a problem, in the SOLUTION_SCHEMA "band" shape (docs/physics.md §8).

    Parameters
    ----------
    problem: a problem without a ``[motion]``, with fixed switch points (or ``switch_s``).
    grid_points: total grid points (default 1000 per phase).
    switch_s: [m], the switch points where the problem frees them.

    Returns
    -------
    ``{"s", "speed_lo", "speed_hi", "phase"}``: speeds [m/s], null where no
    feasible motion passes (the whole band is null when the problem is infeasible).
    """
    return band_on_grid(build_grid(problem, grid_points, switch_s)).to_dict()
