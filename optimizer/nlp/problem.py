"""The multi-phase direct-collocation NLP, in CasADi, solved by IPOPT (docs/physics.md §9).

Mathematics
-----------
The CoM moves on the problem's path ``p(s)`` with state ``(s, sdot)`` at the
nodes of each *stage* (a phase, or a piece of one cut at an apex or at a break
of a piecewise path: every stage lies on one analytic piece of path, see
:mod:`optimizer.nlp.layout`). Stage ``j`` has a free duration ``T_j`` and ``n_j``
nodes evenly spaced in time, ``h_j = T_j/(n_j - 1)``.

- Dynamics, trapezoidal: ``s_{i+1} - s_i = h/2 (sdot_i + sdot_{i+1})``,
  ``sdot_{i+1} - sdot_i = h/2 (u_i + u_{i+1})``; Hermite-Simpson adds midpoint
  states by Hermite interpolation and Simpson's rule, with controls at the
  midpoints.
- Two-contact stages: the path acceleration ``u`` and the tension ``f_t`` are free
  at every node; the reaction forces come from the planar Multi-Contact Matrix
  (docs/physics.md §6, :func:`models.multicontact.planar_reaction_forces`).
- One-contact stages: ``u`` is the closed form of docs/physics.md §4. It is imposed as
  the moment balance ``(c - p) x M (p' u + p'' sdot^2 + g_vec) = m_y`` at every node,
  which is the closed form multiplied by its denominator ``r x p'``; the normalised
  denominator (the sine of the angle of attack,
  :func:`models.single_contact.attack_denominator`) keeps the sign it has in the
  starting trajectory and stays at least :attr:`NlpOptions.attack_margin` away from
  zero. Nothing is ever divided by a quantity that can vanish, so no NaN or inf can
  reach IPOPT.
- At every node (and Hermite-Simpson midpoint): every row ``G f <= h`` of every
  active contact's force set (friction cone, unilateral and ``f_max``, or the grasp
  box; :meth:`models.contacts.Contact.rows`), reach ``|p - c| <= max_reach``,
  tension bounds (the actor's strength).
- Links between stages: ``s`` and ``sdot`` continuous, except across a polyline
  corner, where the declared corner rule sets the jump of ``sdot`` (docs/physics.md §10.3).
- Boundary conditions, fixed or free switch points, apex place and speed (fixed
  or free within ``[search] apex_speed``), contact positions free within their
  boxes or along their segments.
- Objective terms, in SI units: effort ``int sum_i |f_i|^2 dt`` [N^2 s], tension
  ``int f_t^2 dt`` [N^2 s], acceleration ``int |a_com|^2 dt`` [m^2/s^3], time
  [s], fit ``int (|v| - v_ref(s))^2 ds`` [m^3/s^2]; a ``weighted`` objective is
  ``sum weight * term``; ``tension_rate_weight`` w [1/(N/s)^2] adds
  ``w (M g)^2 int (df_t/dt)^2 dt`` [N^2 s], so that w weighs seconds of rate against
  seconds of effort per squared body weight (the fixed-geometry layer's reading).
  Integrals use the transcription's own quadrature.

With a prescribed ``[motion]`` the state is fixed and only the tensions are
free: the NLP is then a (convex) QP, solved the same way.

Build once, solve many times: :func:`build_nlp` returns a :class:`BuiltNlp`
whose variables and constraints are named blocks (``built.describe()``), and
:func:`solve_nlp` runs it from a warm start (any solver's Solution) or from the
NLP's own cold guess. Collocation holds the force sets at the nodes only; the
answer is re-checked densely between them (:mod:`optimizer.nlp.result`), and a row
short there is tightened at its neighbouring nodes and the NLP solved again from
its answer (``NlpOptions.dense_rounds``). :func:`solve_problem` does both steps
and the searches over starts and stage layouts.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Any

import numpy as np

from models.corners import corner_impulse
from models.errors import McsynthError
from optimizer.nlp.build import _build_on, _objective_scale, build_nlp
from optimizer.nlp.evaluate import _backoff, _evaluate, _Evaluation, _with_nodes
from optimizer.nlp.options import DENSE_TOLERANCE_PER_WEIGHT, OBJECTIVE_UNITS, NlpOptions
from optimizer.nlp.program import BuiltNlp
from optimizer.nlp.result import (
    build_samples,
    cone_violations,
    describe_point,
    worst_constraints,
    worst_failure,
)
from optimizer.nlp.trajectory import Trajectory, trajectory_from_solution
from optimizer.solution import Failure, Metrics, Objective, Samples, Solution, SolveInfo, Start, Status, Transition

logger = logging.getLogger(__name__)


#: Least relative gain of the objective for :func:`_explore` to look further: a move of a
#: switch across a break that gains less is kept, but ends the exploration (on a zigzag
#: walk, every corner's other side gains a few parts in a million, each costing a build
#: and a solve: ten of them took 16-37 s under load on five footholds).
EXPLORE_GAIN = 1e-4
#: Builds :func:`_explore` may try, per free switch of the problem.
EXPLORE_TRIES_PER_SWITCH = 2
#: IPOPT ends that are an answer; any other end of a first attempt is solved again.
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

# IPOPT return statuses -> ours; anything unlisted is "failed".
_STATUS = {
    "Solve_Succeeded": Status.OPTIMAL,
    "Solved_To_Acceptable_Level": Status.FEASIBLE,
    "Feasible_Point_Found": Status.FEASIBLE,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.MAX_ITERATIONS,
    "Maximum_CpuTime_Exceeded": Status.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": Status.TIME_LIMIT,
}


# ---------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Named blocks
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Symbolic pieces
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# The built NLP
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Build
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Reading a decision vector
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Solve
# ---------------------------------------------------------------------------


def _phase_table(built: BuiltNlp, ev: _Evaluation) -> list[dict[str, Any]]:
    problem = built.problem
    table = []
    for k, phase in enumerate(problem.phases):
        ts = [v.t for v in ev.values if v.stage.phase == k]
        table.append({"name": phase.name, "contacts": list(phase.contacts),
                      "t0": float(ts[0][0]), "t1": float(ts[-1][-1])})
    return table


def _transitions(built: BuiltNlp, ev: _Evaluation) -> list[Transition]:
    problem, layout = built.problem, built.layout
    out = []
    for j in range(len(layout.stages) - 1):
        a, b = layout.stages[j], layout.stages[j + 1]
        if a.phase == b.phase:
            continue
        pa, pb = ev.nodes[j], ev.nodes[j + 1]
        out.append(Transition(
            problem.phases[a.phase].name, problem.phases[b.phase].name, s=float(pb.s[0]), t=float(pb.t[0]),
            speed=float(np.hypot(*pa.velocity[-1])), speed_after=float(np.hypot(*pb.velocity[0])), method="nlp",
        ))
    return out


def _corner_impulses(built: BuiltNlp, ev: _Evaluation) -> list[dict[str, Any]]:
    problem = built.problem
    return [
        corner_impulse(corner, problem.path.corner_rule, problem.body.mass, ev.nodes[j].velocity[-1],
                       ev.nodes[j + 1].velocity[0], t=float(ev.nodes[j + 1].t[0]))
        for j, corner in enumerate(built.layout.corners) if corner is not None
    ]


def _start_scale(built: BuiltNlp, traj: Trajectory) -> float:
    """The objective scale for a solve started on ``traj`` (its duration sets the size)."""
    duration = float(traj.t[-1] - traj.t[0]) if len(traj.t) > 1 else 1.0
    return _objective_scale(built.problem, duration)


def _attempt(settings: str, result: dict[str, Any]) -> dict[str, Any]:
    return {"settings": settings, "return_status": result["status"], "iterations": result["iterations"],
            "wall_time_s": result["wall"]}


def _retry_with_defaults(built: BuiltNlp, result: dict[str, Any]) -> bool:
    """Whether a fast first attempt's end calls for a run with IPOPT's defaults: anything
    but an answer, except the user's own iteration budget or wall time."""
    status = result["status"]
    return not (status in _SUCCESS or status in ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded"))


def _ipopt_status(name: str, g: np.ndarray, built: BuiltNlp) -> Status:
    status = _STATUS.get(name)
    if status is not None:
        return status
    if name in ("Restoration_Failed", "Search_Direction_Becomes_Too_Small", "Error_In_Step_Computation"):
        # IPOPT stops there both on an infeasible problem and on a numerical dead end:
        # the size of the remaining violation tells them apart.
        miss = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0) if g.size else np.zeros(1)
        return Status.INFEASIBLE if float(miss.max(initial=0.0)) > 1e-4 else Status.FAILED
    return Status.FAILED


def solve_nlp(built: BuiltNlp, warm_start: Solution | None = None) -> Solution:
    """Solve a built NLP (docs/physics.md §9) and return its checked :class:`Solution`.

    Parameters
    ----------
    built: from :func:`build_nlp`.
    warm_start: any solver's Solution of the same problem (recursion baseline, QP, an
        earlier NLP answer), or None for the NLP's own starting guess.

    Returns
    -------
    A Solution with solver "nlp": status mapped from IPOPT; on success the samples at
    the nodes (and Hermite-Simpson midpoints), the dense re-check in ``dense`` with its
    worst cone violation in ``metrics.dense_max_cone_violation_N``; on failure a
    message naming the worst constraints of the last iterate by kind, contact, phase and
    node. ``solve`` holds IPOPT's status, iterations, and the build and solve wall times.

    Raises
    ------
    SolverError: a warm start of another problem, or IPOPT could not run at all.
    """
    problem, options, layout = built.problem, built.options, built.layout
    weight = problem.body.mass * problem.body.gravity
    if warm_start is None or layout.prescribed:
        traj = built.guide
    else:
        traj = trajectory_from_solution(problem, warm_start)
    solve_started = time.perf_counter()
    run = built.ipopt
    previous = run.last if (run is not None and run.last is not None and warm_start is run.last[0]) else None
    if previous is None:
        x0 = built.initial_point(traj)
        scale = _start_scale(built, traj)
        if run is not None:
            run.scale = scale
        ubg = built.ubg.copy()
    else:
        x0, ubg = previous[1]["x"], previous[2].copy()
    iterations, rounds, ipopt_wall = 0, 0, 0.0
    attempts: list[dict[str, Any]] = []
    if run is None:
        x = x0
        g = np.asarray(built._g_fn(x), dtype=float).reshape(-1) if built.n_constraints else np.zeros(0)
        ipopt_name = "no free variables (evaluated)"
        miss = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0) if g.size else np.zeros(0)
        status = Status.OPTIMAL if float(miss.max(initial=0.0)) <= 1e-9 else Status.INFEASIBLE
        ev = _evaluate(built, x)
    else:
        if previous is None:
            run.prepare_warm_solver()
            result = run.run(x0, ubg)
            if run.fast_cap > 0.0:
                attempts.append(_attempt("fast", result))
                if _retry_with_defaults(built, result):
                    logger.info("fast IPOPT attempt ended %s after %d iterations; solving again with IPOPT's "
                                "default barrier settings", result["status"], result["iterations"])
                    iterations += result["iterations"]
                    ipopt_wall += result["wall"]
                    result = run.run(x0, ubg, default=True)
                    attempts.append(_attempt("default", result))
        else:
            result = run.run(x0, ubg, previous[1]["lam_x"], previous[1]["lam_g"])
        iterations += result["iterations"]
        ipopt_wall += result["wall"]
        status = _ipopt_status(result["status"], result["g"], built)
        ev = _evaluate(built, result["x"], nodes=False)
        tolerance = DENSE_TOLERANCE_PER_WEIGHT * weight
        while (status in (Status.OPTIMAL, Status.FEASIBLE) and ev.dense_worst > tolerance
               and rounds < options.dense_rounds and _backoff(built, ubg, ev.dense_items, weight)):
            rounds += 1
            again = run.run(result["x"], ubg, result["lam_x"], result["lam_g"])
            iterations += again["iterations"]
            ipopt_wall += again["wall"]
            again_status = _ipopt_status(again["status"], again["g"], built)
            if again_status not in (Status.OPTIMAL, Status.FEASIBLE):
                logger.info("refinement round %d ended %s; keeping the previous answer", rounds, again["status"])
                break
            result, status = again, again_status
            ev = _evaluate(built, result["x"], nodes=False)
        x, g, ipopt_name = result["x"], result["g"], result["status"]
        ev = _with_nodes(built, ev)
    solve_wall = time.perf_counter() - solve_started

    tol_moment = 1e-6 * weight
    if ev.moment_miss > tol_moment and status in (Status.OPTIMAL, Status.FEASIBLE):
        status = Status.INFEASIBLE
    samples = build_samples(problem, list(zip(layout.stages, ev.nodes, strict=True)), "samples")
    dense = build_samples(problem, list(zip(layout.stages, ev.dense, strict=True)), "dense")
    terms = built.terms(x)
    obj = problem.objective
    value = sum(w * terms[k] for k, w in obj.weights.items() if w > 0)
    if obj.tension_rate_weight > 0:
        value += obj.tension_rate_weight * weight**2 * terms["tension_rate"]
    duration = float(samples.t[-1] - samples.t[0]) if len(samples) else 0.0
    nodes_cone = 0.0
    for stage, pts in zip(layout.stages, ev.nodes, strict=True):
        short, _ = cone_violations(ev.contacts, stage, pts)
        nodes_cone = max(nodes_cone, float(short.max(initial=0.0)))
    balance = _balance_residual(samples, problem)
    scaled_miss = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0) if g.size else np.zeros(0)
    metrics = {
        "max_cone_violation_N": nodes_cone,
        "max_balance_residual_N": balance,
        "duration_s": duration,
        "dense_max_cone_violation_N": ev.dense_worst,
        "max_constraint_violation_scaled": float(scaled_miss.max(initial=0.0)),
        "refinement_rounds": rounds,
        "objective_terms": terms,
    }
    if layout.apexes:
        metrics["apex"] = {}
        for node in layout.apexes:
            pts = ev.nodes[node.stage]
            i = 0 if node.node == 0 else len(ev.values[node.stage].t) - 1
            if built.options.transcription == "hermite_simpson" and i:
                i = len(pts.t) - 1
            metrics["apex"][problem.phases[node.phase].name] = {
                "s": float(pts.s[i]), "x": float(pts.p[i, 0]), "speed": float(np.hypot(*pts.velocity[i])),
            }
    if layout.prescribed:
        metrics["moment_mismatch_Nm"] = ev.moment_miss
    if built._reference_data is not None:
        metrics["fit_rms_speed_error_m_s"] = _fit_rms(built, samples)
    solve = SolveInfo(
        backend="ipopt",
        return_status=ipopt_name,
        iterations=iterations,
        wall_time_s=solve_wall,  # replaced by the whole solve's time once checked
        ipopt_wall_time_s=ipopt_wall,
        build_time_s=built.build_time_s,
        converged=status in (Status.OPTIMAL, Status.FEASIBLE),
        warm_start=traj.source if warm_start is not None or layout.prescribed else f"{traj.source} (built-in)",
        attempts=tuple(attempts) if attempts else None,
        details={"transcription": options.transcription, "nodes_per_phase": options.nodes_per_phase,
                 "graph": options.graph, "n_variables": built.n_variables, "n_constraints": built.n_constraints},
    )
    message = _message(built, status, ipopt_name, iterations, value, duration, ev, g, rounds)
    if status in (Status.OPTIMAL, Status.FEASIBLE):
        message += _vanishing_phases(built, ev)
    solution = Solution.for_problem(
        problem, "nlp", status, message, _phase_table(built, ev), samples, contacts=ev.contacts,
        transitions=_transitions(built, ev),
        corner_impulses=_corner_impulses(built, ev),
        objective=Objective(obj.kind, float(value), _objective_unit(problem)),
        metrics=Metrics(**metrics),
        solve=solve,
        dense=dense,
    )
    if run is not None:
        run.last = (solution, result, ubg)
    if status == Status.INFEASIBLE:
        # what broke: the worst constraint at the last iterate, as the message names it first
        solution.failure = worst_failure(built.constraints, g, layout.stages, [len(p.t) for p in ev.nodes],
                                         options.transcription == "hermite_simpson")
    if solution.is_feasible_status:
        # the one check of this answer: optimizer.solve hands it on rather than checking again
        report = solution.check(dense=dense is not None)
        if not report.passed:
            worst = report.worst.message if report.worst is not None else "an invariant"
            solution.status = Status.FAILED
            solution.message = f"IPOPT reported {ipopt_name}, but the answer fails its own check: {worst}"
            solution.failure = None if report.worst is None else Failure.from_violation(report.worst)
            solution.solve = solution.solve.with_(converged=False)
    solution.solve = solution.solve.with_(wall_time_s=time.perf_counter() - solve_started)
    return solution


def _objective_unit(problem) -> str:
    weights = {k: w for k, w in problem.objective.weights.items() if w > 0}
    if len(weights) == 1 and problem.objective.tension_rate_weight == 0:
        return OBJECTIVE_UNITS[next(iter(weights))]
    return "weighted sum of SI terms"


def _balance_residual(samples: Samples, problem) -> float:
    """[N] the worst force-balance miss over the samples (docs/physics.md §2)."""
    p = samples.position
    total = np.zeros((len(samples), 2))
    for f in samples.forces.values():
        total += f
    need = problem.body.mass * (samples.acceleration + np.array([0.0, problem.body.gravity]))
    return float(np.linalg.norm(total - need, axis=1).max(initial=0.0)) if len(p) else 0.0


def _fit_rms(built: BuiltNlp, samples: Samples) -> float:
    s_ref, v_ref = built._reference_data
    speed = np.hypot(samples.xd, samples.zd)
    ref = np.interp(samples.s, s_ref, v_ref)
    return float(np.sqrt(np.mean((speed - ref) ** 2)))


def _message(built: BuiltNlp, status: Status, ipopt_name: str, iterations: int, value: float, duration: float,
             ev: _Evaluation, g: np.ndarray, rounds: int) -> str:
    problem = built.problem
    kind = problem.objective.kind
    if status in (Status.OPTIMAL, Status.FEASIBLE):
        text = (f"{status.value}: {kind} {value:.6g} {_objective_unit(problem)}, duration {duration:.4g} s, "
                f"{iterations} IPOPT iterations ({ipopt_name})")
        text += f"; dense re-check: worst cone violation between nodes {ev.dense_worst:.3g} N"
        if rounds:
            text += f" after {rounds} refinement round{'s' if rounds > 1 else ''}"
        if ev.dense_items and ev.dense_worst > DENSE_TOLERANCE_PER_WEIGHT * problem.body.mass * problem.body.gravity:
            si, interval, contact, row, short = max(ev.dense_items, key=lambda it: it[4])
            stage = built.layout.stages[si]
            text += (f" ({row} of {contact} {describe_point(stage, problem.phases[stage.phase].name, interval + 0.5)})")
        return text
    worst = worst_constraints(built.constraints, g)
    lead = f"{status.value}: IPOPT ended {ipopt_name} after {iterations} iterations"
    if ev.moment_miss > 1e-6 * problem.body.mass * problem.body.gravity:
        return f"{lead}; {ev.moment_where}"
    if not worst:
        return f"{lead}; no constraint is violated at the last iterate"
    return f"{lead}; worst at the last iterate: " + "; ".join(text for _, text, _ in worst)


#: [s] a phase of a free motion shorter than this, with no ``min_duration`` of its own, is
#: named in the message: the optimum has all but removed it (a leap without its flight)
SHORT_PHASE = 0.01


def _vanishing_phases(built: BuiltNlp, ev: _Evaluation) -> str:
    """A note naming each phase the answer all but removed, where nothing in the problem keeps
    it: free switch points and no ``min_duration``. Such an answer is legal for the problem as
    written (two contacts share the load better than one, so least effort shrinks a flight),
    but it is not the maneuver the phases describe."""
    problem = built.problem
    if built.layout.prescribed or not problem.search.switch_points:
        return ""
    notes = []
    for k, phase in enumerate(problem.phases):
        if phase.min_duration is not None:
            continue
        parts = [v for v in ev.values if v.stage.phase == k]
        if not parts:
            continue
        lasts = float(parts[-1].t[-1] - parts[0].t[0])
        if lasts < SHORT_PHASE:
            length = abs(float(parts[-1].s[-1] - parts[0].s[0]))
            notes.append(f"phase {phase.name} lasts {1e3 * lasts:.3g} ms over {1e3 * length:.3g} mm of path")
    if not notes:
        return ""
    return ("; " + "; ".join(notes) + ": nothing in the problem keeps "
            + ("it" if len(notes) == 1 else "them") + " longer ([[phases]] min_duration [s] sets a floor)")


def _pinned_switches(built: BuiltNlp, solution: Solution) -> list[tuple[int, float, str]]:
    """Free phase switches that sit on a break of the path: (phase before, break s, side).

    side "before": the switch is at the end of the earlier phase's piece (the optimum may
    lie past the break, in the later phase's piece); "after": at the start of the later
    phase's piece.
    """
    problem, layout = built.problem, built.layout
    out = []
    if not problem.search.switch_points or layout.prescribed:
        return out
    tol = 1e-7 * max(1.0, problem.path.s_max)
    for j in range(len(layout.stages) - 1):
        a, b = layout.stages[j], layout.stages[j + 1]
        if a.phase == b.phase:
            continue
        t_switch = next(tr for tr in solution.transitions if tr.from_phase == problem.phases[a.phase].name)
        s = float(t_switch.s)
        if a.piece.index != b.piece.index:
            out.append((a.phase, a.piece.end, "both"))
        elif abs(s - a.piece.end) <= tol and a.piece.end < problem.s_stop - tol:
            out.append((a.phase, a.piece.end, "before"))
        elif abs(s - a.piece.start) <= tol and a.piece.start > problem.s_start + tol:
            out.append((a.phase, a.piece.start, "after"))
    return out


def _moved_guide(problem, solution: Solution, k: int, s_break: float, into_later: bool) -> Trajectory:
    """The solution's trajectory with phase k's switch moved across the break at s_break."""
    traj = trajectory_from_solution(problem, solution)
    span = 0.02 * max(problem.path.length, 1e-3)
    if into_later:
        # the break goes to phase k + 1: samples of phase k just before it change phase
        lo = max(s_break - span, traj.s[traj.phase == k].min(initial=s_break) + 0.5 * span)
        move = (traj.phase == k) & (traj.s > lo) & (traj.s <= s_break + 1e-12)
        traj.phase[move] = k + 1
    else:
        hi = min(s_break + span, traj.s[traj.phase == k + 1].max(initial=s_break) - 0.5 * span)
        move = (traj.phase == k + 1) & (traj.s >= s_break - 1e-12) & (traj.s < hi)
        traj.phase[move] = k
    traj.source = f"{solution.solver} with switch {problem.phases[k].name} moved across s = {s_break:.4g}"
    return traj


def _flipped_guide(problem, built: BuiltNlp) -> Trajectory | None:
    """The guide with every switch that has a sliver stage moved to the corner's other side.

    Where two fixed phase curves cross on (or within a sliver of) a corner, the discrete
    curves cross on one side of it, which the guide cannot tell: a sliver before the corner
    is infeasible when they cross just after it. The samples between the switch and the
    corner, and the first one past the corner, change phase; None where there is no sliver.
    """
    layout = built.layout
    traj = built.guide
    phase = traj.phase.copy()
    moved = False
    for j, stage in enumerate(layout.stages):
        if not stage.sliver:
            continue
        if stage.part == 0:  # the later phase starts on the incoming piece: give it to the earlier
            s_corner, k = float(stage.end_cut.s), stage.phase
            idx = np.flatnonzero(traj.phase == k)
            upto = idx[traj.s[idx] <= s_corner + 1e-12]
            past = idx[traj.s[idx] > s_corner + 1e-12]
            if not past.size:
                continue
            phase[np.concatenate([upto, past[:1]])] = k - 1
        else:  # the earlier phase ends on the outgoing piece: give it to the later
            s_corner, k = float(layout.stages[j - 1].end_cut.s), stage.phase
            idx = np.flatnonzero(traj.phase == k)
            after = idx[traj.s[idx] >= s_corner - 1e-12]
            before = idx[traj.s[idx] < s_corner - 1e-12]
            if not before.size:
                continue
            phase[np.concatenate([before[-1:], after])] = k + 1
        moved = True
    if not moved:
        return None
    flipped = dataclasses.replace(traj, phase=phase, source=f"{traj.source} with its switches across the corners")
    return flipped


def _explore(problem, options: NlpOptions, built: BuiltNlp, solution: Solution) -> Solution:
    """Local search over which side of a break each pinned switch lies (see solve_problem).

    Each round tries the pinned switches of the best answer so far, one side at a time, and
    moves to the first that improves it. A move that gains less than :data:`EXPLORE_GAIN`
    (relative) is kept but ends the search, as does the budget of
    :data:`EXPLORE_TRIES_PER_SWITCH` builds per free switch: each try is a build and a solve.
    """
    best, best_built = solution, built
    tried: set[tuple[int, float, bool]] = set()
    budget = EXPLORE_TRIES_PER_SWITCH * max(1, len(problem.phases) - 1)
    tries = 0
    go_on = True
    while go_on and tries < budget:
        go_on = False
        for k, s_break, side in _pinned_switches(best_built, best):
            sides = (True, False) if side == "both" else (side == "after",)
            for into_later in sides:
                key = (k, round(s_break, 9), into_later)
                if key in tried or tries >= budget:
                    continue
                tried.add(key)
                tries += 1
                try:
                    guide = _moved_guide(problem, best, k, s_break, into_later)
                    candidate_built = _build_on(problem, options, guide)
                    candidate = solve_nlp(candidate_built, None)
                except McsynthError as exc:
                    logger.info("moving switch %s across s = %.4g failed: %s", problem.phases[k].name, s_break, exc)
                    continue
                old = best.objective.value
                new = candidate.objective.value if candidate.is_feasible_status else math.inf
                if new < old - 1e-9 * abs(old):
                    logger.info("switch %s moved across s = %.4g: %s %.6g -> %.6g", problem.phases[k].name, s_break,
                                problem.objective.kind, old, new)
                    best, best_built = candidate, candidate_built
                    go_on = old - new >= EXPLORE_GAIN * abs(old)
                    break
            else:
                continue
            break
    if best is not solution:
        best.solve = best.solve.with_(explored_from=solution.objective.value)
    return best


def solve_problem(problem, options: NlpOptions | None = None, warm_start: Solution | None = None) -> Solution:
    """Build and solve the NLP of a problem in one call.

    The stages are placed on the warm start (else on the built-in guess). With
    ``options.multistart`` and a warm start, the NLP is also built and solved from the
    built-in guess, and the better of the two feasible answers is kept (its
    ``solve.starts`` lists both). With ``options.explore_breaks`` (default), every
    free phase switch that the answer leaves on a break of the path, where the layout
    pins it, is tried on the other side of the break (stages placed again on the answer,
    with a sliver of it given to the other phase), and any improvement is kept.
    """
    if options is None:
        options = NlpOptions.from_problem(problem)
    built = build_nlp(problem, options, guide=warm_start if problem.motion is None else None)
    solution = solve_nlp(built, warm_start)
    if not solution.is_feasible_status and problem.motion is None:
        flipped = _flipped_guide(problem, built)
        if flipped is not None:
            logger.info("no answer with the switches before the corners they lie on (%s); trying the other side",
                        solution.message)
            try:
                other_built = _build_on(problem, options, flipped)
                other = solve_nlp(other_built, None)
            except McsynthError as exc:
                logger.info("the switches on the other side of the corners failed: %s", exc)
            else:
                if other.is_feasible_status:
                    solution, built = other, other_built
    if options.multistart and warm_start is not None and problem.motion is None:
        other_built = build_nlp(problem, options)
        other = solve_nlp(other_built, None)
        starts = tuple(Start(s.solve.warm_start, s.status.value, objective=s.objective.value)
                       for s in (solution, other))
        if other.is_feasible_status and (
            not solution.is_feasible_status or other.objective.value < solution.objective.value
        ):
            solution, built = other, other_built
        solution.solve = solution.solve.with_(starts=starts)
    if options.explore_breaks and solution.is_feasible_status:
        solution = _explore(problem, options, built, solution)
    return solution
