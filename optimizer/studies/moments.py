"""Moments about the CoM: the recursion of thesis appendix A and the studies of App. A-B.

A planner needs the moment m_y about the CoM before it can plan, and the moment
needs the plan (the segment motion follows the CoM motion). App. A breaks the
circle by iterating:

1. plan with a guessed moment profile (zero, or the problem's own ``[moment]``);
2. derive the segment motion from the planned CoM motion and the contacts by a pose
   rule (:class:`models.poses.StanceRule` for walking, :class:`HangingRule` for
   brachiation);
3. recompute the moment from the segments (the full form of docs/physics.md §10.7);
4. replan with it, until the moment fed in and the moment computed agree.

The planner is the recursion baseline (:func:`optimizer.recursion.plan.plan`): walking and
one-hand brachiation take the moment as a table over s, which is monotone in them, so
each iterate is written as a ``[moment] kind = "table", over = "s"`` on a uniform grid.
The pose rules give segment angles as functions of s inside a phase; their time
derivatives are ``theta' = theta_s s_dot`` and ``theta'' = theta_s s_ddot + theta_ss
s_dot^2``, with theta_s, theta_ss by finite differences in s that never straddle a
break of the path (a polyline corner, a blend end). So the moment at a sample is exact
in the plan's (s, s_dot, s_ddot) up to the difference step.

Studies (issue 6, deliverable 5): walking and one-hand brachiation with and without
moments (the velocity change, :func:`walking_study`), and the least apex speeds that still
give a plan with and without moments (App. B, :func:`apex_speed_study`). ``mcsynth moments
PROBLEM`` runs the study that fits the problem and writes its figures and a JSON summary.

Where the rest lives: the profiles and the moment of a motion's segment model
(:class:`MomentProfile`, :func:`moment_trace`) in :mod:`optimizer.studies.segment_moments`;
the constant-tension study of a prescribed two-hand swing (App. C, :func:`tension_study`) in
:mod:`optimizer.studies.constant_tension`; the figures in :mod:`optimizer.figures.moments`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from models.errors import McsynthError, MomentConvergenceError, SolverError
from optimizer.figures.drawing import FigurePool
from optimizer.figures.poses import DEFAULT_HEIGHT, rule_kind
from optimizer.recursion.phase_curve import COMPILE_AFTER_STEPS, expect_steps
from optimizer.recursion.plan import RecursionPlan, plan, planner_kind
from optimizer.solution import Solution, Status
from optimizer.studies.segment_moments import (
    COMPILE_AFTER_POINTS,
    GRID_STEP,
    MomentProfile,
    MomentTrace,
    placement_loops,
    trace_of_plan,
    without_moment,
)
from problems import Problem

if TYPE_CHECKING:
    from optimizer.figures.drawing import FigurePool

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- the App. A recursion


@dataclass
class MomentIteration:
    """The result of the App. A recursion.

    Attributes
    ----------
    problem: the problem with the converged moment profile as its ``[moment]``.
    plan: the recursion plan made with that profile.
    profile: the converged profile fed to the planner; trace: the moment computed from that plan.
    changes: [N m], max |computed - fed| over the grid at each iteration (the last is the final change).
    profiles: the profile fed at each iteration (the first is the guess).
    iterations: how many plans were made.
    tolerance: [N m], the convergence threshold used.
    wall_time_s: [s].
    """

    problem: Problem
    plan: RecursionPlan
    profile: MomentProfile
    trace: MomentTrace
    changes: list[float]
    profiles: list[MomentProfile]
    iterations: int
    tolerance: float
    wall_time_s: float

    @property
    def final_change(self) -> float:
        return self.changes[-1]


def iterate_moments(
    problem: Problem,
    height: float = DEFAULT_HEIGHT,
    guess: MomentProfile | None = None,
    tolerance: float = 0.05,
    max_iterations: int = 30,
    relaxation: float = 1.0,
    epsilon: float | None = None,
    grid_step: float = GRID_STEP,
    form: str = "full",
) -> MomentIteration:
    """Thesis App. A: plan, derive the segment motion, recompute the moments, replan.

    Parameters
    ----------
    problem: a walking-type problem (one contact and an apex per phase: walking, one-hand
        brachiation), planned by :func:`optimizer.recursion.plan.plan`.
    height: [m] body height of the segment model.
    guess: the first moment profile; default the problem's own ``[moment]`` (zeros without one).
    tolerance: [N m], converged when max_s |m_computed(s) - m_fed(s)| <= tolerance.
    max_iterations: plans at most.
    relaxation: the next profile is ``fed + relaxation (computed - fed)``, in (0, 1].
    epsilon: [s] recursion time step (default the problem's ``[baseline]``).
    grid_step: [m], spacing of the s grid of the profile.
    form: ``"full"`` (docs/physics.md §10.7, the default) or ``"spin"`` (Eq. A.1 as the thesis used it).

    Raises
    ------
    MomentConvergenceError: no convergence within ``max_iterations`` (its message and
        ``changes`` give the history), or a plan that fails on the way (naming the iteration).
    SolverError: a problem the baseline cannot plan as walking, or bad settings.
    """
    if planner_kind(problem) != "walking":
        raise SolverError(
            "the App. A recursion replans with the walking-type baseline (one contact and an apex per phase); "
            f"{problem.name} is a {planner_kind(problem)} problem: use tension_study for prescribed motions"
        )
    if not 0.0 < relaxation <= 1.0:
        raise SolverError(f"relaxation must be in (0, 1], got {relaxation}")
    if not tolerance > 0:
        raise SolverError(f"tolerance must be > 0 [N m], got {tolerance}")
    if max_iterations < 1:
        raise SolverError(f"max_iterations must be >= 1, got {max_iterations}")
    if form not in ("full", "spin"):
        raise SolverError(f"moment form must be \"full\" or \"spin\", got {form!r}")
    started = time.perf_counter()
    fed = guess if guess is not None else MomentProfile.of_problem(problem, grid_step)
    changes: list[float] = []
    profiles: list[MomentProfile] = []
    for it in range(1, max_iterations + 1):
        current = fed.apply(problem)
        result = plan(current, epsilon)
        if result.solution.status == Status.FAILED:
            raise MomentConvergenceError(
                f"App. A recursion on {problem.name}: the plan of iteration {it} failed ({result.solution.message})",
                changes,
            )
        trace = trace_of_plan(current, result.solution, height)
        computed = trace.profile_over_s(current, grid_step, form)
        change = float(np.max(np.abs(computed.value - fed.value)))
        changes.append(change)
        profiles.append(fed)
        log.info("App. A iteration %d on %s: max moment change %.4g N m (peak %.3g N m)", it, problem.name,
                 change, float(np.max(np.abs(computed.value))))
        if not math.isfinite(change):
            raise MomentConvergenceError(f"App. A recursion on {problem.name}: non-finite moment at iteration {it}",
                                         changes)
        if change <= tolerance:
            return MomentIteration(current, result, fed, trace, changes, profiles, it, tolerance,
                                   time.perf_counter() - started)
        fed = MomentProfile(fed.s, fed.value + relaxation * (computed.value - fed.value))
    history = ", ".join(f"{c:.3g}" for c in changes)
    raise MomentConvergenceError(
        f"App. A recursion on {problem.name} did not converge in {max_iterations} iterations: the largest moment "
        f"change was still {changes[-1]:.4g} N m > {tolerance:g} N m (history: {history}); try a smaller relaxation",
        changes,
    )


def compile_loops() -> None:
    """Have the App. A recursion's inner loops compiled from now on: the phase-curve stepper (some
    10^4 steps a plan) and the placement of the body and its moment (some 2 x 10^4 points a
    trace). Compiled, they save some 60 and 30 ms an iteration on the shipped problems; loading
    them costs about half a second once a process (numba's import among it). One recursion
    (seven iterations) barely repays that, the apex-speed scan with moments (some forty more)
    does: the scan asks for them (:func:`apex_scan_of`, and :func:`walking_study` before its
    recursion where a scan follows); otherwise the budgets of
    :data:`optimizer.recursion.phase_curve.COMPILE_AFTER_STEPS` and
    :data:`optimizer.studies.segment_moments.COMPILE_AFTER_POINTS` decide. Both tiers give the
    same numbers (:mod:`optimizer.runtime.tiered`)."""
    expect_steps(COMPILE_AFTER_STEPS)
    placement_loops(COMPILE_AFTER_POINTS)


# --------------------------------------------------------------------------- comparing plans


def speed_along_path(solution: Solution) -> tuple[np.ndarray, np.ndarray]:
    """(s [m], CoM speed [m/s]) of a solution's samples, sorted by s, one speed per s (the first)."""
    smp = solution.samples
    speed = np.hypot(smp.xd, smp.zd)
    order = np.argsort(smp.s, kind="stable")
    s, first = np.unique(smp.s[order], return_index=True)
    return s, speed[order][first]


def velocity_change(reference: Solution, other: Solution, points: int = 2001) -> dict[str, Any]:
    """The CoM speed of ``other`` minus that of ``reference`` at the same places along the path.

    Compared at equal s (both motions are monotone in s), on ``points`` places over the
    range both cover: the thesis compared "at any given time-step", which mixes the
    speed change with the change of the motion's timing.

    Returns
    -------
    dict: ``s`` [m] (P,), ``difference`` [m/s] (P,), ``reference_speed`` [m/s] (P,),
    ``max_abs`` [m/s], ``max_relative`` [-] (|dv| / v), ``rms`` [m/s], ``s_at_max`` [m].
    """
    s_a, v_a = speed_along_path(reference)
    s_b, v_b = speed_along_path(other)
    lo, hi = max(s_a[0], s_b[0]), min(s_a[-1], s_b[-1])
    if not hi > lo:
        raise McsynthError("velocity_change: the two motions do not cover a common stretch of the path")
    grid = np.linspace(lo, hi, points)
    ref = np.interp(grid, s_a, v_a)
    diff = np.interp(grid, s_b, v_b) - ref
    k = int(np.argmax(np.abs(diff)))
    rel = np.abs(diff) / np.maximum(ref, 1e-9)
    return {"s": grid, "difference": diff, "reference_speed": ref, "max_abs": float(abs(diff[k])),
            "max_relative": float(rel.max()), "rms": float(np.sqrt(np.mean(diff**2))), "s_at_max": float(grid[k])}


@dataclass
class WalkingStudy:
    """With and without moments on a walking-type problem (App. A for walking, App. B for brachiation).

    Attributes
    ----------
    problem: the problem as given; point_mass: its point-mass plan.
    iteration: the App. A recursion (full moments); spin_only: the same with Eq. A.1 moments, or None.
    change: :func:`velocity_change` of the moment plan against the point-mass plan.
    spin_change: the same for the Eq. A.1 plan, or None.
    apex: the apex-speed study (:func:`apex_speed_study`), or None.
    height: [m] of the segment model.
    """

    problem: Problem
    point_mass: RecursionPlan
    iteration: MomentIteration
    spin_only: MomentIteration | None
    change: dict[str, Any]
    spin_change: dict[str, Any] | None
    apex: dict[str, Any] | None
    height: float

    def summary(self) -> dict[str, Any]:
        it = self.iteration
        tr = it.trace
        pm, wm = self.point_mass.solution, it.plan.solution

        def transitions(sol: Solution) -> list[dict[str, float]]:
            return [{"from": x.from_phase, "to": x.to_phase, "s": x.s, "speed": x.speed} for x in sol.transitions]

        out: dict[str, Any] = {
            "problem": self.problem.name, "study": "walking", "pose_rule": rule_kind(self.problem),
            "body": {"mass_kg": self.problem.body.mass, "height_m": self.height},
            "recursion": {"iterations": it.iterations, "final_change_Nm": it.final_change,
                          "tolerance_Nm": it.tolerance, "changes_Nm": it.changes, "converged": True,
                          "wall_time_s": it.wall_time_s},
            "moment": {"peak_abs_Nm": float(np.max(np.abs(tr.moment))), "rms_Nm": float(np.sqrt(np.mean(tr.moment**2))),
                       "spin_peak_abs_Nm": float(np.max(np.abs(tr.spin))),
                       "orbital_peak_abs_Nm": float(np.max(np.abs(tr.orbital)))},
            "velocity_change": {k: self.change[k] for k in ("max_abs", "max_relative", "rms", "s_at_max")},
            "point_mass": {"status": pm.status.value, "duration_s": pm.metrics.duration_s,
                           "transitions": transitions(pm)},
            "with_moments": {"status": wm.status.value, "duration_s": wm.metrics.duration_s,
                             "transitions": transitions(wm)},
            "pose": {"com_error_max_m": float(tr.com_error.max()),
                     "shortfall_max_m": {k: float(v.max()) for k, v in tr.shortfall.items()}},
        }
        if self.spin_only is not None and self.spin_change is not None:
            sp = self.spin_only
            out["spin_only"] = {
                "iterations": sp.iterations, "final_change_Nm": sp.final_change,
                "peak_abs_Nm": float(np.max(np.abs(sp.profile.value))),
                "velocity_change": {k: self.spin_change[k] for k in ("max_abs", "max_relative", "rms", "s_at_max")},
            }
        if self.apex is not None:
            out["apex_speeds"] = self.apex
        return out


def walking_study(problem: Problem, height: float = DEFAULT_HEIGHT, tolerance: float = 0.05,
                  max_iterations: int = 30, relaxation: float = 1.0, epsilon: float | None = None,
                  spin_only: bool = True, apex_scan: bool = False, pool: FigurePool | None = None,
                  ready: Callable[[WalkingStudy], object] | None = None,
                  queued: Callable[[], object] | None = None) -> WalkingStudy:
    """Plan a walking-type problem as a point mass and with moments by the App. A recursion; compare.

    ``spin_only`` also runs the recursion with Eq. A.1 moments (as the thesis computed
    them); ``apex_scan`` adds :func:`apex_speed_study`, whose scan with moments starts from
    the full recursion (its first trial, at the given apex speeds). With a ``pool``, the
    Eq. A.1 recursion and the point-mass scan (independent of the rest) run in its worker
    processes while this one plans the point mass, the full recursion and the scan with
    moments: the same computations, the same answers. ``ready`` is called with the study
    (its ``apex`` still None) once the recursions are done and before the apex-speed scan,
    which the figures do not show: the command draws them meanwhile. ``queued`` is called once
    the pool's work is asked for and before this process plans: the command asks the workers
    to import the figures' plotting stack next, behind the recursions.
    """
    recursion = (height, tolerance, max_iterations, relaxation, epsilon)
    spin_job = point_mass_scan = None
    if pool is not None:  # longest first: the first worker to be ready takes it
        if spin_only:
            spin_job = pool.run("Eq. A.1 recursion", iterate_moments, problem, height, None, tolerance,
                                max_iterations, relaxation, epsilon, GRID_STEP, "spin")
        if apex_scan:
            point_mass_scan = pool.run("apex scan (point_mass)", apex_scan_of, problem, "point_mass", *recursion)
    if queued is not None:
        queued()
    if apex_scan:  # the scan with moments follows this process's recursion: some fifty iterations in all
        compile_loops()
    point_mass = plan(without_moment(problem), epsilon)
    if point_mass.solution.status == Status.FAILED:
        log.warning("the point-mass plan of %s failed: %s", problem.name, point_mass.solution.message)
    iteration = iterate_moments(problem, height, None, tolerance, max_iterations, relaxation, epsilon)
    change = velocity_change(point_mass.solution, iteration.plan.solution) \
        if point_mass.solution.status != Status.FAILED else None
    spin = spin_change = None
    if spin_only:
        spin = spin_job.result() if spin_job is not None else \
            iterate_moments(problem, height, None, tolerance, max_iterations, relaxation, epsilon, form="spin")
        if point_mass.solution.status != Status.FAILED:
            spin_change = velocity_change(point_mass.solution, spin.plan.solution)
    if change is None:
        change = {"s": np.zeros(0), "difference": np.zeros(0), "reference_speed": np.zeros(0),
                  "max_abs": float("nan"), "max_relative": float("nan"), "rms": float("nan"), "s_at_max": None}
    study = WalkingStudy(problem, point_mass, iteration, spin, change, spin_change, None, height)
    if ready is not None:
        ready(study)
    if point_mass_scan is not None:  # the scan with moments starts from the full recursion, here
        with_moments = apex_scan_of(problem, "with_moments", *recursion, known=iteration)
        study.apex = _apex_summary(problem, {"point_mass": point_mass_scan.result(), "with_moments": with_moments})
    elif apex_scan:
        study.apex = apex_speed_study(problem, height=height, tolerance=tolerance, max_iterations=max_iterations,
                                      relaxation=relaxation, epsilon=epsilon, known=iteration)
    return study


# --------------------------------------------------------------------------- least apex speeds (App. B)


def _scaled_apexes(problem: Problem, scale: float) -> Problem:
    return problem.with_overrides({f"phases[{k}].apex.speed": scale * ph.apex.speed
                                   for k, ph in enumerate(problem.phases)})


def _lowest(ok: Callable[[float], bool], step: float, lo: float, hi: float, resolution: float
            ) -> tuple[float | None, float | None]:
    """(lowest scale found to work, highest found to fail) by a scan down from 1 then bisection."""
    good: float | None = None
    scale = 1.0
    while scale <= hi + 1e-12:  # the given speeds fail: go up until one works
        if ok(scale):
            good = scale
            break
        scale += step
    if good is None:
        return None, hi
    bad = None
    scale = good - step
    while scale >= lo - 1e-12:
        if not ok(scale):
            bad = scale
            break
        good = scale
        scale -= step
    if bad is None:
        return good, None
    while good - bad > resolution:
        mid = 0.5 * (good + bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good, bad


def apex_scan_of(problem: Problem, label: str, height: float = DEFAULT_HEIGHT, tolerance: float = 0.05,
                 max_iterations: int = 30, relaxation: float = 1.0, epsilon: float | None = None,
                 step: float = 0.05, lowest: float = 0.3, highest: float = 2.0, resolution: float = 0.005,
                 known: MomentIteration | None = None) -> tuple[float | None, float | None]:
    """One scan of :func:`apex_speed_study`: ``label`` "point_mass" or "with_moments";
    returns (lowest scale found to work, highest found to fail).

    ``known``: the App. A recursion of ``problem`` as given (scale 1, no seed) with the same
    settings, where it has been run already; the scan with moments takes it as its first
    trial instead of running it again (the same problem, so the same answer).
    """
    if label == "point_mass":
        point_mass = without_moment(problem)

        def ok(scale: float) -> bool:
            return plan(_scaled_apexes(point_mass, scale), epsilon).solution.status != Status.FAILED
    else:
        compile_loops()  # some forty App. A iterations
        seed: dict[str, MomentProfile | None] = {"profile": None}

        def ok(scale: float) -> bool:
            if scale == 1.0 and seed["profile"] is None and known is not None:
                seed["profile"] = known.profile
                return True
            try:
                it = iterate_moments(_scaled_apexes(problem, scale), height, seed["profile"], tolerance,
                                     max_iterations, relaxation, epsilon)
            except MomentConvergenceError as exc:
                log.info("apex scale %.4f with moments: %s", scale, exc)
                return False
            seed["profile"] = it.profile
            return True

    return _lowest(ok, step, lowest, highest, resolution)


def _apex_summary(problem: Problem, scans: dict[str, tuple[float | None, float | None]],
                  step: float = 0.05, resolution: float = 0.005) -> dict[str, Any]:
    base = [ph.apex.speed for ph in problem.phases]
    out: dict[str, Any] = {"apex_speeds_given": base, "step": step, "resolution": resolution}
    for label in ("point_mass", "with_moments"):
        good, bad = scans[label]
        out[label] = {"scale_min": good, "apex_speeds_min": None if good is None else [good * v for v in base],
                      "fails_at_scale": bad}
    a, b = out["point_mass"]["scale_min"], out["with_moments"]["scale_min"]
    out["needs_larger_without_moments"] = None if a is None or b is None else bool(a > b + resolution)
    return out


def apex_speed_study(problem: Problem, height: float = DEFAULT_HEIGHT, step: float = 0.05, lowest: float = 0.3,
                     highest: float = 2.0, resolution: float = 0.005, tolerance: float = 0.05,
                     max_iterations: int = 30, relaxation: float = 1.0, epsilon: float | None = None,
                     known: MomentIteration | None = None) -> dict[str, Any]:
    """The least apex speeds that still give a plan, as a point mass and with moments (App. B).

    Every apex speed of the file is multiplied by one scale; a scale "works" where the
    planner finds every transition (the phase curves cross; App. B's failure is a gap
    between them). The scale is scanned down from 1 in ``step`` and refined by bisection to
    ``resolution``. With moments each trial runs the App. A recursion, seeded with the
    profile of the last scale that worked (continuation): a trial whose seeded plan fails
    counts as failing. ``known``: the recursion at the given speeds, if run already
    (:func:`apex_scan_of`).

    Returns
    -------
    dict with, for ``point_mass`` and ``with_moments``: ``scale_min``, ``apex_speeds_min``
    [m/s], ``fails_at_scale`` (the highest failing scale found, None if none down to
    ``lowest``); and ``needs_larger_without_moments`` (point-mass scale_min > with-moments one).
    """
    scans = {label: apex_scan_of(problem, label, height, tolerance, max_iterations, relaxation, epsilon,
                                 step, lowest, highest, resolution, known if label == "with_moments" else None)
             for label in ("point_mass", "with_moments")}
    return _apex_summary(problem, scans, step, resolution)


# --------------------------------------------------------------------------- command line


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    return value
