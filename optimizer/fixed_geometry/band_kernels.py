"""The band's inner loops (:mod:`optimizer.fixed_geometry.band`), Python until compiling them pays.

The loops over grid points behind the band's stages, in the two tiers of
:class:`optimizer.runtime.tiered.TieredKernels` (``_KERNELS``): plain Python until the process
has put ``COMPILE_AFTER_POINTS`` points through them, compiled with numba from then on, the
same source in both. The compiled tier:

- eliminates the tension of a two-contact phase straight from its rows, a block of
  ``_BLOCK`` points at a time, one constraint over the block's points per loop so that the
  divisions run in SIMD lanes (:func:`_eliminate_block`, :func:`_stage_rows`);
- cuts each point's (u, b) polygon from the box ``|u| <= u_box`` (:func:`_u_box`) by its
  half-planes in turn (Sutherland-Hodgman, :func:`_cut`; :func:`_polygon`), into one compact
  vertex store (:func:`_polygons_flat`);
- runs the forward and the backward pass over the store (:func:`_passes_flat`), and
- does all three from a phase's rows in one call, without the stage arrays
  (:func:`_band_rows`).

The Python tier runs :func:`_u_box` and :func:`_passes_flat` as they are (its elimination and
polygons are the vectorised ones of the band module). Every kernel does the same
floating-point operations in the same order as the code it stands for, so both tiers, and
the one call and the stages, give the same bits; what a kernel skips (a half-plane that holds
at the lowest corner of the polygon's bounding box, a clip that would keep every vertex) is
what would leave its result as it is.
"""

from __future__ import annotations

import numpy as np

from optimizer.fixed_geometry.tension import CT_ZERO
from optimizer.runtime.tiered import TieredKernels

#: Points the compiled elimination takes at a time (its temporaries stay in cache).
_BLOCK = 256


#: Points of band passes after which a process compiles them (see the module's notes).
COMPILE_AFTER_POINTS = 20_000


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
