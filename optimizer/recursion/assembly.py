"""From the recursion's phase curves to a checked Solution (docs/physics.md §5 and §12).

The planners of :mod:`optimizer.recursion.plan` integrate pieces (in integration order)
that :func:`_join` puts in time order as one :class:`Curve` (a corner jump is two samples
at one s, the first :data:`CORNER_NUDGE` before the vertex so that it carries the incoming
direction) and :func:`_merge` joins a backward and a forward curve at their anchor. Here the
curves are cut at the transitions (:func:`_slice`); every sample gets its path acceleration
u [m/s^2 of s], tension [N], moment [N m] and every contact's reaction force [N], recomputed
from the motion, and each corner crossed its impulse [N s] (:func:`_samples`); the plan is
"feasible" only if every force lies in its set, every tension in its limits and every leg
within its reach at every sample, and the speeds the file gives at the start and the end are
met (:func:`_boundary_violation`), else "infeasible" naming the first violation (contact,
row, sample, margin: :func:`_first_violation`, :func:`_solution`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from models.corners import corner_impulse
from models.force_rows import phase_rows
from models.multicontact import planar_reaction_forces
from models.paths import Polyline
from models.single_contact import path_acceleration
from optimizer.recursion.phase_curve import PhaseCurve
from optimizer.recursion.rules import _moment_values, pick_tension
from optimizer.recursion.transitions import Transition
from optimizer.solution import Failure, Metrics, Polyfit, Samples, Solution, SolveInfo, Status
from optimizer.solution import Transition as PhaseSwitch
from problems import Problem

#: the pre-corner sample sits this far [m of s] before the vertex, on the incoming
#: segment, so that it carries the incoming velocity direction (same t as the post-corner one)
CORNER_NUDGE = 1e-12


@dataclass
class Curve:
    """A phase curve in time order, possibly with corner jumps (two samples at one corner)."""

    label: str
    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    stops: list[str] = field(default_factory=list)

    def speed(self, problem: Problem) -> np.ndarray:
        return np.linalg.norm(problem.path.tangent(np.clip(self.s, 0, problem.path.s_max)), axis=-1) * self.sdot


def _join(pieces: list[PhaseCurve], label: str) -> Curve:
    """Concatenate integration pieces (in integration order) into one time-ordered curve."""
    t, s, sd = [], [], []
    offset = 0.0
    for piece in pieces:
        t.append(piece.t + offset)
        s.append(piece.s)
        sd.append(piece.sdot)
        offset += piece.t[-1]
    t, s, sd = np.concatenate(t), np.concatenate(s), np.concatenate(sd)
    if pieces[0].epsilon < 0:
        t, s, sd = t[::-1], s[::-1], sd[::-1]
    return Curve(label, t, s, sd, stops=[p.stop.value + ": " + p.message for p in pieces])


def _merge(backward: Curve, forward: Curve, label: str) -> Curve:
    """A backward curve (ending at the anchor) and a forward one (starting there) as one curve."""
    t = np.concatenate([backward.t, forward.t[1:]])
    return Curve(
        label, t, np.concatenate([backward.s, forward.s[1:]]), np.concatenate([backward.sdot, forward.sdot[1:]]),
        stops=backward.stops + forward.stops,
    )


def _slice(curve: Curve, s_a: float, s_b: float, state_a: tuple[float, float], state_b: tuple[float, float]):
    """(t, s, sdot) of the curve between s_a and s_b, endpoints set to the transition states."""
    inside = (curve.s > s_a + 1e-12) & (curve.s < s_b - 1e-12)
    s_mono, order = np.unique(curve.s, return_index=True)
    t_a = float(np.interp(s_a, s_mono, curve.t[order]))
    t_b = float(np.interp(s_b, s_mono, curve.t[order]))
    t = np.concatenate([[t_a], curve.t[inside], [t_b]])
    s = np.concatenate([[s_a], curve.s[inside], [s_b]])
    sd = np.concatenate([[state_a[1]], curve.sdot[inside], [state_b[1]]])
    return t - t_a, s, sd


def _samples(
    problem: Problem, phase_slices: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    choosers: list, moment: Callable[[float], float],
) -> tuple[Samples, list[dict], list[dict]]:
    """Samples of the assembled plan; u and forces recomputed at every sample."""
    path, mass, g = problem.path, problem.body.mass, problem.body.gravity
    names = list(problem.contacts)
    T, S, SD, U, PH, TEN, MOM = [], [], [], [], [], [], []
    F = {n: [] for n in names}
    phases, impulses = [], []
    t0 = 0.0
    corners = path.corners() if isinstance(path, Polyline) else []
    for k, ((t, s, sd), choose) in enumerate(zip(phase_slices, choosers, strict=True)):
        ph = problem.phases[k]
        contacts = problem.phase_contacts(k)
        # samples sitting on a corner vertex twice: the first carries the incoming segment
        s_eval = s.copy()
        for c in corners:
            hits = np.nonzero(np.abs(s - c.s) < 1e-10)[0]
            if len(hits) == 2:
                s_eval[hits[0]] = c.s - CORNER_NUDGE
                dt_ = t[hits[1]] - t[hits[0]]
                if abs(dt_) < 1e-12:
                    impulses.append(corner_impulse(c, path.corner_rule, mass, np.asarray(c.t_in) * sd[hits[0]],
                                                   np.asarray(c.t_out) * sd[hits[1]], t=float(t0 + t[hits[1]])))
        s_eval = np.clip(s_eval, 0.0, path.s_max)
        u = np.empty_like(s)
        tension = np.full_like(s, np.nan)
        mom = _moment_values(moment, s_eval)
        p, dp, ddp = path.evaluate(s_eval)
        if len(contacts) == 1:
            u = np.asarray(path_acceleration(p, dp, ddp, sd * sd, contacts[0], mass, g, mom, s=s_eval), float)
        else:
            for i in range(len(s)):
                u[i] = choose(s_eval[i], sd[i])
            exact = phase_rows(p, dp, ddp, contacts, mass, g, s=s_eval)
            tension = pick_tension(exact, u, sd * sd, mom, problem.limits.tension, getattr(choose, "rule", "fastest"))
        acc = dp * u[:, None] + ddp * (sd * sd)[:, None]
        for n in names:
            F[n].append(np.zeros((len(s), 2)))
        if len(contacts) == 1:
            F[contacts[0].name][-1] = mass * (acc + np.array([0.0, g]))
        else:
            f1, f2 = planar_reaction_forces(contacts[0], contacts[1], p, mass, g, acc, mom, tension)
            F[contacts[0].name][-1] = np.asarray(f1)
            F[contacts[1].name][-1] = np.asarray(f2)
        T.append(t + t0)
        S.append(s_eval)
        SD.append(sd)
        U.append(u)
        PH.append(np.full(len(s), k))
        TEN.append(tension)
        MOM.append(mom)
        phases.append({"name": ph.name, "contacts": list(ph.contacts), "t0": float(t0), "t1": float(t0 + t[-1])})
        t0 += t[-1]
    cat = np.concatenate
    samples = Samples.from_path_motion(
        path, cat(T), cat(S), cat(SD), cat(U), cat(PH), {n: cat(v) for n, v in F.items()},
        tension=cat(TEN), moment=cat(MOM),
    )
    return samples, phases, impulses


def _first_violation(problem: Problem, samples: Samples, phases: list[dict]) -> tuple[str, Failure] | None:
    """The first sample whose force leaves its set, whose tension leaves its limits, or whose
    leg overreaches: one sentence, and the failure it records."""
    tol = 1e-6 * problem.body.mass * problem.body.gravity
    first: tuple[int, str, Failure] | None = None
    com = np.column_stack([samples.x, samples.z])
    limits = problem.limits.tension
    for k_phase in range(len(problem.phases)):
        idx = np.nonzero(samples.phase == k_phase)[0]
        if len(idx) == 0:
            continue
        if limits is not None and len(problem.phases[k_phase].contacts) == 2:
            f = samples.tension[idx]
            over = np.nonzero(np.isfinite(f) & ((f > limits[1] + tol) | (f < limits[0] - tol)))[0]
            if len(over):
                i = idx[over[0]]
                which, bound = ("upper", limits[1]) if f[over[0]] > limits[1] else ("lower", limits[0])
                text = (f"tension {f[over[0]]:.1f} N beyond its {which} limit {bound:.1f} N (limits.tension) at "
                        f"sample {i} (phase {phases[k_phase]['name']}, t = {samples.t[i]:.3f} s, "
                        f"s = {samples.s[i]:.4f})")
                if first is None or i < first[0]:
                    pair = ",".join(problem.phases[k_phase].contacts)
                    first = (int(i), text, Failure("tension_limits", pair, int(i), phases[k_phase]["name"],
                                                   float(abs(f[over[0]] - bound))))
        for c in problem.phase_contacts(k_phase):
            margins = c.margins(samples.forces[c.name][idx])
            bad = np.nonzero(margins.min(axis=1) < -tol)[0]
            if len(bad):
                i = idx[bad[0]]
                r = int(np.argmin(margins[bad[0]]))
                text = (f"{c.row_names[r]} of {c.name} violated at sample {i} (phase {phases[k_phase]['name']}, "
                        f"t = {samples.t[i]:.3f} s, s = {samples.s[i]:.4f}), short by {-margins[bad[0], r]:.3g} N")
                if first is None or i < first[0]:
                    first = (int(i), text, Failure(c.row_names[r], c.name, int(i), phases[k_phase]["name"],
                                                   float(-margins[bad[0], r])))
            reach = c.reach_margin(com[idx])
            bad = np.nonzero(reach < -1e-9)[0]
            if len(bad):
                i = idx[bad[0]]
                text = (f"reach of {c.name} exceeded at sample {i} (phase {phases[k_phase]['name']}, "
                        f"t = {samples.t[i]:.3f} s) by {-reach[bad[0]]:.3g} m")
                if first is None or i < first[0]:
                    first = (int(i), text, Failure("reach", c.name, int(i), phases[k_phase]["name"],
                                                   float(-reach[bad[0]])))
    return None if first is None else (first[1], first[2])


#: how far a plan's speed at the start or the end may be from the one the file gives: an
#: absolute [m/s] and a relative part (the phase curves are first order in the time step)
BOUNDARY_SPEED_ATOL = 1e-3
BOUNDARY_SPEED_RTOL = 1e-2


def _boundary_violation(problem: Problem, samples: Samples) -> tuple[str, Failure] | None:
    """A speed the file gives at the start or the end ([start] / [end] speed) that the plan
    misses: a walk's phase curves follow from its apex states alone, so a boundary speed is
    met only if it is the one they lead to. One sentence, and the failure it records."""
    if len(samples.t) == 0:
        return None
    for end, k in (("start", 0), ("end", len(samples.t) - 1)):
        given = getattr(problem, end).speed
        if given is None:
            continue
        planned = float(np.hypot(samples.xd[k], samples.zd[k]))
        if abs(planned - given) > BOUNDARY_SPEED_ATOL + BOUNDARY_SPEED_RTOL * given:
            phase = problem.phases[int(samples.phase[k])].name
            text = (f"{end}.speed {given:.4g} m/s is not met: the plan's phase curves, from the apex states the "
                    f"file gives, reach s = {samples.s[k]:.4g} m at {planned:.4g} m/s (sample {k}, phase {phase})")
            return text, Failure(f"{end} speed", None, k, phase, abs(planned - given))
    return None


def _solution(
    problem: Problem, samples: Samples, phases: list[dict], transitions: list[PhaseSwitch], impulses: list[dict],
    wall: float, epsilon: float, extra: dict,
) -> Solution:
    violation = _first_violation(problem, samples, phases) or _boundary_violation(problem, samples)
    status = Status.INFEASIBLE if violation else Status.FEASIBLE
    count = f"{len(phases)} phase" + ("s" if len(phases) != 1 else "")
    crossed = {0: "no transition", 1: "one transition"}.get(len(transitions), f"{len(transitions)} transitions")
    message = violation[0] if violation else (
        f"planned {count} with {crossed}; every reaction force lies in its set at every sample")
    duration = float(samples.t[-1] - samples.t[0])
    solution = Solution.for_problem(
        problem, "recursion", status, message, phases, samples,
        transitions=transitions,
        corner_impulses=impulses,
        objective=None,
        metrics=Metrics(duration_s=duration, epsilon_s=epsilon),
        solve=SolveInfo(backend="recursion", iterations=None, wall_time_s=wall, converged=status == Status.FEASIBLE),
        extra={"baseline": extra},
    )
    solution.failure = violation[1] if violation else None
    return solution


def _transition_record(problem: Problem, a: str, b: str, tr: Transition) -> PhaseSwitch:
    """The solution's record of a crossing ``tr`` from phase ``a`` to ``b`` (speeds in [m/s])."""
    norm = lambda s: float(np.linalg.norm(problem.path.tangent(s)))  # noqa: E731
    polyfit = None
    if tr.polyfit_s is not None and 0 <= tr.polyfit_s <= problem.path.s_max:
        polyfit = Polyfit(tr.polyfit_s, tr.polyfit_sdot * norm(tr.polyfit_s), tr.polyfit_poor)
    return PhaseSwitch(a, b, s=tr.s, speed=tr.sdot * norm(tr.s), method="exact", polyfit=polyfit)


def _failed(problem: Problem, message: str, wall: float) -> Solution:
    empty = np.zeros(0)
    samples = Samples(
        t=empty, s=empty, x=empty, z=empty, xd=empty, zd=empty, xdd=empty, zdd=empty,
        phase=np.zeros(0, int), moment=empty, tension=empty,
        forces={n: np.zeros((0, 2)) for n in problem.contacts},
    )
    phases = [{"name": ph.name, "contacts": list(ph.contacts), "t0": 0.0, "t1": 0.0} for ph in problem.phases]
    return Solution.for_problem(problem, "recursion", Status.FAILED, message, phases, samples, metrics=Metrics(),
                                solve=SolveInfo(backend="recursion", wall_time_s=wall, converged=False))
