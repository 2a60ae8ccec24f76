"""The solvers behind :func:`optimizer.solve`: one protocol, one options class each.

A solver is an object with a ``name``, a one-line ``summary``, its ``Options`` class (a
frozen pydantic dataclass, :mod:`optimizer.options`, whose ``from_problem(problem,
**overrides)`` reads the problem file's settings, overrides given as None left alone) and
``solve(problem, options, warm_start)`` returning a :class:`SolveOutput`. :data:`SOLVERS`
holds them by name, in order of preference; a script may register its own beside them.

A solver does not decide whether its answer counts: :func:`optimizer.solve` re-checks it
once (:meth:`~optimizer.solution.Solution.check`) and reports a "feasible" or "optimal"
answer that fails its own physics check as "failed", naming the invariant.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Annotated, Any, Literal, Protocol, runtime_checkable

import numpy as np
from pydantic import StrictBool

from models.errors import SolverError
from optimizer.options import Count, Positive, Rule, options_class
from optimizer.solution import CheckReport, Failure, Solution, Start, Status
from problems import Problem

if TYPE_CHECKING:
    from optimizer.nlp.problem import NlpOptions

log = logging.getLogger(__name__)

#: Grid points per phase of the band :func:`attach_band` gives a solution for its phase
#: portrait: three to the NLP's one node (its default 100), a few hundredths of a second.
BAND_POINTS_PER_PHASE = 300


@dataclass
class SolveOutput:
    """A solver's answer: the Solution, optional baseline to overlay, raw phase curves.

    ``pending_baseline``: the baseline still being planned in another process
    (:class:`optimizer.runtime.executor.Background`), where the answer did not wait for it;
    :meth:`overlay` waits for it (at most :data:`BASELINE_WAIT`), :meth:`close` stops it.
    """

    solution: Solution
    baseline: Solution | None = None
    curves: list[dict] = field(default_factory=list)
    files: dict[str, str] = field(default_factory=dict)
    pending_baseline: Any = field(default=None, repr=False)

    def overlay(self, wait: float | None = None) -> Solution | None:
        """The baseline to draw beside the answer (None: none, or not planned ``wait`` s after
        this call, default :data:`BASELINE_WAIT`; a plan still running then is stopped)."""
        later, self.pending_baseline = self.pending_baseline, None
        if later is not None:
            wait = BASELINE_WAIT if wait is None else wait
            later.hurry()
            try:
                baseline = later.result() if later.ready(wait) else None
            finally:
                later.cancel()
            if baseline is None:
                log.info("recursion baseline not planned %.1f s after the answer: drawn without it", wait)
            self.baseline = baseline if baseline is not None and len(baseline.samples.t) else None
        return self.baseline

    def close(self) -> None:
        """Stop a baseline still being planned (nothing to draw it for)."""
        later, self.pending_baseline = self.pending_baseline, None
        if later is not None:
            later.cancel()


@runtime_checkable
class Solver(Protocol):
    """What :data:`SOLVERS` holds: a named solver with its options class."""

    name: str
    summary: str

    @property
    def Options(self) -> type:  # noqa: N802 - a class, named as one
        """The frozen options class, with ``from_problem(problem, **overrides)``."""

    def solve(self, problem: Problem, options: Any, warm_start: Solution | None = None) -> SolveOutput:
        """Solve ``problem``; raise :class:`~models.errors.McsynthError` for what it cannot take."""


def _from_problem(cls: type, values: dict[str, Any], overrides: Mapping[str, Any]):
    """``cls(**values)`` with the overrides that are not None; an unknown name is a SolverError."""
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise SolverError(f"unknown {cls.__name__} option {unknown[0]} (known: {', '.join(sorted(names))})")
    values.update({k: v for k, v in overrides.items() if v is not None})
    return cls(**values)


#: two-contact rules of the recursion (``[baseline] two_contact_rule``)
RULES = ("fastest", "least_effort")


@options_class("recursion")
class RecursionOptions:
    """Settings of the phase-curve recursion (docs/physics.md §5).

    epsilon: [s] time step magnitude (> 0); the problem's ``[baseline] epsilon``.
    rule: the (u, f_t) choice in two-contact phases, ``"fastest"`` or ``"least_effort"``;
        the problem's ``[baseline] two_contact_rule``.
    """

    epsilon: Positive("s") = 1e-3
    rule: Annotated[Literal[RULES], Rule(f"must be one of {', '.join(RULES)}")] = "fastest"

    @classmethod
    def from_problem(cls, problem: Problem, **overrides: Any) -> RecursionOptions:
        """The problem's ``[baseline]`` settings with ``overrides`` (None values ignored)."""
        values = {"epsilon": problem.baseline.epsilon, "rule": problem.baseline.two_contact_rule}
        return _from_problem(cls, values, overrides)


#: objectives of the fixed-geometry programs (optimizer.fixed_geometry.programs.solve_fixed_geometry)
QP_OBJECTIVES = ("feasibility", "max_speed", "effort", "time", "tension", "path_effort")


@options_class("qp")
class QpOptions:
    """Settings of the fixed-geometry LP / cone program (docs/physics.md §8).

    objective: one of :data:`QP_OBJECTIVES`: effort [N^2 s] and time [s] are cone programs,
        path_effort the integral of |f|^2 over s [N^2 m]; by default the problem's
        objective where the program has it (time and effort on a free motion, effort and
        tension on a prescribed one), else feasibility.
    grid_points: total grid points (None: the solver's default per phase).
    switch_s: [m] fixed switch points where the problem frees them (None: the search's
        best cell for effort and time, else the recursion baseline's transitions).
    search: run the search over switch places and placements where it applies.
    scheduler: a Dask scheduler address (or ``distributed.Client``) for the search's
        cells; None: a local process pool.
    """

    objective: Annotated[Literal[QP_OBJECTIVES], Rule(f"must be one of {', '.join(QP_OBJECTIVES)}")] = "feasibility"
    grid_points: Annotated[Count(1) | None, Rule("must be a whole number >= 1")] = None
    switch_s: Annotated[tuple[float, ...] | None, Rule("must be finite numbers [m]")] = None
    search: Annotated[StrictBool, Rule("must be true or false")] = True
    scheduler: Any = None

    @classmethod
    def from_problem(cls, problem: Problem, **overrides: Any) -> QpOptions:
        """The objective the problem asks for where this program has it, with ``overrides``."""
        objective = {"effort": "effort", "tension": "tension", "time": "time"}.get(problem.objective.kind,
                                                                                    "feasibility")
        if objective == "time" and problem.motion is not None:
            objective = "feasibility"
        if objective == "tension" and problem.motion is None:
            objective = "feasibility"
        return _from_problem(cls, {"objective": objective}, overrides)


def _no_warm_start(solver: str, warm_start: Solution | None) -> None:
    if warm_start is not None:
        raise SolverError(f"the {solver} solver takes no warm start (only the nlp solver starts from a solution)")


class RecursionSolver:
    """The thesis's phase-curve recursion baseline."""

    name = "recursion"
    summary = "the thesis's phase-curve recursion baseline (docs/physics.md §5)"
    Options = RecursionOptions

    def solve(self, problem: Problem, options: RecursionOptions, warm_start: Solution | None = None) -> SolveOutput:
        # a solver's modules load when it runs: optimizer.solve imports none it does not use
        from optimizer.recursion.plan import plan

        _no_warm_start(self.name, warm_start)
        result = plan(problem, epsilon=options.epsilon, rule=options.rule)
        if result.solution.status in (Status.INFEASIBLE, Status.FAILED):  # no plan, or curves that do not cross
            result.solution.message += kept_by_the_recursion(problem)
        return SolveOutput(result.solution, curves=result.curve_dicts(problem))


def kept_by_the_recursion(problem: Problem) -> str:
    """What the problem frees and the recursion keeps as the file gives it, said after its
    "infeasible" (a verdict on those values, not on the motion the problem asks for); empty
    where the problem frees neither apex speeds nor contacts."""
    kept = []
    speeds = ", ".join(f"{ph.name} {ph.apex.speed:g}" for ph in problem.phases if ph.apex is not None)
    if problem.search.apex_speed is not None and speeds:
        lo, hi = problem.search.apex_speed
        kept.append(f"the apex speeds the file gives ({speeds} m/s), which [search] apex_speed frees in "
                    f"[{lo:g}, {hi:g}] m/s")
    if problem.search.contacts:
        kept.append(f"the contact positions the file gives, which [search.contacts] frees for "
                    f"{', '.join(problem.search.contacts)}")
    if not kept:
        return ""
    return (f"; this holds for {' and '.join(kept)}: the recursion keeps them, the qp and nlp solvers "
            "choose them")


def baseline_switch_points(problem: Problem) -> list[float]:
    """Switch points for a fixed-geometry solve of a problem that leaves them free: the
    recursion baseline's transitions."""
    # a solver's modules load when it runs: optimizer.solve imports none it does not use
    from optimizer.recursion.plan import plan

    baseline = plan(problem).solution
    if len(baseline.transitions) != len(problem.phases) - 1:
        raise SolverError(
            "the qp solver needs fixed switch points; this problem frees them and the recursion baseline, "
            f"which would supply them, found none ({baseline.message}); give --switch-s"
        )
    return [float(tr.s) for tr in baseline.transitions]


_baseline_switch_points = baseline_switch_points  # the sweep's name for it

#: [s] CPU-time cap of each IPOPT run started from the search (IPOPT's ``max_cpu_time``): a
#: start that stalls gives way to the next one instead of using the problem's whole budget,
#: and the same start ends the same way on a busy machine. (A wall-time cap of 4 s cut off,
#: at load 14, every start of a leap whose polish takes 1.3 s of CPU: variant 26 of
#: benchmarks/bench_leap_variants.py, see benchmarks/README.md.)
SEARCH_ATTEMPT_CPU = 4.0
#: after the first start (the best cell's), no further start is tried once the
#: best answer is within this fraction above the best cell (cells are priced on a coarser
#: grid than the NLP's).
SEARCH_ACCEPT = 5e-3


#: [s] once an answer is known (the NLP's, or a cell's checked motion) and this much CPU time
#: of this process has gone into the solve, no further start is tried (the first, the best
#: cell's or else the next, always is). A leap with floors on all three phases, whose every
#: start fails after IPOPT's fast and default attempts (4 s of CPU each), took 24 s before
#: the cells' motions counted as an answer.
SEARCH_POLISH_BUDGET = 8.0

#: [s] how long the figures wait for the recursion baseline (their overlay, planned on a
#: second core from the end of the search, while the NLP polishes) once the answer is
#: known (:meth:`SolveOutput.overlay`; the answer itself does not wait for it): a plan still
#: running then is stopped and the figures go without an overlay (variant 26 of the leap
#: variants tries 60 flight seeds, 11 s of CPU, for no plan; the shipped leap's plan takes
#: 0.3 s).
BASELINE_WAIT = 2.0
#: how much lower the recursion baseline's priority is while the NLP builds and solves (its
#: Hessian is made on a second thread: build._derivatives); it gets the normal one back when
#: the figures ask for it (SolveOutput.overlay)
BASELINE_NICE = 10


def _search_options(options: QpOptions | NlpOptions):
    # a solver's modules load when it runs: optimizer.solve imports none it does not use
    from optimizer.search import SearchOptions

    return SearchOptions(scheduler=options.scheduler)


def _wants_search(problem: Problem, options: QpOptions | NlpOptions) -> bool:
    # a solver's modules load when it runs: optimizer.solve imports none it does not use
    from optimizer.search import applies

    return options.search and applies(problem)


class QpSolver:
    """The fixed-geometry LP / cone program with the feasible band."""

    name = "qp"
    summary = "the fixed-geometry LP / cone program (exact effort and time) with the feasible band (docs/physics.md §8)"
    Options = QpOptions

    def solve(self, problem: Problem, options: QpOptions, warm_start: Solution | None = None) -> SolveOutput:
        # a solver's modules load when it runs: optimizer.solve imports none it does not use
        from optimizer.fixed_geometry.programs import BASELINE_SWITCH_WINDOW, solve_fixed_geometry

        _no_warm_start(self.name, warm_start)
        objective = options.objective
        switch_s = None if options.switch_s is None else list(options.switch_s)
        free = problem.search.switch_points and problem.motion is None
        window = 0.0
        geometry, found = problem, None
        if free and switch_s is None and objective in ("effort", "time") and _wants_search(problem, options):
            from optimizer.search import _placed, search

            found = search(problem, _search_options(options))
            if found.best is not None:
                switch_s = list(found.best["switch_s"])
                geometry = _placed(problem, found.best["position"])
                log.info("switch points and placement from the search: %s %s", switch_s, found.best["position"])
        if free and switch_s is None:
            # The baseline's crossings are estimates: the qp may settle them onto its own curves.
            try:
                switch_s = baseline_switch_points(problem)
            except SolverError as exc:
                if found is None:
                    raise
                # no cell of the search holds, nor do the baseline's curves cross: the
                # search's verdict, as the NLP gives it, not a demand for --switch-s
                return SolveOutput(_no_cell_holds(problem, found, str(exc)))
            window = BASELINE_SWITCH_WINDOW
            log.info("switch points from the recursion baseline: %s", switch_s)
        solution = solve_fixed_geometry(geometry, objective=objective, grid_points=options.grid_points,
                                        switch_s=switch_s if free else None, switch_window=window)
        if window and solution.status == Status.INFEASIBLE:
            # the verdict holds for these switch points, which the problem leaves free
            places = ", ".join(f"{v:.4g}" for v in switch_s)
            solution.message += (f"; at the recursion baseline's switch points s = {places} m, which qp keeps "
                                 "(the nlp solver chooses them)")
        if found is not None:
            solution.solve = solution.solve.with_(search=found.summary())
        if solution.is_feasible_status:
            solution.message += _left_out_by_qp(problem, objective)
        return SolveOutput(solution)


def _left_out_by_qp(problem: Problem, objective: str) -> str:
    """What of the file's [objective] the qp's program did not minimise, said after its
    answer (empty where it minimised all of it)."""
    kind = problem.objective.kind
    if objective == "feasibility" and QpOptions.from_problem(problem).objective == "feasibility":
        return (f"; the file's objective ({kind}) is not one of qp's programs, which found a feasible motion: the "
                "nlp solver minimises it")
    if problem.motion is None and problem.objective.tension_rate_weight > 0 and objective in ("effort", "time"):
        return ("; objective.tension_rate_weight is left out: qp's cone programs on a free motion have no "
                "tension-rate term (the nlp solver takes it)")
    return ""


def _no_cell_holds(problem: Problem, found, baseline_failure: str) -> Solution:
    """qp's infeasible where no cell of the search holds and the recursion baseline gives no
    switch points: the closest cell's motion and what breaks there (failed instead, where a
    motion there holds every force row and only the phase floors' restrictions or the cone
    program's end kept the cell out)."""
    # a solver's modules load when it runs: optimizer.solve imports none it does not use
    from optimizer.search import cell_solution, closest_cell, describe_cell

    cell, why, holds = closest_cell(problem, found)
    if cell is None:
        raise SolverError(f"the qp solver found no switch points: no cell of the search holds ({why}) and "
                          f"{baseline_failure}")
    solution = cell_solution(problem, cell, found.nodes_per_phase)
    solution.status = Status.FAILED if holds else Status.INFEASIBLE
    record = found.summary()
    solution.message = (f"{solution.status.value}: no cell of the search ({record.cells_tried} cells) holds; "
                        f"closest cell {describe_cell(cell)}: {why}")
    solution.solve = solution.solve.with_(search=record)
    return solution


class NlpSolver:
    """The multi-phase direct-collocation NLP (CasADi + IPOPT), from the search's cells."""

    name = "nlp"
    summary = "the multi-phase direct-collocation NLP in CasADi + IPOPT (docs/physics.md §9)"

    @property
    def Options(self) -> type[NlpOptions]:  # noqa: N802 - a class, named as one
        from optimizer.nlp.problem import NlpOptions  # CasADi: only where the NLP is asked for

        return NlpOptions

    def solve(self, problem: Problem, options: NlpOptions, warm_start: Solution | None = None) -> SolveOutput:
        """From ``warm_start`` where given; else as ``options.start`` says."""
        # a solver's modules load when it runs: optimizer.solve imports none it does not use
        from optimizer.nlp.problem import solve_problem
        from optimizer.runtime.executor import Background
        from problems import check_node_budget

        check_node_budget(options.nodes_per_phase, len(problem.phases), "nodes_per_phase")
        if warm_start is not None:
            solution = solve_problem(problem, options, warm_start=warm_start)
            solution.solve = solution.solve.with_(warm_start_from="given")
            return SolveOutput(solution)
        source = options.start
        if source == "recursion" and _wants_search(problem, options):
            # the baseline (a fallback start, and the figures' overlay) is planned on a
            # second core once the search, whose cells take both, is done, at a lower
            # priority than the NLP's build and its Hessian's thread; the answer does not
            # wait for it: SolveOutput.overlay does, for the figures (an error stops it)
            later = Background(_recursion_baseline, problem, deferred=True, nice=BASELINE_NICE)
            try:
                solution = _search_and_polish(problem, options, lambda: _hurried(later), later.start)
            except BaseException:
                later.cancel()
                raise
            return SolveOutput(solution, pending_baseline=later)
        baseline = _recursion_baseline(problem)
        overlay = baseline if baseline is not None and len(baseline.samples.t) else None
        warm = None
        if source == "recursion" and baseline is not None and baseline.is_feasible_status:
            warm = baseline
        elif source == "qp":
            warm = QpSolver().solve(problem, QpOptions.from_problem(problem, objective="feasibility")).solution
            if not warm.is_feasible_status:
                raise SolverError(f"the qp warm start is not feasible: {warm.message}")
        solution = solve_problem(problem, options, warm_start=warm)
        solution.solve = solution.solve.with_(warm_start_from=source if warm is not None else "none")
        if solution.status == Status.INFEASIBLE and problem.motion is None:
            solution.message += _local_verdict(problem, options)
        return SolveOutput(solution, baseline=overlay)


def _local_verdict(problem: Problem, options: NlpOptions) -> str:
    """What an NLP's "infeasible" on a free motion rests on: IPOPT's end from its starts, a
    local verdict (the search's cells, convex programs, are what can show that none holds)."""
    # a solver's modules load when it runs: optimizer.solve imports none it does not use
    from optimizer.search import applies

    text = "; this is IPOPT's verdict from its start, a local one, not a proof that no motion exists"
    if not options.search and applies(problem):
        text += ("; the search (the default, which --no-search or search=False turns off) prices every cell "
                 "by an exact convex program")
    return text


def _hurried(later):
    """A background call's answer, wanted now (its priority back first: it is a start)."""
    later.hurry()
    return later.result()


def _recursion_baseline(problem: Problem) -> Solution | None:
    """The recursion baseline's answer; None where it does not plan the problem."""
    # a solver's modules load when it runs: optimizer.solve imports none it does not use
    from optimizer.recursion.plan import plan

    try:
        baseline = plan(problem).solution
    except SolverError as exc:  # a problem the baseline does not plan: start from the NLP's own guess
        log.info("no recursion baseline: %s", exc)
        return None
    if not baseline.is_feasible_status:
        log.info("recursion baseline not feasible (%s)", baseline.message)
    return baseline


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


def _search_and_polish(problem: Problem, options: NlpOptions, baseline: Callable[[], Solution | None],
                       searched: Callable[[], None] = lambda: None) -> Solution:
    """The search over switch places and placements, then the NLP from its best cell, and
    from the next cell, the recursion baseline and its own guess in turn until an answer is
    within SEARCH_ACCEPT of the best cell (issue 11): the best answer that passes
    its check; the best cell where the NLP finds none; infeasible only where no cell is
    feasible and the NLP fails from every start, naming the closest cell and what breaks.
    Each IPOPT run of a start is capped at SEARCH_ATTEMPT_CPU of CPU time.
    ``baseline()`` gives the recursion baseline (None where there is none): asked for only
    where that start is tried (it may still be planning: the cells, ready at once, go
    first); ``searched()`` is called when the search is done."""
    # a solver's modules load when it runs: optimizer.solve imports none it does not use
    from models.errors import McsynthError
    from optimizer.nlp.problem import solve_problem
    from optimizer.search import cell_solution, closest_cell, describe_cell, search

    started, cpu_started = time.perf_counter(), time.process_time()
    found = search(problem, _search_options(options))
    searched()
    record = found.summary()
    cell_answers: list[Solution] = []
    made: dict[int, Solution | None] = {}

    def start_of(k: int, cell: dict) -> Solution | None:
        """The checked motion of a cell on its own grid (made when first asked for)."""
        if k not in made:
            try:
                warm = cell_solution(problem, cell, found.nodes_per_phase)
            except McsynthError as exc:
                log.info("cell %s gives no start: %s", describe_cell(cell), exc)
                warm = None
            if warm is not None and not len(warm.samples.t):
                warm = None
            if warm is not None and warm.is_feasible_status:
                cell_answers.append(warm)
            made[k] = warm
        return made[k]

    distinct = _distinct_cells(found)
    cells = [(f"search cell {describe_cell(cell)}", k) for k, cell in enumerate(distinct)]
    # the best cell always; the next cell, the recursion start (the NLP's start before the
    # search) and the NLP's own guess only until an answer near the best cell is known
    # (each start is an NLP build and solve, 0.4 s on the leap; a cell's motion, 0.05 s; the
    # recursion baseline may still be planning, 11 s of CPU on a leap it finds no plan for)
    starts: list[tuple[str, int | None]] = [*cells, ("recursion", None), ("the NLP's own guess", None)]
    always = 1
    cpu_cap = min(float(options.ipopt.get("max_cpu_time", math.inf)), SEARCH_ATTEMPT_CPU)
    capped = options.replace(ipopt={**options.ipopt, "max_cpu_time": cpu_cap}, multistart=False)
    best: Solution | None = None
    last: Solution | None = None
    tried = []
    for k, (label, which) in enumerate(starts):
        if time.perf_counter() - started > options.max_wall_time:
            break
        spent = time.process_time() - cpu_started > SEARCH_POLISH_BUDGET
        if k >= always and best is not None and (
                found.best is None or best.objective.value <= found.best["value"] * (1 + SEARCH_ACCEPT) or spent):
            break
        if k >= always and spent and cell_answers:  # no start answered; a cell's checked motion will
            break
        warm = None
        if label == "recursion":
            warm = baseline()
            if warm is None or not warm.is_feasible_status:
                continue
        elif which is not None:
            warm = start_of(which, distinct[which])
            if warm is None:
                continue
        try:
            sol = solve_problem(problem, capped, warm_start=warm)
        except McsynthError as exc:
            tried.append(Start(label, "error", message=str(exc).splitlines()[0]))
            continue
        last = sol
        tried.append(Start(label, sol.status.value, objective=None if sol.objective is None else sol.objective.value,
                           wall_time_s=sol.solve.wall_time_s))
        if sol.is_feasible_status and (best is None or sol.objective.value < best.objective.value):
            best = sol
            best.solve = best.solve.with_(warm_start_from=label)
    record = replace(record, starts=tuple(tried))
    if best is not None:
        if found.best is not None:
            record = replace(record, nlp_improvement=(found.best["value"] - best.objective.value) / found.best["value"])
        best.solve = best.solve.with_(search=record)
        return best
    for k, cell in enumerate(distinct):  # the NLP answered from no start: every cell's own motion
        start_of(k, cell)
    if cell_answers:
        answer = min(cell_answers, key=lambda s: s.objective.value)
        answer.status = Status.FEASIBLE
        answer.message = (f"feasible: the search's best cell ({describe_cell(found.best)}), "
                          f"{problem.objective.kind} {answer.objective.value:.6g} "
                          f"{answer.objective.unit or ''}, not proven optimal: the NLP found no answer from "
                          f"any start ({'; '.join(f'{t.start}: {t.status}' for t in tried)})")
        answer.solve = answer.solve.with_(search=record)
        return answer
    if found.best is not None:
        # feasible cells, yet neither the NLP nor the finer grid of the start answered
        cell = found.best
        answer = cell_solution(problem, cell, found.nodes_per_phase)
        if answer.is_feasible_status:
            answer.status = Status.FEASIBLE
            answer.message = (f"feasible: the search's best cell ({describe_cell(cell)}) on its own grid, not "
                              "proven optimal: the NLP found no answer from any start")
            answer.solve = answer.solve.with_(search=record)
            return answer
    cell, why, holds = closest_cell(problem, found)
    solution = last if last is not None else cell_solution(problem, cell, found.nodes_per_phase)
    if found.best is None:
        # a closest cell whose motion holds every force row proves nothing infeasible: the NLP's starts failed
        solution.status = Status.FAILED if holds else Status.INFEASIBLE
        where = f"closest cell {describe_cell(cell)}: {why}" if cell is not None else why
        solution.message = (f"{solution.status.value}: no cell of the search ({record.cells_tried} cells) holds "
                            f"and the NLP fails from every start; {where}")
    solution.solve = solution.solve.with_(search=record)
    return solution


#: name -> solver, in order of preference
SOLVERS: dict[str, Solver] = {s.name: s for s in (NlpSolver(), RecursionSolver(), QpSolver())}


def default_solver() -> str:
    """The solver ``mcsynth solve`` uses without --solver: the NLP where it exists."""
    return "nlp" if "nlp" in SOLVERS else "recursion"


def get_solver(name: str) -> Solver:
    """The registered solver of that name; SolverError naming the available ones."""
    try:
        return SOLVERS[name]
    except KeyError:
        raise SolverError(f"unknown solver {name!r} (available: {', '.join(SOLVERS)})") from None


def attach_band(problem: Problem, solution: Solution) -> None:
    """Give a solution without one the feasible band of its own geometry (docs/physics.md §8): the
    problem with the solution's contact positions and switch points, for the phase portrait;
    on a prescribed motion, the feasible tension at each sample instead.

    Prescribed motions and plans without every transition have no band; a band that cannot be
    built is left out (logged), never an error of the solve.
    """
    if not len(solution.samples.t):
        return
    if problem.motion is not None:
        if solution.tension_interval is None:
            # a solver's modules load when it runs: optimizer.solve imports none it does not use
            from models.errors import McsynthError
            from optimizer.fixed_geometry.motion import motion_tension_interval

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
    from optimizer.fixed_geometry.band import feasible_band

    overrides = {}
    for name, contact in problem.contacts.items():
        solved = solution.contacts.get(name, {}).get("position")
        if solved is not None and any(abs(a - b) > 1e-12 for a, b in zip(solved, contact.position, strict=True)):
            overrides[f"contacts.{name}.position"] = [float(v) for v in solved]
    try:
        geometry = problem.with_overrides(overrides) if overrides else problem
        free = problem.search.switch_points
        solution.band = feasible_band(geometry, grid_points=BAND_POINTS_PER_PHASE * len(problem.phases),
                                      switch_s=[t.s for t in solution.transitions] if free else None)
    except McsynthError as exc:
        log.info("no feasible band for the phase portrait: %s", exc)


def verify(solution: Solution) -> CheckReport:
    """The answer's check (made once: a solver's own check of the answer as returned is
    taken as it is); a feasible/optimal answer that fails becomes "failed"."""
    report = solution.checked(dense=solution.dense is not None)
    if solution.is_feasible_status and not report.passed:
        worst = report.worst
        solution.message = (
            f"the {solution.solver} solver reported {solution.status.value}, but its answer fails the "
            f"physics check: {worst.message if worst else ', '.join(report.failed)}"
        )
        solution.status = Status.FAILED
        if worst is not None:
            solution.failure = Failure.from_violation(worst)
    return report
