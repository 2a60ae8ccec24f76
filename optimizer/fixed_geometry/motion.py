"""A prescribed motion on a fixed geometry: only the tensions are free (SPEC section 8).

With ``[motion]`` the path, its timing and every contact are given; each sample's tension
f_t [N] lies in its closed-form interval (:func:`optimizer.fixed_geometry.tension.tension_interval`),
and the best profile is a small QP (:func:`_motion_effort_qp`): least squared reaction force
over time, sum_c |f_c|^2 [N^2 s] by trapezoid weights in t (:func:`_time_effort`), plus the
problem's penalty on the tension rate. :func:`_solve_motion` turns it into a checked Solution.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from models.errors import SolverError
from models.force_rows import phase_rows
from optimizer.fixed_geometry.backends import _run_backend, sp
from optimizer.fixed_geometry.lp import _solution_shell
from optimizer.fixed_geometry.tension import sample_motion, tension_interval
from optimizer.solution import Failure, Metrics, Objective, Samples, Solution, SolveInfo, Status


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
    ``tension_only``; zero on one contact), plus the tension-rate penalty."""
    if tension_only:
        f2 = np.where(np.isfinite(tension), tension, 0.0) ** 2
    else:
        f2 = sum(np.sum(f**2, axis=1) for f in forces.values())
    dt = np.diff(ms.t)
    value = float(np.sum(0.5 * (f2[1:] + f2[:-1]) * dt))
    rho = float(problem.objective.tension_rate_weight)
    ok = (dt > 0) & np.isfinite(tension[1:]) & np.isfinite(tension[:-1]) & (ms.phase[1:] == ms.phase[:-1])
    if rho > 0 and ok.any():
        value += rho * float(np.sum((np.diff(tension)[ok] / dt[ok]) ** 2 * dt[ok]))
    return value


def _motion_effort_qp(problem, ms, two, lo, hi, f0, ft, backend, tension_only=False):
    """Least sum_k w_k sum_c |f_c|^2 (or f_t^2) + rho sum (df_t/dt)^2 dt over the tensions, in their intervals.

    w_k are trapezoid weights in time; rho is ``objective.tension_rate_weight``. The
    forces are affine in each sample's tension (SPEC section 8), so this is a QP in
    the tensions alone, with the closed-form intervals as bounds.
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
    # in units of W: tau = f_t / W
    diag = 2.0 * w[idx] * a2
    q = 2.0 * w[idx] * a1 / weight
    P = sp.diags(diag)
    rho = float(problem.objective.tension_rate_weight) * weight**2
    if rho > 0:
        ri, ci, vv = [], [], []
        for a in range(n - 1):
            j, k = idx[a], idx[a + 1]
            if k != j + 1 or ms.phase[j] != ms.phase[k] or t[k] - t[j] <= 0:
                continue
            c = 2.0 * rho / (t[k] - t[j])
            ri += [a, a, a + 1, a + 1]
            ci += [a, a + 1, a, a + 1]
            vv += [c, -c, -c, c]
        if vv:
            P = P + sp.csc_matrix((vv, (ri, ci)), shape=(n, n))
    scale = max(float(np.max(np.abs(P.diagonal()))), 1e-12)
    rows, h = [], []
    eye = sp.eye(n, format="csr")
    fl, fh = np.isfinite(lo[idx]), np.isfinite(hi[idx])
    if fl.any():
        rows.append(-eye[fl])
        h.append(-lo[idx][fl] / weight)
    if fh.any():
        rows.append(eye[fh])
        h.append(hi[idx][fh] / weight)
    if not rows:
        rows, h = [sp.csr_matrix((0, n))], [np.zeros(0)]
    res = _run_backend(backend, P / scale, q / scale, sp.vstack(rows), np.concatenate(h), None, None)
    if res.x is None or res.status != Status.OPTIMAL:
        raise SolverError(f"the tension QP did not solve ({res.backend}: {res.raw})")
    tau = np.clip(res.x, np.where(fl, lo[idx], -np.inf) / weight, np.where(fh, hi[idx], np.inf) / weight)
    tension = np.full(ms.t.shape[0], np.nan)
    tension[idx] = tau * weight
    return tension, math.nan, res.backend
