"""Closed-form tension and acceleration intervals (docs/physics.md §8).

For a fixed configuration every row of every active contact's force set is
affine in the motion and the tension (:mod:`models.force_rows`):

    margin_r = c0_r + cu_r u + cb_r b + ct_r f_t + cm_r m_y  >= 0       [N]

with u = s_ddot and b = s_dot^2. Three questions follow in closed form:

* the motion given (u, b fixed): each row bounds the tension on one side
  (``ct_r > 0`` from below, ``ct_r < 0`` from above), so the feasible tension is
  an interval, the exact answer to the thesis's trial-and-error search for
  tensions (thesis section 5.1, Eq. 4.14) -- :func:`tension_interval`;
* b given, the tension free: eliminating f_t (Fourier-Motzkin) leaves one
  linear condition on u per pair (lower row, upper row), so u lies in an
  interval -- :func:`u_interval`, called once per integration step by the
  recursion planner's two-contact rule;
* over a whole grid: the same elimination leaves linear constraints in
  (u, b) per point (:func:`eliminate_tension`), the stages of the feasible band.

The tension limits of the problem (the actor's strength) enter as two more rows,
named :data:`TENSION_LOWER` and :data:`TENSION_UPPER`.

The same closed forms over a prescribed motion sampled in time (``[motion]``, docs/physics.md
§11: the swing), the tension interval over time and every margin as a line in a
tension scale, are :mod:`optimizer.fixed_geometry.motion`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import SolverError
from models.force_rows import ForceRows

logger = logging.getLogger(__name__)

TENSION_LOWER = "tension:lower"
TENSION_UPPER = "tension:upper"
#: A row whose tension coefficient is below this (relative to the largest of the
#: point) does not depend on the tension: it is a condition on the motion alone.
CT_ZERO = 1e-12


def _col(v: Any, n: int, name: str) -> np.ndarray:
    """A per-point value as (n,): a scalar is broadcast; non-finite values are refused."""
    arr = np.broadcast_to(np.asarray(v, dtype=float), (n,)) if np.ndim(v) else np.full(n, float(v))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {np.shape(v)}")
    if not np.all(np.isfinite(arr)):
        k = int(np.argmax(~np.isfinite(arr)))
        raise SolverError(f"{name} is not finite at point {k} ({arr[k]})")
    return arr


def _limit_rows(limits: tuple[float, float] | None, n: int) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The tension limits as rows ``c0 + ct f_t >= 0``: names, c0 (n, 2), ct (n, 2)."""
    if limits is None:
        return [], np.zeros((n, 0)), np.zeros((n, 0))
    lo, hi = float(limits[0]), float(limits[1])
    if not lo <= hi:
        raise SolverError(f"tension limits [{lo}, {hi}] N: the lower bound is above the upper")
    c0 = np.tile([-lo, hi], (n, 1))
    ct = np.tile([1.0, -1.0], (n, 1))
    return [TENSION_LOWER, TENSION_UPPER], c0, ct


# ---------------------------------------------------------------------------
# tension interval for a given motion


def tension_interval(
    rows: ForceRows,
    u: Any,
    b: Any,
    moment: Any = 0.0,
    limits: tuple[float, float] | None = None,
    tol: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """Feasible tension at each point of a two-contact phase for a given motion (docs/physics.md §8).

    Each row reads ``ct_r f_t >= -a_r`` with ``a_r = c0 + cu u + cb b + cm m``: a
    lower bound where ``ct_r > 0``, an upper bound where ``ct_r < 0``; the
    interval is the tightest of each, and the tension limits bound it too.

    Parameters
    ----------
    rows: the rows of a two-contact phase at N points.
    u: [m/s^2 per unit of s], scalar or (N,), path acceleration s_ddot.
    b: [(m/s)^2 per unit of s^2], scalar or (N,), s_dot^2.
    moment: [N m], scalar or (N,), m_y about the CoM.
    limits: [N], (lo, hi) tension limits, or None.
    tol: [N], how far a row that does not depend on the tension may be short
        before it empties the interval.

    Returns
    -------
    lo, hi: [N], (N,). ``-inf``/``+inf`` on a side that nothing bounds (no limit
        given); where a row that does not involve the tension is violated, no
        tension works and the interval is ``(+inf, -inf)``; elsewhere an empty
        interval has finite ``lo > hi``.
    binding_lo, binding_hi: (N,) "contact:row" (or :data:`TENSION_LOWER`/
        :data:`TENSION_UPPER`) that sets each end; "" where unbounded; both name
        the violated row where a tension-free row empties the interval.
    """
    if not rows.two_contacts:
        raise SolverError(
            "tension_interval needs the rows of a two-contact phase; with one contact there is no tension"
        )
    n = rows.c0.shape[0]
    u, b, m = _col(u, n, "u"), _col(b, n, "b"), _col(moment, n, "moment")
    lim_names, lim_c0, lim_ct = _limit_rows(limits, n)
    names = np.array(list(rows.names) + lim_names, dtype=object)
    a = np.hstack([rows.c0 + rows.cu * u[:, None] + rows.cb * b[:, None] + rows.cm * m[:, None], lim_c0])
    ct = np.hstack([rows.ct, lim_ct])
    scale = np.maximum(np.abs(ct).max(axis=1, keepdims=True), 1e-300)
    pos = ct > CT_ZERO * scale
    neg = ct < -CT_ZERO * scale
    free = ~(pos | neg)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = -a / ct
    lower = np.where(pos, bound, -np.inf)
    upper = np.where(neg, bound, np.inf)
    k_lo = np.argmax(lower, axis=1)
    k_hi = np.argmin(upper, axis=1)
    idx = np.arange(n)
    lo = lower[idx, k_lo]
    hi = upper[idx, k_hi]
    binding_lo = np.where(np.isfinite(lo), names[k_lo], "")
    binding_hi = np.where(np.isfinite(hi), names[k_hi], "")
    short = np.where(free, -a, -np.inf)
    k_free = np.argmax(short, axis=1)
    broken = short[idx, k_free] > tol
    if broken.any():
        lo = np.where(broken, np.inf, lo)
        hi = np.where(broken, -np.inf, hi)
        binding_lo = np.where(broken, names[k_free], binding_lo)
        binding_hi = np.where(broken, names[k_free], binding_hi)
    return lo, hi, [str(v) for v in binding_lo], [str(v) for v in binding_hi]


# ---------------------------------------------------------------------------
# elimination of the tension: constraints in (u, b)


@dataclass(frozen=True)
class EliminatedRows:
    """Constraints on (u, b) of one phase once the tension is eliminated (docs/physics.md §8).

    At point k, ``au[k, q] u + ab[k, q] b + a0[k, q] >= 0`` for every q, in
    newtons: a pair constraint is the weighted mean of the two rows' margins
    that leaves room for a tension between them, so its value is a force.

    Attributes
    ----------
    names: (Q,), "row" for a row used alone, "lower_row | upper_row" for a pair.
    au: [N s^2 per unit of s], (N, Q).
    ab: [N s^2 per unit of s^2], (N, Q).
    a0: [N], (N, Q), with the moment folded in.
    single: True for a one-contact phase (u is then fixed by b: ``u = ua + ub b``).
    ua, ub: (N,), the one-contact closed form with the moment folded in (zeros for two contacts).
    """

    names: tuple[str, ...]
    au: np.ndarray
    ab: np.ndarray
    a0: np.ndarray
    single: bool
    ua: np.ndarray
    ub: np.ndarray

    def values(self, u: Any, b: Any) -> np.ndarray:
        """(N, Q) constraint values [N] at per-point u and b (scalars or (N,))."""
        n = self.a0.shape[0]
        uu, bb = _col(u, n, "u"), _col(b, n, "b")
        return self.a0 + self.au * uu[:, None] + self.ab * bb[:, None]


def eliminate_tension(
    rows: ForceRows, moment: Any = 0.0, limits: tuple[float, float] | None = None
) -> EliminatedRows:
    """Project a phase's rows onto (u, b) by eliminating the tension (Fourier-Motzkin).

    A tension exists at a point iff every lower bound on it (row r, ``ct_r > 0``)
    is below every upper bound (row q, ``ct_q < 0``), i.e.
    ``(ct_r a_q + |ct_q| a_r) / (ct_r + |ct_q|) >= 0`` with ``a = c0 + cu u + cb b + cm m``
    (no division by a small ``ct``: the pair tends to the row alone as its ``ct``
    vanishes), and every row without the tension holds. One linear condition per
    pair; a row whose ``ct`` vanishes at some points is also kept alone there.

    For a one-contact phase there is nothing to eliminate: u is fixed by b
    (docs/physics.md §4) and the rows, written with u substituted, are constraints
    on b alone (``au = 0``).

    Parameters
    ----------
    rows: a phase's rows at N points.
    moment: [N m], scalar or (N,).
    limits: [N], (lo, hi) tension limits, or None (used for two contacts only).
    """
    n = rows.c0.shape[0]
    m = _col(moment, n, "moment")
    base = rows.c0 + rows.cm * m[:, None]
    if not rows.two_contacts:
        ua, ub, um = rows.u_single
        zeros = np.zeros_like(base)
        return EliminatedRows(
            tuple(rows.names), zeros, np.array(rows.cb, float), base, True,
            np.asarray(ua + um * m, float), np.asarray(ub, float),
        )
    lim_names, lim_c0, lim_ct = _limit_rows(limits, n)
    names = list(rows.names) + lim_names
    c0, cu, cb, ct = _with_limits(rows, base, lim_c0, lim_ct)
    pos, neg, free = _signs(ct)
    if np.all(pos.all(axis=0) | neg.all(axis=0) | free.all(axis=0)):
        return _eliminate_uniform(names, c0, cu, cb, ct, pos.all(axis=0), neg.all(axis=0), n)
    lower_cols = np.flatnonzero(pos.any(axis=0))
    upper_cols = np.flatnonzero(neg.any(axis=0))
    free_cols = np.flatnonzero(free.any(axis=0))
    out_names: list[str] = []
    au: list[np.ndarray] = []
    ab: list[np.ndarray] = []
    a0: list[np.ndarray] = []
    trivial = np.zeros(n), np.zeros(n), np.ones(n)  # 0 u + 0 b + 1 >= 0
    for r in free_cols:
        mask = free[:, r]
        out_names.append(names[r])
        au.append(np.where(mask, cu[:, r], trivial[0]))
        ab.append(np.where(mask, cb[:, r], trivial[1]))
        a0.append(np.where(mask, c0[:, r], trivial[2]))
    for r in lower_cols:
        for q in upper_cols:
            if r == q:
                continue
            mask = pos[:, r] & neg[:, q]
            if not mask.any():
                continue
            wr, wq = np.where(mask, ct[:, r], 0.0), np.where(mask, -ct[:, q], 0.0)
            total = np.where(mask, wr + wq, 1.0)
            out_names.append(f"{names[r]} | {names[q]}")
            au.append(np.where(mask, (wr * cu[:, q] + wq * cu[:, r]) / total, trivial[0]))
            ab.append(np.where(mask, (wr * cb[:, q] + wq * cb[:, r]) / total, trivial[1]))
            a0.append(np.where(mask, (wr * c0[:, q] + wq * c0[:, r]) / total, trivial[2]))
    if not out_names:
        zeros = np.zeros((n, 0))
        return EliminatedRows((), zeros, zeros, zeros, False, np.zeros(n), np.zeros(n))
    return EliminatedRows(
        tuple(out_names), np.column_stack(au), np.column_stack(ab), np.column_stack(a0), False,
        np.zeros(n), np.zeros(n),
    )


def _with_limits(rows: ForceRows, base: np.ndarray, lim_c0: np.ndarray, lim_ct: np.ndarray):
    """(c0, cu, cb, ct), (N, R + limits): the rows with the tension limits as rows of their own."""
    extra = np.zeros((base.shape[0], lim_c0.shape[1]))
    return (np.hstack([base, lim_c0]), np.hstack([rows.cu, extra]), np.hstack([rows.cb, extra]),
            np.hstack([rows.ct, lim_ct]))


def _signs(ct: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each row bounds the tension from below, from above, or not at all (N, R) each."""
    scale = np.maximum(np.abs(ct).max(axis=1, keepdims=True), 1e-300)
    pos = ct > CT_ZERO * scale
    neg = ct < -CT_ZERO * scale
    return pos, neg, ~(pos | neg)


def _uniform_columns(rows: ForceRows, moment: Any, limits: tuple[float, float] | None):
    """For a two-contact phase whose rows keep the sign of their tension coefficient: (c0, cu,
    cb, ct) with the limits appended and the moment folded in, and the columns of the lower
    bounds, the upper bounds and the rows free of the tension; None where a sign changes."""
    n = rows.c0.shape[0]
    base = rows.c0 + rows.cm * _col(moment, n, "moment")[:, None]
    _, lim_c0, lim_ct = _limit_rows(limits, n)
    c0, cu, cb, ct = _with_limits(rows, base, lim_c0, lim_ct)
    pos, neg, free = _signs(ct)
    lower, upper = pos.all(axis=0), neg.all(axis=0)
    if not np.all(lower | upper | free.all(axis=0)):
        return None
    return c0, cu, cb, ct, np.flatnonzero(lower), np.flatnonzero(upper), np.flatnonzero(~(lower | upper))


def _eliminate_uniform(names, c0, cu, cb, ct, lower, upper, n) -> EliminatedRows:
    """:func:`eliminate_tension` where every row keeps the sign of its tension coefficient
    along the phase (fixed contacts: always), all pairs at once by broadcasting."""
    lo_c, up_c = np.flatnonzero(lower), np.flatnonzero(upper)
    free_c = np.flatnonzero(~(lower | upper))
    wr = ct[:, lo_c][:, :, None]
    wq = -ct[:, up_c][:, None, :]
    total = wr + wq

    def pair(coef: np.ndarray) -> np.ndarray:
        mixed = (wr * coef[:, up_c][:, None, :] + wq * coef[:, lo_c][:, :, None]) / total
        return mixed.reshape(n, -1)

    out_names = [names[r] for r in free_c] + [f"{names[r]} | {names[q]}" for r in lo_c for q in up_c]
    if not out_names:
        zeros = np.zeros((n, 0))
        return EliminatedRows((), zeros, zeros, zeros, False, np.zeros(n), np.zeros(n))
    au = np.hstack([cu[:, free_c], pair(cu)])
    ab = np.hstack([cb[:, free_c], pair(cb)])
    a0 = np.hstack([c0[:, free_c], pair(c0)])
    return EliminatedRows(tuple(out_names), au, ab, a0, False, np.zeros(n), np.zeros(n))


# ---------------------------------------------------------------------------
# u interval for a given b (scalar, for the recursion planner)


def u_interval(
    rows: ForceRows,
    b: float,
    moment: float = 0.0,
    limits: tuple[float, float] | None = None,
    k: int = 0,
    tol: float = 1e-9,
) -> tuple[float, float, str, str]:
    """Feasible path acceleration u at point k for a given b, the tension free in its limits.

    Two contacts: every pair (row bounding f_t from below, row bounding it from
    above) must leave room for a tension, one linear condition on u each
    (Fourier-Motzkin, as :func:`eliminate_tension`); rows without the tension
    bound u directly. One contact: u is fixed by the moment balance (docs/physics.md
    §4), and the interval is that single value if every row holds.

    Plain Python floats throughout: one call costs tens of microseconds, which
    suits one call per integration step.

    Parameters
    ----------
    rows: rows of the phase (only point ``k`` is read).
    b: [(m/s)^2 per unit of s^2], s_dot^2 >= 0.
    moment: [N m], m_y at the point.
    limits: [N], (lo, hi) tension limits, or None.
    k: the point's index in ``rows``.
    tol: [N], slack allowed on a condition that does not involve u.

    Returns
    -------
    (lo, hi, binding_lo, binding_hi): the interval [m/s^2 per unit of s] and the
    condition that sets each end ("row" or "lower_row | upper_row"; "" where
    unbounded). Empty where lo > hi; where a condition without u fails, the
    interval is ``(inf, -inf)`` and both names give it.
    """
    if not (math.isfinite(b) and math.isfinite(moment)):
        raise SolverError(f"u_interval: b = {b} and moment = {moment} must be finite")
    names = rows.names
    c0 = rows.c0[k].tolist()
    cb = rows.cb[k].tolist()
    cm = rows.cm[k].tolist()
    d = [c0[r] + cb[r] * b + cm[r] * moment for r in range(len(names))]
    if not rows.two_contacts:
        ua, ub, um = rows.u_single
        u = float(ua[k] + ub[k] * b + um[k] * moment)
        worst = min(range(len(d)), key=d.__getitem__) if d else -1
        if worst >= 0 and d[worst] < -tol:
            return math.inf, -math.inf, names[worst], names[worst]
        return u, u, "", ""
    cu = rows.cu[k].tolist()
    ct = rows.ct[k].tolist()
    names = list(names)
    if limits is not None:
        d += [-float(limits[0]), float(limits[1])]
        cu += [0.0, 0.0]
        ct += [1.0, -1.0]
        names += [TENSION_LOWER, TENSION_UPPER]
    scale = max((abs(v) for v in ct), default=0.0) or 1.0
    zero_tol = CT_ZERO * scale
    lo, hi, blo, bhi = -math.inf, math.inf, "", ""
    lows = [r for r in range(len(ct)) if ct[r] > zero_tol]
    ups = [r for r in range(len(ct)) if ct[r] < -zero_tol]
    conditions: list[tuple[float, float, str]] = []  # coef * u + rest >= 0
    for r in range(len(ct)):
        if -zero_tol <= ct[r] <= zero_tol:
            conditions.append((cu[r], d[r], names[r]))
    for r in lows:
        for q in ups:
            wr, wq = ct[r], -ct[q]
            total = wr + wq
            conditions.append(((wr * cu[q] + wq * cu[r]) / total, (wr * d[q] + wq * d[r]) / total,
                               f"{names[r]} | {names[q]}"))
    for coef, rest, name in conditions:
        if abs(coef) <= 1e-14:
            if rest < -tol:
                return math.inf, -math.inf, name, name
            continue
        v = -rest / coef
        if coef > 0:
            if v > lo:
                lo, blo = v, name
        elif v < hi:
            hi, bhi = v, name
    return lo, hi, blo, bhi
