"""A prescribed motion on a fixed geometry: only the tensions are free (docs/physics.md §8, §11).

With ``[motion]`` (the swing, brachiation) the path, its timing and every contact are
given; the motion may reverse along the path, and nothing here needs it monotone, since u
and b come from s(t) directly (a = p' s_ddot + p'' s_dot^2 whatever the sign of s_dot).
:func:`sample_motion` samples it in time (switch instants twice, once per phase). Each
sample's tension f_t [N] lies in its closed-form interval
(:func:`optimizer.fixed_geometry.tension.tension_interval`), which
:func:`motion_tension_interval` gives over the motion as the SOLUTION_SCHEMA
"tension_interval" block. :func:`motion_lines` writes every margin [N] of the motion as an
affine function of a tension scale, the engine of tension sweeps: their lower envelope
(:func:`lower_envelope`) is the worst margin at every tension at once.

The best tension profile is a small QP (:func:`_motion_effort_qp`): least squared reaction
force over time, sum_c |f_c|^2 [N^2 s] by trapezoid weights in t (:func:`_time_effort`),
plus the problem's penalty on the tension rate; :func:`_solve_motion` makes it a checked
Solution.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.contacts import Contact
from models.errors import SolverError
from models.force_rows import phase_rows
from models.moment import moment_about_com
from optimizer.fixed_geometry.backends import _run_backend, sp
from optimizer.fixed_geometry.lp import _solution_shell
from optimizer.fixed_geometry.tension import TENSION_LOWER, TENSION_UPPER, _col, tension_interval
from optimizer.solution import Failure, Metrics, Objective, Samples, Solution, SolveInfo, Status

#: Default number of samples over a prescribed motion.
MOTION_SAMPLES = 401


@dataclass(frozen=True)
class MotionSamples:
    """A prescribed motion sampled in time, with each sample's phase (docs/physics.md §8).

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
    """The feasible tension at each instant of a prescribed motion (docs/physics.md §8; thesis 5.2).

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


# ---------------------------------------------------------------------------
# the tension QP


def _solve_motion(problem: Any, objective: str, n_samples: int | None, backend: str | None) -> Solution:
    if objective == "max_speed":
        raise SolverError(f"max_speed needs a free motion; problem {problem.name} prescribes it ([motion])")
    start = time.perf_counter()
    ms = sample_motion(problem, n_samples)
    mass, gravity = problem.body.mass, problem.body.gravity
    weight = mass * gravity
    k = ms.t.shape[0]
    lo = np.full(k, np.nan)
    hi = np.full(k, np.nan)
    blo, bhi = [""] * k, [""] * k
    f0 = {name: np.zeros((k, 2)) for name in problem.contacts}
    ft = {name: np.zeros((k, 2)) for name in problem.contacts}
    two = np.zeros(k, dtype=bool)
    limits = problem.limits.tension
    for i in range(len(problem.phases)):
        idx = np.flatnonzero(ms.phase == i)
        contacts = problem.phase_contacts(i)
        if len(contacts) == 2:
            rows = phase_rows(ms.p[idx], ms.dp[idx], ms.ddp[idx], contacts, mass, gravity, ms.s[idx])
            u, b = ms.sddot[idx], ms.sdot[idx] ** 2
            l, h, bl, bh = tension_interval(rows, u, b, ms.moment[idx], limits, 1e-6 * weight)
            lo[idx], hi[idx] = l, h
            for j, kk in enumerate(idx):
                blo[kk], bhi[kk] = bl[j], bh[j]
            two[idx] = True
            base = rows.forces(u, b, 0.0, ms.moment[idx])
            unit = rows.forces(u, b, 1.0, ms.moment[idx])
            for name in base:
                f0[name][idx] = base[name]
                ft[name][idx] = unit[name] - base[name]
        else:
            (c,) = contacts
            acc = ms.dp[idx] * ms.sddot[idx, None] + ms.ddp[idx] * (ms.sdot[idx] ** 2)[:, None]
            f0[c.name][idx] = mass * (acc + np.array([0.0, gravity]))
    empty = two & ~(lo <= hi)
    # A tension for every two-contact sample: inside the interval where one exists.
    finite_lo, finite_hi = np.where(np.isfinite(lo), lo, np.nan), np.where(np.isfinite(hi), hi, np.nan)
    mid = np.where(np.isfinite(finite_lo) & np.isfinite(finite_hi), 0.5 * (finite_lo + finite_hi),
                   np.where(np.isfinite(finite_lo), np.maximum(finite_lo, 0.0),
                            np.where(np.isfinite(finite_hi), np.minimum(finite_hi, 0.0), 0.0)))
    tension = np.where(two, mid, np.nan)
    value = 0.0
    used = "closed form"
    if objective in ("effort", "tension") and two.any() and not empty.any():
        tension, value, used = _motion_effort_qp(problem, ms, two, lo, hi, f0, ft, backend or "clarabel",
                                                 tension_only=objective == "tension")
    forces = {name: f0[name] + ft[name] * np.where(two, np.nan_to_num(tension), 0.0)[:, None] for name in f0}
    if objective in ("effort", "tension"):
        value = _time_effort(problem, ms, forces, tension, tension_only=objective == "tension")
    samples = Samples.from_path_motion(problem.path, ms.t, ms.s, ms.sdot, ms.sddot, ms.phase, forces,
                                       tension=tension, moment=ms.moment)
    fin = lambda v: [float(x) if math.isfinite(x) else None for x in v]  # noqa: E731
    interval = {"t": ms.t.tolist(), "lo": fin(lo), "hi": fin(hi), "binding_lo": blo, "binding_hi": bhi}
    if empty.any():
        j = int(np.flatnonzero(empty)[0])
        ph = problem.phases[int(ms.phase[j])].name
        message = (f"infeasible: no tension works at t = {ms.t[j]:.4g} s (sample {j}, phase {ph}): "
                   f"{blo[j]} needs at least {lo[j]:.4g} N, {bhi[j]} allows at most {hi[j]:.4g} N")
        status = Status.INFEASIBLE
    else:
        status = Status.FEASIBLE if objective == "feasibility" else Status.OPTIMAL
        message = f"{status.value}: tension inside its closed-form interval at every sample ({used})"
    unit = "N^2 s" if objective in ("effort", "tension") else None
    sol = _solution_shell(problem, samples, status, message, objective=Objective(objective, value, unit),
                          tension_interval=interval)
    if empty.any():
        sol.failure = Failure("tension", ",".join(problem.phases[int(ms.phase[j])].contacts), j, ph)
    report = sol.check()
    if status != Status.INFEASIBLE and not report.passed:
        sol.status = Status.FAILED if report.worst.invariant not in ("cone", "reach") else Status.INFEASIBLE
        sol.message = f"{sol.status.value}: {report.worst.message}"
        sol.failure = Failure.from_violation(report.worst)
    sol.metrics = Metrics(max_cone_violation_N=report.residuals["cone"],
                          max_balance_residual_N=report.residuals["balance_force"],
                          duration_s=float(ms.t[-1] - ms.t[0]))
    sol.solve = SolveInfo(backend=used, iterations=None, wall_time_s=time.perf_counter() - start, converged=True,
                          details={"grid_points": int(k), "objective": objective})
    return sol


def _time_effort(
    problem: Any, ms: Any, forces: dict[str, np.ndarray], tension: np.ndarray, tension_only: bool = False
) -> float:
    """[N^2 s] the integral over time (trapezoid) of sum_c |f_c|^2 (or of f_t^2 where
    ``tension_only``; zero on one contact), plus the tension-rate penalty
    w (M g)^2 int (df_t/dt)^2 dt (docs/physics.md §9), the one :func:`_motion_effort_qp`
    minimises and the NLP reports."""
    if tension_only:
        f2 = np.where(np.isfinite(tension), tension, 0.0) ** 2
    else:
        f2 = sum(np.sum(f**2, axis=1) for f in forces.values())
    dt = np.diff(ms.t)
    value = float(np.sum(0.5 * (f2[1:] + f2[:-1]) * dt))
    rho = float(problem.objective.tension_rate_weight) * (problem.body.mass * problem.body.gravity) ** 2
    ok = (dt > 0) & np.isfinite(tension[1:]) & np.isfinite(tension[:-1]) & (ms.phase[1:] == ms.phase[:-1])
    if rho > 0 and ok.any():
        value += rho * float(np.sum((np.diff(tension)[ok] / dt[ok]) ** 2 * dt[ok]))
    return value


def _motion_effort_qp(problem, ms, two, lo, hi, f0, ft, backend, tension_only=False):
    """Least sum_k w_k sum_c |f_c|^2 (or f_t^2) + rho sum (df_t/dt)^2 dt over the tensions, in their intervals.

    w_k are trapezoid weights in time; rho is ``objective.tension_rate_weight`` (M g)^2. The
    forces are affine in each sample's tension (docs/physics.md §8), so this is a QP in
    the tensions alone, with the closed-form intervals as bounds.

    The rate term is lifted: one residual r_j = sqrt(rho / dt_j) (tau_{j+1} - tau_j) per
    step, tied to the tensions by an equality row, so the Hessian is diagonal and the rate's
    weight enters the rows at its square root. Written as one tridiagonal Hessian, the rate
    outweighed the force term by up to 1e10 (w = 0.5 s^2/N^2 of a 70 kg body at 401
    samples), and Clarabel stopped on that scale with the force term unresolved: a swing's
    least constant tension 445.1 N came back as 462.9 N, 8 % over in objective
    (bench_swing_variants.py --family swing --seed 3, variant 1).
    """
    weight = problem.body.mass * problem.body.gravity
    idx = np.flatnonzero(two)
    n = idx.size
    t = ms.t
    w = np.zeros(ms.t.shape[0])
    dt = np.diff(t)
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    a2 = np.zeros(n)
    a1 = np.zeros(n)
    if tension_only:
        a2 += 1.0  # the integrand is f_t^2 itself
    else:
        for name in f0:
            a2 += np.sum(ft[name][idx] ** 2, axis=1)
            a1 += np.sum(ft[name][idx] * f0[name][idx], axis=1)
    # in units of W: tau = f_t / W; the objective divided by the force term's largest weight
    diag = 2.0 * w[idx] * a2
    scale = max(float(np.max(np.abs(diag), initial=0.0)), 1e-12)
    q = 2.0 * w[idx] * a1 / weight
    rho = float(problem.objective.tension_rate_weight) * weight**2
    steps = []  # (a, sqrt(rho / dt)) of each step between consecutive samples of one phase
    if rho > 0:
        for a in range(n - 1):
            j, k = idx[a], idx[a + 1]
            if k == j + 1 and ms.phase[j] == ms.phase[k] and t[k] - t[j] > 0:
                steps.append((a, math.sqrt(rho / (t[k] - t[j]))))
    m = len(steps)
    P = sp.diags(np.concatenate([diag, np.full(m, 2.0)]) / scale)
    q = np.concatenate([q, np.zeros(m)]) / scale
    if m:
        first = np.array([a for a, _ in steps])
        root = np.array([c for _, c in steps]) / math.sqrt(scale)
        rows = np.arange(m)
        A = sp.csr_matrix((np.concatenate([root, -root, -np.ones(m)]),
                           (np.concatenate([rows, rows, rows]), np.concatenate([first + 1, first, n + rows]))),
                          shape=(m, n + m))
        beq = np.zeros(m)
    else:
        A, beq = None, None
    rows, h = [], []
    eye = sp.eye(n, n + m, format="csr")
    fl, fh = np.isfinite(lo[idx]), np.isfinite(hi[idx])
    if fl.any():
        rows.append(-eye[fl])
        h.append(-lo[idx][fl] / weight)
    if fh.any():
        rows.append(eye[fh])
        h.append(hi[idx][fh] / weight)
    if not rows:
        rows, h = [sp.csr_matrix((0, n + m))], [np.zeros(0)]
    res = _run_backend(backend, P, q, sp.vstack(rows), np.concatenate(h), A, beq)
    if res.x is None or res.status != Status.OPTIMAL:
        raise SolverError(f"the tension QP did not solve ({res.backend}: {res.raw})")
    tau = np.clip(res.x[:n], np.where(fl, lo[idx], -np.inf) / weight, np.where(fh, hi[idx], np.inf) / weight)
    tension = np.full(ms.t.shape[0], np.nan)
    tension[idx] = tau * weight
    return tension, math.nan, res.backend
