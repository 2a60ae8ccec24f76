"""The solver registry behind ``mcsynth solve``.

Each solver takes a validated Problem and the command-line options and returns a
:class:`SolveOutput`. Whatever the solver claims, its Solution is re-checked here
(:meth:`optimizer.solution.Solution.check`); a "feasible" or "optimal" answer that
fails its own physics check is reported as "failed", naming the invariant.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from models.errors import SolverError
from optimizer.solution import CheckReport, Solution, Status
from problems import Problem

log = logging.getLogger(__name__)

#: Grid points per phase of the band :func:`attach_band` gives a solution for its phase
#: portrait: three to the NLP's one node (its default 100), a few hundredths of a second.
BAND_POINTS_PER_PHASE = 300


@dataclass
class SolveOutput:
    """A solver's answer: the Solution, optional baseline to overlay, raw phase curves."""

    solution: Solution
    baseline: Solution | None = None
    curves: list[dict] = field(default_factory=list)
    files: dict[str, str] = field(default_factory=dict)


SolverFunction = Callable[[Problem, argparse.Namespace], SolveOutput]


def _recursion(problem: Problem, args: argparse.Namespace) -> SolveOutput:
    from optimizer.recursion import plan

    result = plan(problem, epsilon=getattr(args, "epsilon", None), rule=getattr(args, "rule", None))
    return SolveOutput(result.solution, curves=result.curve_dicts(problem))


def _baseline_switch_points(problem: Problem) -> list[float]:
    """Switch points for a fixed-geometry solve of a problem that leaves them free: the
    recursion baseline's transitions."""
    from optimizer.recursion import plan

    baseline = plan(problem).solution
    if len(baseline.transitions) != len(problem.phases) - 1:
        raise SolverError(
            "the qp solver needs fixed switch points; this problem frees them and the recursion baseline, "
            f"which would supply them, found none ({baseline.message}); give --switch-s"
        )
    return [float(tr["s"]) for tr in baseline.transitions]


def _qp(problem: Problem, args: argparse.Namespace) -> SolveOutput:
    from optimizer.fixed_geometry import solve_fixed_geometry

    objective = getattr(args, "objective", None)
    if objective is None:
        objective = {"effort": "effort", "tension": "tension", "time": "time"}.get(problem.objective.kind,
                                                                                    "feasibility")
        if objective == "time" and problem.motion is not None:
            objective = "feasibility"
        if objective == "tension" and problem.motion is None:
            objective = "feasibility"
    from optimizer.fixed_geometry import BASELINE_SWITCH_WINDOW

    switch_s = getattr(args, "switch_s", None)
    free = problem.search.switch_points and problem.motion is None
    window = 0.0
    if free and switch_s is None:
        # The baseline's crossings are estimates: the qp may settle them onto its own curves.
        switch_s = _baseline_switch_points(problem)
        window = BASELINE_SWITCH_WINDOW
        log.info("switch points from the recursion baseline: %s", switch_s)
    solution = solve_fixed_geometry(problem, objective=objective, grid_points=getattr(args, "grid_points", None),
                                    switch_s=switch_s if free else None, switch_window=window)
    return SolveOutput(solution)


def _nlp(problem: Problem, args: argparse.Namespace) -> SolveOutput:
    from optimizer.nlp import NlpOptions, solve_problem
    from optimizer.recursion import plan

    options = NlpOptions.from_problem(
        problem,
        tolerance=getattr(args, "tolerance", None),
        max_iterations=getattr(args, "max_iterations", None),
        max_wall_time=getattr(args, "max_wall_time", None),
        nodes_per_phase=getattr(args, "nodes", None),
        transcription=getattr(args, "transcription", None),
        verbose=bool(getattr(args, "ipopt_log", False)) or None,
    )
    baseline = None
    try:
        baseline = plan(problem).solution
    except SolverError as exc:  # a problem the baseline does not plan: start from the NLP's own guess
        log.info("no recursion baseline: %s", exc)
    if baseline is not None and not baseline.is_feasible_status:
        log.info("recursion baseline not feasible (%s)", baseline.message)
    source = getattr(args, "warm_start", None) or "recursion"
    warm = None
    if source == "recursion" and baseline is not None and baseline.is_feasible_status:
        warm = baseline
    elif source == "qp":
        warm = _qp(problem, argparse.Namespace(objective="feasibility")).solution
        if not warm.is_feasible_status:
            raise SolverError(f"the qp warm start is not feasible: {warm.message}")
    solution = solve_problem(problem, options, warm_start=warm)
    solution.solve["warm_start_from"] = source if warm is not None else "none"
    return SolveOutput(solution, baseline=baseline if baseline is not None and len(baseline.samples.t) else None)


#: name -> (function, one line of help); filled at import, in order of preference
SOLVERS: dict[str, tuple[SolverFunction, str]] = {
    "nlp": (_nlp, "the multi-phase direct-collocation NLP in CasADi + IPOPT (SPEC section 9)"),
    "recursion": (_recursion, "the thesis's phase-curve recursion baseline (SPEC section 5)"),
    "qp": (_qp, "the fixed-geometry LP / cone program (exact effort and time) with the feasible band "
                "(SPEC section 8)"),
}


def default_solver() -> str:
    """The solver ``mcsynth solve`` uses without --solver: the NLP where it exists."""
    return "nlp" if "nlp" in SOLVERS else "recursion"


def get_solver(name: str) -> SolverFunction:
    try:
        return SOLVERS[name][0]
    except KeyError:
        raise SolverError(f"unknown solver {name!r} (available: {', '.join(SOLVERS)})") from None


def attach_band(problem: Problem, solution: Solution) -> None:
    """Give a solution without one the feasible band of its own geometry (SPEC section 8): the
    problem with the solution's contact positions and switch points, for the phase portrait;
    on a prescribed motion, the feasible tension at each sample instead.

    Prescribed motions and plans without every transition have no band; a band that cannot be
    built is left out (logged), never an error of the solve.
    """
    if not len(solution.samples.t):
        return
    if problem.motion is not None:
        if solution.tension_interval is None:
            from models.errors import McsynthError
            from optimizer.tension import motion_tension_interval

            try:
                ti = motion_tension_interval(problem, times=np.unique(solution.samples.t))
                solution.tension_interval = {k: ti[k] for k in ("t", "lo", "hi", "binding_lo", "binding_hi")}
            except McsynthError as exc:
                log.info("no tension interval for the figure: %s", exc)
        return
    if solution.band is not None:
        return
    if len(solution.transitions) != len(problem.phases) - 1:
        return
    from models.errors import McsynthError
    from optimizer.band import feasible_band

    overrides = {}
    for name, contact in problem.contacts.items():
        solved = solution.contacts.get(name, {}).get("position")
        if solved is not None and any(abs(a - b) > 1e-12 for a, b in zip(solved, contact.position, strict=True)):
            overrides[f"contacts.{name}.position"] = [float(v) for v in solved]
    try:
        geometry = problem.with_overrides(overrides) if overrides else problem
        free = problem.search.switch_points
        solution.band = feasible_band(geometry, grid_points=BAND_POINTS_PER_PHASE * len(problem.phases),
                                      switch_s=[t["s"] for t in solution.transitions] if free else None)
    except McsynthError as exc:
        log.info("no feasible band for the phase portrait: %s", exc)


def verify(solution: Solution) -> CheckReport:
    """Re-check a solver's answer; a feasible/optimal one that fails becomes "failed"."""
    report = solution.check(dense=solution.dense is not None)
    if solution.is_feasible_status and not report.passed:
        worst = report.worst
        solution.message = (
            f"the {solution.solver} solver reported {solution.status.value}, but its answer fails the "
            f"physics check: {worst.message if worst else ', '.join(report.failed)}"
        )
        solution.status = Status.FAILED
    return report
