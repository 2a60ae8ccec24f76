"""The fixed-geometry convex layer: LP and QP along a fixed path (SPEC section 8).

With the path, the contacts and the phase-switch points fixed, s is discretised
on a grid (:class:`FixedGrid`). Per grid point j the unknowns are the path
acceleration u_j, b_j = s_dot_j^2 >= 0 and, in a two-contact phase, the tension
f_t,j; the dynamics are ``b_{j+1} = b_j + 2 u_j (s_{j+1} - s_j)`` (constant s_ddot
between points, so the same ``b`` grid is exact for the time stamps below); every
cone row, unilateral bound and tension limit is linear (:mod:`models.force_rows`).
Hence

* feasibility is an LP, and so is the largest final speed;
* the effort, the integral over time of sum_c |f_c|^2 [N^2 s], and the duration [s]
  are second-order cone programs (:mod:`optimizer.fixed_geometry.convex`: quadratic over linear in
  the speed), the same quantities as the NLP's;
* ``path_effort``, ``sum_j w_j sum_c |f_c,j|^2`` with trapezoid weights w_j [m] in s
  [N^2 m], is a sparse convex QP. It is not an effort over time: it favours slow
  motions without bound (a leap minimising it lasts over a minute), and is kept only
  under this name.

Phase switches are grid points taken twice, once per phase, with the same s and
b (the state must be feasible in both phases at the instant of the switch);
corners of a polyline are taken twice too, with the corner rule's jump
``b+ = rho b-`` (SPEC section 10.3), and so are the points where p'' jumps (the
ends of a rounded corner's blend), so that each sample's acceleration is that of
its own side. Where the apex speed of a phase is given,
its grid point carries that speed (or the ``[search] apex_speed`` bounds).

Backends go through qpsolvers: Clarabel (interior point) by default for the LPs
and the QPs, chosen by measurement (it holds at 10^4 grid points where OSQP runs
out of iterations, and reaches the checker's accuracy where OSQP stalls), OSQP
on request; a found answer is trusted only once :meth:`Solution.check` has
recomputed its residuals from the samples. An infeasible LP is answered by an elastic LP (a slack
on every row, their sum minimised): the largest slack names the constraint,
contact and sample that cannot hold.

A prescribed motion (``[motion]``) leaves only the tensions free: each sample's
tension lies in its closed-form interval (:mod:`optimizer.fixed_geometry.tension`), and the
best profile is a small QP (least squared force over time, plus the problem's
penalty on the tension rate).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.corners import corner_impulse
from models.errors import SolverError
from models.force_rows import ForceRows, phase_rows
from optimizer.fixed_geometry.band import band_on_grid
from optimizer.fixed_geometry.convex import clarabel_status, problem_floors, solve_with_floors
from optimizer.fixed_geometry.grid import DEFAULT_POINTS_PER_PHASE, SPEED_CAP, FixedGrid, build_grid
from optimizer.fixed_geometry.tension import TENSION_LOWER, TENSION_UPPER, sample_motion, tension_interval, u_interval
from optimizer.solution import Failure, Metrics, Objective, Samples, Solution, SolveInfo, Status, Transition

logger = logging.getLogger(__name__)


class _LazySparse:
    """``scipy.sparse``, imported on first use: a grid and its band need no matrices, and the
    import costs about 0.1 s of every ``mcsynth solve`` that only draws a band."""

    def __getattr__(self, name: str) -> Any:
        import scipy.sparse  # see the class's docstring

        return getattr(scipy.sparse, name)


sp = _LazySparse()

OBJECTIVES = ("feasibility", "max_speed", "effort", "time", "path_effort")
#: Objectives solved as second-order cone programs (:mod:`optimizer.fixed_geometry.convex`).
CONE_OBJECTIVES = ("effort", "time")
#: Grid points per phase of the cone programs (effort, time): their trapezoidal dynamics
#: are second order, and 100 a phase already meet the checker on the shipped leap.
CONE_POINTS_PER_PHASE = 200
#: [-] of the body weight: a row short by less is held (the checker's tolerance, SOLUTION_SCHEMA.md).
FORCE_TOLERANCE = 1e-6
#: [m] how far the qp may move a switch point the recursion baseline estimated (the
#: ``switch_window`` of :func:`build_grid`). The baseline's crossings come from phase
#: curves stepped at epsilon = 1 ms, first order: their speeds are off by about 1e-3
#: relative, which moves a crossing by 0.005-0.02 mm on ``arc_line`` and ``stairs`` and
#: 0.15 mm on ``brachiation`` with their apex speeds fixed (curves meeting at a shallower
#: angle); the window is thirty times that.
BASELINE_SWITCH_WINDOW = 0.005


# ---------------------------------------------------------------------------
# the linear program


@dataclass
class _Program:
    """The LP/QP of a grid, scaled: forces in body weights W = M g, tension tau = f_t / W.

    Variables: u (N), b (N), tau (one per two-contact point). Inequalities
    ``G x <= h`` come in two kinds: ``soft`` rows (force rows and tension
    limits, which an elastic LP may relax; each has a sample and a name) and
    hard bounds on b. Equalities ``A x = beq``: the dynamics and, on one
    contact, the closed form of u.
    """

    grid: FixedGrid
    weight: float
    t_index: np.ndarray
    nx: int
    G_soft: sp.csr_matrix
    h_soft: np.ndarray
    soft_sample: np.ndarray
    soft_name: np.ndarray
    G_hard: sp.csr_matrix
    h_hard: np.ndarray
    A: sp.csr_matrix
    beq: np.ndarray

    def u(self, x: np.ndarray) -> np.ndarray:
        return x[: self.grid.n]

    def b(self, x: np.ndarray) -> np.ndarray:
        return x[self.grid.n : 2 * self.grid.n]

    def tension(self, x: np.ndarray) -> np.ndarray:
        """[N], (N,), NaN at one-contact points."""
        out = np.full(self.grid.n, np.nan)
        has = self.t_index >= 0
        out[has] = x[self.t_index[has]] * self.weight
        return out


def _assemble(grid: FixedGrid, fixed_tension: float | None = None) -> _Program:
    n = grid.n
    weight = grid.problem.body.mass * grid.problem.body.gravity
    t_index, nx = grid.tension_columns()
    ri, ci, vals, h, smp, names = [], [], [], [], [], []
    row = 0
    limits = grid.tension_limits
    for rows, sl in zip(grid.rows, grid.slices, strict=True):
        idx = np.arange(sl.start, sl.stop)
        n_i, n_r = rows.c0.shape
        m = grid.moment[idx]
        base = (rows.c0 + rows.cm * m[:, None]) / weight
        rid = row + np.arange(n_i * n_r).reshape(n_i, n_r)
        j = np.repeat(idx[:, None], n_r, axis=1)
        for coef, col in ((rows.cu / weight, j), (rows.cb / weight, n + j)):
            nz = coef != 0
            ri.append(rid[nz])
            ci.append(col[nz])
            vals.append(-coef[nz])
        if rows.two_contacts:
            nz = rows.ct != 0
            ri.append(rid[nz])
            ci.append(t_index[j][nz])
            vals.append(-rows.ct[nz])
        h.append(base.reshape(-1))
        smp.append(j.reshape(-1))
        names.append(np.tile(np.array(rows.names, dtype=object), n_i))
        row += n_i * n_r
        if rows.two_contacts and limits is not None and fixed_tension is None:
            for sign, bound, name in ((-1.0, -limits[0], TENSION_LOWER), (1.0, limits[1], TENSION_UPPER)):
                ri.append(row + np.arange(idx.size))
                ci.append(t_index[idx])
                vals.append(np.full(idx.size, sign))
                h.append(np.full(idx.size, bound / weight))
                smp.append(idx)
                names.append(np.full(idx.size, name, dtype=object))
                row += idx.size
    G_soft = sp.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(ci))), shape=(row, nx))
    # b bounds, hard
    jj = np.arange(n)
    G_hard = sp.vstack([
        sp.csr_matrix((-np.ones(n), (jj, n + jj)), shape=(n, nx)),
        sp.csr_matrix((np.ones(n), (jj, n + jj)), shape=(n, nx)),
    ]).tocsr()
    h_hard = np.concatenate([-grid.b_lo, grid.b_hi])
    # equalities: dynamics, then one-contact closed forms, then a fixed tension
    er, ec, ev, eb = [], [], [], []
    # b_{j+1} = ratio_j b_j + 2 delta_j u_j, or the exact one-contact step where there is one.
    k = np.arange(n - 1)
    phi = np.full(n - 1, np.nan) if grid.stage_map is None else grid.stage_map[:, 0]
    exact = np.isfinite(phi)
    er += [k, k, k]
    ec += [n + k + 1, n + k, k]
    ev += [np.ones(n - 1), -np.where(exact, phi, grid.ratio), np.where(exact, 0.0, -2.0 * grid.delta)]
    eb.append(np.where(exact, grid.stage_map[:, 1], 0.0) if grid.stage_map is not None else np.zeros(n - 1))
    eq = n - 1
    for rows, sl in zip(grid.rows, grid.slices, strict=True):
        if rows.two_contacts:
            continue
        idx = np.arange(sl.start, sl.stop)
        ua, ub, um = rows.u_single
        e = eq + np.arange(idx.size)
        er += [e, e]
        ec += [idx, n + idx]
        ev += [np.ones(idx.size), -np.asarray(ub, float)]
        eb.append(np.asarray(ua + um * grid.moment[idx], float))
        eq += idx.size
    if fixed_tension is not None and np.any(t_index >= 0):
        idx = np.flatnonzero(t_index >= 0)
        e = eq + np.arange(idx.size)
        er.append(e)
        ec.append(t_index[idx])
        ev.append(np.ones(idx.size))
        eb.append(np.full(idx.size, fixed_tension / weight))
        eq += idx.size
    A = sp.csr_matrix((np.concatenate(ev), (np.concatenate(er), np.concatenate(ec))), shape=(eq, nx))
    return _Program(grid, weight, t_index, nx, G_soft, np.concatenate(h), np.concatenate(smp),
                    np.concatenate(names), G_hard, h_hard, A, np.concatenate(eb))


def _effort_matrices(prog: _Program) -> tuple[sp.csc_matrix, np.ndarray, float]:
    """P, q, c of sum_j w_j sum_c |f_c,j / W|^2 = 1/2 x'Px + q'x + c (w_j: trapezoid weights in s)."""
    grid, n, weight = prog.grid, prog.grid.n, prog.weight
    w = np.zeros(n)
    for sl in grid.slices:
        idx = np.arange(sl.start, sl.stop)
        d = np.diff(grid.s[idx])
        w[idx[:-1]] += 0.5 * d
        w[idx[1:]] += 0.5 * d
    pr, pc, pv = [], [], []
    q = np.zeros(prog.nx)
    const = 0.0
    for rows, sl in zip(grid.rows, grid.slices, strict=True):
        idx = np.arange(sl.start, sl.stop)
        cols = [idx, n + idx] + ([prog.t_index[idx]] if rows.two_contacts else [])
        m = grid.moment[idx]
        for f in rows.force.values():
            terms = [f["cu"] / weight, f["cb"] / weight] + ([f["ct"]] if rows.two_contacts else [])
            d0 = (f["c0"] + f["cm"] * m[:, None]) / weight
            for a, ca in zip(terms, cols, strict=True):
                for bb, cb in zip(terms, cols, strict=True):
                    pr.append(ca)
                    pc.append(cb)
                    pv.append(2.0 * w[idx] * np.sum(a * bb, axis=1))
                np.add.at(q, ca, 2.0 * w[idx] * np.sum(a * d0, axis=1))
            const += float(np.sum(w[idx] * np.sum(d0 * d0, axis=1)))
    P = sp.csc_matrix((np.concatenate(pv), (np.concatenate(pr), np.concatenate(pc))), shape=(prog.nx, prog.nx))
    return P, q, const


def _roughness_matrix(prog: _Program) -> sp.csc_matrix:
    """P of R = sum over stages inside a phase of ((u_{j+1} - u_j) / g)^2 / delta_j [1/m], R = 1/2 x'Px.

    R tends to the integral of (du/ds / g)^2 over s as the grid is refined. An
    LP's vertex answer (or a QP with flat directions) may switch u from one
    extreme to the other at every point; the samples' kinematics, integrated in
    time, would then disagree with their accelerations. R picks, among equal
    answers, the one with the smoothest path acceleration.
    """
    grid = prog.grid
    g = grid.problem.body.gravity
    j = np.flatnonzero((grid.delta > 0) & (grid.phase[:-1] == grid.phase[1:]))
    w = 2.0 / (g * g * grid.delta[j])
    rows = np.concatenate([j, j, j + 1, j + 1])
    cols = np.concatenate([j, j + 1, j, j + 1])
    vals = np.concatenate([w, -w, -w, w])
    return sp.csc_matrix((vals, (rows, cols)), shape=(prog.nx, prog.nx))


#: [m] weight of the roughness R against the effort (a tie-breaker, not a term of the physics).
ROUGHNESS_WEIGHT_EFFORT = 1e-4


# ---------------------------------------------------------------------------
# backends


_CLARABEL_OPTIONS = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, "max_iter": 500}
# OSQP reaches 1e-5 on these problems in a few seconds and no further within 40000
# iterations (benchmarks/README.md); its answers are rechecked like any other.
_OSQP_OPTIONS = {"eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 40000, "polish": True}
BACKENDS: dict[str, dict[str, Any]] = {"clarabel": _CLARABEL_OPTIONS, "osqp": _OSQP_OPTIONS}
#: Default backend per objective, by measurement (benchmarks/README.md): Clarabel solves
#: the LPs and the QPs of the layer to 1e-9 in a tenth of a second at 10^3 points, where
#: OSQP stalls near 1e-5 after seconds; OSQP stays available as ``backend="osqp"``.
DEFAULT_BACKEND = {"feasibility": "clarabel", "max_speed": "clarabel", "path_effort": "clarabel"}


@dataclass(frozen=True)
class BackendResult:
    """What a backend returned, mapped onto our statuses.

    Attributes
    ----------
    x: the primal solution (None where none came back).
    z: duals of the inequalities (None where unavailable).
    status: our :class:`Status` (OPTIMAL means "the backend says solved").
    raw: the backend's own status text.
    backend: its name.
    wall_time: [s].
    """

    x: np.ndarray | None
    z: np.ndarray | None
    status: Status
    raw: str
    backend: str
    wall_time: float


def _backend_status(backend: str, sol: Any) -> tuple[Status, str]:
    """Our :class:`Status` of a qpsolvers ``Solution`` and the backend's own status text.

    Read from ``sol.found`` (qpsolvers: the backend says solved) and the backend's status
    enum (Clarabel's ``SolverStatus`` in ``extras["status"]``, OSQP's ``info.status_val``),
    not from text. A solve to reduced tolerances (Clarabel's AlmostSolved, OSQP's solved
    inaccurate) is OPTIMAL too: the answer is re-checked whatever the backend says.
    """
    extras = sol.extras or {}
    if backend == "clarabel":
        code = extras.get("status")
        raw = "unknown" if code is None else str(code).split(".")[-1]
        return (Status.OPTIMAL if sol.found else clarabel_status(code)), raw
    from osqp import SolverStatus as S  # the backend's library, loaded by the solve whose status this reads

    info = extras.get("info")
    raw = str(getattr(info, "status", "unknown")) if info is not None else "unknown"
    table = {S.OSQP_SOLVED: Status.OPTIMAL, S.OSQP_SOLVED_INACCURATE: Status.OPTIMAL,
             S.OSQP_PRIMAL_INFEASIBLE: Status.INFEASIBLE, S.OSQP_PRIMAL_INFEASIBLE_INACCURATE: Status.INFEASIBLE,
             S.OSQP_MAX_ITER_REACHED: Status.MAX_ITERATIONS, S.OSQP_TIME_LIMIT_REACHED: Status.TIME_LIMIT}
    return (Status.OPTIMAL if sol.found else table.get(getattr(info, "status_val", None), Status.FAILED)), raw


def _run_backend(
    backend: str,
    P: sp.spmatrix | None,
    q: np.ndarray,
    G: sp.spmatrix,
    h: np.ndarray,
    A: sp.spmatrix | None,
    beq: np.ndarray | None,
    time_limit: float | None = None,
) -> BackendResult:
    """Solve ``min 1/2 x'Px + q'x  s.t.  Gx <= h, Ax = beq`` through qpsolvers."""
    import qpsolvers  # qpsolvers imports every backend it finds (0.3 s): only an LP/QP solve needs it

    if backend not in BACKENDS:
        raise SolverError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if backend not in qpsolvers.available_solvers:
        raise SolverError(
            f"backend {backend} is not installed (qpsolvers sees: {', '.join(qpsolvers.available_solvers)})"
        )
    n = q.shape[0]
    if P is None:
        P = sp.csc_matrix((n, n))
    options = dict(BACKENDS[backend])
    if time_limit is not None:
        options["time_limit" if backend == "clarabel" else "time_limit"] = float(time_limit)
    problem = qpsolvers.Problem(sp.csc_matrix(P), q, sp.csc_matrix(G), h,
                                None if A is None else sp.csc_matrix(A), beq)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(problem, solver=backend, **options)
    except Exception as exc:  # a backend's own exception must not leak (STYLE.md)
        raise SolverError(f"{backend} failed: {exc}") from exc
    wall = time.perf_counter() - start
    status, raw = _backend_status(backend, sol)
    x = None if sol.x is None else np.asarray(sol.x, float)
    if x is not None and not np.all(np.isfinite(x)):
        x, status = None, Status.FAILED if status == Status.OPTIMAL else status
    z = None if sol.z is None else np.asarray(sol.z, float)
    return BackendResult(x, z, status, raw, backend, wall)


# ---------------------------------------------------------------------------
# from a solution vector to a Solution


def _times(grid: FixedGrid, b: np.ndarray) -> np.ndarray:
    sdot = np.sqrt(np.maximum(b, 0.0))
    t = np.zeros(grid.n)
    for j in range(grid.n - 1):
        d = grid.delta[j]
        if d == 0.0:
            t[j + 1] = t[j]
            continue
        v = sdot[j] + sdot[j + 1]
        if not v > 0:
            raise SolverError(f"the motion stops between {grid.where(j)} and the next point (speed 0 at both)")
        t[j + 1] = t[j] + 2.0 * d / v
    return t


def _settle_free_points(prog: _Program, x: np.ndarray) -> np.ndarray:
    """Give the last point of each two-contact phase the acceleration of the stage before it.

    The dynamics never read u at a phase's last point (the next stage has zero
    length), so a backend returns any feasible value there; the motion's own
    value is the left limit, u of the last stage. Keep it where it is feasible
    (else the nearest feasible u) and a tension that goes with it: the LP's
    answer is unchanged, the samples' kinematics become consistent.
    """
    grid = prog.grid
    x = x.copy()
    unused = np.ones(grid.n, dtype=bool)  # u_j enters no stage
    unused[:-1] = grid.delta == 0.0
    for rows, sl in zip(grid.rows, grid.slices, strict=True):
        if not rows.two_contacts:
            continue
        for j in range(sl.start + 1, sl.stop):
            if unused[j] and grid.delta[j - 1] > 0.0:
                _settle(prog, rows, sl, j, x)
    return x


def _settle(prog: _Program, rows: ForceRows, sl: slice, j: int, x: np.ndarray) -> None:
    """Set u_j (unused by the dynamics) to the nearest feasible value to u_{j-1}, in place."""
    grid = prog.grid
    k = j - sl.start
    b = float(np.clip(x[grid.n + j], grid.b_lo[j], grid.b_hi[j]))
    lo, hi, _, _ = u_interval(rows, b, float(grid.moment[j]), grid.tension_limits, k)
    if not lo <= hi:
        return
    u = float(np.clip(x[j - 1], lo, hi))
    t_lo, t_hi, _, _ = tension_interval(_slice_rows(rows, k), u, b, float(grid.moment[j]), grid.tension_limits)
    if not t_lo[0] <= t_hi[0]:
        return
    x[j] = u
    ti = prog.t_index[j]
    x[ti] = float(np.clip(x[ti] * prog.weight, t_lo[0], t_hi[0])) / prog.weight


def _slice_rows(rows: ForceRows, k: int) -> ForceRows:
    """The rows of one point, as a ForceRows of length 1."""
    pick = slice(k, k + 1)
    return ForceRows(
        contacts=rows.contacts, names=rows.names, row_contact=rows.row_contact,
        c0=rows.c0[pick], cu=rows.cu[pick], cb=rows.cb[pick], ct=rows.ct[pick], cm=rows.cm[pick],
        force={n: {t: v[pick] for t, v in f.items()} for n, f in rows.force.items()},
        u_single=None if rows.u_single is None else tuple(v[pick] for v in rows.u_single),
        reach_margin=rows.reach_margin[pick],
    )


def _motion_samples(prog: _Program, x: np.ndarray, settle: bool = True
                    ) -> tuple[Samples, np.ndarray, np.ndarray, np.ndarray]:
    """The samples of a solution vector; ``settle``: first give the points whose u no stage
    reads the u of the stage before (the LP's dynamics, constant u a stage; the cone
    programs' trapezoidal dynamics read every u)."""
    grid = prog.grid
    if settle:
        x = _settle_free_points(prog, x)
    u = prog.u(x).copy()
    b = np.clip(prog.b(x), grid.b_lo, grid.b_hi)
    tension = prog.tension(x)
    forces = {name: np.zeros((grid.n, 2)) for name in grid.problem.contacts}
    for rows, sl in zip(grid.rows, grid.slices, strict=True):
        idx = np.arange(sl.start, sl.stop)
        if not rows.two_contacts:
            u[idx] = rows.single_u(b[idx], grid.moment[idx])
        f = rows.forces(u[idx], b[idx], 0.0 if not rows.two_contacts else tension[idx], grid.moment[idx])
        for name, v in f.items():
            forces[name][idx] = v
    t = _times(grid, b)
    sdot = np.sqrt(b)
    vel = grid.dp * sdot[:, None]
    acc = grid.dp * u[:, None] + grid.ddp * b[:, None]
    samples = Samples(
        t=t, s=grid.s.copy(), x=grid.p[:, 0].copy(), z=grid.p[:, 1].copy(), xd=vel[:, 0], zd=vel[:, 1],
        xdd=acc[:, 0], zdd=acc[:, 1], phase=grid.phase.copy(), moment=grid.moment.copy(), tension=tension,
        forces=forces,
    )
    return samples, u, b, t


def _solution_shell(problem: Any, samples: Samples | None, status: Status, message: str, **kw: Any) -> Solution:
    if samples is None:
        empty = np.zeros(0)
        samples = Samples(t=empty, s=empty, x=empty, z=empty, xd=empty, zd=empty, xdd=empty, zdd=empty,
                          phase=np.zeros(0, int), moment=empty, tension=empty,
                          forces={name: np.zeros((0, 2)) for name in problem.contacts})
    phases = []
    for i, ph in enumerate(problem.phases):
        m = samples.phase == i
        # A phase without samples (no motion came back) has no time span of its own.
        t0 = float(samples.t[m][0]) if m.any() else 0.0
        t1 = float(samples.t[m][-1]) if m.any() else 0.0
        phases.append({"name": ph.name, "contacts": list(ph.contacts), "t0": t0, "t1": t1})
    return Solution.for_problem(problem, "qp", status, message, phases, samples, **kw)


def _interval_block(grid: FixedGrid, u: np.ndarray, b: np.ndarray, t: np.ndarray) -> dict[str, Any] | None:
    """The tension interval along the solved motion (SOLUTION_SCHEMA optional field)."""
    if not any(r.two_contacts for r in grid.rows):
        return None
    lo = np.full(grid.n, np.nan)
    hi = np.full(grid.n, np.nan)
    blo, bhi = [""] * grid.n, [""] * grid.n
    for rows, sl in zip(grid.rows, grid.slices, strict=True):
        if not rows.two_contacts:
            continue
        idx = np.arange(sl.start, sl.stop)
        lo_i, hi_i, bl, bh = tension_interval(rows, u[idx], b[idx], grid.moment[idx], grid.tension_limits)
        lo[idx], hi[idx] = lo_i, hi_i
        for k, j in enumerate(idx):
            blo[j], bhi[j] = bl[k], bh[k]
    fin = lambda v: [float(x) if math.isfinite(x) else None for x in v]  # noqa: E731
    return {"t": t.tolist(), "lo": fin(lo), "hi": fin(hi), "binding_lo": blo, "binding_hi": bhi}


def _transitions(grid: FixedGrid, samples: Samples) -> list[Transition]:
    out = []
    speed = np.hypot(samples.xd, samples.zd)
    names = [ph.name for ph in grid.problem.phases]
    for j in range(grid.n - 1):
        if grid.phase[j + 1] != grid.phase[j]:
            out.append(Transition(names[grid.phase[j]], names[grid.phase[j + 1]], s=float(grid.s[j]),
                                  speed=float(speed[j]), method="fixed"))
    return out


def _corner_impulses(grid: FixedGrid, samples: Samples) -> list[dict[str, Any]]:
    mass = grid.problem.body.mass
    return [
        corner_impulse(c.corner, c.rule, mass, (samples.xd[c.stage], samples.zd[c.stage]),
                       (samples.xd[c.stage + 1], samples.zd[c.stage + 1]), t=float(samples.t[c.stage + 1]))
        for c in grid.corners
    ]


def _describe_soft(prog: _Program, k: int, short: float) -> tuple[str, Failure]:
    """The sentence naming soft row ``k`` short by ``short`` [N], and the failure it records."""
    grid = prog.grid
    name = str(prog.soft_name[k])
    j = int(prog.soft_sample[k])
    contact: str | None = None
    if ":" in name and not name.startswith("tension:"):
        contact, row = name.split(":", 1)
        what = f"{row} of {contact}"
    else:
        row = what = name
    failure = Failure(row, contact, j, grid.problem.phases[int(grid.phase[j])].name, short)
    return f"{what} at {grid.where(j)} short by {short:.4g} N", failure


def _fixed_speeds(grid: FixedGrid) -> list[str]:
    """Where the grid fixes the speed (start, end, apex), for a message."""
    out = []
    names = [ph.name for ph in grid.problem.phases]
    pins = dict(grid.apex_pins)
    for j in sorted(set(np.flatnonzero(grid.b_lo == grid.b_hi).tolist()) | set(pins)):
        speed = pins.get(j, math.sqrt(grid.b_lo[j]) * grid.speed_scale[j])
        where = "the start" if j == 0 else "the end" if j == grid.n - 1 else f"the apex of {names[grid.phase[j]]}"
        out.append(f"{where} (s = {grid.s[j]:.4g} m, {speed:.3g} m/s)")
    return out


def _reach_failure(grid: FixedGrid) -> tuple[str, Failure] | None:
    """Where the fixed path leaves a contact's reach: the sentence and the failure; None where it does not."""
    if grid.reach_margin is None:
        return None
    j = int(np.argmin(grid.reach_margin))
    if grid.reach_margin[j] >= -1e-6:
        return None
    c = grid.problem.contacts[str(grid.reach_contact[j])]
    failure = Failure("reach", c.name, j, grid.problem.phases[int(grid.phase[j])].name, float(-grid.reach_margin[j]))
    return (f"reach of {c.name} at {grid.where(j)} exceeded by {-grid.reach_margin[j]:.4g} m "
            f"(max_reach {c.max_reach:g} m)"), failure


def _elastic(prog: _Program, backend: str) -> tuple[np.ndarray | None, float, str, Failure | None]:
    """Least total relaxation of the soft rows; the largest slack names what cannot hold.

    Returns the motion (None where the elastic LP did not solve), the largest
    slack [N], the sentence naming its row and sample, and that failure (None where the
    elastic LP did not solve).
    """
    m = prog.G_soft.shape[0]
    nx = prog.nx
    G = sp.vstack([
        sp.hstack([prog.G_soft, -sp.eye(m)]),
        sp.hstack([prog.G_hard, sp.csr_matrix((prog.G_hard.shape[0], m))]),
        sp.hstack([sp.csr_matrix((m, nx)), -sp.eye(m)]),
    ]).tocsc()
    h = np.concatenate([prog.h_soft, prog.h_hard, np.zeros(m)])
    A = sp.hstack([prog.A, sp.csr_matrix((prog.A.shape[0], m))]).tocsc()
    q = np.concatenate([np.zeros(nx), np.ones(m)])
    res = _run_backend(backend, None, q, G, h, A, prog.beq)
    if res.x is None or res.status != Status.OPTIMAL:
        return None, math.nan, f"the elastic LP did not solve either ({res.raw})", None
    # Among the least relaxations, the smoothest motion (an LP vertex jerks at every point).
    total = float(res.x[nx:].sum())
    keep = sp.csr_matrix(np.concatenate([np.zeros(nx), np.ones(m)]).reshape(1, -1))
    rough = sp.block_diag([_roughness_matrix(prog), sp.csc_matrix((m, m))]).tocsc()
    smooth = _run_backend(backend, rough, np.zeros(nx + m), sp.vstack([G, keep]).tocsc(),
                          np.concatenate([h, [total * (1 + 1e-6) + 1e-9]]), A, prog.beq)
    if smooth.x is not None and smooth.status == Status.OPTIMAL:
        res = smooth
    slack = res.x[nx:]
    k = int(np.argmax(slack))
    short = float(slack[k]) * prog.weight
    return res.x[:nx], short, *_describe_soft(prog, k, short)


def solve_fixed_geometry(
    problem: Any,
    objective: str = "feasibility",
    grid_points: int | None = None,
    backend: str | None = None,
    switch_s: Sequence[float] | None = None,
    with_band: bool = True,
    switch_window: float = 0.0,
) -> Solution:
    """Solve the fixed-geometry LP/QP of a problem (SPEC section 8); solver "qp".

    Parameters
    ----------
    problem: a :class:`problems.Problem`. With a ``[motion]`` only the
        tensions are free (see the module docstring).
    objective: ``"feasibility"`` (any motion: an LP), ``"max_speed"`` (the
        largest CoM speed at the end of the path, the end speed left free: an
        LP), ``"effort"`` (least integral over time of sum_c |f_c|^2 [N^2 s]) or
        ``"time"`` (least duration [s]), both second-order cone programs
        (:mod:`optimizer.fixed_geometry.convex`, a phase's ``min_duration`` by its speed cap), or
        ``"path_effort"`` (least ``sum_j w_j |f_j|^2`` along s [N^2 m]: a QP). With a
        prescribed motion: ``"feasibility"`` (the middle of each sample's
        tension interval), ``"effort"`` (least integral of the squared forces
        over time) or ``"tension"`` (least integral of f_t^2), both plus
        ``objective.tension_rate_weight`` times the integral of (df_t/dt)^2.
    grid_points: total grid points (default :data:`DEFAULT_POINTS_PER_PHASE` per phase).
    backend: ``"clarabel"`` or ``"osqp"``; default Clarabel for LPs, OSQP for QPs.
    switch_s: [m], switch points, required where ``[search] switch_points`` frees them.
    with_band: also compute the feasible band on the same grid (``solution.band``).
    switch_window: [m], how far ``switch_s``, an estimate, may move to where two fixed
        phase curves cross (:func:`build_grid`); :data:`BASELINE_SWITCH_WINDOW` for the
        recursion baseline's crossings.

    Returns
    -------
    A :class:`Solution` (solver "qp"): status optimal (max_speed, effort) or
    feasible (feasibility) only after :meth:`Solution.check` passed on it;
    infeasible with the constraint, contact and sample that cannot hold (from
    an elastic LP), and the closest motion as samples; max_iterations,
    time_limit or failed from the backend. ``band`` and ``tension_interval``
    are filled.

    Raises
    ------
    SolverError: unknown objective or backend, free switch points without
        ``switch_s``, a moment over time, max_speed with a fixed end speed.
    """
    if problem.motion is not None:
        if objective not in ("feasibility", "effort", "tension", "max_speed"):
            raise SolverError(f"objective {objective!r} needs a free motion; a prescribed one ([motion]) takes "
                              "feasibility, effort or tension")
        return _solve_motion(problem, objective, grid_points, backend)
    if objective not in OBJECTIVES:
        raise SolverError(f"unknown objective {objective!r}; known: {', '.join(OBJECTIVES)}")
    start = time.perf_counter()
    per_phase = CONE_POINTS_PER_PHASE if objective in CONE_OBJECTIVES else DEFAULT_POINTS_PER_PHASE
    if grid_points is None and objective in CONE_OBJECTIVES:
        grid_points = per_phase * len(problem.phases)
        refine = True
    else:
        refine = grid_points is None
    grid = build_grid(problem, grid_points, switch_s, switch_window=switch_window)
    sol = solve_on_grid(grid, objective, backend, with_band)
    if refine:
        # First order in the spacing: where the samples' time integration misses the
        # checker's 2 %, a finer grid is the honest fix (up to 4x the default).
        for factor in (2, 4):
            if not _kinematics_failed(sol):
                break
            logger.info("kinematics off on %d points; solving again on %dx the grid", grid.n, factor)
            grid = build_grid(problem, factor * per_phase * len(problem.phases), switch_s,
                              switch_window=switch_window)
            sol = solve_on_grid(grid, objective, backend, with_band)
    sol.solve = sol.solve.with_(wall_time_s=time.perf_counter() - start)
    if switch_s is not None and switch_window > 0.0:
        sol.solve = sol.solve.with_(switch_s_given=[float(v) for v in switch_s])
    return sol


def _kinematics_failed(sol: Solution) -> bool:
    return sol.status == Status.FAILED and sol.failure is not None and sol.failure.constraint == "kinematics"


def solve_on_grid(
    grid: FixedGrid, objective: str = "feasibility", backend: str | None = None, with_band: bool = True
) -> Solution:
    """:func:`solve_fixed_geometry` on a prepared grid (bounds on b may have been narrowed)."""
    if objective not in OBJECTIVES:
        raise SolverError(f"unknown objective {objective!r}; known: {', '.join(OBJECTIVES)}")
    problem = grid.problem
    start = time.perf_counter()
    if objective == "max_speed" and problem.end.speed is not None:
        raise SolverError(
            f"max_speed leaves the end speed free, but problem {problem.name} fixes it ({problem.end.speed} m/s)"
        )
    prog = _assemble(grid)
    if objective in CONE_OBJECTIVES:
        return _solve_cone(prog, objective, with_band, start)
    G = sp.vstack([prog.G_soft, prog.G_hard]).tocsc()
    h = np.concatenate([prog.h_soft, prog.h_hard])
    P = None
    q = np.zeros(prog.nx)
    if objective == "max_speed":
        q[2 * grid.n - 1] = -1.0
    elif objective == "path_effort":
        P, q, _ = _effort_matrices(prog)
    rough = _roughness_matrix(prog)
    chosen = backend or DEFAULT_BACKEND[objective]
    tried = []
    if objective == "max_speed":
        # First the largest final speed (an LP), then the smoothest motion that keeps it.
        res = _run_backend(chosen, None, q, G, h, prog.A, prog.beq)
        tried.append(res)
        if res.status == Status.OPTIMAL and res.x is not None:
            b_best = float(res.x[2 * grid.n - 1])
            keep = sp.csr_matrix(([-1.0], ([0], [2 * grid.n - 1])), shape=(1, prog.nx))
            G2 = sp.vstack([G, keep]).tocsc()
            h2 = np.concatenate([h, [-(b_best - 1e-7 * max(1.0, b_best))]])
            res2 = _run_backend(chosen, rough, np.zeros(prog.nx), G2, h2, prog.A, prog.beq)
            tried.append(res2)
            if res2.status == Status.OPTIMAL and res2.x is not None:
                res = res2
    else:
        if objective == "feasibility":
            P = rough
        else:
            P = P + ROUGHNESS_WEIGHT_EFFORT * rough
        res = _run_backend(chosen, P, q, G, h, prog.A, prog.beq)
        tried.append(res)
    sol = None
    if res.status == Status.OPTIMAL and res.x is not None:
        sol = _accept(prog, res, objective)
        if not sol.is_feasible_status and backend is None and chosen == "osqp":
            logger.info("osqp answer failed its residual check; solving again with clarabel")
            res = _run_backend("clarabel", P, q, G, h, prog.A, prog.beq)
            tried.append(res)
            if res.status == Status.OPTIMAL and res.x is not None:
                sol = _accept(prog, res, objective)
    if sol is None:
        sol = _not_found(prog, res)
    sol.solve = SolveInfo(
        backend=res.backend, iterations=None, wall_time_s=time.perf_counter() - start,
        converged=res.status == Status.OPTIMAL,
        details={"backend_time_s": sum(r.wall_time for r in tried), "backend_status": res.raw,
                 "grid_points": grid.n, "objective": objective, "switch_s": list(grid.switch_s)},
    )
    if with_band:
        sol.band = band_on_grid(grid).to_dict()
    return sol


def _solve_cone(prog: _Program, objective: str, with_band: bool, start: float) -> Solution:
    """Least effort or least time on a grid as a cone program (:mod:`optimizer.fixed_geometry.convex`).

    A phase's ``min_duration`` enters through a convex restriction that guarantees it
    (:func:`optimizer.fixed_geometry.convex.solve_with_floors`). Where only the restrictions have no
    answer, the message says so: the floor may still be met by a motion they exclude
    (the NLP takes the exact floor).
    """
    grid = prog.grid
    floors = problem_floors(grid.problem)
    res, how = solve_with_floors(grid, objective, floors)
    only_motion = False
    if res.status != Status.OPTIMAL and objective == "effort" and _pinned(grid):
        # One motion is all the dynamics leave (see _pinned): the effort program has no
        # interior, and Clarabel may call it infeasible; the time program finds the motion,
        # whose effort is then the least.
        pinned, pinned_how = solve_with_floors(grid, "time", floors)
        if pinned.status == Status.OPTIMAL:
            res, how, only_motion = pinned, pinned_how, True
    backend = BackendResult(res.x, None, res.status, res.raw, "clarabel-socp", res.solve_time)
    if res.status == Status.OPTIMAL:
        sol = _accept(prog, backend, objective)
        sol.objective = dataclasses.replace(sol.objective, unit="N^2 s" if objective == "effort" else "s")
        if sol.is_feasible_status:
            value = sol.objective.value
            what = f"effort {value:.6g} N^2 s" if objective == "effort" else f"duration {value:.6g} s"
            how_found = ("the only motion the fixed speeds allow, found by the time program" if only_motion
                         else "second-order cone program")
            sol.message = (f"{sol.status.value}: {what} ({how_found}), "
                           f"duration {sol.metrics.duration_s:.4g} s")
    elif how == "restricted":
        names = ", ".join(f"{k} >= {v:g} s" for k, v in floors.items())
        sol = _solution_shell(grid.problem, None, Status.FAILED,
                              f"failed: no motion on these switch points meets the convex restrictions that "
                              f"guarantee the phase floors ({names}), though one exists without them; the floors "
                              "may still be met by a motion they exclude (the NLP takes the exact floor)")
    else:
        sol = _not_found(prog, backend)
    details = {"backend_status": res.raw, "grid_points": grid.n, "objective": objective,
               "switch_s": list(grid.switch_s), "program_value": res.value if res.status == Status.OPTIMAL else None}
    if floors:
        details["min_duration"] = {"floors": floors, "restriction": how}
    sol.solve = SolveInfo(backend="clarabel-socp", iterations=res.iterations, wall_time_s=time.perf_counter() - start,
                          converged=res.status == Status.OPTIMAL, details=details)
    if with_band:
        sol.band = band_on_grid(grid).to_dict()
    return sol


def _pinned(grid: FixedGrid) -> bool:
    """Whether the grid leaves exactly one motion: every phase on one contact (u = ua + ub b,
    so b obeys a first-order recursion along the phase) with a speed the problem fixes on
    one of its points (its start, end or apex, the last held to APEX_SPEED_RTOL), which
    then sets every b of the phase."""
    fixed = grid.b_hi <= grid.b_lo * (1 + 1e-12) + 1e-15
    fixed[[j for j, _ in grid.apex_pins]] = True
    return all(not rows.two_contacts and bool(np.any(fixed[sl]))
               for rows, sl in zip(grid.rows, grid.slices, strict=True))


def _effort_of(samples: Samples) -> float:
    """[N^2 m] sum over phases of the trapezoid in s of sum_c |f_c|^2, from the samples returned."""
    f2 = sum(np.sum(f**2, axis=1) for f in samples.forces.values())
    total = 0.0
    for k in np.unique(samples.phase):
        m = samples.phase == k
        total += float(np.sum(0.5 * (f2[m][1:] + f2[m][:-1]) * np.diff(samples.s[m])))
    return total


def lp_feasible(grid: FixedGrid, backend: str = "clarabel") -> bool:
    """Whether the grid's LP has a solution at all (no objective, no samples, no recheck).

    The cheap question behind the band's "a state just outside is infeasible".
    """
    prog = _assemble(grid)
    G = sp.vstack([prog.G_soft, prog.G_hard]).tocsc()
    h = np.concatenate([prog.h_soft, prog.h_hard])
    res = _run_backend(backend, None, np.zeros(prog.nx), G, h, prog.A, prog.beq)
    if res.status == Status.OPTIMAL:
        return True
    if res.status == Status.INFEASIBLE:
        return False
    _, short, _, _ = _elastic(prog, backend)
    return bool(short <= FORCE_TOLERANCE * prog.weight)


def _accept(prog: _Program, res: BackendResult, objective: str) -> Solution:
    """A backend's "solved": rebuild the motion, recheck it, and only then call it feasible."""
    grid = prog.grid
    problem = grid.problem
    samples, u, b, t = _motion_samples(prog, res.x, settle=objective not in CONE_OBJECTIVES)
    status = Status.FEASIBLE if objective == "feasibility" else Status.OPTIMAL
    duration = float(t[-1] - t[0])
    speed = np.hypot(samples.xd, samples.zd)
    if objective == "max_speed":
        value, what = float(speed[-1]), f"final speed {speed[-1]:.4g} m/s"
        if b[-1] >= grid.b_hi[-1] * (1 - 1e-9):
            what += f" (the speed cap {SPEED_CAP:g} m/s)"
    elif objective == "path_effort":
        value = _effort_of(samples)
        what = f"path effort {value:.5g} N^2 m"
    elif objective == "effort":
        f2 = sum(np.sum(f**2, axis=1) for f in samples.forces.values())
        value = float(np.sum(0.5 * (f2[1:] + f2[:-1]) * np.diff(samples.t)))
        what = f"effort {value:.6g} N^2 s"
    elif objective == "time":
        value, what = duration, f"duration {duration:.6g} s"
    else:
        value, what = 0.0, "a feasible motion"
    reach = _reach_failure(grid)
    kw = dict(
        transitions=_transitions(grid, samples), corner_impulses=_corner_impulses(grid, samples),
        objective=Objective(objective, value), tension_interval=_interval_block(grid, u, b, t),
    )
    if reach is not None:
        sol = _solution_shell(problem, samples, Status.INFEASIBLE, f"infeasible: {reach[0]}", **kw)
        sol.failure = reach[1]
    else:
        sol = _solution_shell(problem, samples, status, f"{status.value}: {what}, duration {duration:.4g} s", **kw)
    report = sol.check()
    sol.metrics = Metrics(max_cone_violation_N=report.residuals["cone"],
                          max_balance_residual_N=report.residuals["balance_force"], duration_s=duration)
    if reach is None and not report.passed:
        sol.status = Status.FAILED
        sol.failure = Failure.from_violation(report.worst)
        hint = " (the grid is too coarse for the dynamics there: raise grid_points)" if (
            report.worst.invariant == "kinematics") else ""
        sol.message = (f"the {res.backend} answer fails its residual check ({report.worst.invariant}): "
                       f"{report.worst.message}{hint}")
    return sol


def _not_found(prog: _Program, res: BackendResult) -> Solution:
    """No answer from the backend: an elastic LP tells infeasible from a numerical failure."""
    problem = prog.grid.problem
    if res.status in (Status.INFEASIBLE, Status.FAILED):
        x, short, what, failure = _elastic(prog, "clarabel")
        tol = FORCE_TOLERANCE * prog.weight
        if x is not None and short > tol:
            samples = None
            kw: dict[str, Any] = {}
            try:
                samples, u, b, t = _motion_samples(prog, x)
                kw = dict(transitions=_transitions(prog.grid, samples),
                          tension_interval=_interval_block(prog.grid, u, b, t))
            except SolverError:
                samples = None
            reach = _reach_failure(prog.grid)
            if reach is not None:
                what, failure = f"{reach[0]}; and {what}", reach[1]
            sol = _solution_shell(problem, samples, Status.INFEASIBLE,
                                  f"infeasible: {what} (closest motion, elastic LP)", **kw)
            sol.failure = failure
            return sol
        if x is not None:
            return _solution_shell(problem, None, Status.FAILED,
                                   f"failed: {res.backend} stopped with status {res.raw}, yet an elastic LP "
                                   f"holds every row within {short:.2g} N (a numerical failure)")
        fixed = _fixed_speeds(prog.grid)
        if fixed and res.status == Status.INFEASIBLE:
            # With one contact the dynamics fix u by b: fixed speeds at several places
            # (start, apex, end) may be out of reach of each other whatever the forces.
            grid = prog.grid
            fixed_at = grid.b_lo == grid.b_hi
            fixed_at[[j for j, _ in grid.apex_pins]] = True
            free = dataclasses.replace(grid, b_lo=np.where(fixed_at, 0.0, grid.b_lo),
                                       b_hi=np.where(fixed_at, SPEED_CAP**2 / grid.speed_scale**2, grid.b_hi))
            x, short, what, _ = _elastic(_assemble(free), "clarabel")
            tail = (f"even without them: {what}" if x is not None and short > FORCE_TOLERANCE * prog.weight
                    else "without them a motion exists")
            return _solution_shell(problem, None, Status.INFEASIBLE,
                                   f"infeasible: the speeds fixed at {', '.join(fixed)} cannot all be met on this "
                                   f"geometry with these switch points (a one-contact phase's speed follows from "
                                   f"its start); {tail}")
    return _solution_shell(problem, None, res.status,
                           f"{res.status.value}: {res.backend} stopped with status {res.raw}")


# ---------------------------------------------------------------------------
# largest margin (for sweeps of free-motion problems)


def max_margin(
    problem: Any,
    tension: float | None = None,
    grid_points: int | None = None,
    switch_s: Sequence[float] | None = None,
    backend: str = "clarabel",
    switch_window: float = 0.0,
) -> tuple[float, str, Status]:
    """The largest worst margin [N] of any motion along the fixed geometry (an LP).

    Maximises delta subject to every force row and tension limit having a
    margin of at least delta (and delta <= M g), over all motions; with
    ``tension`` given, the tension is held at that value in every two-contact
    phase. delta >= 0 means feasible.

    Returns
    -------
    (margin [N], the binding row "contact:row@s" (largest multiplier), status).
    """
    grid = build_grid(problem, grid_points, switch_s, switch_window=switch_window)
    prog = _assemble(grid, fixed_tension=tension)
    m = prog.G_soft.shape[0]
    rows_extra = []
    h_extra = []
    if tension is not None and grid.tension_limits is not None and any(r.two_contacts for r in grid.rows):
        lo, hi = grid.tension_limits
        rows_extra = [TENSION_LOWER, TENSION_UPPER]
        h_extra = [(tension - lo) / prog.weight, (hi - tension) / prog.weight]
    G = sp.vstack([
        sp.hstack([prog.G_soft, sp.csr_matrix(np.ones((m, 1)))]),
        sp.hstack([sp.csr_matrix((len(h_extra), prog.nx)), sp.csr_matrix(np.ones((len(h_extra), 1)))]),
        sp.hstack([prog.G_hard, sp.csr_matrix((prog.G_hard.shape[0], 1))]),
        sp.hstack([sp.csr_matrix((1, prog.nx)), sp.csr_matrix(np.ones((1, 1)))]),
    ]).tocsc()
    h = np.concatenate([prog.h_soft, h_extra, prog.h_hard, [1.0]])
    A = sp.hstack([prog.A, sp.csr_matrix((prog.A.shape[0], 1))]).tocsc()
    q = np.zeros(prog.nx + 1)
    q[-1] = -1.0
    res = _run_backend(backend, None, q, G, h, A, prog.beq)
    if res.x is None or res.status != Status.OPTIMAL:
        fixed = _fixed_speeds(grid)
        if res.status == Status.INFEASIBLE and fixed:
            # Every force row may go short by any margin: only the fixed speeds can clash.
            return (math.nan, f"the speeds fixed at {', '.join(fixed)} cannot all be met with switch points "
                    f"{', '.join(f'{v:.6g}' for v in grid.switch_s)} m", Status.INFEASIBLE)
        return math.nan, f"backend {res.raw}", res.status
    delta = float(res.x[-1]) * prog.weight
    reach = _reach_failure(grid)
    if reach is not None:
        return delta, reach[0].split(" exceeded")[0], Status.INFEASIBLE
    z = res.z[: m + len(h_extra)] if res.z is not None else np.zeros(m + len(h_extra))
    k = int(np.argmax(z))
    if k < m:
        j = int(prog.soft_sample[k])
        label = f"{prog.soft_name[k]}@s={grid.s[j]:.4g}"
    else:
        label = rows_extra[k - m]
    return delta, label, Status.OPTIMAL if delta >= -1e-6 * prog.weight else Status.INFEASIBLE


# ---------------------------------------------------------------------------
# prescribed motions: only the tensions are free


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


__all__ = [
    "OBJECTIVES",
    "SPEED_CAP",
    "BackendResult",
    "FixedGrid",
    "build_grid",
    "lp_feasible",
    "max_margin",
    "solve_fixed_geometry",
    "solve_on_grid",
]
