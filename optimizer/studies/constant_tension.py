"""Thesis App. C: the reaction forces of a prescribed two-contact motion at constant tensions, with and without moments.

On a prescribed motion (a ``[motion]``, two contacts in every phase) the CoM acceleration is
known at every sample, and the planar Multi-Contact balance (docs/physics.md §6, thesis Eq. 4.14)
fixes both contacts' forces [N] once the internal tension f_t = e12 . (f1 - f2) [N] is chosen
(:func:`constant_tension_forces`). :func:`tension_study` takes a few constant tensions with the
moment m_y [N m] of the file's ``[moment]`` or of the segment model (the hanging rule on the
prescribed motion, :mod:`optimizer.studies.segment_moments`) and with m_y = 0, and reports
the first cone, box or reach violation of each (:class:`TensionStudy`) and the constant
tensions feasible throughout (from the prescribed baseline). The x-forces sum to M x''
whatever the moment, so their integral over x (the thesis's "external work") is the same
with and without moments: kept as a balance check against M [x'^2 / 2] of the kinematics.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import SolverError
from models.moment import moment_about_com
from models.multicontact import planar_reaction_forces
from optimizer.figures.poses import DEFAULT_HEIGHT, MotionStates, make_rule
from optimizer.recursion.plan import plan
from optimizer.solution import Status
from optimizer.studies.segment_moments import MomentTrace, moment_trace, motion_states, without_moment
from problems import Problem, problem_from_dict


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
        (from the prescribed baseline); lo > hi where none is. It bounds the tension only (the
        cones and the tension limit at every sample): the motion itself may break a rule no
        tension changes (a hold out of reach), for which see ``constant_blocked``.
    constant_blocked: "with"/"without" -> None, or the baseline's verdict (one sentence) where the
        motion is infeasible whatever the constant tension (a reach exceeded).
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
    constant_blocked: dict[str, str | None]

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
            "constant_tension_blocked_by": dict(self.constant_blocked),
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

    The planar Multi-Contact balance of docs/physics.md §6 (thesis Eq. 4.14) in every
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
    ranges, blocked = {}, {}
    for label, prob in (("with", with_problem), ("without", point_mass)):
        sol = plan(prob, epsilon).solution
        ranges[label] = tuple(sol.extra.get("baseline", {}).get("constant_tension_range_N", (math.nan, math.nan)))
        # a verdict no tension changes (a hold out of reach) empties the range whatever its ends
        tension_only = sol.failure is not None and sol.failure.constraint == "tension"
        blocked[label] = sol.message if sol.status == Status.INFEASIBLE and not tension_only else None
    return TensionStudy(problem, states, p, acc, moment, source, trace, [float(v) for v in tensions], forces,
                        violations, work, ranges, height, blocked)
