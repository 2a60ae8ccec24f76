"""Moments about the CoM: the recursion of thesis appendix A and the studies of App. A-C.

A planner needs the moment m_y about the CoM before it can plan, and the moment
needs the plan (the segment motion follows the CoM motion). App. A breaks the
circle by iterating:

1. plan with a guessed moment profile (zero, or the problem's own ``[moment]``);
2. derive the segment motion from the planned CoM motion and the contacts by a pose
   rule (:class:`models.poses.StanceRule` for walking, :class:`HangingRule` for
   brachiation);
3. recompute the moment from the segments (the full form of SPEC section 10.7);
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
moments (the velocity change), the least apex speeds that still give a plan with and
without moments (App. B), and constant-tension reaction forces with and without moments
on a prescribed two-hand swing (App. C). ``mcsynth moments PROBLEM`` runs the study
that fits the problem and writes its figures and a JSON summary.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from models.body import SegmentChain
from models.contacts import GRASP, Contact
from models.errors import McsynthError, MomentConvergenceError, ProblemError, SolverError
from models.moment import moment_about_com, needs_time
from models.multicontact import planar_reaction_forces
from models.poses import HangingRule, StanceRule
from optimizer.figures.drawing import FigurePool
from optimizer.figures.poses import (
    DEFAULT_HEIGHT,
    DIFFERENCE_STEP,
    MotionStates,
    _wrap,
    attitude_of,
    make_rule,
    plan_states,
    rule_kind,
)
from optimizer.recursion.plan import RecursionPlan, plan, planner_kind
from optimizer.solution import Solution, Status
from problems import Moment, Problem, problem_from_dict

if TYPE_CHECKING:
    from optimizer.figures.drawing import FigurePool

log = logging.getLogger(__name__)

#: [m] spacing of the s grid on which a moment profile is tabulated for the planner
GRID_STEP = 0.005


# --------------------------------------------------------------------------- problems with and without moments


def without_moment(problem: Problem) -> Problem:
    """The same problem as a point mass (its ``[moment]`` table removed)."""
    raw = copy.deepcopy(problem.raw)
    raw.pop("moment", None)
    return problem_from_dict(raw, problem.source)


@dataclass(frozen=True)
class MomentProfile:
    """A moment profile m_y(s) [N m] tabulated on a uniform grid of s [m] (N,)."""

    s: np.ndarray
    value: np.ndarray

    def __post_init__(self) -> None:
        if self.s.shape != self.value.shape or self.s.ndim != 1 or len(self.s) < 2:
            raise McsynthError("MomentProfile: s and value must be two arrays (N,) of one length N >= 2")
        bad = ~np.isfinite(self.value)
        if bad.any():
            k = int(np.argmax(bad))
            raise McsynthError(f"MomentProfile: non-finite moment at s = {self.s[k]:.4f} (knot {k})")

    @classmethod
    def zeros(cls, problem: Problem, step: float = GRID_STEP) -> MomentProfile:
        grid = _grid(problem, step)
        return cls(grid, np.zeros_like(grid))

    @classmethod
    def of_problem(cls, problem: Problem, step: float = GRID_STEP) -> MomentProfile:
        """The problem's own ``[moment]`` on the grid (zeros without one); a table over t is refused."""
        grid = _grid(problem, step)
        if needs_time(problem.moment):
            raise SolverError("moment.over = \"t\" cannot seed the App. A recursion of the baseline planner, "
                              "which takes moments over s; give the guess over s")
        return cls(grid, moment_about_com(problem.moment, grid, clip=True))

    def table(self) -> dict[str, Any]:
        """The ``[moment]`` table of PROBLEM_FORMAT.md holding this profile."""
        return {"kind": "table", "over": "s", "at": [float(v) for v in self.s],
                "value": [float(v) for v in self.value]}

    def apply(self, problem: Problem) -> Problem:
        """The problem with this profile as its ``[moment]``.

        Where the profile is a table the builder would take as it is (a walking-type problem,
        knots strictly increasing over the whole path, the values finite: the profiles the
        App. A recursion makes on :func:`_grid`), the frozen problem is copied with the new
        :class:`problems.Moment` (the same knots and values, so the same spline) instead of
        validating the whole document again (:meth:`Problem.with_overrides`, some 5 ms, once
        an iteration); any other profile goes through the builder and its rules.
        """
        table = self.table()
        s_max = float(problem.path.s_max)
        if (problem.motion is None and self.s[0] <= 0.0 and self.s[-1] >= s_max
                and bool(np.all(np.diff(self.s) > 0))):
            moment = Moment("table", "s", tuple(table["at"]), tuple(table["value"]))
            return dataclasses.replace(problem, moment=moment, raw={**problem.raw, "moment": table})
        return problem.with_overrides({"moment": table})


def _grid(problem: Problem, step: float) -> np.ndarray:
    s_max = float(problem.path.s_max)
    n = max(int(math.ceil(s_max / step)), 2) + 1
    return np.linspace(0.0, s_max, n)


# --------------------------------------------------------------------------- pose rules: optimizer/figures/poses.py


# --------------------------------------------------------------------------- moments of a motion


def motion_states(problem: Problem, epsilon: float | None = None) -> MotionStates:
    """The prescribed motion sampled every epsilon [s] (as the prescribed planner samples it)."""
    motion = problem.motion
    if motion is None:
        raise ProblemError("motion", "is required for a prescribed-motion study")
    eps = epsilon or problem.baseline.epsilon
    n = max(int(round(motion.duration / eps)), 2) + 1
    t = np.linspace(motion.t_start, motion.t_stop, n)
    s, sdot, sddot = motion.s_of_t(t)
    phase = np.zeros(n, int)
    for k, ph in enumerate(problem.phases[:-1]):
        phase[t > ph.t_end] = k + 1
    return MotionStates(t, s, sdot, sddot, phase)


@dataclass
class MomentTrace:
    """The segment motion and the moment it makes, at the samples of a motion.

    Attributes
    ----------
    states: the motion (t, s, s_dot, s_ddot, phase).
    theta, theta_dot, theta_ddot: [rad], [rad/s], [rad/s^2], (N, S), segment angles.
    moment: [N m], (N,), m_y in the full form of SPEC 10.7.
    spin: [N m], (N,), its Eq. A.1 part, sum J_i theta''_i; orbital = moment - spin.
    angular_momentum: [kg m^2/s], (N,), about the CoM.
    com_error: [m], (N,), |segment-model CoM - planned CoM|.
    shortfall: limb -> [m], (N,), how far the limb misses its foothold or hold.
    names: the segments' names.
    """

    states: MotionStates
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    moment: np.ndarray
    spin: np.ndarray
    angular_momentum: np.ndarray
    com_error: np.ndarray
    shortfall: dict[str, np.ndarray]
    names: tuple[str, ...]

    @property
    def orbital(self) -> np.ndarray:
        return self.moment - self.spin

    def of_form(self, form: str) -> np.ndarray:
        """[N m], (N,): the full moment (``"full"``) or its Eq. A.1 part (``"spin"``)."""
        if form == "full":
            return self.moment
        if form == "spin":
            return self.spin
        raise SolverError(f"moment form must be \"full\" or \"spin\", got {form!r}")

    def profile_over_s(self, problem: Problem, step: float = GRID_STEP, form: str = "full") -> MomentProfile:
        """The moment on the uniform s grid, as averages over each knot's cell.

        The samples, in s order, are read as a piecewise-linear function that may jump
        where two samples share an s (a phase change); each knot gets its mean over
        [s_j - step/2, s_j + step/2] (ends held beyond the samples). A jump thus becomes a
        one-cell ramp whose knot values move continuously with the jump's place, which keeps
        the App. A map continuous (a plain interpolation flips a knot's value when a switch
        moves past a sample, and the recursion can then cycle).

        ``form``: ``"full"`` (SPEC 10.7) or ``"spin"`` (the thesis's Eq. A.1, spin terms only).
        """
        return MomentProfile(*cell_averages(self.states.s, self.of_form(form), _grid(problem, step)))


def cell_averages(s: np.ndarray, value: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Means of a sampled function over the cells of a uniform grid (N,) -> (grid, means).

    ``s`` (M,) need not be sorted; samples sharing an s are a jump (kept in the order given).
    The function is linear between samples and constant beyond the first and last.
    """
    order = np.argsort(s, kind="stable")
    xs, ys = np.asarray(s, float)[order], np.asarray(value, float)[order]
    widths = np.diff(xs)
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (ys[1:] + ys[:-1]) * widths)])

    def integral(x: np.ndarray) -> np.ndarray:
        # the last sample at or before x; its right neighbour lies strictly after x
        i = np.searchsorted(xs, x, side="right") - 1
        below, above = i < 0, i >= len(xs) - 1
        ic = np.clip(i, 0, len(xs) - 2)
        w = np.where(widths[ic] > 0, widths[ic], 1.0)
        dx = x - xs[ic]
        inside = cumulative[ic] + ys[ic] * dx + 0.5 * (ys[ic + 1] - ys[ic]) * dx * dx / w
        return np.where(below, (x - xs[0]) * ys[0],
                        np.where(above, cumulative[-1] + (x - xs[-1]) * ys[-1], inside))

    if len(xs) < 2:
        return grid, np.full_like(grid, ys[0] if len(ys) else 0.0)
    half = 0.5 * (grid[1] - grid[0])
    a, b = grid - half, grid + half
    return grid, (integral(b) - integral(a)) / (b - a)


def _breaks(problem: Problem) -> np.ndarray:
    return np.unique(np.concatenate([[0.0, float(problem.path.s_max)], problem.path.breakpoints()]))


def _stencils(problem: Problem, s: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets (N, 3) in s of each sample's difference stencil, its kind (0 central, 1 forward,
    2 backward) and the index (N,) of the sample itself among the three."""
    breaks = _breaks(problem)
    # the smooth piece [lo, hi) holding each sample; a sample on a break belongs to the piece after it
    j = np.clip(np.searchsorted(breaks, s, side="right") - 1, 0, len(breaks) - 2)
    lo, hi = breaks[j], breaks[j + 1]
    central = (s - h >= lo) & (s + h <= hi)
    forward = ~central & (s + 2 * h <= hi)
    kind = np.where(central, 0, np.where(forward, 1, 2))
    table = np.array([[-h, 0.0, h], [0.0, h, 2 * h], [-2 * h, -h, 0.0]])
    return table[kind], kind, np.array([1, 0, 2])[kind]


def _derivatives(f: np.ndarray, kind: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives from values f (N, 3, ...) on the stencils of :func:`_stencils`."""
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    shape = (-1,) + (1,) * (a.ndim - 1)
    k = kind.reshape(shape)
    first = np.where(k == 0, (c - a) / (2 * h), np.where(k == 1, (-3 * a + 4 * b - c) / (2 * h),
                                                          (a - 4 * b + 3 * c) / (2 * h)))
    return first, (a - 2 * b + c) / (h * h)


def moment_trace(problem: Problem, states: MotionStates, rule: StanceRule | HangingRule,
                 step: float = DIFFERENCE_STEP) -> MomentTrace:
    """Segment angles, their rates and the moment m_y at every sample of a motion.

    The pose rule gives the angles as a function of s (and, for the hanging rule, of the
    body attitude b, whose motion comes from :func:`attitude_of`). Their derivatives
    theta_s, theta_ss (and theta_b, theta_bb, theta_sb) are differences of the rule, central
    where the stencil stays inside one smooth piece of the path and one-sided next to a
    break; then theta' = theta_s s_dot + theta_b b' and
    theta'' = theta_s s_ddot + theta_ss s_dot^2 + 2 theta_sb s_dot b' + theta_bb b'^2 + theta_b b''.
    """
    chain = rule.chain
    n, S = len(states.s), len(chain)
    theta = np.empty((n, S))
    theta_dot = np.empty((n, S))
    theta_ddot = np.empty((n, S))
    com_error = np.empty(n)
    shortfall: dict[str, np.ndarray] = {}
    h = step
    if rule.uses_attitude:
        att, att_rate, att_acc = attitude_of(rule, states)
        hb = step
        att_offsets = np.array([-hb, 0.0, hb])
    else:
        att = att_rate = att_acc = np.zeros(n)
        hb = 1.0
        att_offsets = np.array([0.0])
    for k in np.unique(states.phase):
        idx = np.nonzero(states.phase == k)[0]
        s = states.s[idx]
        m = len(s)
        offsets, kind, base = _stencils(problem, s, h)
        pts = (s[:, None] + offsets)[:, :, None] * np.ones(len(att_offsets))  # (m, 3, B)
        bodies = att[idx][:, None, None] + att_offsets[None, None, :] + 0 * pts
        pose = rule.pose(pts.reshape(-1), int(k), bodies.reshape(-1) if rule.uses_attitude else None)
        f = pose.theta.reshape(m, 3, len(att_offsets), S)
        rows = np.arange(m)
        jb = len(att_offsets) // 2
        f0 = f[rows, base, jb]
        f = _wrap(f - f0[:, None, None, :])  # differences relative to the sample: no 2 pi jumps
        ds, dss = _derivatives(f[:, :, jb], kind, h)
        sd, sdd = states.sdot[idx, None], states.sddot[idx, None]
        td = ds * sd
        tdd = ds * sdd + dss * sd * sd
        if rule.uses_attitude:
            fb_lo, fb_hi = f[rows, base, 0], f[rows, base, 2]
            db = (fb_hi - fb_lo) / (2 * hb)
            dbb = (fb_hi + fb_lo) / (hb * hb)  # f[.., jb] is zero after the shift
            dsb, _ = _derivatives((f[:, :, 2] - f[:, :, 0]) / (2 * hb), kind, h)
            br, ba = att_rate[idx, None], att_acc[idx, None]
            td = td + db * br
            tdd = tdd + 2 * dsb * sd * br + dbb * br * br + db * ba
        theta[idx] = f0
        theta_dot[idx] = td
        theta_ddot[idx] = tdd
        com_error[idx] = pose.com_error.reshape(m, 3, len(att_offsets))[rows, base, jb]
        for name, gap in pose.shortfall.items():
            shortfall.setdefault(name, np.zeros(n))[idx] = gap.reshape(m, 3, len(att_offsets))[rows, base, jb]
    spin, orbital, momentum = chain.moment_terms(theta, theta_dot, theta_ddot)
    moment = spin + orbital
    bad = ~np.isfinite(moment)
    if bad.any():
        i = int(np.argmax(bad))
        raise McsynthError(f"moment_trace: non-finite moment at sample {i} (s = {states.s[i]:.4f}, "
                           f"phase {int(states.phase[i])})")
    return MomentTrace(states, theta, theta_dot, theta_ddot, moment, spin,
                       momentum, com_error, shortfall, chain.names)


def trace_of_plan(problem: Problem, solution: Solution, height: float = DEFAULT_HEIGHT) -> MomentTrace:
    """The segment motion and moment of a planned (or prescribed) motion's samples."""
    states = plan_states(problem, solution)
    rule = make_rule(problem, states.phase_spans(len(problem.phases)), height)
    return moment_trace(problem, states, rule)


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
    form: ``"full"`` (SPEC 10.7, the default) or ``"spin"`` (Eq. A.1 as the thesis used it).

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
                  ready: Callable[[WalkingStudy], object] | None = None) -> WalkingStudy:
    """Plan a walking-type problem as a point mass and with moments by the App. A recursion; compare.

    ``spin_only`` also runs the recursion with Eq. A.1 moments (as the thesis computed
    them); ``apex_scan`` adds :func:`apex_speed_study`, whose scan with moments starts from
    the full recursion (its first trial, at the given apex speeds). With a ``pool``, the
    Eq. A.1 recursion and the point-mass scan (independent of the rest) run in its worker
    processes while this one plans the point mass, the full recursion and the scan with
    moments: the same computations, the same answers. ``ready`` is called with the study
    (its ``apex`` still None) once the recursions are done and before the apex-speed scan,
    which the figures do not show: the command draws them meanwhile.
    """
    recursion = (height, tolerance, max_iterations, relaxation, epsilon)
    spin_job = point_mass_scan = None
    if pool is not None:  # longest first: the first worker to be ready takes it
        if spin_only:
            spin_job = pool.run("Eq. A.1 recursion", iterate_moments, problem, height, None, tolerance,
                                max_iterations, relaxation, epsilon, GRID_STEP, "spin")
        if apex_scan:
            point_mass_scan = pool.run("apex scan (point_mass)", apex_scan_of, problem, "point_mass", *recursion)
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


# --------------------------------------------------------------------------- constant tensions (App. C)


@dataclass
class TensionStudy:
    """Reaction forces of a prescribed two-contact motion at constant tensions, with and without moments.

    Attributes
    ----------
    problem: the problem; states: the motion's samples.
    com, acceleration: [m], [m/s^2], (N, 2), CoM position and acceleration.
    moment: [N m], (N,), the moment used "with moments"; moment_source: "problem" or "segments".
    segment_trace: the segment model's moment of the motion (a cross-check), or None.
    tensions: [N], the constant tensions tried.
    forces: "with"/"without" -> tension -> contact name -> [N], (N, 2).
    violations: "with"/"without" -> tension -> None (feasible) or the first violation, one sentence.
    external_work: "with"/"without" -> tension -> [J], sum over contacts of the integral of f_x dx.
    constant_range: "with"/"without" -> [N] (lo, hi), the constant tensions feasible throughout
        (from the prescribed baseline); lo > hi where none is.
    """

    problem: Problem
    states: MotionStates
    com: np.ndarray
    acceleration: np.ndarray
    moment: np.ndarray
    moment_source: str
    segment_trace: MomentTrace | None
    tensions: list[float]
    forces: dict[str, dict[float, dict[str, np.ndarray]]]
    violations: dict[str, dict[float, str | None]]
    external_work: dict[str, dict[float, float]]
    constant_range: dict[str, tuple[float, float]]
    height: float

    def summary(self) -> dict[str, Any]:
        names = list(self.forces["with"][self.tensions[0]])
        rows = []
        for T in self.tensions:
            row: dict[str, Any] = {"tension_N": T}
            for label in ("with", "without"):
                f = self.forces[label][T]
                row[label] = {
                    "feasible": self.violations[label][T] is None,
                    "first_violation": self.violations[label][T],
                    "external_work_J": self.external_work[label][T],
                    "forces_N": {n: {"x_min": float(f[n][:, 0].min()), "x_max": float(f[n][:, 0].max()),
                                     "z_min": float(f[n][:, 1].min()), "z_max": float(f[n][:, 1].max())}
                                 for n in names},
                }
            diff = {n: float(np.max(np.abs(self.forces["with"][T][n] - self.forces["without"][T][n])))
                    for n in names}
            row["largest_force_change_N"] = diff
            rows.append(row)
        out: dict[str, Any] = {
            "problem": self.problem.name, "study": "constant_tension", "moment_source": self.moment_source,
            "moment_peak_abs_Nm": float(np.max(np.abs(self.moment))),
            "constant_tension_range_N": {k: list(v) for k, v in self.constant_range.items()},
            "tensions": rows,
            "x_work_from_kinematics_J": _x_work_closed_form(self),
        }
        if self.segment_trace is not None:
            tr = self.segment_trace
            out["segment_model"] = {"height_m": self.height, "peak_abs_Nm": float(np.max(np.abs(tr.moment))),
                                    "spin_peak_abs_Nm": float(np.max(np.abs(tr.spin))),
                                    "shortfall_max_m": {k: float(v.max()) for k, v in tr.shortfall.items()}}
        return out


def _x_work_closed_form(study: TensionStudy) -> float:
    """[J] the integral of M x'' dx = M [x'^2 / 2] from the motion's ends (independent of m_y)."""
    st = study.states
    _, dp, _ = study.problem.path.evaluate(st.s[[0, -1]])
    xd = dp[:, 0] * st.sdot[[0, -1]]
    return float(0.5 * study.problem.body.mass * (xd[1] ** 2 - xd[0] ** 2))


def _first_violation(problem: Problem, states: MotionStates, com: np.ndarray, forces: dict[str, np.ndarray]
                     ) -> str | None:
    tol = 1e-6 * problem.body.mass * problem.body.gravity
    first: tuple[int, str] | None = None
    for k in range(len(problem.phases)):
        idx = np.nonzero(states.phase == k)[0]
        for c in problem.phase_contacts(k):
            margins = c.margins(forces[c.name][idx])
            bad = np.nonzero(margins.min(axis=1) < -tol)[0]
            if len(bad):
                i = int(idx[bad[0]])
                r = int(np.argmin(margins[bad[0]]))
                text = (f"{c.row_names[r]} of {c.name} at t = {states.t[i]:.3f} s (s = {states.s[i]:.4f}), "
                        f"short by {-margins[bad[0], r]:.1f} N")
                if first is None or i < first[0]:
                    first = (i, text)
            reach = c.reach_margin(com[idx])
            bad = np.nonzero(reach < -1e-9)[0]
            if len(bad):
                i = int(idx[bad[0]])
                text = f"reach of {c.name} exceeded at t = {states.t[i]:.3f} s by {-reach[bad[0]]:.3f} m"
                if first is None or i < first[0]:
                    first = (i, text)
    return None if first is None else first[1]


def constant_tension_forces(problem: Problem, states: MotionStates, moment: np.ndarray, tension: float
                            ) -> dict[str, np.ndarray]:
    """Reaction forces [N], (N, 2) per contact, of a prescribed motion at one constant tension [N].

    The planar Multi-Contact balance of SPEC section 6 (thesis Eq. 4.14) in every
    two-contact phase; contacts not active in a sample carry zero.
    """
    path, mass, g = problem.path, problem.body.mass, problem.body.gravity
    p, dp, ddp = path.evaluate(states.s)
    acc = dp * states.sddot[:, None] + ddp * (states.sdot**2)[:, None]
    forces = {n: np.zeros((len(states.s), 2)) for n in problem.contacts}
    for k in range(len(problem.phases)):
        contacts = problem.phase_contacts(k)
        if len(contacts) != 2:
            raise SolverError(f"phase {problem.phases[k].name} has {len(contacts)} contact(s): a constant-tension "
                              "study needs two in every phase")
        idx = np.nonzero(states.phase == k)[0]
        f1, f2 = planar_reaction_forces(contacts[0], contacts[1], p[idx], mass, g, acc[idx], moment[idx], tension)
        forces[contacts[0].name][idx] = f1
        forces[contacts[1].name][idx] = f2
    return forces


def _segment_moment_problem(problem: Problem, states: MotionStates, moment: np.ndarray, knots: int = 201) -> Problem:
    """The problem with a moment table over t sampled from ``moment`` (N,) at the states' times."""
    t = np.linspace(states.t[0], states.t[-1], knots)
    value = np.interp(t, states.t, moment)
    raw = copy.deepcopy(problem.raw)
    raw["moment"] = {"kind": "table", "over": "t", "at": [float(v) for v in t], "value": [float(v) for v in value]}
    return problem_from_dict(raw, problem.source)


def tension_study(problem: Problem, tensions: Sequence[float] = (-100.0, -250.0, -400.0),
                  moment_source: str | None = None, height: float = DEFAULT_HEIGHT,
                  epsilon: float | None = None) -> TensionStudy:
    """App. C: reaction forces of a prescribed two-contact motion at constant tensions, with and without moments.

    Parameters
    ----------
    problem: a problem with a ``[motion]`` and two contacts in every phase.
    tensions: [N], constant tensions f_t = e12 . (f1 - f2) (negative: hands pulling together).
    moment_source: ``"problem"`` (the file's ``[moment]``) or ``"segments"`` (the hanging pose
        rule on the prescribed motion: one pass, the motion being fixed); default the file's
        where it has one.
    height: [m] of the segment model.
    epsilon: [s] sampling of the motion (default the problem's ``[baseline]``).

    The summed x-forces are M x'' whatever the moment (force balance), so their integral
    over x, the thesis's "external work", is the same with and without moments: kept in
    the summary as a balance check, and compared with M [x'^2/2] from the kinematics.
    """
    if problem.motion is None:
        raise SolverError(f"{problem.name} has no [motion]: the constant-tension study needs a prescribed motion")
    source = moment_source or ("problem" if problem.moment is not None else "segments")
    if source not in ("problem", "segments"):
        raise SolverError(f"moment_source must be \"problem\" or \"segments\", got {source!r}")
    if not tensions:
        raise SolverError("tension_study needs at least one tension")
    states = motion_states(problem, epsilon)
    point_mass = without_moment(problem)
    trace, no_rule = None, None
    try:
        rule = make_rule(point_mass, states.phase_spans(len(problem.phases)), height)
        trace = moment_trace(point_mass, states, rule)
    except SolverError as exc:
        if source == "segments":
            if moment_source is None:  # the default, for want of a [moment]
                raise SolverError(f"{problem.name} has no [moment] to study, and the segment model cannot give "
                                  f"one: {exc}; add a [moment] table (docs/PROBLEM_FORMAT.md)") from None
            raise
        no_rule = exc
    if source == "problem":
        if problem.moment is None:
            # suggest the segment model only where it has a pose rule for these contacts
            raise SolverError(f"{problem.name} has no [moment]: " + (
                "use --moment-source segments (the segment model's moments)" if trace is not None
                else f"add a [moment] table (docs/PROBLEM_FORMAT.md); the segment model cannot give one: {no_rule}"))
        moment = moment_about_com(problem.moment, states.s, states.t)
        with_problem = problem
    else:
        moment = trace.moment
        with_problem = _segment_moment_problem(problem, states, moment)
    p, dp, ddp = problem.path.evaluate(states.s)
    acc = dp * states.sddot[:, None] + ddp * (states.sdot**2)[:, None]
    zero = np.zeros(len(states.t))
    forces: dict[str, dict[float, dict[str, np.ndarray]]] = {"with": {}, "without": {}}
    violations: dict[str, dict[float, str | None]] = {"with": {}, "without": {}}
    work: dict[str, dict[float, float]] = {"with": {}, "without": {}}
    for T in (float(v) for v in tensions):
        for label, mom in (("with", moment), ("without", zero)):
            f = constant_tension_forces(problem, states, mom, T)
            forces[label][T] = f
            violations[label][T] = _first_violation(problem, states, p, f)
            fx = sum(v[:, 0] for v in f.values())
            work[label][T] = float(np.sum(0.5 * (fx[1:] + fx[:-1]) * np.diff(p[:, 0])))
    ranges = {}
    for label, prob in (("with", with_problem), ("without", point_mass)):
        sol = plan(prob, epsilon).solution
        ranges[label] = tuple(sol.extra.get("baseline", {}).get("constant_tension_range_N", (math.nan, math.nan)))
    return TensionStudy(problem, states, p, acc, moment, source, trace, [float(v) for v in tensions], forces,
                        violations, work, ranges, height)


# --------------------------------------------------------------------------- figures


def _plt():
    import matplotlib  # matplotlib costs half a second to import: only a figure needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (7.0, 4.5), suptitle: bool = False,
            **kwargs):
    """A figure of ``rows`` x ``cols`` axes with margins fixed in inches (room for the tick
    labels, the axis labels, a title and a ``suptitle``): drawn once, where ``tight_layout``
    drew every text twice to measure it (a third of a figure's time)."""
    plt = _plt()
    width, height = size
    left, right, bottom, top = 0.9, 0.25, 0.55, 0.45 + (0.4 if suptitle else 0.0)
    gap_x, gap_y = 1.0, (0.45 if kwargs.get("sharex") else 0.85)
    axes_w = (width - left - right - gap_x * (cols - 1)) / cols
    axes_h = (height - bottom - top - gap_y * (rows - 1)) / rows
    fig, axes = plt.subplots(rows, cols, figsize=size, **kwargs)
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
                        wspace=gap_x / axes_w, hspace=gap_y / axes_h)
    return fig, axes


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=110)
    _plt().close(fig)


def _draw_contacts(ax, problem: Problem) -> None:
    for name, c in problem.contacts.items():
        ax.plot(*c.position, "ks", ms=5)
        ax.annotate(name, c.position, textcoords="offset points", xytext=(4, -10), fontsize=7)


def _draw_poses(ax, trace: MomentTrace, rule_chain: SegmentChain, count: int, problem: Problem) -> None:
    """Stick figures of the segment model at ``count`` instants, placed on the planned CoM."""
    from matplotlib.collections import LineCollection  # matplotlib: imported by the figures only

    st = trace.states
    picks = np.unique(np.linspace(0, len(st.t) - 1, count).round().astype(int))
    p = problem.path.position(np.clip(st.s[picks], 0, problem.path.s_max)).reshape(-1, 2)
    theta = trace.theta[picks]
    starts, ends = rule_chain.joint_points(theta, p - rule_chain.com_offset(theta))  # (P, S, 2) each
    colours = _plt().cm.viridis(np.arange(len(picks)) / max(len(picks) - 1, 1))
    segments = np.stack([starts, ends], axis=2).reshape(-1, 2, 2)  # one line per segment and pose
    ax.add_collection(LineCollection(segments, colors=np.repeat(colours, len(rule_chain), axis=0), linewidths=1.2,
                                     alpha=0.8))
    ax.scatter(p[:, 0], p[:, 1], c=colours, s=9, zorder=3)
    ax.autoscale_view()


WALKING_FIGURES = ("moments_overview.png", "state_space.png", "velocity_difference.png", "moment_profile.png",
                   "poses.png", "convergence.png")


def walking_figures(study: WalkingStudy) -> dict[str, Callable[[Path], None]]:
    """Figure writers of a walking study (the thesis's Figs. A.1 and B.2, and diagnostics),
    named as :data:`WALKING_FIGURES`."""
    problem, it = study.problem, study.iteration
    pm, wm = study.point_mass.solution, it.plan.solution
    tr = it.trace
    chain = make_rule(problem, tr.states.phase_spans(len(problem.phases)), study.height).chain

    def state_space(ax) -> None:
        for sol, label, style, colour in ((pm, "point mass", "--", "C0"), (wm, "with moments (App. A)", "-", "C3")):
            s, v = speed_along_path(sol)
            x = problem.path.position(np.clip(s, 0, problem.path.s_max))[:, 0]
            ax.plot(x, v, style, color=colour, label=label)
            if sol.transitions:
                at = problem.path.position(np.array([trn.s for trn in sol.transitions])).reshape(-1, 2)
                ax.plot(at[:, 0], [trn.speed for trn in sol.transitions], "o", mfc="none", mec="k", ms=6)
        if study.spin_only is not None:
            s, v = speed_along_path(study.spin_only.plan.solution)
            ax.plot(problem.path.position(np.clip(s, 0, problem.path.s_max))[:, 0], v, ":", color="C6",
                    label="with Eq. A.1 moments (spin only)")
        ax.set_xlabel("CoM x [m]")
        ax.set_ylabel("CoM speed [m/s]")
        ax.set_title("state space (o: transitions)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    def moment_panel(ax) -> None:
        ax.plot(tr.states.t, tr.moment, label="m_y, full form (orbital terms kept)")
        ax.plot(tr.states.t, tr.spin, "--", label="spin part only (Eq. A.1)")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("moment about the CoM m_y [N m]")
        ax.set_title("moment of the converged plan")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    def difference_panel(ax) -> None:
        ch = study.change
        x = problem.path.position(np.clip(ch["s"], 0, problem.path.s_max))[:, 0] if len(ch["s"]) else ch["s"]
        ax.plot(x, ch["difference"], label="with moments - point mass")
        if study.spin_change is not None:
            xs = problem.path.position(np.clip(study.spin_change["s"], 0, problem.path.s_max))[:, 0]
            ax.plot(xs, study.spin_change["difference"], ":", label="Eq. A.1 moments - point mass")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_xlabel("CoM x [m]")
        ax.set_ylabel("speed difference [m/s]")
        ax.set_title(f"velocity change: max {ch['max_abs']:.3f} m/s ({100 * ch['max_relative']:.1f} %)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    def path_panel(ax) -> None:
        pts = problem.path.sample(400)
        ax.plot(pts[:, 0], pts[:, 1], color="0.6", lw=1, label="CoM path")
        _draw_contacts(ax, problem)
        _draw_poses(ax, tr, chain, 12, problem)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.set_title("path, contacts and segment poses")
        ax.grid(alpha=0.3)

    def overview(path: Path) -> None:
        fig, axes = _figure(2, 2, (11, 8), suptitle=True)
        path_panel(axes[0, 0])
        moment_panel(axes[0, 1])
        state_space(axes[1, 0])
        difference_panel(axes[1, 1])
        fig.suptitle(f"{problem.name}: effect of the moments about the CoM")
        _save(fig, path)

    def single(panel: Callable, size=(7, 4.5)) -> Callable[[Path], None]:
        def write(path: Path) -> None:
            fig, ax = _figure(size=size)
            panel(ax)
            ax.set_title(f"{problem.name}: {ax.get_title()}")
            _save(fig, path)
        return write

    def convergence(path: Path) -> None:
        fig, ax = _figure(size=(6, 4))
        ax.semilogy(range(1, len(it.changes) + 1), it.changes, "o-", label="full form")
        if study.spin_only is not None:
            ax.semilogy(range(1, len(study.spin_only.changes) + 1), study.spin_only.changes, "s--",
                        label="Eq. A.1 (spin only)")
        ax.axhline(it.tolerance, color="tab:red", lw=0.8, ls=":", label="tolerance")
        ax.set_xlabel("App. A iteration")
        ax.set_ylabel("max |m computed - m fed| [N m]")
        ax.set_title(f"{problem.name}: convergence of the App. A recursion")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        _save(fig, path)

    return {
        "moments_overview.png": overview,
        "state_space.png": single(state_space),
        "velocity_difference.png": single(difference_panel),
        "moment_profile.png": single(moment_panel),
        "poses.png": single(path_panel, (8, 6)),
        "convergence.png": convergence,
    }


def draw_walking_figure(study: WalkingStudy, name: str, path: str) -> str:
    """Draw one figure of :func:`walking_figures` (in a figure worker); returns its name."""
    walking_figures(study)[name](Path(path))
    return name


def tension_figures(study: TensionStudy, reference: float | None = None) -> dict[str, Callable[[Path], None]]:
    """Figure writers of a constant-tension study (the thesis's Figs. C.2 and C.3)."""
    problem = study.problem
    names = [c.name for c in problem.phase_contacts(0)]
    t = study.states.t
    ref = reference if reference is not None else study.tensions[len(study.tensions) // 2]
    if ref not in study.forces["with"]:
        ref = study.tensions[0]

    def limits(ax, contact: Contact, axis: int) -> None:
        if contact.kind != GRASP:
            return
        # the box is in the contact frame; draw it where that frame is the x-z frame up to sign
        for vec, bounds in ((contact.normal, contact.normal_force), (contact.tangent, contact.tangential_force)):
            if abs(abs(vec[axis]) - 1.0) < 1e-9:
                for b in bounds:
                    ax.axhline(b * vec[axis], color="0.4", lw=0.7, ls=":")

    def grid_of_forces(path: Path, series: list[tuple[str, dict[str, np.ndarray], str]], title: str) -> None:
        fig, axes = _figure(2, 2, (10, 6.5), suptitle=True, sharex=True)
        for col, name in enumerate(names):
            contact = problem.contacts[name]
            for row, axis in enumerate((0, 1)):
                ax = axes[row, col]
                for label, forces, style in series:
                    ax.plot(t, forces[name][:, axis], style, label=label)
                limits(ax, contact, axis)
                ax.set_ylabel(f"{name} {'xz'[axis]}-force [N]")
                ax.grid(alpha=0.3)
        for ax in axes[1]:
            ax.set_xlabel("time t [s]")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(title)
        _save(fig, path)

    def with_without(path: Path) -> None:
        grid_of_forces(path, [("with moments", study.forces["with"][ref], "-"),
                              ("without moments", study.forces["without"][ref], "--")],
                       f"{problem.name}: reaction forces at a constant tension of {ref:g} N, with and without "
                       "moments (dotted: grasp limits)")

    def per_tension(path: Path) -> None:
        grid_of_forces(path, [(f"f_t = {T:g} N", study.forces["with"][T], "-") for T in study.tensions],
                       f"{problem.name}: reaction forces with moments at constant tensions (dotted: grasp limits)")

    def moment_profile(path: Path) -> None:
        fig, ax = _figure(size=(7, 4))
        ax.plot(t, study.moment, label=f"used ({study.moment_source})")
        if study.segment_trace is not None and study.moment_source != "segments":
            ax.plot(t, study.segment_trace.moment, "--", label="segment model (hanging rule)")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("moment about the CoM m_y [N m]")
        ax.set_title(f"{problem.name}: moment about the CoM")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        _save(fig, path)

    return {"forces_with_without.png": with_without, "forces_per_tension.png": per_tension,
            "moment_profile.png": moment_profile}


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
