"""The feasible phase-plane band of a fixed geometry (SPEC section 8).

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
   is fixed by b (SPEC section 4) and the "polygon" is a segment.
3. forward: ``L_{j+1} = {rho b + 2 delta u : (u, b) in P_j, b in L_j} & X_{j+1}``
   with ``X`` the polygons' b ranges; backward:
   ``K_j = {b : (u, b) in P_j, rho b + 2 delta u in K_{j+1}}``. Each is two more
   clips and a min/max over a handful of vertices.
4. the band is ``L_j & K_j``; for a 1-D state and convex stages it holds exactly
   the states of feasible motions.

The stages run in two tiers (:mod:`optimizer.runtime.tiered`): until the process has put
``COMPILE_AFTER_POINTS`` points through them, step 1 by ``eliminate_tension``, step 2
vectorised over all points (numpy) and the passes of step 3 as a plain Python loop
(about 30 us a point); from then on as loops compiled with numba (about 0.35 us a
point): step 1 straight from the rows for a phase whose rows keep their sides, a block
of points at a time (one constraint over the block's points per loop, so the divisions
run in SIMD lanes), steps 2 and 3 point by point with the polygons in one compact vertex
store. Both tiers do the same floating-point operations in the same order, so they
agree to the bit. One band of a shipped problem costs less as Python than loading the
compiled loops would.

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
from optimizer.fixed_geometry.tension import CT_ZERO, EliminatedRows, _col, _limit_rows, eliminate_tension
from optimizer.runtime.tiered import TieredKernels

if TYPE_CHECKING:
    from optimizer.fixed_geometry.grid import FixedGrid

logger = logging.getLogger(__name__)

#: [N per body weight] slack on a force half-plane when clipping: round-off, not physics.
FORCE_TOL = 1e-9
#: relative slack on b when clipping (keeps a degenerate set, a single b, alive).
B_TOL = 1e-12

_POLYGON, _SEGMENT, _EMPTY = 0, 1, 2
#: Points the compiled elimination takes at a time (its temporaries stay in cache).
_BLOCK = 256


#: Points of band passes after which a process compiles them (see the module's notes).
COMPILE_AFTER_POINTS = 20_000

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


def _cut(sx, sy, s0, n, dx, dy, d0, cap, cu, cb, c0, tol, vals):
    """Keep the part of the polygon ``(sx, sy)[s0 : s0 + n]`` where ``cu x + cb y + c0 >= -tol``
    (Sutherland-Hodgman: each edge p -> q keeps q where q holds, and adds the crossing point
    where p and q lie on different sides), into ``(dx, dy)[d0:]``, at most ``cap`` vertices.
    The half-plane is evaluated at every vertex first (into ``vals``): returns -1 where
    every vertex holds (the clip would return the polygon as it is, so the caller keeps it),
    else the size of the clipped polygon."""
    if n == 0:
        return 0
    if n == 4:  # the most common polygon, four lanes at once
        v0 = cu * sx[s0] + cb * sy[s0] + c0 + tol
        v1 = cu * sx[s0 + 1] + cb * sy[s0 + 1] + c0 + tol
        v2 = cu * sx[s0 + 2] + cb * sy[s0 + 2] + c0 + tol
        v3 = cu * sx[s0 + 3] + cb * sy[s0 + 3] + c0 + tol
        vals[0] = v0
        vals[1] = v1
        vals[2] = v2
        vals[3] = v3
        if (v0 >= 0.0) & (v1 >= 0.0) & (v2 >= 0.0) & (v3 >= 0.0):
            return -1
    else:
        inside = True
        for k in range(n):
            v = cu * sx[s0 + k] + cb * sy[s0 + k] + c0 + tol
            vals[k] = v
            inside = inside & (v >= 0.0)
        if inside:
            return -1
    m = 0
    px = sx[s0 + n - 1]
    py = sy[s0 + n - 1]
    pv = vals[n - 1]
    for k in range(n):
        qx = sx[s0 + k]
        qy = sy[s0 + k]
        qv = vals[k]
        if qv >= 0.0:
            if pv < 0.0 and m < cap:
                w = pv / (pv - qv)
                dx[d0 + m] = px + w * (qx - px)
                dy[d0 + m] = py + w * (qy - py)
                m += 1
            if m < cap:
                dx[d0 + m] = qx
                dy[d0 + m] = qy
                m += 1
        elif pv >= 0.0 and m < cap:
            w = pv / (pv - qv)
            dx[d0 + m] = px + w * (qx - px)
            dy[d0 + m] = py + w * (qy - py)
            m += 1
        px = qx
        py = qy
        pv = qv
    return m


def _column_classes(ct, limits, cls):
    """Which side each row bounds the tension on at the first point, as
    :func:`optimizer.fixed_geometry.tension._signs` decides it: ``cls[r]`` 0 from below, 1 from above, 2 not
    at all (the rows, then the two limit rows if ``limits``); all 3 where a coefficient is
    not finite (left to ``eliminate_tension``)."""
    nr = ct.shape[1]
    scale = 1.0 if limits else 0.0  # the limit rows' |ct| = 1
    for r in range(nr):
        t = ct[0, r]
        if not t - t == 0.0:
            for k in range(cls.shape[0]):
                cls[k] = 3
            return
        scale = max(scale, abs(t))
    thr = CT_ZERO * max(scale, 1e-300)
    for r in range(cls.shape[0]):
        t = ct[0, r] if r < nr else (1.0 if r == nr else -1.0)
        cls[r] = 0 if t > thr else (1 if t < -thr else 2)


def _block_buffers(total, nr, q, lim_lo, lim_hi):
    """The temporaries of :func:`_eliminate_block`: a block's rows transposed (constraint by
    row, point by column; the two limit rows, the same at every point, filled in here) and
    its eliminated constraints, small enough to stay in cache."""
    t0 = np.empty((total, _BLOCK))
    tu = np.empty((total, _BLOCK))
    tb = np.empty((total, _BLOCK))
    tt = np.empty((total, _BLOCK))
    ou = np.empty((q, _BLOCK))
    ob = np.empty((q, _BLOCK))
    o0 = np.empty((q, _BLOCK))
    for r in range(nr, total):  # the limit rows
        for i in range(_BLOCK):
            t0[r, i] = -lim_lo if r == nr else lim_hi
            tu[r, i] = 0.0
            tb[r, i] = 0.0
            tt[r, i] = 1.0 if r == nr else -1.0
    return t0, tu, tb, tt, ou, ob, o0


def _eliminate_block(c0, cu, cb, ct, cm, moment, i0, m, cls, weight, t0, tu, tb, tt, ou, ob, o0):
    """The uniform Fourier-Motzkin elimination of points ``i0 ... i0 + m - 1`` into columns
    ``0 ... m - 1`` of (ou, ob, o0) (constraint by row): the moment folded in
    (``c0 + cm m``), each row free of the tension alone, then each lower-bound row r with
    each upper-bound row q as ``(ct_r a_q + |ct_q| a_r) / (ct_r + |ct_q|)``, divided by the
    body weight; each constraint over the block's points in one loop, so that the divisions
    run in SIMD lanes. Returns the number of constraints, or -1 where a row bounds the
    tension on another side than ``cls`` gives (or its coefficient is not finite)."""
    nr = c0.shape[1]
    total = cls.shape[0]
    for i in range(m):
        scale = 1.0 if total > nr else 0.0  # the limit rows' |ct| = 1
        for r in range(nr):
            t = ct[i0 + i, r]
            if not t - t == 0.0:
                return -1
            scale = max(scale, abs(t))
            t0[r, i] = c0[i0 + i, r] + cm[i0 + i, r] * moment[i0 + i]
            tu[r, i] = cu[i0 + i, r]
            tb[r, i] = cb[i0 + i, r]
            tt[r, i] = t
        thr = CT_ZERO * max(scale, 1e-300)
        for r in range(nr):
            t = tt[r, i]
            if (0 if t > thr else (1 if t < -thr else 2)) != cls[r]:
                return -1
    col = 0
    for r in range(total):
        if cls[r] == 2:
            for i in range(m):
                ou[col, i] = tu[r, i] / weight
                ob[col, i] = tb[r, i] / weight
                o0[col, i] = t0[r, i] / weight
            col += 1
    for r in range(total):
        if cls[r] != 0:
            continue
        for s in range(total):
            if cls[s] != 1:
                continue
            for i in range(m):
                wr = tt[r, i]
                wq = -tt[s, i]
                tot = wr + wq
                ou[col, i] = ((wr * tu[s, i] + wq * tu[r, i]) / tot) / weight
                ob[col, i] = ((wr * tb[s, i] + wq * tb[r, i]) / tot) / weight
                o0[col, i] = ((wr * t0[s, i] + wq * t0[r, i]) / tot) / weight
            col += 1
    return col


def _stage_rows(c0, cu, cb, ct, cm, moment, lim_lo, lim_hi, cls, weight, au, ab, a0, k0):
    """The uniform Fourier-Motzkin elimination of ``optimizer.fixed_geometry.tension._eliminate_uniform``
    straight from a phase's rows, for rows that bound the tension on the side ``cls`` gives
    at every point (:func:`_eliminate_block`, the tension limits as two more rows), into
    rows ``k0...`` of the stage arrays (N, Q) (constraints past the phase's own are the
    trivial ``0 u + 0 b + 1 >= 0``). The same operations in the same order as the
    vectorised version, so the same bits, without its (N, L, U) temporaries: a block of
    points at a time, then the block written out.

    Returns 0, or 1 where a coefficient is not finite, or 2 where a row changes the side it
    bounds the tension on (the caller then eliminates the phase by ``eliminate_tension``).
    """
    n, nr = c0.shape
    q = au.shape[1]
    t0, tu, tb, tt, ou, ob, o0 = _block_buffers(cls.shape[0], nr, q, lim_lo, lim_hi)
    finite = True
    for i0 in range(0, n, _BLOCK):
        m = min(_BLOCK, n - i0)
        col = _eliminate_block(c0, cu, cb, ct, cm, moment, i0, m, cls, weight, t0, tu, tb, tt, ou, ob, o0)
        if col < 0:
            return 2
        for i in range(m):
            row = k0 + i0 + i
            for j in range(col):
                au[row, j] = ou[j, i]
                ab[row, j] = ob[j, i]
                a0[row, j] = o0[j, i]
                v = ou[j, i] + ob[j, i] + o0[j, i]  # inf or NaN if any of the three is
                finite = finite & (v - v == 0.0)
            for j in range(col, q):
                au[row, j] = 0.0
                ab[row, j] = 0.0
                a0[row, j] = 1.0
    return 0 if finite else 1


def _u_box(b_hi, delta, ua):
    """u beyond this would leave [0, b_max] in one stage (b_max the largest b bound, over the
    shortest step), so a box of this half-width about u = 0 loses nothing of a stage."""
    n = b_hi.shape[0]
    bmax = 1.0
    if n:
        bmax = b_hi[0]
        for i in range(1, n):
            v = b_hi[i]
            if v > bmax or v != v:
                bmax = v
            if bmax != bmax:
                break
    dmin = np.inf
    for i in range(delta.shape[0]):
        d = delta[i]
        if d > 0.0 and d < dmin:
            dmin = d
    if dmin == np.inf:
        dmin = 1.0
    umax = 0.0
    for i in range(ua.shape[0]):
        umax = max(umax, abs(ua[i]))
    return 2.0 * (bmax + 1.0) / (2.0 * dmin) + umax


def _polygon(au, ab, a0, i, q, b_lo, b_hi, u_box, ftol, bx, by, vals):
    """The feasible (u, b) polygon of point i on two contacts: the box ``|u| <= u_box``,
    ``b_lo <= b <= b_hi`` clipped by the half-planes ``au[i, k] u + ab[i, k] b + a0[i, k]
    >= -ftol``, k < q, in turn, ping-ponging between the two halves of (bx, by) (2 cap,).
    Returns its vertex count m (0 where empty) and where in (bx, by) it starts (0 or cap).
    A half-plane that holds at the corner of the polygon's bounding box lowest on its form
    is skipped (rounding keeps the order of products and sums, so it holds at every vertex
    and the clip keeps them all)."""
    cap = bx.shape[0] // 2
    src = 0
    bx[0] = -u_box
    by[0] = b_lo
    bx[1] = u_box
    by[1] = b_lo
    bx[2] = u_box
    by[2] = b_hi
    bx[3] = -u_box
    by[3] = b_hi
    m = 4
    x_lo, x_hi, y_lo, y_hi = -u_box, u_box, b_lo, b_hi  # the polygon's bounding box
    for k in range(q):
        c1 = au[i, k]
        c2 = ab[i, k]
        c3 = a0[i, k]
        if c1 == 0.0 and c2 == 0.0:
            if c3 < -ftol:
                return 0, src
            continue
        if c1 * (x_lo if c1 > 0.0 else x_hi) + c2 * (y_lo if c2 > 0.0 else y_hi) + c3 + ftol >= 0.0:
            continue
        out = _cut(bx, by, src, m, bx, by, cap - src, cap, c1, c2, c3, ftol, vals)
        if out < 0:
            continue
        m = out
        src = cap - src
        if m == 0:
            return 0, src
        x_lo = x_hi = bx[src]
        y_lo = y_hi = by[src]
        for j in range(src + 1, src + m):
            x_lo = min(x_lo, bx[j])
            x_hi = max(x_hi, bx[j])
            y_lo = min(y_lo, by[j])
            y_hi = max(y_hi, by[j])
    return m, src


def _wider(v, top):
    """The vertex store ``v`` twice as long, its first ``top`` entries kept."""
    wider = np.empty(2 * v.shape[0])
    wider[:top] = v[:top]
    return wider


def _keep(bx, by, src, m, vx, vy, top, count, X, i):
    """Point i's polygon (``(bx, by)[src : src + m]``) into the vertex store from
    ``top``, its count into ``count[i]`` and its b range into ``X[i]`` (left as it is where
    m = 0); returns the store's new top."""
    if m == 0:
        return top
    lo = by[src]
    hi = by[src]
    for j in range(m):
        vx[top + j] = bx[src + j]
        vy[top + j] = by[src + j]
        lo = min(lo, by[src + j])
        hi = max(hi, by[src + j])
    count[i] = m
    X[i, 0] = lo
    X[i, 1] = hi
    return top + m


def _polygons_flat(mode, au, ab, a0, ua, ub, b_lo, b_hi, delta, ftol, btol, cap, start, count, X):
    """:func:`_polygons` as a loop over the points, for the compiled tier: point i's vertices
    go to ``(vx, vy)[start[i] : start[i] + count[i]]``, one after the other (a compact store
    the passes read in order), and its b range to ``X[i]`` (left NaN where empty). A
    half-plane every vertex satisfies is skipped (clipping by it would change nothing).
    The same vertices to the bit as the vectorised version (``tests/optimizer/fixed_geometry/test_band.py``)."""
    n, q = a0.shape
    u_box = _u_box(b_hi, delta, ua)
    bx = np.empty(2 * cap)  # the polygon in one half, its clip into the other
    by = np.empty(2 * cap)
    vals = np.empty(cap)
    vx = np.empty(6 * n + cap)  # grows when full: most polygons have 4 vertices
    vy = np.empty(6 * n + cap)
    top = 0
    for i in range(n):
        if top + cap > vx.shape[0]:
            vx = _wider(vx, top)
            vy = _wider(vy, top)
        start[i] = top
        count[i] = 0
        if mode[i] == 2 or b_lo[i] > b_hi[i]:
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
                continue
            vx[top] = ua[i] + ub[i] * lo
            vy[top] = lo
            vx[top + 1] = ua[i] + ub[i] * hi
            vy[top + 1] = hi
            count[i] = 2
            X[i, 0] = min(lo, hi)
            X[i, 1] = max(lo, hi)
            top += 2
            continue
        m, src = _polygon(au, ab, a0, i, q, b_lo[i], b_hi[i], u_box, ftol, bx, by, vals)
        top = _keep(bx, by, src, m, vx, vy, top, count, X, i)
    return vx, vy


def _image(sx, sy, s0, n, lo_b, hi_b, r, two_d, off):
    """The least and the greatest ``r b + two_d u + off`` over the n > 0 vertices (u, b) =
    ``(sx, sy)[s0 + j]``, b clamped to [lo_b, hi_b] (one step of the forward pass); four
    vertices in independent lanes, reduced in the order of the vertices."""
    lo = r * min(max(sy[s0], lo_b), hi_b) + two_d * sx[s0] + off
    hi = lo
    if n == 4:
        v1 = r * min(max(sy[s0 + 1], lo_b), hi_b) + two_d * sx[s0 + 1] + off
        v2 = r * min(max(sy[s0 + 2], lo_b), hi_b) + two_d * sx[s0 + 2] + off
        v3 = r * min(max(sy[s0 + 3], lo_b), hi_b) + two_d * sx[s0 + 3] + off
        return min(min(min(lo, v1), v2), v3), max(max(max(hi, v1), v2), v3)
    for j in range(s0 + 1, s0 + n):
        v = r * min(max(sy[j], lo_b), hi_b) + two_d * sx[j] + off
        lo = min(lo, v)
        hi = max(hi, v)
    return lo, hi


def _passes_flat(start, count, vx, vy, X, delta, ratio, offset, btol, cap, L, K):
    """Forward reachable and backward controllable b intervals into L and K (left NaN where
    empty) from the polygons of :func:`_polygons_flat`; stage i maps (u, b) to
    ``ratio_i b + 2 delta_i u + offset_i``. Each stage is two clips of its polygon and a
    min/max over the vertices left. The clips read the polygon in the store (the first one
    that cuts writes it into a buffer); forward, a clip is skipped where the polygon's b
    range X[i] lies on its side of the strip of L[i] (so every vertex does)."""
    n = count.shape[0]
    fx = np.empty(2 * cap)  # the clipped polygon in one half, its next clip into the other
    fy = np.empty(2 * cap)
    vals = np.empty(cap)
    L[0, 0] = X[0, 0]
    L[0, 1] = X[0, 1]
    K[n - 1, 0] = X[n - 1, 0]
    K[n - 1, 1] = X[n - 1, 1]
    for i in range(n - 1):  # forward
        if np.isnan(L[i, 0]) or np.isnan(X[i + 1, 0]):
            break
        m = count[i]
        s = start[i]
        lo_b = L[i, 0]
        hi_b = L[i, 1]
        tol = btol * (1.0 + abs(hi_b))
        r = ratio[i]
        two_d = 2.0 * delta[i]
        off = offset[i]
        # the slack only keeps degenerate sets alive; it must not add up over the stages
        # (hence the clamp of b to L[i] below)
        stored = True  # the polygon still the one in the store, from s
        if not X[i, 0] - lo_b + tol >= 0.0:  # the clip's form at the lowest vertex
            out = _cut(vx, vy, s, m, fx, fy, 0, cap, 0.0, 1.0, -lo_b, tol, vals)
            if out >= 0:
                m, s, stored = out, 0, False
        if not -X[i, 1] + hi_b + tol >= 0.0:  # at the highest
            if stored:
                out = _cut(vx, vy, s, m, fx, fy, 0, cap, 0.0, -1.0, hi_b, tol, vals)
                if out >= 0:
                    m, s, stored = out, 0, False
            else:
                out = _cut(fx, fy, s, m, fx, fy, cap - s, cap, 0.0, -1.0, hi_b, tol, vals)
                if out >= 0:
                    m, s = out, cap - s
        if m == 0:
            break
        if stored:
            lo, hi = _image(vx, vy, s, m, lo_b, hi_b, r, two_d, off)
        else:
            lo, hi = _image(fx, fy, s, m, lo_b, hi_b, r, two_d, off)
        lo = max(lo, X[i + 1, 0])
        hi = min(hi, X[i + 1, 1])
        if lo > hi + btol * (1.0 + abs(hi)):
            break
        if lo > hi:
            lo = hi
        L[i + 1, 0] = lo
        L[i + 1, 1] = hi
    for i in range(n - 2, -1, -1):  # backward
        if np.isnan(K[i + 1, 0]) or count[i] == 0:
            break
        m = count[i]
        s = start[i]
        two_d = 2.0 * delta[i]
        rho = ratio[i]
        tol = btol * (1.0 + abs(K[i + 1, 1]))
        out = _cut(vx, vy, s, m, fx, fy, 0, cap, two_d, rho, offset[i] - K[i + 1, 0], tol, vals)
        stored = out < 0
        if not stored:
            m, s = out, 0
            out = _cut(fx, fy, s, m, fx, fy, cap, cap, -two_d, -rho, K[i + 1, 1] - offset[i], tol, vals)
            if out >= 0:
                m, s = out, cap
        else:
            out = _cut(vx, vy, s, m, fx, fy, 0, cap, -two_d, -rho, K[i + 1, 1] - offset[i], tol, vals)
            if out >= 0:
                m, s, stored = out, 0, False
        if m == 0:
            break
        if stored:  # every vertex steps into K[i + 1]: the whole polygon, its b range X[i]
            K[i, 0] = X[i, 0]
            K[i, 1] = X[i, 1]
            continue
        lo = fy[s]
        hi = fy[s]
        for j in range(s + 1, s + m):
            lo = min(lo, fy[j])
            hi = max(hi, fy[j])
        K[i, 0] = max(lo, X[i, 0])
        K[i, 1] = min(hi, X[i, 1])


def _reach(mode, au, ab, a0, ua, ub, b_lo, b_hi, delta, ratio, offset, ftol, btol):
    """(X, L, K) of :func:`reachability` in the compiled tier: :func:`_polygons_flat`, then
    :func:`_passes_flat`, in one call."""
    n, q = a0.shape
    cap = 2 * (q + 4) + 4
    X = np.full((n, 2), np.nan)
    L = np.full((n, 2), np.nan)
    K = np.full((n, 2), np.nan)
    start = np.empty(n, dtype=np.int64)
    count = np.empty(n, dtype=np.int64)
    vx, vy = _polygons_flat(mode, au, ab, a0, ua, ub, b_lo, b_hi, delta, ftol, btol, cap, start, count, X)
    if n:
        _passes_flat(start, count, vx, vy, X, delta, ratio, offset, btol, cap + 4, L, K)
    return X, L, K


def _band_rows(c0, cu, cb, ct, cm, moment, lim_lo, lim_hi, limits, weight, blocked, b_lo, b_hi, delta, ratio,
               offset, ftol, btol, out):
    """:func:`stages_from_rows` of one two-contact phase, then :func:`reachability`, in one
    compiled call: the rows eliminated a block of points at a time (:func:`_eliminate_block`),
    each block's polygons cut straight from the block's constraints (no stage arrays), then
    the passes. The same operations as the two calls, so the same bits. (X, L, K) into
    ``out`` (3, N, 2), filled with NaN by the caller.

    Returns 0; or, leaving ``out`` to the caller to fill again, 1 where a coefficient is not
    finite, 2 where a row changes the side it bounds the tension on, 3 where the rows at the
    first point leave no constraint or are not finite (the two calls then say why).
    """
    n, nr = c0.shape
    total = nr + (2 if limits else 0)
    cls = np.empty(total, dtype=np.int64)
    _column_classes(ct, limits, cls)
    lower = upper = free = 0
    for r in range(total):
        if cls[r] == 3:
            return 3
        lower += cls[r] == 0
        upper += cls[r] == 1
        free += cls[r] == 2
    q = free + lower * upper
    if q == 0:
        return 3
    t0, tu, tb, tt, ou, ob, o0 = _block_buffers(total, nr, q, lim_lo, lim_hi)
    au, ab, a0 = ou.T, ob.T, o0.T  # point by row, as _polygon reads them
    X = out[0]
    L = out[1]
    K = out[2]
    cap = 2 * (q + 4) + 4
    u_box = _u_box(b_hi, delta, np.zeros(1))  # no one-contact point: |ua| = 0
    bx = np.empty(2 * cap)
    by = np.empty(2 * cap)
    vals = np.empty(cap)
    start = np.empty(n, dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    vx = np.empty(6 * n + cap)  # grows when full: most polygons have 4 vertices
    vy = np.empty(6 * n + cap)
    top = 0
    for i0 in range(0, n, _BLOCK):
        m = min(_BLOCK, n - i0)
        col = _eliminate_block(c0, cu, cb, ct, cm, moment, i0, m, cls, weight, t0, tu, tb, tt, ou, ob, o0)
        if col < 0:
            return 2
        finite = True
        for j in range(col):
            for i in range(m):
                v = ou[j, i] + ob[j, i] + o0[j, i]  # inf or NaN if any of the three is
                finite = finite & (v - v == 0.0)
        if not finite:
            return 1
        for i in range(m):
            p = i0 + i
            if top + cap > vx.shape[0]:
                vx = _wider(vx, top)
                vy = _wider(vy, top)
            start[p] = top
            if blocked[p] or b_lo[p] > b_hi[p]:
                continue
            k, src = _polygon(au, ab, a0, i, col, b_lo[p], b_hi[p], u_box, ftol, bx, by, vals)
            top = _keep(bx, by, src, k, vx, vy, top, count, X, p)
    _passes_flat(start, count, vx, vy, X, delta, ratio, offset, btol, cap + 4, L, K)
    return 0


_KERNELS = TieredKernels(globals(), ("_cut", "_column_classes", "_block_buffers", "_eliminate_block", "_stage_rows",
                                     "_u_box", "_polygon", "_wider", "_keep", "_polygons_flat", "_image",
                                     "_passes_flat", "_reach", "_band_rows"),
                         COMPILE_AFTER_POINTS, error_model="numpy",
                         inline=("_cut", "_block_buffers", "_eliminate_block", "_polygon", "_keep", "_image"))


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
