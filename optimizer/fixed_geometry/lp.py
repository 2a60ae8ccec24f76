"""The LP/QP of a fixed geometry: its rows, and its answer read back into samples (docs/physics.md §8).

:func:`_assemble` writes the program of a :class:`~optimizer.fixed_geometry.grid.FixedGrid`
(a :class:`_Program`), scaled: forces in body weights W = M g, tension tau = f_t / W. Per
grid point j the unknowns are the path acceleration u_j [m/s^2 of s], b_j = s_dot_j^2 >= 0
and, in a two-contact phase, tau_j; the dynamics ``b_{j+1} = b_j + 2 u_j (s_{j+1} - s_j)``
and, on one contact, the closed form of u are equalities; every cone row, unilateral bound
and tension limit is a linear inequality (:mod:`models.force_rows`), the force rows and
tension limits *soft*: an elastic LP (a slack on every soft row, their sum minimised,
:func:`_elastic`) names by its largest slack the constraint, contact and sample that cannot
hold. :func:`_effort_matrices` gives the path effort's QP, sum_j w_j sum_c |f_c,j / W|^2 with
trapezoid weights w_j [m] in s, and :func:`_roughness_matrix` the roughness R [1/m] of u along
s, a tie-breaker among equal answers (weighted by :data:`ROUGHNESS_WEIGHT_EFFORT`).

A solution vector becomes samples (:func:`_motion_samples`: times [s] from the trapezoidal
``b`` grid, the unread u at the end of a two-contact phase settled onto the stage before it
(:func:`_settle_free_points`), every reaction force [N] recomputed) and the blocks of a
Solution (:func:`_solution_shell`; phases, transitions, corner impulses [N s], the tension
interval).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.corners import corner_impulse
from models.errors import SolverError
from models.force_rows import ForceRows
from optimizer.fixed_geometry.backends import _run_backend, sp
from optimizer.fixed_geometry.grid import FixedGrid
from optimizer.fixed_geometry.tension import TENSION_LOWER, TENSION_UPPER, tension_interval, u_interval
from optimizer.solution import Failure, Samples, Solution, Status, Transition


@dataclass
class _Program:
    """The LP/QP of a grid, scaled: forces in body weights W = M g, tension tau = f_t / W.

    Variables: u (N), b (N), tau (one per two-contact point). Inequalities
    ``G x <= h`` come in two kinds: ``soft`` rows (force rows and tension
    limits, which an elastic LP may relax; each has a sample and a name) and
    hard bounds on b. Equalities ``A x = beq``: the dynamics and, on one
    contact, the closed form of u.

    The matrices are made when first read (each field holds a matrix, or the function
    that makes it): a cone program on the grid (:mod:`optimizer.fixed_geometry.convex`)
    reads only the grid, its answer's samples and blocks none of them, and ``scipy.sparse``
    costs 0.2-0.5 s to import (the leap's start from its best cell needs it for nothing else).
    """

    grid: FixedGrid
    weight: float
    t_index: np.ndarray
    nx: int
    _G_soft: Any
    h_soft: np.ndarray
    soft_sample: np.ndarray
    soft_name: np.ndarray
    _G_hard: Any
    h_hard: np.ndarray
    _A: Any
    beq: np.ndarray

    def _made(self, name: str) -> Any:
        value = getattr(self, name)
        if callable(value):
            value = value()
            setattr(self, name, value)
        return value

    @property
    def G_soft(self) -> sp.csr_matrix:  # noqa: N802 - the matrix G of G x <= h
        return self._made("_G_soft")

    @property
    def G_hard(self) -> sp.csr_matrix:  # noqa: N802 - as G_soft
        return self._made("_G_hard")

    @property
    def A(self) -> sp.csr_matrix:  # noqa: N802 - the matrix A of A x = beq
        return self._made("_A")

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
    soft = (np.concatenate(vals), (np.concatenate(ri), np.concatenate(ci)))
    G_soft = lambda: sp.csr_matrix(soft, shape=(row, nx))  # noqa: E731 - made when read (see _Program)
    # b bounds, hard
    jj = np.arange(n)
    G_hard = lambda: sp.vstack([  # noqa: E731 - as G_soft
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
    eqs = (np.concatenate(ev), (np.concatenate(er), np.concatenate(ec)))
    A = lambda: sp.csr_matrix(eqs, shape=(eq, nx))  # noqa: E731 - as G_soft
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
