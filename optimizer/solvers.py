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


#: [s] wall-time cap of each IPOPT attempt started from the search: a start that stalls
#: gives way to the next one instead of using the problem's whole budget.
SEARCH_ATTEMPT_WALL = 4.0
#: after the best cell's and the recursion's starts, no further start is tried once the
#: best answer is within this fraction above the best cell (cells are priced on a coarser
#: grid than the NLP's).
SEARCH_ACCEPT = 5e-3


#: [s] once an answer is known and this much of the solve has passed, no further start is
#: tried (the best cell's and the recursion's always are).
SEARCH_POLISH_BUDGET = 8.0


def _search_options(args: argparse.Namespace):
    from optimizer.search import SearchOptions

    return SearchOptions(scheduler=getattr(args, "scheduler", None))


def _wants_search(problem: Problem, args: argparse.Namespace) -> bool:
    from optimizer.search import applies

    return applies(problem) and not getattr(args, "no_search", False)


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
    geometry, found = problem, None
    if free and switch_s is None and objective in ("effort", "time") and _wants_search(problem, args):
        from optimizer.search import _placed, search

        found = search(problem, _search_options(args))
        if found.best is not None:
            switch_s = list(found.best["switch_s"])
            geometry = _placed(problem, found.best["position"])
            log.info("switch points and placement from the search: %s %s", switch_s, found.best["position"])
    if free and switch_s is None:
        # The baseline's crossings are estimates: the qp may settle them onto its own curves.
        switch_s = _baseline_switch_points(problem)
        window = BASELINE_SWITCH_WINDOW
        log.info("switch points from the recursion baseline: %s", switch_s)
    solution = solve_fixed_geometry(geometry, objective=objective, grid_points=getattr(args, "grid_points", None),
                                    switch_s=switch_s if free else None, switch_window=window)
    if found is not None:
        solution.solve["search"] = found.summary()
    return SolveOutput(solution)


def _nlp(problem: Problem, args: argparse.Namespace) -> SolveOutput:
    from optimizer.nlp import NlpOptions, solve_problem
    from optimizer.recursion import plan
    from problems.schema import check_node_budget

    if getattr(args, "nodes", None) is not None:
        check_node_budget(args.nodes, len(problem.phases), "--nodes")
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
    if source == "recursion" and _wants_search(problem, args):
        solution = _search_and_polish(problem, options, baseline, args)
        return SolveOutput(solution, baseline=baseline if baseline is not None and len(baseline.samples.t) else None)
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


def _distinct_cells(found, count: int = 2) -> list[dict]:
    """The best cells, each at least 2 cm (in some switch place) or a placement from the others."""
    picked: list[dict] = []
    for cell in found.ranked():
        if all(cell["position"] != c["position"] or
               max(abs(a - b) for a, b in zip(cell["switch_s"], c["switch_s"], strict=True)) >= 0.02
               for c in picked):
            picked.append(cell)
        if len(picked) == count:
            break
    return picked


def _search_and_polish(problem: Problem, options, baseline: Solution | None, args: argparse.Namespace) -> Solution:
    """The search over switch places and placements, then the NLP from its best cells, the
    recursion baseline and its own guess in turn (issue 11): the best answer that passes
    its check; the best cell where the NLP finds none; infeasible only where no cell is
    feasible and the NLP fails from every start, naming the closest cell and what breaks."""
    import time

    from models.errors import McsynthError
    from optimizer.nlp import solve_problem
    from optimizer.search import cell_solution, closest_cell, describe_cell, search

    started = time.perf_counter()
    found = search(problem, _search_options(args))
    record = found.summary()
    cells: list[tuple[str, Solution]] = []
    cell_answers: list[Solution] = []
    for cell in _distinct_cells(found):
        try:
            warm = cell_solution(problem, cell, found.nodes_per_phase)
        except McsynthError as exc:
            log.info("cell %s gives no start: %s", describe_cell(cell), exc)
            continue
        if len(warm.samples.t):
            cells.append((f"search cell {describe_cell(cell)}", warm))
            if warm.is_feasible_status:
                cell_answers.append(warm)
    # the best cell and the recursion start (the NLP's start before the search) always;
    # the next cell and the NLP's own guess only until an answer near the best cell is known
    starts: list[tuple[str, Solution | None]] = cells[:1]
    if baseline is not None and baseline.is_feasible_status:
        starts.append(("recursion", baseline))
    always = len(starts)
    starts += cells[1:] + [("the NLP's own guess", None)]
    capped = options.replace(max_wall_time=min(options.max_wall_time, SEARCH_ATTEMPT_WALL), multistart=False)
    best: Solution | None = None
    last: Solution | None = None
    tried = []
    for k, (label, warm) in enumerate(starts):
        if time.perf_counter() - started > options.max_wall_time:
            break
        if k >= always and best is not None and (
                found.best is None or best.objective["value"] <= found.best["value"] * (1 + SEARCH_ACCEPT)
                or time.perf_counter() - started > SEARCH_POLISH_BUDGET):
            break
        try:
            sol = solve_problem(problem, capped, warm_start=warm)
        except McsynthError as exc:
            tried.append({"start": label, "status": "error", "message": str(exc).splitlines()[0]})
            continue
        last = sol
        tried.append({"start": label, "status": sol.status.value,
                      "objective": sol.objective.get("value") if sol.objective else None,
                      "wall_time_s": sol.solve.get("wall_time_s")})
        if sol.is_feasible_status and (best is None or sol.objective["value"] < best.objective["value"]):
            best = sol
            best.solve["warm_start_from"] = label
    record["starts"] = tried
    if best is not None:
        if found.best is not None:
            record["nlp_improvement"] = (found.best["value"] - best.objective["value"]) / found.best["value"]
        best.solve["search"] = record
        return best
    if cell_answers:
        answer = min(cell_answers, key=lambda s: s.objective["value"])
        answer.status = Status.FEASIBLE
        answer.message = (f"feasible: the search's best cell ({describe_cell(found.best)}), "
                          f"{problem.objective.kind} {answer.objective['value']:.6g} "
                          f"{answer.objective.get('unit', '')}, not proven optimal: the NLP found no answer from "
                          f"any start ({'; '.join(t['start'] + ': ' + t['status'] for t in tried)})")
        answer.solve["search"] = record
        return answer
    if found.best is not None:
        # feasible cells, yet neither the NLP nor the finer grid of the start answered
        cell = found.best
        answer = cell_solution(problem, cell, found.nodes_per_phase)
        if answer.is_feasible_status:
            answer.status = Status.FEASIBLE
            answer.message = (f"feasible: the search's best cell ({describe_cell(cell)}) on its own grid, not "
                              "proven optimal: the NLP found no answer from any start")
            answer.solve["search"] = record
            return answer
    cell, why = closest_cell(problem, found)
    solution = last if last is not None else cell_solution(problem, cell, found.nodes_per_phase)
    if found.best is None:
        solution.status = Status.INFEASIBLE
        where = f"closest cell {describe_cell(cell)}: {why}" if cell is not None else why
        solution.message = (f"infeasible: no cell of the search ({record['cells_tried']} cells) holds and the NLP "
                            f"fails from every start; {where}")
    solution.solve["search"] = record
    return solution


#: name -> (function, one line of help); filled at import, in order of preference
SOLVERS: dict[str, tuple[SolverFunction, str]] = {
    "nlp": (_nlp, "the multi-phase direct-collocation NLP in CasADi + IPOPT (docs/physics.md)"),
    "recursion": (_recursion, "the thesis's phase-curve recursion baseline (docs/physics.md)"),
    "qp": (_qp, "the fixed-geometry LP / cone program (exact effort and time) with the feasible band "
                "(docs/physics.md)"),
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
