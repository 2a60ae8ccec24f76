"""Closed-form tension and acceleration intervals (SPEC section 8).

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

For a prescribed motion (``[motion]``, SPEC section 11: the swing), the motion
may reverse along the path; nothing here needs it monotone, since u and b come
from s(t) directly (a = p' s_ddot + p'' s_dot^2 whatever the sign of s_dot).
:func:`motion_tension_interval` gives the SOLUTION_SCHEMA "tension_interval"
block, and :func:`motion_lines` every margin of the motion as an affine function
of a tension scale, the engine of tension sweeps (:func:`lower_envelope`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.contacts import Contact
from models.errors import SolverError
from models.force_rows import ForceRows, phase_rows
from models.moment import moment_about_com

logger = logging.getLogger(__name__)

TENSION_LOWER = "tension:lower"
TENSION_UPPER = "tension:upper"
#: A row whose tension coefficient is below this (relative to the largest of the
#: point) does not depend on the tension: it is a condition on the motion alone.
CT_ZERO = 1e-12
#: Default number of samples over a prescribed motion.
MOTION_SAMPLES = 401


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
    """Feasible tension at each point of a two-contact phase for a given motion (SPEC section 8).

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
    """Constraints on (u, b) of one phase once the tension is eliminated (SPEC section 8).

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
    (SPEC section 4) and the rows, written with u substituted, are constraints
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
    bound u directly. One contact: u is fixed by the moment balance (SPEC
    section 4), and the interval is that single value if every row holds.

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


# ---------------------------------------------------------------------------
# prescribed motions


@dataclass(frozen=True)
class MotionSamples:
    """A prescribed motion sampled in time, with each sample's phase (SPEC section 8).

    Switch instants appear twice, once at the end of a phase and once at the
    start of the next, so that both force sets are checked there.

    Attributes
    ----------
    t: [s], (K,); s: [m], (K,); sdot: (K,) ds/dt; sddot: (K,) d2s/dt2.
    phase: (K,) int.
    p, dp, ddp: [m], (K, 2), the path at s.
    moment: [N m], (K,).
    """

    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    phase: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    moment: np.ndarray


def sample_motion(problem: Any, n_samples: int | None = None, times: Any = None) -> MotionSamples:
    """Sample a problem's ``[motion]`` (PROBLEM_FORMAT.md) on a time grid.

    Parameters
    ----------
    problem: a :class:`problems.Problem` with a motion.
    n_samples: number of uniform times over the motion (default :data:`MOTION_SAMPLES`);
        the switch instants are added.
    times: [s], explicit sample times instead (sorted; switch instants added).
    """
    motion = problem.motion
    if motion is None:
        raise SolverError(f"problem {problem.name} has no [motion]: a tension interval needs a given motion")
    if times is None:
        n = MOTION_SAMPLES if n_samples is None else int(n_samples)
        if n < 2:
            raise SolverError(f"a motion needs at least 2 samples, got {n}")
        times = np.linspace(motion.t_start, motion.t_stop, n)
    t = np.sort(np.asarray(times, dtype=float).reshape(-1))
    bounds = [problem.phase_t_range(i) for i in range(len(problem.phases))]
    ts: list[np.ndarray] = []
    ph: list[np.ndarray] = []
    for i, (t0, t1) in enumerate(bounds):
        inside = t[(t > t0) & (t < t1)]
        seg = np.unique(np.concatenate([[t0], inside, [t1]]))
        ts.append(seg)
        ph.append(np.full(seg.shape, i))
    tt = np.concatenate(ts)
    phase = np.concatenate(ph)
    s, sdot, sddot = (np.asarray(v, float).reshape(-1) for v in motion.s_of_t(tt))
    s = np.clip(s, 0.0, float(problem.path.s_max))
    p, dp, ddp = (np.asarray(v, float).reshape(-1, 2) for v in problem.path.evaluate(s))
    moment = np.asarray(moment_about_com(problem.moment, s, tt), dtype=float).reshape(-1)
    return MotionSamples(tt, s, sdot, sddot, phase, p, dp, ddp, moment)


def _one_contact_margins(contact: Contact, ms: MotionSamples, idx: np.ndarray, mass: float, gravity: float):
    """Margins (n, R) [N] of a one-contact sample set, and the moment-balance miss as a force [N]."""
    acc = ms.dp[idx] * ms.sddot[idx, None] + ms.ddp[idx] * (ms.sdot[idx] ** 2)[:, None]
    f = mass * (acc + np.array([0.0, gravity]))
    margins = contact.margins(f)
    r = contact.position - ms.p[idx]
    torque = r[:, 1] * f[:, 0] - r[:, 0] * f[:, 1]
    lever = np.maximum(np.linalg.norm(r, axis=1), 1e-9)
    miss = np.abs(torque - ms.moment[idx]) / lever
    return f, margins, miss


def motion_tension_interval(
    problem: Any,
    n_samples: int | None = None,
    times: Any = None,
    tol: float | None = None,
) -> dict[str, Any]:
    """The feasible tension at each instant of a prescribed motion (SPEC section 8; thesis 5.2).

    The forces of a two-contact phase are affine in the tension for a given
    motion, whatever its direction (u = s_ddot, b = s_dot^2 from
    ``Motion.s_of_t``), so each sample's feasible tension is the closed-form
    interval of :func:`tension_interval`, bounded by ``[limits] tension``. A
    one-contact sample has no tension (null), but its force is checked: it is
    feasible only if the prescribed motion keeps that force inside its set and
    satisfies the moment balance about the CoM.

    Parameters
    ----------
    problem: a problem with a ``[motion]``.
    n_samples: uniform sample times (switch instants added), default 401.
    times: [s], explicit times instead.
    tol: [N], slack on the conditions without the tension (default 1e-6 M g).

    Returns
    -------
    The SOLUTION_SCHEMA "tension_interval" block: ``t`` [s], ``lo``, ``hi`` [N]
    (null where no bound exists or there is no tension), ``binding_lo``,
    ``binding_hi`` ("contact:row"), plus ``phase`` (index), ``feasible``
    (bool per sample) and ``s`` [m].
    """
    ms = sample_motion(problem, n_samples, times)
    mass, gravity = problem.body.mass, problem.body.gravity
    tol = 1e-6 * mass * gravity if tol is None else float(tol)
    k = ms.t.shape[0]
    lo = np.full(k, np.nan)
    hi = np.full(k, np.nan)
    blo = [""] * k
    bhi = [""] * k
    feasible = np.zeros(k, dtype=bool)
    limits = problem.limits.tension
    for i in range(len(problem.phases)):
        idx = np.flatnonzero(ms.phase == i)
        if idx.size == 0:
            continue
        contacts = problem.phase_contacts(i)
        reach_ok = np.ones(idx.size, dtype=bool)
        for c in contacts:
            reach_ok &= c.reach_margin(ms.p[idx]) >= -1e-6
        if len(contacts) == 2:
            rows = phase_rows(ms.p[idx], ms.dp[idx], ms.ddp[idx], contacts, mass, gravity, ms.s[idx])
            l, h, bl, bh = tension_interval(rows, ms.sddot[idx], ms.sdot[idx] ** 2, ms.moment[idx], limits, tol)
            for j, kk in enumerate(idx):
                lo[kk], hi[kk], blo[kk], bhi[kk] = l[j], h[j], bl[j], bh[j]
            feasible[idx] = (l <= h + tol) & reach_ok
        else:
            (c,) = contacts
            _, margins, miss = _one_contact_margins(c, ms, idx, mass, gravity)
            worst = np.argmin(margins, axis=1)
            ok = (margins.min(axis=1) >= -tol) & (miss <= tol) & reach_ok
            feasible[idx] = ok
            for j, kk in enumerate(idx):
                if miss[j] > tol:
                    blo[kk] = bhi[kk] = f"{c.name}:moment_balance"
                elif margins[j, worst[j]] < -tol:
                    blo[kk] = bhi[kk] = f"{c.name}:{c.row_names[worst[j]]}"
    def finite_or_none(v: np.ndarray) -> list[float | None]:
        return [float(x) if math.isfinite(x) else None for x in v]

    return {
        "t": ms.t.tolist(),
        "lo": finite_or_none(lo),
        "hi": finite_or_none(hi),
        "binding_lo": blo,
        "binding_hi": bhi,
        "phase": ms.phase.tolist(),
        "s": ms.s.tolist(),
        "feasible": feasible.tolist(),
    }


# ---------------------------------------------------------------------------
# every margin of a motion as a line in the tension scale


@dataclass(frozen=True)
class MotionLines:
    """Every margin of a prescribed motion as an affine function of a tension scale.

    With the tension ``f_t(t) = lam * w(t)`` (``w = 1``: a constant tension
    ``lam``; else a profile scaled by ``lam``), every cone row and tension limit
    at every sample is ``margin = intercept + slope lam`` [N]. The smallest over
    all lines (:func:`lower_envelope`) is the margin of the whole motion.

    Attributes
    ----------
    intercept: [N], (L,); slope: [N per unit of lam], (L,).
    names: (L,) "contact:row"; sample: (L,) int index into ``t``.
    t: [s], (K,), the samples' times.
    reach_margin: [m], the smallest reach margin over the motion (+inf where unset).
    reach_where: "contact:reach@t" of that margin, or "".
    """

    intercept: np.ndarray
    slope: np.ndarray
    names: np.ndarray
    sample: np.ndarray
    t: np.ndarray
    reach_margin: float
    reach_where: str

    def label(self, line: int) -> str:
        """"contact:row@t" of one line, as the sweep's ``binding`` column."""
        return f"{self.names[line]}@{self.t[self.sample[line]]:.4g}"


def motion_lines(
    problem: Any,
    n_samples: int | None = None,
    profile: Any = None,
    times: Any = None,
) -> MotionLines:
    """The lines of :class:`MotionLines` for a problem with a ``[motion]``.

    Parameters
    ----------
    problem: a problem with a motion.
    n_samples: uniform sample times (switch instants added).
    profile: None for a constant tension (``w = 1``), or a callable
        ``w(t) -> (K,)`` [N per unit of lam] giving the profile to scale.
    times: [s], explicit sample times instead of ``n_samples``.
    """
    ms = sample_motion(problem, n_samples, times)
    mass, gravity = problem.body.mass, problem.body.gravity
    w = np.ones_like(ms.t) if profile is None else _col(profile(ms.t), ms.t.shape[0], "tension profile")
    limits = problem.limits.tension
    icp: list[np.ndarray] = []
    slp: list[np.ndarray] = []
    nms: list[np.ndarray] = []
    smp: list[np.ndarray] = []
    reach_margin, reach_where = math.inf, ""
    for i in range(len(problem.phases)):
        idx = np.flatnonzero(ms.phase == i)
        if idx.size == 0:
            continue
        contacts = problem.phase_contacts(i)
        for c in contacts:
            rm = c.reach_margin(ms.p[idx])
            j = int(np.argmin(rm))
            if rm[j] < reach_margin:
                reach_margin = float(rm[j])
                reach_where = f"{c.name}:reach@{ms.t[idx[j]]:.4g}"
        if len(contacts) == 2:
            rows = phase_rows(ms.p[idx], ms.dp[idx], ms.ddp[idx], contacts, mass, gravity, ms.s[idx])
            u, b, m = ms.sddot[idx], ms.sdot[idx] ** 2, ms.moment[idx]
            a = rows.c0 + rows.cu * u[:, None] + rows.cb * b[:, None] + rows.cm * m[:, None]
            sl = rows.ct * w[idx, None]
            names = list(rows.names)
            if limits is not None:
                a = np.hstack([a, np.column_stack([np.full(idx.size, -limits[0]), np.full(idx.size, limits[1])])])
                sl = np.hstack([sl, np.column_stack([w[idx], -w[idx]])])
                names += [TENSION_LOWER, TENSION_UPPER]
        else:
            (c,) = contacts
            _, margins, miss = _one_contact_margins(c, ms, idx, mass, gravity)
            a = np.hstack([margins, -miss[:, None]])
            sl = np.zeros_like(a)
            names = [f"{c.name}:{r}" for r in c.row_names] + [f"{c.name}:moment_balance"]
        icp.append(a.reshape(-1))
        slp.append(sl.reshape(-1))
        nms.append(np.tile(np.array(names, dtype=object), idx.size))
        smp.append(np.repeat(idx, len(names)))
    return MotionLines(
        np.concatenate(icp), np.concatenate(slp), np.concatenate(nms), np.concatenate(smp), ms.t,
        reach_margin, reach_where,
    )


def lower_envelope(intercept: np.ndarray, slope: np.ndarray, values: Sequence[float] | np.ndarray):
    """min over lines of ``intercept + slope * x`` at many x, with the line that attains it.

    The lower envelope of L lines is built once (sort by slope, keep the least
    intercept per slope, then a monotone stack: O(L log L)); each x is then a
    binary search. Exact up to rounding; far cheaper than L evaluations per x.

    Parameters
    ----------
    intercept, slope: (L,), L >= 1.
    values: (V,) the x at which to evaluate.

    Returns
    -------
    (margin (V,), line index (V,) int).
    """
    c = np.asarray(intercept, dtype=float)
    m = np.asarray(slope, dtype=float)
    x = np.asarray(values, dtype=float).reshape(-1)
    if c.size == 0:
        raise SolverError("lower_envelope needs at least one line")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(m))):
        raise SolverError("lower_envelope: a line has a non-finite coefficient")
    # As x grows the minimum passes to lines of smaller slope: sort by slope,
    # descending, and by intercept within a slope so that the first is kept.
    # Slopes equal to 12 decimals are parallel: only the lowest of them can be the minimum
    # (the error of that choice is below 1e-12 |x|).
    key = np.round(m, 12)
    order = np.lexsort((c, -key))
    keys = key[order]
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = keys[1:] != keys[:-1]
    order = order[keep]
    ms_, cs_ = m[order], c[order]
    hull: list[int] = []
    starts: list[float] = []  # x from which hull[j] is the minimum
    for j in range(order.size):
        while hull:
            top = hull[-1]
            # x where line j meets the top line (slope of j is smaller)
            xj = (cs_[j] - cs_[top]) / (ms_[top] - ms_[j])
            if xj <= starts[-1]:
                hull.pop()
                starts.pop()
                continue
            hull.append(j)
            starts.append(xj)
            break
        else:
            hull.append(j)
            starts.append(-math.inf)
    h = np.array(hull)
    st = np.array(starts)
    pos = np.searchsorted(st, x, side="right") - 1
    pos = np.clip(pos, 0, h.size - 1)
    lines = h[pos]
    return cs_[lines] + ms_[lines] * x, order[lines]
