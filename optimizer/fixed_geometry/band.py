"""The feasible phase-plane band of a fixed geometry (SPEC section 8).

For every grid point, the interval of b = s_dot^2 (drawn as CoM speed) that is
both reachable from the start and controllable to the end, the tension free
within its limits: the exact set of states that some feasible motion of the
fixed-geometry LP passes through (:mod:`optimizer.fixed_geometry.programs`, same grid,
same dynamics ``b_{j+1} = rho_j b_j + 2 delta_j u_j``).

As in time-optimal path parameterisation by reachability analysis (TOPP-RA),
it takes one forward and one backward pass of small LPs. Here each stage is
solved in closed form:

1. per point, the feasible (u, b) set is a convex polygon: the tension is
   eliminated exactly (:func:`optimizer.fixed_geometry.tension.eliminate_tension`), which
   leaves half-planes in (u, b); clipping a box by them (Sutherland-Hodgman)
   gives the polygon. On one contact u is fixed by b (SPEC section 4) and the
   "polygon" is a segment.
2. forward: ``L_{j+1} = {rho b + 2 delta u : (u, b) in P_j, b in L_j} & X_{j+1}``
   with ``X`` the polygons' b ranges; backward:
   ``K_j = {b : (u, b) in P_j, rho b + 2 delta u in K_{j+1}}``. Each is two more
   clips and a min/max over a handful of vertices.
3. the band is ``L_j & K_j``; for a 1-D state and convex stages it holds exactly
   the states of feasible motions.

The stages run in two tiers (:mod:`optimizer.runtime.tiered`): until the process has put
``COMPILE_AFTER_POINTS`` points through them, step 1 vectorised over all points
(numpy) and the passes of step 2 as a plain Python loop (about 30 us a point); from
then on both as loops compiled with numba (well under 1 us a point). One band of a
shipped problem costs less as Python than loading the compiled loops would.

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
from optimizer.fixed_geometry.grid import SPEED_CAP, build_grid
from optimizer.fixed_geometry.tension import EliminatedRows, _uniform_columns, eliminate_tension
from optimizer.runtime.tiered import TieredKernels

if TYPE_CHECKING:
    from optimizer.fixed_geometry.grid import FixedGrid

logger = logging.getLogger(__name__)

#: [N per body weight] slack on a force half-plane when clipping: round-off, not physics.
FORCE_TOL = 1e-9
#: relative slack on b when clipping (keeps a degenerate set, a single b, alive).
B_TOL = 1e-12

_POLYGON, _SEGMENT, _EMPTY = 0, 1, 2


#: Points of band passes after which a process compiles them (see the module's notes).
COMPILE_AFTER_POINTS = 20_000

# ---------------------------------------------------------------------------
# the per-point polygons (vectorised) and the passes (a kernel, Python or compiled)


def _clip(xs, ys, n, cu, cb, c0, tol, ox, oy):
    """Keep the part of polygon (xs, ys)[:n] where cu x + cb y + c0 >= -tol; return its size."""
    if n == 0:
        return 0
    cap = ox.shape[0]
    m = 0
    px = xs[n - 1]
    py = ys[n - 1]
    pv = cu * px + cb * py + c0 + tol
    for k in range(n):
        qx = xs[k]
        qy = ys[k]
        qv = cu * qx + cb * qy + c0 + tol
        if qv >= 0.0:
            if pv < 0.0 and m < cap:
                w = pv / (pv - qv)
                ox[m] = px + w * (qx - px)
                oy[m] = py + w * (qy - py)
                m += 1
            if m < cap:
                ox[m] = qx
                oy[m] = qy
                m += 1
        elif pv >= 0.0 and m < cap:
            w = pv / (pv - qv)
            ox[m] = px + w * (qx - px)
            oy[m] = py + w * (qy - py)
            m += 1
        px = qx
        py = qy
        pv = qv
    return m


def _clip_all(x, y, m, cu, cb, c0, tol, cap):
    """:func:`_clip` of every polygon at once: row i of (x, y)[:, :m[i]] by the half-plane
    ``cu[i] x + cb[i] y + c0[i] >= -tol``; rows with ``cu = cb = 0`` or m = 0 are left alone.

    Same arithmetic, vertex order and capacity ``cap`` as :func:`_clip` (Sutherland-Hodgman),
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


def _polygons_loop(mode, au, ab, a0, ua, ub, b_lo, b_hi, u_box, ftol, btol, vx, vy, nv):
    """:func:`_polygons` as a loop over the points (vertices into vx, vy; counts into nv), for
    the compiled tier: compiled, it is ten times faster than the vectorised version; as
    Python, a hundred times slower. The two agree to the bit (``tests/test_band.py``)."""
    n, q = a0.shape
    cap = vx.shape[1]
    bx = np.empty(cap)
    by = np.empty(cap)
    cx = np.empty(cap)
    cy = np.empty(cap)
    for i in range(n):
        if mode[i] == 2 or b_lo[i] > b_hi[i]:
            nv[i] = 0
            continue
        if mode[i] == 1:
            lo = b_lo[i] - btol * (1.0 + abs(b_lo[i]))
            hi = b_hi[i] + btol * (1.0 + abs(b_hi[i]))
            ok = True
            for k in range(q):
                c = ab[i, k]
                d = a0[i, k] + ftol
                if c > 0.0:
                    v = -d / c
                    if v > lo:
                        lo = v
                elif c < 0.0:
                    v = d / -c
                    if v < hi:
                        hi = v
                elif d < 0.0:
                    ok = False
            if not ok or lo > hi:
                nv[i] = 0
                continue
            vx[i, 0] = ua[i] + ub[i] * lo
            vy[i, 0] = lo
            vx[i, 1] = ua[i] + ub[i] * hi
            vy[i, 1] = hi
            nv[i] = 2
            continue
        bx[0] = -u_box
        by[0] = b_lo[i]
        bx[1] = u_box
        by[1] = b_lo[i]
        bx[2] = u_box
        by[2] = b_hi[i]
        bx[3] = -u_box
        by[3] = b_hi[i]
        m = 4
        for k in range(q):
            c1 = au[i, k]
            c2 = ab[i, k]
            c3 = a0[i, k]
            if c1 == 0.0 and c2 == 0.0:
                if c3 < -ftol:
                    m = 0
                    break
                continue
            m = _clip(bx, by, m, c1, c2, c3, ftol, cx, cy)
            for j in range(m):
                bx[j] = cx[j]
                by[j] = cy[j]
            if m == 0:
                break
        m = min(m, cap)
        for j in range(m):
            vx[i, j] = bx[j]
            vy[i, j] = by[j]
        nv[i] = m


def _passes(vx, vy, nv, delta, ratio, offset, btol):
    """Forward reachable and backward controllable b intervals (NaN where empty); stage i maps
    (u, b) to ``ratio_i b + 2 delta_i u + offset_i``."""
    n = nv.shape[0]
    cap = vx.shape[1] + 4
    X = np.full((n, 2), np.nan)
    L = np.full((n, 2), np.nan)
    K = np.full((n, 2), np.nan)
    ax = np.empty(cap)
    ay = np.empty(cap)
    bx = np.empty(cap)
    by = np.empty(cap)
    for i in range(n):
        if nv[i] > 0:
            lo = vy[i, 0]
            hi = vy[i, 0]
            for j in range(1, nv[i]):
                lo = min(lo, vy[i, j])
                hi = max(hi, vy[i, j])
            X[i, 0] = lo
            X[i, 1] = hi
    # forward
    L[0, 0] = X[0, 0]
    L[0, 1] = X[0, 1]
    for i in range(n - 1):
        if np.isnan(L[i, 0]) or np.isnan(X[i + 1, 0]):
            break
        m = nv[i]
        for j in range(m):
            ax[j] = vx[i, j]
            ay[j] = vy[i, j]
        tol = btol * (1.0 + abs(L[i, 1]))
        m = _clip(ax, ay, m, 0.0, 1.0, -L[i, 0], tol, bx, by)
        m = _clip(bx, by, m, 0.0, -1.0, L[i, 1], tol, ax, ay)
        if m == 0:
            break
        for j in range(m):
            # the slack only keeps degenerate sets alive; it must not add up over the stages
            ay[j] = min(max(ay[j], L[i, 0]), L[i, 1])
        lo = ratio[i] * ay[0] + 2.0 * delta[i] * ax[0] + offset[i]
        hi = lo
        for j in range(1, m):
            v = ratio[i] * ay[j] + 2.0 * delta[i] * ax[j] + offset[i]
            lo = min(lo, v)
            hi = max(hi, v)
        lo = max(lo, X[i + 1, 0])
        hi = min(hi, X[i + 1, 1])
        if lo > hi + btol * (1.0 + abs(hi)):
            break
        if lo > hi:
            lo = hi
        L[i + 1, 0] = lo
        L[i + 1, 1] = hi
    # backward
    K[n - 1, 0] = X[n - 1, 0]
    K[n - 1, 1] = X[n - 1, 1]
    for i in range(n - 2, -1, -1):
        if np.isnan(K[i + 1, 0]) or nv[i] == 0:
            break
        m = nv[i]
        for j in range(m):
            ax[j] = vx[i, j]
            ay[j] = vy[i, j]
        two_d = 2.0 * delta[i]
        tol = btol * (1.0 + abs(K[i + 1, 1]))
        m = _clip(ax, ay, m, two_d, ratio[i], offset[i] - K[i + 1, 0], tol, bx, by)
        m = _clip(bx, by, m, -two_d, -ratio[i], K[i + 1, 1] - offset[i], tol, ax, ay)
        if m == 0:
            break
        lo = ay[0]
        hi = ay[0]
        for j in range(1, m):
            lo = min(lo, ay[j])
            hi = max(hi, ay[j])
        K[i, 0] = max(lo, X[i, 0])
        K[i, 1] = min(hi, X[i, 1])
    return X, L, K


def _pairs_loop(c0, cu, cb, ct, lo_c, up_c, free_c, weight, au, ab, a0, k0):
    """The uniform Fourier-Motzkin elimination of ``optimizer.fixed_geometry.tension._eliminate_uniform``
    (rows alone, then each lower-bound row r with each upper-bound row q), divided by the
    body weight and written into rows ``k0...`` of the stage arrays in one pass: the same
    operations in the same order as the vectorised version, so the same bits, without its
    (N, L, U) temporaries."""
    n = c0.shape[0]
    nf = free_c.shape[0]
    for i in range(n):
        row = k0 + i
        for j in range(nf):
            r = free_c[j]
            au[row, j] = cu[i, r] / weight
            ab[row, j] = cb[i, r] / weight
            a0[row, j] = c0[i, r] / weight
        col = nf
        for r in lo_c:
            wr = ct[i, r]
            for q in up_c:
                wq = -ct[i, q]
                total = wr + wq
                au[row, col] = ((wr * cu[i, q] + wq * cu[i, r]) / total) / weight
                ab[row, col] = ((wr * cb[i, q] + wq * cb[i, r]) / total) / weight
                a0[row, col] = ((wr * c0[i, q] + wq * c0[i, r]) / total) / weight
                col += 1


_KERNELS = TieredKernels(globals(), ("_clip", "_polygons_loop", "_passes", "_pairs_loop"), COMPILE_AFTER_POINTS)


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


@dataclass(frozen=True)
class _Uniform:
    """A two-contact phase's rows (tension limits appended) whose tension coefficients keep
    their signs over the phase, for :func:`_pairs_loop`; ``a0`` only gives the shape (N, Q)."""

    c0: np.ndarray
    cu: np.ndarray
    cb: np.ndarray
    ct: np.ndarray
    lo_c: np.ndarray
    up_c: np.ndarray
    free_c: np.ndarray
    a0: np.ndarray


def _uniform(rows: ForceRows, moment: Any, limits: tuple[float, float] | None) -> _Uniform | None:
    """The rows as :func:`optimizer.fixed_geometry.tension.eliminate_tension` sees them, where it would take
    its uniform branch (None elsewhere: one contact, or signs that change along the phase)."""
    if not rows.two_contacts:
        return None
    pieces = _uniform_columns(rows, moment, limits)
    if pieces is None:
        return None
    c0, cu, cb, ct, lo_c, up_c, free_c = pieces
    width = free_c.size + lo_c.size * up_c.size
    if width == 0:
        return None
    return _Uniform(c0, cu, cb, ct, lo_c, up_c, free_c, np.empty((c0.shape[0], width)))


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
    kernels = _KERNELS.select(0)
    # compiled: a two-contact phase whose rows keep their signs is eliminated straight into the
    # stage arrays (_pairs_loop); otherwise (and as Python) by eliminate_tension
    elims: list[EliminatedRows | _Uniform] = [
        (_uniform(r, m, limits) if kernels.compiled else None) or eliminate_tension(r, m, limits)
        for r, m in zip(rows, moments, strict=True)]
    q = max((e.a0.shape[1] for e in elims), default=0)
    n = sum(e.a0.shape[0] for e in elims)
    au = np.zeros((n, q))
    ab = np.zeros((n, q))
    a0 = np.ones((n, q))
    ua = np.zeros(n)
    ub = np.zeros(n)
    mode = np.zeros(n, dtype=np.int8)
    k = 0
    for e in elims:
        n_i, q_i = e.a0.shape
        if isinstance(e, _Uniform):
            kernels["_pairs_loop"](e.c0, e.cu, e.cb, e.ct, e.lo_c, e.up_c, e.free_c, float(weight), au, ab, a0, k)
            k += n_i
            continue
        au[k : k + n_i, :q_i] = e.au / weight
        ab[k : k + n_i, :q_i] = e.ab / weight
        a0[k : k + n_i, :q_i] = e.a0 / weight
        if e.single:
            mode[k : k + n_i] = _SEGMENT
            ua[k : k + n_i] = e.ua
            ub[k : k + n_i] = e.ub
        k += n_i
    if blocked is not None:
        mode[np.asarray(blocked, bool)] = _EMPTY
    for name, arr in (("a0", a0), ("ab", ab), ("au", au), ("ua", ua), ("ub", ub)):
        if not np.all(np.isfinite(arr)):
            j = int(np.argmax(~np.isfinite(arr).reshape(n, -1).all(axis=1)))
            raise SolverError(f"band stage {j}: the coefficient {name} is not finite")
    return Stages(mode, au, ab, a0, ua, ub, np.asarray(b_lo, float), np.asarray(b_hi, float))


def reachability(stages: Stages, delta: np.ndarray, ratio: np.ndarray | None = None,
                 offset: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Feasible, reachable and controllable sets of b at every point (SPEC section 8).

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
    delta = np.ascontiguousarray(delta, dtype=float)
    ratio = np.ones(n - 1) if ratio is None else np.ascontiguousarray(ratio, dtype=float)
    offset = np.zeros(n - 1) if offset is None else np.ascontiguousarray(offset, dtype=float)
    if delta.shape != (n - 1,) or ratio.shape != (n - 1,) or offset.shape != (n - 1,):
        raise SolverError(f"delta and ratio need shape ({n - 1},), got {delta.shape} and {ratio.shape}")
    q = stages.a0.shape[1]
    cap = 2 * (q + 4) + 4
    bmax = float(np.max(stages.b_hi)) if n else 1.0
    positive = delta[delta > 0]
    dmin = float(positive.min()) if positive.size else 1.0
    # u beyond this would leave [0, b_max] in one stage, so the box loses nothing.
    u_box = 2.0 * (bmax + 1.0) / (2.0 * dmin) + float(np.max(np.abs(stages.ua), initial=0.0))
    kernels = _KERNELS.select(n)
    if kernels.compiled:
        vx, vy = np.empty((n, cap)), np.empty((n, cap))  # read only below nv
        nv = np.zeros(n, dtype=np.int64)
        kernels["_polygons_loop"](stages.mode, np.ascontiguousarray(stages.au), np.ascontiguousarray(stages.ab),
                                  np.ascontiguousarray(stages.a0), stages.ua, stages.ub, stages.b_lo, stages.b_hi,
                                  u_box, FORCE_TOL, B_TOL, vx, vy, nv)
    else:
        vx, vy, nv = _polygons(stages.mode, stages.au, stages.ab, stages.a0, stages.ua, stages.ub,
                               stages.b_lo, stages.b_hi, u_box, FORCE_TOL, B_TOL, cap)
    return kernels["_passes"](vx, vy, nv, delta, ratio, offset, B_TOL)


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
    stages = stages_from_rows(grid.rows, moments, grid.b_lo, grid.b_hi, weight, grid.tension_limits, blocked)
    ratio, offset = grid.ratio, None
    if grid.stage_map is not None:
        # The LP's exact one-contact steps b_{j+1} = phi b_j + gamma, written on the segment
        # u = ua + ub b as ratio b + 2 delta u + offset.
        phi, gamma = grid.stage_map[:, 0], grid.stage_map[:, 1]
        exact = np.isfinite(phi)
        ua, ub = stages.ua[:-1], stages.ub[:-1]
        ratio = np.where(exact, phi - 2.0 * grid.delta * ub, grid.ratio)
        offset = np.where(exact, gamma - 2.0 * grid.delta * ua, 0.0)
    X, L, K = reachability(stages, grid.delta, ratio, offset)
    return band_from_sets(grid.s, grid.phase, grid.speed_scale, X, L, K)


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
    stages = stages_from_rows([rows], [moment], b_lo, b_hi, weight, limits)
    X, L, K = reachability(stages, np.diff(s))
    return band_from_sets(s, np.zeros(n, int), scale, X, L, K)


def feasible_band(
    problem: Any,
    grid_points: int | None = None,
    switch_s: Sequence[float] | None = None,
) -> dict[str, Any]:
    """The feasible band of a problem, in the SOLUTION_SCHEMA "band" shape (SPEC section 8).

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
