"""The moment about the CoM that the segment model makes along a motion (thesis App. A, docs/physics.md §10.7).

A moment profile m_y(s) [N m] is tabulated on a uniform grid of s [m] (:class:`MomentProfile`,
spaced :data:`GRID_STEP`) and reaches the planner as the problem's ``[moment]`` table over s.
The segment motion comes from a pose rule (:mod:`models.poses`) placed at the samples of a
motion (:class:`optimizer.figures.poses.MotionStates`: t, s, s_dot, s_ddot, phase). The angles
theta(s), and theta(s, b) with the hanging body's attitude b, are differenced in s over
``DIFFERENCE_STEP`` (and in b over the same step), central inside one smooth piece of the path
and one-sided next to a break (a polyline corner, a blend end); the time derivatives follow
by the chain rule::

    theta'  = theta_s s_dot + theta_b b'
    theta'' = theta_s s_ddot + theta_ss s_dot^2 + 2 theta_sb s_dot b' + theta_bb b'^2 + theta_b b''

:func:`moment_trace` gives the angles, their rates and the moment's parts at every sample
(:class:`MomentTrace`); :meth:`MomentTrace.profile_over_s` makes a profile of the samples by
cell averages (:func:`cell_averages`), which keep the App. A map continuous where a jump of
the moment moves past a sample. Second differences over 1e-4 m of s magnify the last bit of
an angle some 1e8 times: a moment sample is known to about 1e-8 of its size (measured in
benchmarks/README.md), its cell averages and the plans made with them much better.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import models.body as body
import models.poses as poses
from models.errors import McsynthError, ProblemError, SolverError
from models.moment import moment_about_com, needs_time
from models.poses import HangingRule, StanceRule
from optimizer.figures.poses import (
    DEFAULT_HEIGHT,
    DIFFERENCE_STEP,
    MotionStates,
    _wrap,
    attitude_of,
    make_rule,
    plan_states,
)
from optimizer.runtime.tiered import KernelSet, TieredKernels
from optimizer.solution import Solution
from problems import Moment, Problem, problem_from_dict

#: [m] spacing of the s grid on which a moment profile is tabulated for the planner
GRID_STEP = 0.005

#: Points placed (of all the traces' stencils) after which a process compiles the placement's
#: loops and the moment's (:data:`models.poses.COMPILED_LOOPS`, :data:`models.body.COMPILED_LOOPS`,
#: :mod:`optimizer.runtime.tiered`): a trace of brachiation's plan takes some 45 ms as array
#: operations and 30 ms compiled, one of stairs' 70 and 40 ms (benchmarks/README.md); loading
#: the compiled loops costs about half a second in a process (numba's import among it). A
#: trace places 1.5-2 x 10^4 points (a shipped
#: problem's plan, three points a sample, three attitudes a point while hanging); the
#: App. A recursion makes seven traces, the apex-speed scan with moments some forty more
#: (:func:`optimizer.studies.moments.compile_loops`).
COMPILE_AFTER_POINTS = 200_000
_LOOPS = TieredKernels(vars(poses), poses.COMPILED_LOOPS, COMPILE_AFTER_POINTS, error_model="numpy")
#: the moment's loop over the samples (:data:`models.body.COMPILED_LOOPS`), compiled with the placement's
_MOMENT_LOOPS = TieredKernels(vars(body), body.COMPILED_LOOPS, COMPILE_AFTER_POINTS)


def placement_loops(points: int = 0) -> tuple[KernelSet, KernelSet]:
    """The loops of a trace for ``points`` more points placed: the placement's and the
    moment's, compiled once the process's placements pass :data:`COMPILE_AFTER_POINTS` (the
    apex-speed scan asks for them at its start with its expected work), else plain Python,
    which :func:`moment_trace` does not run (it takes array operations then). Either way the
    same numbers."""
    placement = _LOOPS.select(points)
    with _MOMENT_LOOPS.forced(placement.compiled):
        return placement, _MOMENT_LOOPS.select()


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
        an iteration); any other profile goes through the builder and its rules. The copy
        shares the problem's apexes found so far (and finds the rest for both): where an apex
        lies does not depend on the moment, and the recursion would otherwise look for every
        apex again (a root finder per phase) at every iteration.
        """
        table = self.table()
        s_max = float(problem.path.s_max)
        if (problem.motion is None and self.s[0] <= 0.0 and self.s[-1] >= s_max
                and bool(np.all(np.diff(self.s) > 0))):
            moment = Moment("table", "s", tuple(table["at"]), tuple(table["value"]))
            copied = dataclasses.replace(problem, moment=moment, raw={**problem.raw, "moment": table})
            object.__setattr__(copied, "_apex_cache", problem._apex_cache)  # a frozen dataclass's cache
            return copied
        return problem.with_overrides({"moment": table})


def _grid(problem: Problem, step: float) -> np.ndarray:
    s_max = float(problem.path.s_max)
    n = max(int(math.ceil(s_max / step)), 2) + 1
    return np.linspace(0.0, s_max, n)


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
    moment: [N m], (N,), m_y in the full form of docs/physics.md §10.7.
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

        ``form``: ``"full"`` (docs/physics.md §10.7) or ``"spin"`` (the thesis's Eq. A.1, spin terms only).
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
    placement, moment_loops = placement_loops(n * 3 * (3 if rule.uses_attitude else 1))
    loops = placement if placement.compiled else None
    if rule.uses_attitude:
        att, att_rate, att_acc = attitude_of(rule, states, loops)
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
        # the planned CoM once per stencil point, not once per attitude
        com = np.repeat(poses._path_points(rule.path, (s[:, None] + offsets).reshape(-1)), len(att_offsets), axis=0)
        pose = rule.pose(pts.reshape(-1), int(k), bodies.reshape(-1) if rule.uses_attitude else None, loops, com)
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
    spin, orbital, momentum = chain.moment_terms(theta, theta_dot, theta_ddot,
                                                 moment_loops if moment_loops.compiled else None)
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
