"""The recursion baseline: phase-curve planning as in the thesis (docs/physics.md §5).

Two planners, chosen by the shape of the problem:

- **walking** (thesis chapter 3): every phase has one contact and an apex state.
  Each step's phase curve is integrated forward and backward from its apex with
  the T2.23 update (:mod:`optimizer.recursion.phase_curve`) over the span between its
  neighbours' apexes; polyline corners are crossed by the problem's corner rule
  (docs/physics.md §10.3); neighbouring curves meet at the transitions
  (:mod:`optimizer.recursion.transitions`).
- **leap** (thesis section 5.3, Algorithms 1 and 2): two contacts, one, two; start
  and end at rest. The single-contact phase is integrated from a seed state whose
  speed is found by bisection so that the curve reaches its apex (default: the top
  of the path) with the apex speed asked (default 0: just reaching it); the
  takeoff is integrated forward from rest and the landing backward from rest,
  choosing at each step a feasible (u, f_t) pair by the two-contact rule:

  * ``fastest`` (default): the largest path acceleration in the direction of
    travel, i.e. the largest u forward in time (fastest takeoff) and the smallest
    u backward in time (hardest braking, seen backward), with the tension the
    middle of its feasible interval at that u. docs/physics.md §5 finds this u by
    bisection on u with the tension interval at each trial; here the feasible u
    interval is computed exactly by eliminating the tension from the cone rows
    (:func:`optimizer.fixed_geometry.tension.u_interval`), which gives the same u without a
    bisection tolerance.
  * ``least_effort``: halfway from the feasible u nearest zero to the fastest one,
    and the tension in its interval at that u that minimises the summed squared
    reaction forces.

Every sample's reaction forces are recomputed from the chosen motion, and the
plan is "feasible" only if every force lies in its set at every sample; else it
is "infeasible" naming the first violation (contact, row, sample, margin).

The rules the integrator asks at each state (the moment along the path, the one- and
two-contact accelerations, speed caps) are :mod:`optimizer.recursion.rules`; the curves
are cut, joined, sampled and checked into a Solution in :mod:`optimizer.recursion.assembly`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from models.contacts import Contact
from models.corners import corner_ratio
from models.errors import (
    CornerRuleError,
    McsynthError,
    NoTransitionError,
    PlanningError,
    SingularConfigurationError,
    SolverError,
)
from models.force_rows import phase_rows
from models.moment import moment_about_com
from models.paths import Polyline
from models.single_contact import attack_denominator
from optimizer.fixed_geometry.screen import dead_places
from optimizer.fixed_geometry.tension import tension_interval
from optimizer.recursion.assembly import (
    CORNER_NUDGE,
    Curve,
    _failed,
    _first_violation,
    _join,
    _merge,
    _samples,
    _slice,
    _solution,
    _transition_record,
)
from optimizer.recursion.phase_curve import PhaseCurve, Stop, integrate, integrate_table
from optimizer.recursion.rules import (
    AccelerationTable,
    RowTable,
    _moment_function,
    single_contact_rule,
    single_contact_table,
    speed_cap,
    two_contact_rule,
)
from optimizer.recursion.transitions import Transition, exact_crossings, find_transition
from optimizer.solution import Failure, Samples, Solution, Status
from problems import Problem

log = logging.getLogger(__name__)


@dataclass
class RecursionPlan:
    """What the baseline produced: the Solution, and the raw curves for the phase portrait."""

    solution: Solution
    curves: list[Curve]
    transitions: list[Transition]

    def curve_dicts(self, problem: Problem) -> list[dict]:
        return [{"label": c.label, "s": c.s, "speed": c.speed(problem)} for c in self.curves]


# --------------------------------------------------------------------------- corners


def _integrate_across_corners(
    problem: Problem, accel, s0: float, sdot0: float, eps: float, lo: float, hi: float,
    contact: Contact | None, label: str, table: AccelerationTable | None = None,
) -> list[PhaseCurve]:
    """Integrate over [lo, hi], crossing polyline corners by the corner rule (one contact)."""
    path = problem.path
    corners = path.corners() if isinstance(path, Polyline) else []
    forward = eps > 0
    pieces: list[PhaseCurve] = []
    s, sd = s0, sdot0
    budget = problem.baseline.max_steps
    while True:
        if forward:
            ahead = [c for c in corners if s + 1e-12 < c.s < hi - 1e-12]
            target = ahead[0] if ahead else None
            horizon = (lo, target.s if target else hi)
        else:
            ahead = [c for c in corners if lo + 1e-12 < c.s < s - 1e-12]
            target = ahead[-1] if ahead else None
            horizon = (target.s if target else lo, hi)
        start_s = s if pieces == [] else s + (CORNER_NUDGE if forward else -CORNER_NUDGE)
        start = min(max(start_s, horizon[0]), horizon[1])
        if table is not None:
            t = table
            curve = integrate_table(t.knots, t.n0, t.n1, t.d, t.d_min, start, sd, eps, horizon, budget)
        else:
            curve = integrate(accel, start, sd, eps, horizon, budget, getattr(accel, "denominator", None))
        budget -= len(curve)
        pieces.append(curve)
        if curve.stop != Stop.HORIZON or target is None or abs(curve.s[-1] - target.s) > 1e-9 or budget <= 0:
            break
        if contact is None:
            raise PlanningError(f"{label}: a polyline corner inside a two-contact phase is not supported")
        ratio = corner_ratio(path.corner_rule, target, [contact])
        before = curve.sdot[-1]
        after = before * ratio if forward else before / ratio
        s, sd = target.s, after
    return pieces


# --------------------------------------------------------------------------- walking


#: a transition closer than this [m of s] to a polyline corner is moved just before it
CORNER_SNAP = 1e-9
#: how far before the corner it then lies [m of s]
CORNER_SETBACK = 1e-7


def _off_corner(problem: Problem, tr: Transition, before: Curve) -> Transition:
    """A transition that falls on a corner's velocity jump is ambiguous (which side of the jump
    switches contacts?): switch just before the corner, on the incoming curve, so that the next
    phase crosses the corner by its own contact's rule and the jump stays in the samples."""
    path = problem.path
    if not isinstance(path, Polyline):
        return tr
    for c in path.corners():
        if abs(tr.s - c.s) < CORNER_SNAP:
            s_new = c.s - CORNER_SETBACK
            m = before.s < c.s - 0.5 * CORNER_SETBACK
            sdot = float(np.interp(s_new, before.s[m], before.sdot[m]))
            return Transition(s_new, sdot, tr.polyfit_s, tr.polyfit_sdot, tr.disagreement, tr.polyfit_poor)
    return tr


def plan_walking(problem: Problem, epsilon: float | None = None, tabulated: bool = True) -> RecursionPlan:
    """Thesis chapter 3: one curve per step from its apex, transitions between neighbours.

    ``tabulated`` steps the phase curves with the loop over a tabulated closed form
    (:func:`optimizer.recursion.phase_curve.integrate_table`, compiled once a process has stepped
    enough); False uses the plain Python loop that calls the closed form at every step
    (the benchmark compares the two).
    """
    started = time.perf_counter()
    eps = epsilon or problem.baseline.epsilon
    moment = _moment_function(problem)
    n = len(problem.phases)
    apex_s = [problem.apex_s(k) for k in range(n)]
    lo_all = problem.start.s if problem.start.s is not None else 0.0
    hi_all = problem.end.s if problem.end.s is not None else problem.path.s_max
    curves: list[Curve] = []
    rules = []
    for k in range(n):
        contact = problem.phase_contacts(k)[0]
        accel = single_contact_rule(problem, contact, moment)
        rules.append(accel)
        s_apex = apex_s[k]
        sdot_apex = problem.path.sdot_from_speed(s_apex, problem.phases[k].apex.speed)
        lo = apex_s[k - 1] if k > 0 else lo_all
        hi = apex_s[k + 1] if k + 1 < n else hi_all
        label = problem.phases[k].name
        table = single_contact_table(problem, contact, moment, lo, hi) if tabulated else None
        fwd = _integrate_across_corners(problem, accel, s_apex, sdot_apex, eps, lo, hi, contact, label, table)
        back = _integrate_across_corners(problem, accel, s_apex, sdot_apex, -eps, lo, hi, contact, label, table)
        curve = _merge(_join(back, label), _join(fwd, label), label)
        curves.append(curve)
    transitions: list[Transition] = []
    bounds = [(curves[0].s[0], (curves[0].s[0], curves[0].sdot[0]))]
    for k in range(n - 1):
        a, b = curves[k], curves[k + 1]
        tr = _off_corner(problem, find_transition(a.s, a.sdot, b.s, b.sdot, names=(a.label, b.label)), a)
        transitions.append(tr)
        bounds.append((tr.s, (tr.s, tr.sdot)))
    bounds.append((curves[-1].s[-1], (curves[-1].s[-1], curves[-1].sdot[-1])))
    slices = [_slice(curves[k], bounds[k][0], bounds[k + 1][0], bounds[k][1], bounds[k + 1][1]) for k in range(n)]
    samples, phases, impulses = _samples(problem, slices, rules, moment)
    trs = [_transition_record(problem, problem.phases[k].name, problem.phases[k + 1].name, tr)
           for k, tr in enumerate(transitions)]
    extra = {"planner": "walking", "curve_stops": {c.label: c.stops for c in curves}}
    sol = _solution(problem, samples, phases, trs, impulses, time.perf_counter() - started, eps, extra)
    return RecursionPlan(sol, curves, transitions)


# --------------------------------------------------------------------------- singular points


def singular_points(problem: Problem, contact: Contact, lo: float, hi: float, n: int = 4001,
                    xtol: float = 1e-13) -> list[float]:
    """Where the path tangent is along the leg of ``contact`` (angle of attack zero) in [lo, hi].

    Sign changes of the attack denominator on an n-point grid, each narrowed to ``xtol`` by
    bisection of all brackets at once (the denominator is smooth and has one root in a bracket
    of a fine grid; a vectorised bisection costs a few path evaluations, where a scalar root
    finder would cost its import).
    """
    path = problem.path

    def sine(x: np.ndarray) -> np.ndarray:
        p, dp, _ = path.evaluate(x)
        return np.asarray(attack_denominator(p, dp, contact), dtype=float).reshape(-1)

    grid = np.linspace(lo, hi, n)
    d = sine(grid)
    roots = list(grid[d == 0.0])
    k = np.nonzero(d[:-1] * d[1:] < 0)[0]
    a, b, d_a = grid[k], grid[k + 1], d[k]
    while a.size and float(np.max(b - a)) > xtol:
        mid = 0.5 * (a + b)
        d_mid = sine(mid)
        left = d_a * d_mid <= 0.0  # the root lies in [a, mid]
        b = np.where(left, mid, b)
        a, d_a = np.where(left, a, mid), np.where(left, d_a, d_mid)
    roots.extend(0.5 * (a + b))
    return sorted(float(r) for r in roots)


# --------------------------------------------------------------------------- leap


def _flight_search(problem: Problem, accel, seed: float, s_apex: float, apex_sdot: float, eps: float):
    """Bisection on the seed speed so that the forward curve reaches s_apex with apex_sdot."""
    lo_v, hi_v = problem.baseline.flight_speed_range
    path = problem.path

    def miss(v: float) -> float:
        sdot0 = problem.path.sdot_from_speed(seed, v)
        c = integrate(accel, seed, sdot0, eps, (0.0, s_apex), problem.baseline.max_steps)
        if c.stop == Stop.HORIZON and c.s[-1] >= s_apex - 1e-9:
            return c.sdot[-1] ** 2 - apex_sdot**2
        return -(s_apex - c.s[-1])  # fell short: negative, growing with the shortfall

    f_lo, f_hi = miss(lo_v), miss(hi_v)
    if f_lo > 0 or f_hi < 0:
        raise PlanningError(
            f"no seed speed in baseline.flight_speed_range [{lo_v:g}, {hi_v:g}] m/s at s = {seed:.3f} reaches "
            f"the apex s = {s_apex:.3f} with speed {apex_sdot * np.linalg.norm(path.tangent(s_apex)):.3f} m/s"
        )
    for _ in range(60):
        mid = 0.5 * (lo_v + hi_v)
        if miss(mid) < 0:
            lo_v = mid
        else:
            hi_v = mid
        if hi_v - lo_v < 1e-10:
            break
    return hi_v


def _flight_curve(problem: Problem, accel, contact: Contact, seed: float, sdot_seed: float, eps: float,
                  s_start: float, s_end: float, s_apex: float | None,
                  table: AccelerationTable | None = None) -> Curve:
    """The one-contact curve through (seed, sdot_seed), backward to s_start and forward to s_end
    (through the apex, where one is aimed at: forward integration then restarts from it so that a
    zero apex speed does not end the curve)."""

    def run(s0: float, sd0: float, e: float, hi: float):
        return _integrate_across_corners(problem, accel, s0, sd0, e, s_start, hi, contact, "flight", table)

    back = run(seed, sdot_seed, -eps, s_end)
    if s_apex is None:
        return _merge(_join(back, "flight"), _join(run(seed, sdot_seed, eps, s_end), "flight"), "flight")
    up = run(seed, sdot_seed, eps, s_apex)
    down = run(up[-1].s[-1], up[-1].sdot[-1], eps, s_end)
    return _merge(_join(back, "flight"), _merge(_join(up, "flight"), _join(down, "flight"), "flight"), "flight")


#: Fractions of each stretch where the flight can be entered at which a seed is tried.
SEED_FRACTIONS = (0.2, 0.5, 0.8, 0.05)
#: Seeds tried at most (each a whole plan, a few tenths of a second).
MAX_SEEDS = 6


def flight_seeds(problem: Problem, step: float = 0.002) -> list[float]:
    """[m] places to seed the leap's flight where ``baseline.flight_seed_s`` is not given.

    The flight's contact alone can carry the CoM only on some stretches of the path (the
    band of one contact: some speed keeps every row, :func:`optimizer.fixed_geometry.screen.dead_places`);
    a seed is tried at :data:`SEED_FRACTIONS` of each stretch, the longest stretch first, at most
    :data:`MAX_SEEDS` in all.
    """
    s_start = problem.start.s if problem.start.s is not None else 0.0
    s_end = problem.end.s if problem.end.s is not None else problem.path.s_max
    s = np.linspace(s_start, s_end, max(3, int(np.ceil((s_end - s_start) / step)) + 1))
    dead = dead_places(problem, s)[1]
    stretches = []
    k = 0
    while k < s.size:
        if dead[k]:
            k += 1
            continue
        j = k
        while j + 1 < s.size and not dead[j + 1]:
            j += 1
        a, b = s[k], s[j]
        if b - a > 2 * step:
            stretches.append((a, b))
        k = j + 1
    stretches.sort(key=lambda ab: ab[0] - ab[1])
    seeds = [float(a + f * (b - a)) for a, b in stretches for f in SEED_FRACTIONS]
    return [v for v in seeds if s_start < v < s_end][:MAX_SEEDS]


def plan_leap(problem: Problem, epsilon: float | None = None, rule: str | None = None) -> RecursionPlan:
    """:func:`plan_leap_at` the file's ``baseline.flight_seed_s``, or, without one, at the seeds of
    :func:`flight_seeds` in turn: the first plan that keeps every force in its set (else the first
    plan found, else the first error)."""
    if problem.baseline.flight_seed_s is not None:
        return plan_leap_at(problem, problem.baseline.flight_seed_s, epsilon, rule)
    first: RecursionPlan | None = None
    error: Exception | None = None
    seeds = flight_seeds(problem)
    for seed in seeds:
        try:
            result = plan_leap_at(problem, seed, epsilon, rule)
        except McsynthError as exc:
            error = error or exc
            continue
        if result.solution.is_feasible_status:
            result.solution.solve = result.solution.solve.with_(flight_seeds_tried=seeds[: seeds.index(seed) + 1])
            return result
        first = first or result
    if first is not None:
        return first
    if error is not None:
        raise error
    raise PlanningError("the flight's contact alone cannot carry the CoM anywhere on the path: no flight seed")


def plan_leap_at(problem: Problem, seed: float, epsilon: float | None = None,
                 rule: str | None = None) -> RecursionPlan:
    """Thesis Algorithms 1 and 2: takeoff forward from rest (or the file's ``[start] speed``), flight
    through a seed, landing backward from rest (or ``[end] speed``); transitions at the crossings.

    The flight's seed speed: with an apex in the flight phase of the file, the thesis's bisection
    for the speed that reaches it with the apex speed asked; without one (on a smooth top the
    vertical velocity is zero there at any speed, so "reaching the vertical apex" does not fix the
    speed) the seed speeds of ``baseline.flight_speed_range`` are tried in turn, as the thesis
    tried its candidates, and the first whose plan keeps every force in its set is kept.
    """
    started = time.perf_counter()
    eps = epsilon or problem.baseline.epsilon
    rule = rule or problem.baseline.two_contact_rule
    moment = _moment_function(problem)
    path = problem.path
    s_start = problem.start.s if problem.start.s is not None else 0.0
    s_end = problem.end.s if problem.end.s is not None else path.s_max
    takeoff_c, flight_c, landing_c = (problem.phase_contacts(k) for k in range(3))
    names = [ph.name for ph in problem.phases]
    flight_phase = problem.phases[1]
    if not s_start < seed < s_end:
        raise PlanningError(f"baseline.flight_seed_s = {seed:.3f} must lie inside the path ({s_start:g}, {s_end:.3f})")
    flight_accel = single_contact_rule(problem, flight_c[0], moment)
    s_apex = problem.apex_s(1) if flight_phase.apex is not None else None
    if s_apex is not None:
        # a one-contact curve cannot pass a point where its leg is along the path (docs/physics.md §4)
        for x in singular_points(problem, flight_c[0], s_start, s_end):
            if min(seed, s_apex) < x < max(seed, s_apex):
                raise PlanningError(
                    f"the flight seed s = {seed:.4f} and the flight apex s = {s_apex:.4f} lie on either side of "
                    f"s = {x:.4f}, where the path is along the leg of {flight_c[0].name} (angle of attack "
                    f"zero): no one-contact curve joins them; move baseline.flight_seed_s past {x:.4f}"
                )
        apex_sdot = problem.path.sdot_from_speed(s_apex, flight_phase.apex.speed)
        v = _flight_search(problem, flight_accel, seed, s_apex, apex_sdot, eps)
        seeds = [(seed, problem.path.sdot_from_speed(seed, v))]
    else:
        seeds = None  # taken on the takeoff curve below
    # the flight lives between the points around the seed where its leg is along the path
    singular = singular_points(problem, flight_c[0], s_start, s_end)
    f_lo = max([s_start] + [x + 1e-6 for x in singular if x < seed])
    f_hi = min([s_end] + [x - 1e-6 for x in singular if x > seed])
    budget = problem.baseline.max_steps
    flight_table = single_contact_table(problem, flight_c[0], moment, f_lo, f_hi)
    # The seed is a place of the flight (thesis: "a point perceived as belonging to the flight"):
    # the takeoff ends before it and the landing starts after it. Each two-contact curve keeps
    # below the speed from which its contacts can still carry it to the seed (speed_cap).
    caps = {
        0: speed_cap(problem, takeoff_c, moment, s_start, seed),
        2: speed_cap(problem, landing_c, moment, s_end, seed),
    }
    tables = {0: RowTable.build(problem, takeoff_c, s_start, seed), 2: RowTable.build(problem, landing_c, seed, s_end)}
    to_accel = two_contact_rule(problem, takeoff_c, moment, True, rule, caps[0], eps, tables[0])
    # the takeoff starts, and the landing ends, at the speeds the file gives there (at rest where it gives none)
    sdot_start = path.sdot_from_speed(s_start, problem.start.speed) if problem.start.speed else 0.0
    sdot_end = path.sdot_from_speed(s_end, problem.end.speed) if problem.end.speed else 0.0
    takeoff = _join([integrate(to_accel, s_start, sdot_start, eps, (s_start, seed), budget)], names[0])
    la_accel = two_contact_rule(problem, landing_c, moment, False, rule, caps[2], -eps, tables[2])
    landing = _join([integrate(la_accel, s_end, sdot_end, -eps, (seed, s_end), budget)], names[2])
    if seeds is None:
        # Without an apex to aim at, the flight curves are tried through states of the takeoff
        # curve between the flight's lower end and the seed: each candidate then meets the
        # takeoff by construction (the thesis tried seed speeds; this family is the same one,
        # labelled by where it leaves the takeoff curve, and cannot miss a narrow window).
        inside = np.nonzero((takeoff.s > f_lo) & (takeoff.s < seed) & (takeoff.sdot > 0))[0]
        if len(inside) == 0:
            raise PlanningError(
                f"the takeoff curve does not reach the flight's range ({f_lo:.4f}, {seed:.4f}): it stopped with "
                f"{takeoff.stops[-1]}"
            )
        picks = inside[np.unique(np.linspace(0, len(inside) - 1, 60).round().astype(int))][::-1]
        seeds = [(float(takeoff.s[k]), float(takeoff.sdot[k])) for k in picks]

    def flight_slice_ok(flight: Curve, a: float, b: float) -> bool:
        m = (flight.s >= a) & (flight.s <= b)
        if not m.any():
            return True
        x = np.clip(flight.s[m], 0.0, path.s_max)
        p, dp, ddp = path.evaluate(x)
        rows = phase_rows(p, dp, ddp, flight_c, problem.body.mass, problem.body.gravity, s=x)
        mom = np.array([moment(v) for v in x])
        margins = rows.c0 + rows.cb * (flight.sdot[m] ** 2)[:, None] + rows.cm * mom[:, None]
        return bool(margins.min() >= -1e-6 * problem.body.mass * problem.body.gravity)

    first_plan = None
    chosen = None
    trials = 0
    last_error: Exception | None = None
    for seed_s, seed_sdot in seeds:
        flight = _flight_curve(problem, flight_accel, flight_c[0], seed_s, seed_sdot, eps, f_lo, f_hi, s_apex,
                               flight_table)
        v = (seed_s, seed_sdot)
        try:
            first, _, _ = exact_crossings(takeoff.s, takeoff.sdot, flight.s, flight.sdot)
            second, _, _ = exact_crossings(flight.s, flight.sdot, landing.s, landing.sdot)
            if not first:
                find_transition(takeoff.s, takeoff.sdot, flight.s, flight.sdot, names=(names[0], names[1]))
            if not second:
                find_transition(flight.s, flight.sdot, landing.s, landing.sdot, names=(names[1], names[2]))
        except NoTransitionError as exc:
            last_error = exc
            continue
        for c1 in first:
            for c2 in reversed(second):
                if not (c1[0] < seed < c2[0] or (c1[0] <= seed and abs(c1[0] - v[0]) < 1e-6 and c2[0] > seed)):
                    continue
                trials += 1
                if not flight_slice_ok(flight, c1[0], c2[0]) and first_plan is not None:
                    continue
                tr1 = find_transition(takeoff.s, takeoff.sdot, flight.s, flight.sdot, names=(names[0], names[1]),
                                      prefer=c1[0])
                tr2 = find_transition(flight.s, flight.sdot, landing.s, landing.sdot, names=(names[1], names[2]),
                                      prefer=c2[0])
                bounds = [(s_start, sdot_start), (tr1.s, tr1.sdot), (tr2.s, tr2.sdot), (s_end, sdot_end)]
                slices = [_slice(c, bounds[k][0], bounds[k + 1][0], bounds[k], bounds[k + 1])
                          for k, c in enumerate((takeoff, flight, landing))]
                samples, phases, impulses = _samples(problem, slices, [to_accel, flight_accel, la_accel], moment)
                plan_ = (samples, phases, impulses, [tr1, tr2], flight, v)
                if first_plan is None:
                    first_plan = plan_
                if _first_violation(problem, samples, phases) is None:
                    chosen = plan_
                    break
            if chosen:
                break
        if chosen:
            break
    if first_plan is None:
        if last_error is not None:
            raise last_error
        raise PlanningError(
            f"no crossing of the takeoff curve before the flight seed s = {seed:.3f} pairs with a crossing of "
            "the landing curve after it"
        )
    samples, phases, impulses, transitions, flight, (seed_s, seed_sdot) = chosen or first_plan
    trs = [_transition_record(problem, names[k], names[k + 1], tr) for k, tr in enumerate(transitions)]
    seed_speed = seed_sdot * float(np.linalg.norm(path.tangent(seed_s)))
    extra = {
        "planner": "leap", "two_contact_rule": rule, "flight_seed_s": seed_s, "flight_seed_speed": seed_speed,
        "flight_apex_s": s_apex, "flight_range": [f_lo, f_hi], "seeds_tried": len(seeds), "pairings_tried": trials,
        "curve_stops": {c.label: c.stops for c in (takeoff, flight, landing)},
    }
    sol = _solution(problem, samples, phases, trs, impulses, time.perf_counter() - started, eps, extra)
    if chosen is None:
        # The seeds and crossings are the recursion's picks among many: a violation on each of
        # its plans says nothing of the motions that switch elsewhere (a leap variant at the
        # file's board, which qp answers switching 0.14 m later, read "infeasible").
        sol.status = Status.FAILED
        sol.message += (f" (none of {len(seeds)} flight seeds gave a feasible plan: a verdict on the recursion's "
                        "own flight seeds and switch points, not a proof that no motion exists)")
    return RecursionPlan(sol, [takeoff, flight, landing], transitions)


# --------------------------------------------------------------------------- entry point


def plan_prescribed(problem: Problem, epsilon: float | None = None) -> RecursionPlan:
    """Thesis section 5.1 on a prescribed motion (the swing): forces by Eq. 4.14 for a tension.

    The motion s(t) is sampled every epsilon [s]. At each sample the feasible tension is an
    interval (each cone row is affine in f_t, docs/physics.md §8). The thesis tried tension values
    until the forces fit the cones; here the constant tensions that fit at every sample are the
    intersection of those intervals, and the plan uses its middle. Where no constant fits but
    every sample has some tension, the middle of each sample's interval is used; where a sample
    has none (the cone rows and the tension limits leave no value), the motion is infeasible
    there whatever the tension: the answer is "infeasible", naming the rows that clash at the
    first such sample, and its samples carry the nearest end of the rows' interval.
    """
    started = time.perf_counter()
    eps = epsilon or problem.baseline.epsilon
    motion, path, mass, g = problem.motion, problem.path, problem.body.mass, problem.body.gravity
    n = max(int(round(motion.duration / eps)), 2) + 1
    t = np.linspace(motion.t_start, motion.t_stop, n)
    s, sdot, sddot = motion.s_of_t(t)
    moment = moment_about_com(problem.moment, s, t)
    phase = np.zeros(n, int)
    ends = [ph.t_end for ph in problem.phases[:-1]]
    for k, t_end in enumerate(ends):
        phase[t > t_end] = k + 1
    tension = np.full(n, np.nan)
    lo = np.full(n, np.nan)
    hi = np.full(n, np.nan)
    blo = [""] * n
    bhi = [""] * n
    rows_by_phase = {}
    p, dp, ddp = path.evaluate(s)
    for k in range(len(problem.phases)):
        contacts = problem.phase_contacts(k)
        if len(contacts) != 2:
            raise SolverError(
                f"phase {problem.phases[k].name} of a prescribed motion has one contact: its moment balance "
                "fixes the motion, so it cannot be prescribed; use two contacts or the NLP"
            )
        idx = np.nonzero(phase == k)[0]
        rows = phase_rows(p[idx], dp[idx], ddp[idx], contacts, mass, g, s=s[idx])
        rows_by_phase[k] = (idx, rows)
        t_lo, t_hi, b_lo, b_hi = tension_interval(rows, sddot[idx], sdot[idx] ** 2, moment[idx],
                                                  problem.limits.tension)
        lo[idx], hi[idx] = t_lo, t_hi
        for j, i in enumerate(idx):
            blo[i], bhi[i] = b_lo[j], b_hi[j]
    empty = lo > hi + 1e-9
    constant = (float(np.max(lo)), float(np.min(hi)))
    if constant[0] <= constant[1]:
        tension[:] = 0.5 * (constant[0] + constant[1])
        how = f"constant tension {tension[0]:.1f} N, the middle of the constant tensions that fit: " \
              f"[{constant[0]:.1f}, {constant[1]:.1f}] N"
    else:
        tension[:] = np.where(empty, np.where(np.isfinite(lo), lo, hi), 0.5 * (lo + hi))
        how = "no constant tension fits every sample; the middle of each sample's feasible interval is used"
    forces = {name: np.zeros((n, 2)) for name in problem.contacts}
    for idx, rows in rows_by_phase.values():
        f = rows.forces(sddot[idx], sdot[idx] ** 2, tension[idx], moment[idx])
        for name, val in f.items():
            forces[name][idx] = val
    samples = Samples.from_path_motion(path, t, s, sdot, sddot, phase, forces, tension=tension, moment=moment)
    phases = []
    for k, ph in enumerate(problem.phases):
        idx = np.nonzero(phase == k)[0]
        phases.append({"name": ph.name, "contacts": list(ph.contacts),
                       "t0": float(t[idx[0]]), "t1": float(t[idx[-1]])})
    sol = _solution(problem, samples, phases, [], [], time.perf_counter() - started, eps,
                    {"planner": "prescribed", "tension_rule": how, "constant_tension_range_N": list(constant)})
    if empty.any():
        # An empty interval is infeasible whatever the samples' forces look like: its fallback
        # tension may keep every cone and break a tension limit.
        i = int(np.argmax(empty))
        ph = problem.phases[int(phase[i])].name
        sol.status = Status.INFEASIBLE
        sol.solve = sol.solve.with_(converged=False)
        sol.failure = Failure("tension", ",".join(problem.phases[int(phase[i])].contacts), i, ph)
        sol.message = (
            f"no tension keeps the forces in their sets at sample {i} (phase {ph}, t = {t[i]:.3f} s, "
            f"s = {s[i]:.4f}): {blo[i]} needs at least {lo[i]:.1f} N, {bhi[i]} allows at most {hi[i]:.1f} N"
        )
    elif sol.status == Status.FEASIBLE:
        sol.message = f"the prescribed motion is feasible with {how}"
    sol.tension_interval = {"t": t.tolist(), "lo": lo.tolist(), "hi": hi.tolist(),
                            "binding_lo": blo, "binding_hi": bhi}
    return RecursionPlan(sol, [], [])


def planner_kind(problem: Problem) -> str:
    """Which baseline planner applies: "walking", "leap", "prescribed", or raise SolverError."""
    counts = [len(ph.contacts) for ph in problem.phases]
    if problem.motion is not None:
        return "prescribed"
    if all(c == 1 for c in counts) and all(ph.apex is not None for ph in problem.phases):
        return "walking"
    if counts == [2, 1, 2]:
        return "leap"
    raise SolverError(
        "the recursion baseline plans walking (one contact and an apex in every phase) or a leap "
        f"(two contacts, one, two); this problem's phases have {counts} contacts"
    )


def plan(problem: Problem, epsilon: float | None = None, rule: str | None = None) -> RecursionPlan:
    """Plan a problem with the baseline; failures become a Solution with status "failed"."""
    started = time.perf_counter()
    kind = planner_kind(problem)
    try:
        if kind == "walking":
            return plan_walking(problem, epsilon)
        if kind == "prescribed":
            return plan_prescribed(problem, epsilon)
        return plan_leap(problem, epsilon, rule)
    except (NoTransitionError, PlanningError, CornerRuleError, SingularConfigurationError) as exc:
        return RecursionPlan(_failed(problem, str(exc), time.perf_counter() - started), [], [])
