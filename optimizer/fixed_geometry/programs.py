"""The fixed-geometry convex layer: LP and QP along a fixed path (docs/physics.md §8).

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
``b+ = rho b-`` (docs/physics.md §10.3), and so are the points where p'' jumps (the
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

Here: the entry points (:func:`solve_fixed_geometry`, :func:`solve_on_grid`,
:func:`lp_feasible`, :func:`max_margin`) and how a backend's answer is accepted. The rows of
the program and its answer read back into samples are :mod:`optimizer.fixed_geometry.lp`;
the qpsolvers backends :mod:`optimizer.fixed_geometry.backends`; a prescribed motion's
tension QP :mod:`optimizer.fixed_geometry.motion`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from models.errors import SolverError
from optimizer.fixed_geometry.backends import DEFAULT_BACKEND, BackendResult, _run_backend, sp
from optimizer.fixed_geometry.band import band_on_grid
from optimizer.fixed_geometry.convex import phase_durations, problem_floors, solve_with_floors
from optimizer.fixed_geometry.grid import DEFAULT_POINTS_PER_PHASE, SPEED_CAP, FixedGrid, build_grid
from optimizer.fixed_geometry.lp import (
    ROUGHNESS_WEIGHT_EFFORT,
    _assemble,
    _corner_impulses,
    _effort_matrices,
    _elastic,
    _fixed_speeds,
    _interval_block,
    _motion_samples,
    _Program,
    _reach_failure,
    _roughness_matrix,
    _solution_shell,
    _transitions,
)
from optimizer.fixed_geometry.motion import _solve_motion
from optimizer.fixed_geometry.tension import TENSION_LOWER, TENSION_UPPER
from optimizer.solution import Failure, Metrics, Objective, Samples, Solution, SolveInfo, Status

logger = logging.getLogger(__name__)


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


def solve_fixed_geometry(
    problem: Any,
    objective: str = "feasibility",
    grid_points: int | None = None,
    backend: str | None = None,
    switch_s: Sequence[float] | None = None,
    with_band: bool = True,
    switch_window: float = 0.0,
) -> Solution:
    """Solve the fixed-geometry LP/QP of a problem (docs/physics.md §8); solver "qp".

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
    SolverError: unknown objective or backend, tension on a free motion, free switch points without
        ``switch_s``, a moment over time, max_speed with a fixed end speed.
    """
    if problem.motion is not None:
        if objective not in ("feasibility", "effort", "tension", "max_speed"):
            raise SolverError(f"objective {objective!r} needs a free motion; a prescribed one ([motion]) takes "
                              "feasibility, effort or tension")
        return _solve_motion(problem, objective, grid_points, backend)
    if objective == "tension":
        raise SolverError(f"objective 'tension' needs a prescribed motion ([motion]); problem {problem.name} plans "
                          f"its own, which takes {', '.join(OBJECTIVES)}")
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
    only_motion = ""  # how the one motion the dynamics leave was found, where it was
    pinned_grid = _pinned(grid)
    if res.status != Status.OPTIMAL and objective == "effort" and pinned_grid:
        # One motion is all the dynamics leave (see _pinned): the effort program has no
        # interior, and Clarabel may call it infeasible; the time program finds the motion,
        # whose effort is then the least.
        pinned, pinned_how = solve_with_floors(grid, "time", floors)
        if pinned.status == Status.OPTIMAL:
            res, how, only_motion = pinned, pinned_how, "found by the time program"
    backend = BackendResult(res.x, None, res.status, res.raw, "clarabel-socp", res.solve_time)
    elastic = None  # the elastic LP's answer, where it was solved (_not_found reads it then)
    floor_miss = None  # the floors the one motion the dynamics leave does not last, where it holds every row
    if res.status != Status.OPTIMAL and pinned_grid:
        # Neither program has an interior to step through, and Clarabel may stop short of
        # the motion; the elastic LP finds it where it exists, and a motion that holds every
        # row and lasts each phase's floor is the answer (the recheck below still decides).
        elastic = _elastic(prog, "clarabel")
        x, short, _, _ = elastic
        floor_miss = _floor_miss(prog, x, floors) if x is not None else None
        if x is not None and short <= FORCE_TOLERANCE * prog.weight and floor_miss is None:
            backend = BackendResult(x, None, Status.OPTIMAL, res.raw, "clarabel-socp", res.solve_time)
            only_motion = "found by an elastic LP that holds every row"
    if backend.status == Status.OPTIMAL:
        sol = _accept(prog, backend, objective)
        sol.objective = dataclasses.replace(sol.objective, unit="N^2 s" if objective == "effort" else "s")
        if sol.is_feasible_status:
            value = sol.objective.value
            what = f"effort {value:.6g} N^2 s" if objective == "effort" else f"duration {value:.6g} s"
            how_found = (f"the only motion the fixed speeds allow, {only_motion}" if only_motion
                         else "second-order cone program")
            sol.message = (f"{sol.status.value}: {what} ({how_found}), "
                           f"duration {sol.metrics.duration_s:.4g} s")
    elif floor_miss is not None and elastic[1] <= FORCE_TOLERANCE * prog.weight:
        sol = _solution_shell(grid.problem, None, Status.INFEASIBLE,
                              f"infeasible: the only motion the fixed speeds allow holds every row but lasts "
                              f"{floor_miss}")
    elif how == "restricted":
        names = ", ".join(f"{k} >= {v:g} s" for k, v in floors.items())
        sol = _solution_shell(grid.problem, None, Status.FAILED,
                              f"failed: no motion on these switch points meets the convex restrictions that "
                              f"guarantee the phase floors ({names}), though one exists without them; the floors "
                              "may still be met by a motion they exclude (the NLP takes the exact floor)")
    else:
        sol = _not_found(prog, backend, elastic)
    details = {"backend_status": res.raw, "grid_points": grid.n, "objective": objective,
               "switch_s": list(grid.switch_s), "program_value": res.value if res.status == Status.OPTIMAL else None}
    if floors:
        details["min_duration"] = {"floors": floors, "restriction": how}
    sol.solve = SolveInfo(backend="clarabel-socp", iterations=res.iterations, wall_time_s=time.perf_counter() - start,
                          converged=res.status == Status.OPTIMAL, details=details)
    if with_band:
        sol.band = band_on_grid(grid).to_dict()
    return sol


def _floor_miss(prog: _Program, x: np.ndarray, floors: dict[str, float]) -> str | None:
    """The phases whose floor [s] the motion ``x`` of the LP does not last ("step2 0.853 s,
    under its min_duration 1.2 s"), None where it lasts every floor."""
    grid = prog.grid
    durations = phase_durations(grid, np.clip(prog.b(x), grid.b_lo, grid.b_hi)) if floors else []
    names = [ph.name for ph in grid.problem.phases]
    short = [f"{k} {durations[names.index(k)]:.4g} s, under its min_duration {v:g} s" for k, v in floors.items()
             if durations[names.index(k)] < v]
    return "; ".join(short) or None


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


def _not_found(prog: _Program, res: BackendResult, elastic: tuple | None = None) -> Solution:
    """No answer from the backend: an elastic LP tells infeasible from a numerical failure
    (``elastic``: that LP's answer where the caller solved it already)."""
    problem = prog.grid.problem
    if res.status in (Status.INFEASIBLE, Status.FAILED):
        x, short, what, failure = elastic if elastic is not None else _elastic(prog, "clarabel")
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
