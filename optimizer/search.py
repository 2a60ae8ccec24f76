"""A search over what is not convex in a free motion: switch points and contact positions.

With the switch points and the contact positions fixed, least effort and least time are
cone programs (:mod:`optimizer.fixed_geometry.convex`). What is left is a handful of numbers: for a
motion of two or three phases with free switch points, one or two switch places s_k;
for each contact free in a box, where in the box it sits (for one free along a segment,
where along it). The search lays a grid over them:

* switch places every ``step`` (1 cm) along the path, every ordered pair for three
  phases, and every ``fine_step`` (2.5 mm) over the first ``fine_span`` after each place
  where a one-contact phase becomes possible (just after a singular point of the board's
  leg, say: there the phase's feasible set is thin), at the problem's own placement; where
  more than ``max_grid_cells`` of them pass the screen, an evenly spread subset (a
  feasible set that is thin keeps its full resolution, a wide one is sampled coarser);
* each free contact at the corners and the centre of its box (the ends and the middle
  of its segment), one combination at a time (every combination for two free
  contacts), at the best cells' switch places (at every one where no cell holds);
* a pattern search around the best cells: their neighbours at half the step (at least
  5 mm), moving to the best, halving the spacing where none is better, down to the fine
  step.

Before any cone program, the screens of :mod:`optimizer.fixed_geometry.screen` leave out the cells that cannot hold
whatever the motion (a one-contact phase over a place where its contact alone cannot
carry the CoM at any speed, or whose entry speeds lead nowhere the next phase can take,
or which cannot last its ``min_duration``; a place out of reach; a phase that misses its
apex, or whose apex speed, the ``[search] apex_speed`` range where it is free, leads
nowhere; the map is made for the grid's placements, the few cells of the other
placements only pass the dead-place test).
The cells go to the sweeps' executor (Dask with a scheduler; else this process, or a
local process pool for a stage of more than ``pool_cells``).

The cells are upper bounds on the best motion up to their grid's discretisation (each
is an achievable motion; floors are met exactly on one contact, by the restrictions of
:func:`optimizer.fixed_geometry.convex.solve_with_floors` on two) and the best cell
starts the NLP, which then frees everything. The search applies to free-motion problems
with free switch points, two or three phases and an effort or time objective: a leap (a
phase on two contacts), and a walk of two or three steps whose apex speeds ``[search]
apex_speed`` frees (the brachiation), whose switch points are then as free as a leap's. A
walk whose apex speeds are given (each step one phase curve, the switches where the
curves cross), a longer walk and a prescribed motion have nothing to gain from it and
keep their own paths (qp takes a walk's switch points from the recursion baseline).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import logging
import math
import pathlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.errors import McsynthError, SolverError
from optimizer.fixed_geometry.screen import FeasibilityMap, dead_places, feasibility_map, screen_cells
from optimizer.options import Count, Positive, options_class
from optimizer.solution import SearchCell, SearchMap, SearchRecord, Status
from problems import problem_from_dict

logger = logging.getLogger(__name__)

#: Objectives the cone programs price a cell by.
SEARCH_OBJECTIVES = ("effort", "time")


#: [m] a spacing of the search
Length = Positive("m")


@options_class("search")
class SearchOptions:
    """Settings of the search.

    Parameters
    ----------
    step: [m] spacing of the switch places.
    fine_step: [m] spacing where a one-contact phase's feasible set is thin, and of the
        refinement around the best cells.
    fine_span: [m] how far past the start of such a stretch the fine spacing reaches.
    nodes_per_phase: grid points of each phase in a cell's cone program.
    screen_nodes: grid points of each phase on the screen of the grid's cells (0: no
        screen, every cell at ``nodes_per_phase``): the grid is solved at this coarser
        resolution first, and only its ``screen_top`` best cells again at full
        resolution (every cell, where none holds on the screen); placements and the
        pattern search work at full resolution. A cell at 10 points a phase costs about
        half one at 30 (the layout of a cell costs as much as its solve there).
    screen_top: cells of the screen solved again at full resolution.
    refine_top: best cells the pattern search starts from.
    placement_top: best cells of the problem's own placement tried at the other placements.
    max_grid_cells: cone programs of the grid at most: where more cells pass the screen, an
        evenly spread subset of them (the pattern search refines from the best).
    workers: processes of the local pool (1: this process).
    pool_cells: the local pool is used only for a stage of more cells than this: below,
        the pool's start-up and each task's re-reading of the problem cost more than the
        second process gains (the leap's 49 cells: 1.9 s in this process, 2.3 s on two
        workers; benchmarks/README.md).
    split_cells: a stage of at least this many cells (and at least 2) and at most
        ``pool_cells`` (with ``workers`` > 1) is shared between this process and the
        search's second process as they go (:func:`_shared`): a fork of this process
        (:class:`optimizer.runtime.executor.Helper`: the problem is not re-read), made when
        the search starts and kept for all its stages (a fork costs about 25 ms, a stage's
        cells sent to it and back well under 1 ms); it makes the grid's feasibility map
        while this process lays out the grid's cells.
    scheduler: a Dask scheduler address (or ``distributed.Client``): cells go there.
    chunk: cells per task.
    map_step: [m] spacing of the :class:`FeasibilityMap`.
    """

    step: Length = 0.01
    fine_step: Length = 0.0025
    fine_span: Length = 0.02
    nodes_per_phase: Count(2) = 30
    screen_nodes: Count(0) = 10
    screen_top: Count(1) = 4
    refine_top: Count(0) = 2
    placement_top: Count(0) = 3
    max_grid_cells: Count(1) = 40
    workers: Count(1) = 2
    pool_cells: Count(0) = 200
    split_cells: Count(0) = 2
    scheduler: Any = None
    chunk: Count(1) = 16
    map_step: Length = 0.002


def applies(problem: Any) -> bool:
    """Whether the search has anything to add (see the module docstring)."""
    return (problem.motion is None and bool(problem.search.switch_points)
            and 2 <= len(problem.phases) <= 3 and problem.objective.kind in SEARCH_OBJECTIVES
            and not _curves_fixed(problem))


def _curves_fixed(problem: Any) -> bool:
    """Whether every phase is on one contact with its apex speed given: each phase's curve
    is then one curve, and the switch points are where neighbouring curves cross (a walk
    whose apex speeds ``[search] apex_speed`` frees has its switch points as free as a leap's)."""
    return problem.search.apex_speed is None and all(
        len(ph.contacts) == 1 and ph.apex is not None for ph in problem.phases)


# ---------------------------------------------------------------------------
# the cells


def contact_positions(problem: Any) -> list[dict[str, list[float]]]:
    """Contact placements to try: each free contact at the corners and the centre of its
    box (ends and middle of its segment); the problem's own placement first."""
    options: list[list[tuple[str, list[float]]]] = []
    for name, cs in problem.search.contacts.items():
        if cs.position_box is not None:
            (x0, z0), (x1, z1) = cs.position_box
            pts = [[0.5 * (x0 + x1), 0.5 * (z0 + z1)], [x0, z0], [x1, z0], [x0, z1], [x1, z1]]
        elif cs.along is not None:
            (x0, z0), (x1, z1) = cs.along
            pts = [[0.5 * (x0 + x1), 0.5 * (z0 + z1)], [x0, z0], [x1, z1]]
        else:
            continue
        own = [float(v) for v in problem.contacts[name].position]
        if all(any(abs(a - b) > 1e-12 for a, b in zip(own, p, strict=True)) for p in pts):
            pts.insert(0, own)
        options.append([(name, p) for p in pts])
    if not options:
        return [{}]
    return [dict(combo) for combo in itertools.product(*options)]


_PLACED: dict[tuple[int, str], tuple[Any, Any]] = {}


def _placed(problem: Any, position: dict[str, list[float]]) -> Any:
    """The problem with its free contacts at ``position`` (kept per problem and placement: a
    placement is validated afresh, about 10 ms, and the search asks for each many times)."""
    if not position:
        return problem
    key = (id(problem), _key(position, ()))
    hit = _PLACED.get(key)
    if hit is None or hit[0] is not problem:
        hit = (problem, problem.with_overrides({f"contacts.{k}.position": v for k, v in position.items()}))
        _PLACED[key] = hit
        if len(_PLACED) > 32:
            _PLACED.pop(next(iter(_PLACED)))
    return hit[1]


def switch_places(problem: Any, options: SearchOptions, dead: list[np.ndarray], s_fine: np.ndarray) -> np.ndarray:
    """[m] the switch places of the grid (see the module docstring)."""
    lo, hi = problem.s_start, problem.s_stop
    places = list(np.arange(lo + options.step, hi - 0.25 * options.step, options.step))
    for i, d in enumerate(dead):
        if len(problem.phase_contacts(i)) != 1:
            continue
        starts = np.flatnonzero(d[:-1] & ~d[1:]) + 1  # dead -> live
        for k in starts:
            a = s_fine[k]
            places += list(np.arange(a, min(a + options.fine_span, hi), options.fine_step))
    # the grid loads when a search runs: dead_places, read by the recursion, needs none of it
    from optimizer.fixed_geometry.grid import sorted_unique

    arr = sorted_unique(np.round(np.asarray(places, float), 9))
    return arr[(arr > lo + 1e-6) & (arr < hi - 1e-6)]


def _combinations(problem: Any, places: np.ndarray, n_sw: int, dead: list[np.ndarray],
                  s_fine: np.ndarray) -> list[tuple[float, ...]]:
    """The grid's cells: every ordered tuple of switch places. On a walk (every phase on one
    contact) its grid spans the whole path (brachiation's 2.3 m: 30 000 pairs, all but a
    few thousand with a hand out of reach), so each switch's places are first cut to those
    where the phases on either side hold and which lie between their apexes: the cells left
    out are ones :func:`screen_cells` would leave out, unrecorded (a leap's keep their record)."""
    if any(len(problem.phase_contacts(i)) != 1 for i in range(len(problem.phases))):
        return list(itertools.combinations(places, n_sw))
    counts = [np.concatenate([[0], np.cumsum(d)]) for d in dead]
    a = np.searchsorted(s_fine, places, side="left")
    b = np.searchsorted(s_fine, places, side="right")
    last = len(problem.phases) - 1
    options = []
    for k in range(n_sw):
        ok = (counts[k][b] == counts[k][a]) & (counts[k + 1][b] == counts[k + 1][a])
        if k == 0:
            ok &= counts[0][b] == 0  # the first phase from the start
        if k == n_sw - 1:
            ok &= counts[last][-1] == counts[last][a]  # the last phase to the end
        for i in (k, k + 1):
            if problem.phases[i].apex is not None:
                ok &= (places >= problem.apex_s(i)) if i == k else (places <= problem.apex_s(i))
        options.append(places[ok])
    return [sw for sw in itertools.product(*options) if all(x < y for x, y in zip(sw, sw[1:], strict=False))]


def _thin(todo: list[tuple[str, tuple[float, ...]]], most: int) -> list[tuple[str, tuple[float, ...]]]:
    """At most ``most`` of the cells, spread evenly: a cell is kept where no kept one lies
    within d in every switch place, d growing from 1 cm until few enough are kept. A kept
    cell that close lies in the same box of side d or a neighbouring one: only those are
    compared (a walk's thousand cells)."""
    pts = [tuple(float(v) for v in sw) for _, sw in todo]
    for d in (0.01, 0.015, 0.02, 0.03, 0.04, 0.06, 0.08, 0.12):
        kept: list[int] = []
        boxes: dict[tuple[int, ...], list[int]] = {}
        for k, p in enumerate(pts):
            home = tuple(math.floor(v / d) for v in p)
            if all(max(abs(a - b) for a, b in zip(pts[j], p, strict=True)) >= d - 1e-9
                   for off in itertools.product((-1, 0, 1), repeat=len(p))
                   for j in boxes.get(tuple(h + o for h, o in zip(home, off, strict=True)), ())):
                kept.append(k)
                boxes.setdefault(home, []).append(k)
        if len(kept) <= most:
            break
    return [todo[k] for k in kept]


@dataclass(frozen=True)
class SearchTask:
    """Cells of one contact placement, sent to a worker (picklable)."""

    raw: dict
    source: str | None
    position: dict[str, list[float]]
    switches: tuple[tuple[float, ...], ...]
    objective: str
    nodes_per_phase: int
    keys: tuple[str, ...]
    params: dict = field(default_factory=dict)
    #: switch places of the cells of the stage this task is part of (its own where empty):
    #: their phases are laid out together before its first cell (a task shared out cell
    #: by cell still lays out the stage's phases once)
    ahead: tuple[tuple[float, ...], ...] = ()


def evaluate_cells(task: SearchTask) -> list[dict[str, Any]]:
    """One cone program per cell of a task (a worker's entry: the problem is read from the task)."""
    problem = problem_from_dict(task.raw, None if task.source is None else pathlib.Path(task.source))
    return _evaluate(problem, task)


def _evaluate(problem: Any, task: SearchTask) -> list[dict[str, Any]]:
    """The cells of a task on ``problem`` (the problem the task was made from)."""
    # the programs load when a search runs: dead_places, read by the recursion, needs none
    from optimizer.fixed_geometry.convex import phase_durations, solve_with_floors
    from optimizer.fixed_geometry.lp import _reach_failure
    from optimizer.fixed_geometry.programs import build_grid

    problem = _placed(problem, task.position)
    out = []
    n = len(problem.phases)
    _lay_out_ahead(problem, task.ahead or task.switches, task.nodes_per_phase)
    for key, sw in zip(task.keys, task.switches, strict=True):
        cell = {"key": key, "switch_s": list(sw), "position": task.position}
        try:
            grid = build_grid(problem, switch_s=sw, phase_points=[task.nodes_per_phase] * n)
            reach = _reach_failure(grid)
            if reach is not None:  # the screen tests the places on its own grid only
                out.append({**cell, "status": "infeasible", "value": None, "why": reach[0]})
                continue
            res, how = solve_with_floors(grid, task.objective)
        except McsynthError as exc:
            out.append({**cell, "status": "error", "value": None, "why": str(exc).splitlines()[0]})
            continue
        if res.status == Status.OPTIMAL:
            durations = phase_durations(grid, res.x[grid.n:2 * grid.n])
            out.append({**cell, "status": "feasible", "value": res.value, "duration": res.duration,
                        "phase_durations": durations.tolist(), "restriction": how})
        else:
            why = FLOORS_ONLY if how == "restricted" else res.raw
            out.append({**cell, "status": "infeasible", "value": None, "why": why})
    return out


#: a cell's "why" where the cone program has a motion, but only without the restrictions of the phase floors
FLOORS_ONLY = "only without the floors' restrictions"

_AHEAD: dict[tuple, Any] = {}


def _lay_out_ahead(problem: Any, switches: tuple[tuple[float, ...], ...], nodes: int) -> None:
    """The phases of cells ``switches`` laid out together (:func:`lay_out_phases`), once per
    problem and set of cells (a stage shared out cell by cell asks for them at every cell)."""
    # the grid loads when a search runs: dead_places, read by the recursion, needs none of it
    from optimizer.fixed_geometry.grid import lay_out_phases

    key = (id(problem), nodes, switches)
    if _AHEAD.get(key) is problem:
        return
    lay_out_phases(problem, switches, [nodes] * len(problem.phases))
    _AHEAD[key] = problem
    if len(_AHEAD) > 16:
        _AHEAD.pop(next(iter(_AHEAD)))


def _evaluate_all(problem: Any, tasks: Sequence[SearchTask]) -> list[dict[str, Any]]:
    return [cell for task in tasks for cell in _evaluate(problem, task)]


def _halves(tasks: Sequence[SearchTask]) -> tuple[list[SearchTask], list[SearchTask]]:
    """The tasks' cells in two halves of (nearly) equal size, every other cell to each: the
    other process's the larger by one where a task's count is odd (this one lays out the
    stages between)."""
    mine: list[SearchTask] = []
    theirs: list[SearchTask] = []
    for task in tasks:
        for part, start in ((theirs, 0), (mine, 1)):
            keys = task.keys[start::2]
            if keys:
                part.append(dataclasses.replace(task, switches=task.switches[start::2], keys=keys))
    return mine, theirs


def _shared(problem: Any, tasks: Sequence[SearchTask], helper: Any) -> list[dict[str, Any]]:
    """The tasks' cells shared out between this process and ``helper`` as they go: the helper
    takes them from the front, a third of those left at a time (the last ones one by one),
    this process one at a time from the back, until they meet. A cell's cost varies five
    times over (a bound that fails costs no cone program, a cone program that fails stops
    early), so halves fixed in advance leave one process waiting; here the two end within
    about a cell of each other. Each cell's answer is its own, whichever process solves it."""
    units = [dataclasses.replace(t, switches=(sw,), keys=(key,), ahead=t.ahead or t.switches)
             for t in tasks for sw, key in zip(t.switches, t.keys, strict=True)]
    front, back = 0, len(units)
    cells: list[dict[str, Any]] = []
    busy = False
    while True:
        if busy and helper.ready():
            cells += helper.result()
            busy = False
        if not busy and front < back:
            take = max(1, (back - front) // 3)
            helper.submit(units[front:front + take])
            front += take
            busy = True
        if front >= back:
            break
        back -= 1
        cells += _evaluate_all(problem, units[back:back + 1])
    if busy:
        cells += helper.result()
    return cells


@dataclass(frozen=True)
class _MapJob:
    """The feasibility map of a placement on the map's points ``s``, made by the helper."""

    position: dict[str, list[float]]
    s: np.ndarray


def _helper_job(problem: Any, job: Any) -> Any:
    """What the search's second process does with a job: a map, or the cells of tasks."""
    if isinstance(job, _MapJob):
        return feasibility_map(_placed(problem, job.position), job.s)
    return _evaluate_all(problem, job)


class _Second:
    """The search's second process (:class:`optimizer.runtime.executor.Helper`), forked when
    first asked for and kept for the search's later stages."""

    def __init__(self, problem: Any) -> None:
        self.problem = problem
        self.helper = None

    def get(self):
        # the programs load when a search runs: dead_places, read by the recursion, needs none
        from optimizer.runtime.executor import Helper

        if self.helper is None:
            self.helper = Helper(_helper_job, self.problem)
        return self.helper

    def close(self) -> None:
        if self.helper is not None:
            self.helper.close()
            self.helper = None


def _run(tasks: list[SearchTask], options: SearchOptions, problem: Any = None,
         second: _Second | None = None) -> list[dict[str, Any]]:
    """The cells of the tasks, on the sweeps' executor (:mod:`optimizer.runtime.executor`), or
    on this process and a second one (``options.split_cells``: the search's ``second``, else a
    fork for these tasks alone); in the tasks' order."""
    # the programs load when a search runs: dead_places, read by the recursion, needs none
    from optimizer.runtime.executor import Background, connect, run_tasks

    cells: list[dict[str, Any]] = []
    if not tasks:
        return cells

    def collect(task: SearchTask, result: list[dict[str, Any]]) -> None:
        cells.extend(result)

    if options.scheduler is not None:
        client, own = connect(options.scheduler)
        try:
            run_tasks(tasks, evaluate_cells, collect, client=client,
                      key=lambda t: "mcsynth-search-" + hashlib.sha256("".join(t.keys).encode()).hexdigest()[:20])
        finally:
            if own:
                client.close()
    else:
        count = sum(len(t.keys) for t in tasks)
        if count > options.pool_cells and len(tasks) > 1 and options.workers > 1:
            run_tasks(tasks, evaluate_cells, collect, workers=options.workers)
        elif problem is not None and options.workers > 1 and count >= max(options.split_cells, 2):
            if second is not None:
                cells = _shared(problem, tasks, second.get())
            else:
                mine, theirs = _halves(tasks)
                with Background(_evaluate_all, problem, theirs) as other:
                    cells = _evaluate_all(problem, mine)
                    cells += other.result()
        elif problem is not None:
            cells = _evaluate_all(problem, tasks)
        else:
            run_tasks(tasks, evaluate_cells, collect)
    order = {key: k for k, key in enumerate(key for t in tasks for key in t.keys)}
    return sorted(cells, key=lambda c: order[c["key"]])


# ---------------------------------------------------------------------------
# the search


@dataclass
class SearchResult:
    """What the search found.

    Attributes
    ----------
    cells: every cell: switch_s, position, status ("feasible", "infeasible",
        "screened", "error"), value (objective [N^2 s] or [s]) where feasible, why not.
    best: the best feasible cell (None where none).
    objective: what the cells minimised.
    wall_time: [s].
    nodes_per_phase: grid points of each phase in a cell.
    screen_nodes: grid points of each phase on the grid's screen (0: no screen). A cell
        the screen left out has status "screened" and its screen's value (None: no
        motion there) as ``screen_value``; a cell solved again has both values.
    """

    cells: list[dict[str, Any]]
    best: dict[str, Any] | None
    objective: str
    wall_time: float
    nodes_per_phase: int
    screen_nodes: int = 0

    @property
    def feasible(self) -> list[dict[str, Any]]:
        return [c for c in self.cells if c["status"] == "feasible"]

    def ranked(self) -> list[dict[str, Any]]:
        return sorted(self.feasible, key=lambda c: c["value"])

    def summary(self) -> SearchRecord:
        """The search's record in ``solution.json``'s ``solve`` block (SOLUTION_SCHEMA.md)."""
        solved = [c for c in self.cells if c["status"] in ("feasible", "infeasible")]
        best, found_map = None, None
        if self.best is not None:
            best = SearchCell(tuple(self.best["switch_s"]), {k: tuple(v) for k, v in self.best["position"].items()})
            # The map of the best placement: every cell over the switch places (for the figure).
            pos = self.best["position"]
            same = [c for c in self.cells if c["position"] == pos]
            screen = None
            if self.screen_nodes:
                # the screen's value where it is all there is (a cell solved again has its own)
                screen = tuple(c.get("screen_value") if c["status"] == "screened" else None for c in same)
            found_map = SearchMap(position={k: tuple(v) for k, v in pos.items()},
                                  switch_s=tuple(tuple(c["switch_s"]) for c in same),
                                  value=tuple(c["value"] if c["status"] == "feasible" else None for c in same),
                                  stage=tuple(c["stage"] for c in same), screen_value=screen)
        return SearchRecord(
            objective=self.objective, cells_tried=len(self.cells), cells_solved=len(solved),
            cells_screened=sum(c["status"] == "screened" for c in self.cells), cells_feasible=len(self.feasible),
            nodes_per_phase=self.nodes_per_phase, screen_nodes_per_phase=self.screen_nodes,
            cells_on_screen=sum("screen_value" in c for c in self.cells), wall_time_s=self.wall_time,
            best_value=None if self.best is None else self.best["value"], best_cell=best, map=found_map,
        )


def _key(position: dict[str, list[float]], sw: Sequence[float]) -> str:
    pos = ";".join(f"{k}={v[0]:.6f},{v[1]:.6f}" for k, v in sorted(position.items()))
    return f"{pos}|{_switch_key(sw)}"


def _switch_key(sw: Sequence[float]) -> str:
    """The switch places' part of a cell's :func:`_key` (after its placement's)."""
    return ",".join(f"{v:.6f}" for v in sw)


def search(problem: Any, options: SearchOptions | None = None,
           progress: Callable[[str], None] | None = None) -> SearchResult:
    """Search the switch places and contact placements of a problem (module docstring).

    Raises
    ------
    SolverError: a problem the search does not apply to (:func:`applies`).
    """
    if options is None:
        options = SearchOptions()
    second = _Second(problem)
    try:
        return _search(problem, options, progress, second)
    finally:
        second.close()


def _search(problem: Any, options: SearchOptions, progress: Callable[[str], None] | None,
            second: _Second) -> SearchResult:
    """:func:`search`, splitting its stages with ``second``."""
    if not applies(problem):
        raise SolverError(
            f"the search needs a free motion with free switch points, two or three phases, a two-contact phase or "
            f"free apex speeds, and an effort or time objective; problem {problem.name} has {len(problem.phases)} "
            f"phases, objective {problem.objective.kind}"
        )
    started = time.perf_counter()
    objective = problem.objective.kind
    n_sw = len(problem.phases) - 1
    s_fine = np.linspace(problem.s_start, problem.s_stop, int(math.ceil((problem.s_stop - problem.s_start) / 1e-3)) + 1)
    s_map = np.linspace(problem.s_start, problem.s_stop,
                        int(math.ceil((problem.s_stop - problem.s_start) / options.map_step)) + 1)
    cells: list[dict[str, Any]] = []
    tasks: list[SearchTask] = []
    seen: set[str] = set()
    dead_of: dict[str, list[np.ndarray]] = {}

    maps: dict[str, FeasibilityMap] = {}
    mapping: dict[str, Any] = {}  # placement -> the helper making its map
    stages: dict[str, str] = {}
    helping = options.scheduler is None and options.workers > 1

    def plan(position: dict[str, list[float]], combos, stage: str, nodes: int | None = None) -> None:
        placed = _placed(problem, position)
        pkey = _key(position, ())
        if pkey not in dead_of:
            dead_of[pkey] = dead_places(placed, s_fine)
        dead = dead_of[pkey]
        todo = []
        fresh = []
        for sw in combos:
            sw = tuple(float(v) for v in sw)
            key = pkey + _switch_key(sw)  # _key(position, sw), its placement's part made once
            if key not in seen:
                seen.add(key)
                fresh.append((key, sw))
        whys = screen_cells(placed, np.array([sw for _, sw in fresh], float).reshape(len(fresh), n_sw), dead, s_fine)
        # the map (0.07 s a placement on the leap) pays only where it screens many cells:
        # the few cells of another placement go to the cone programs as they are
        if pkey not in maps and stage == "grid":
            maps[pkey] = mapping.pop(pkey).result() if pkey in mapping else feasibility_map(placed, s_map)
        fmap = maps.get(pkey)
        if fmap is not None:
            rest = [c for c, why in enumerate(whys) if why is None]
            for c, why in zip(rest, fmap.why_not_many(placed, np.array([fresh[c][1] for c in rest], float).reshape(
                    len(rest), n_sw)), strict=True):
                whys[c] = why
        for (key, sw), why in zip(fresh, whys, strict=True):
            if why is not None:
                cells.append({"key": key, "switch_s": list(sw), "position": position, "status": "screened",
                              "stage": stage,
                              "value": None, "why": why})
            else:
                todo.append((key, sw))
        if stage == "grid" and len(todo) > options.max_grid_cells:
            todo = _thin(todo, options.max_grid_cells)
        for key, _ in todo:
            stages[key] = stage
        for i in range(0, len(todo), options.chunk):
            part = todo[i:i + options.chunk]
            tasks.append(SearchTask(problem.raw, None if problem.source is None else str(problem.source), position,
                                    tuple(sw for _, sw in part), objective, nodes or options.nodes_per_phase,
                                    tuple(k for k, _ in part)))

    screening = 0 < options.screen_nodes < options.nodes_per_phase

    def coarse(position: dict[str, list[float]]) -> None:
        nonlocal tasks
        pkey = _key(position, ())
        if helping and pkey not in maps:  # the map made beside this process's layout of the cells
            helper = second.get()
            helper.submit(_MapJob(position, s_map))
            mapping[pkey] = helper
        if pkey not in dead_of:
            dead_of[pkey] = dead_places(_placed(problem, position), s_fine)
        dead = dead_of[pkey]
        places = switch_places(problem, options, dead, s_fine)
        combos = _combinations(problem, places, n_sw, dead, s_fine)
        if not screening:
            plan(position, combos, "grid")
            return
        # the screen: every cell at screen_nodes, then its best again at full resolution
        pending, tasks = tasks, []
        plan(position, combos, "grid", options.screen_nodes)
        mine, tasks = tasks, pending
        screened = _run(mine, options, problem, second)
        held = sorted((c for c in screened if c["status"] == "feasible"), key=lambda c: c["value"])
        # the best of the screen, screen_top at a time, until one holds at full resolution
        # (a cell by a boundary of the feasible set may hold on the coarse grid only); where
        # none does, every cell of the screen
        full: dict[str, dict[str, Any]] = {}
        for k in range(0, len(held), options.screen_top):
            part = _run(_tasks_of(position, held[k:k + options.screen_top]), options, problem, second)
            full.update((c["key"], c) for c in part)
            if any(c["status"] == "feasible" for c in part):
                break
        else:
            rest = [c for c in screened if c["status"] == "infeasible"]
            full.update((c["key"], c) for c in _run(_tasks_of(position, rest), options, problem, second))
        for c in screened:
            c["screen_value"] = c["value"]
            if c["key"] in full:
                c.update(full[c["key"]])
            elif c["status"] != "error":
                c.update(status="screened", value=None, why=(
                    f"{'below the best' if c['screen_value'] is not None else 'no motion'} on the screen at "
                    f"{options.screen_nodes} points a phase"))
        cells.extend(screened)

    def _tasks_of(position: dict[str, list[float]], chosen: list[dict[str, Any]]) -> list[SearchTask]:
        out = []
        for i in range(0, len(chosen), options.chunk):
            part = chosen[i:i + options.chunk]
            out.append(SearchTask(problem.raw, None if problem.source is None else str(problem.source), position,
                                  tuple(tuple(c["switch_s"]) for c in part), objective, options.nodes_per_phase,
                                  tuple(c["key"] for c in part)))
        return out

    def ranked() -> list[dict[str, Any]]:
        return sorted((c for c in cells if c["status"] == "feasible"), key=lambda c: c["value"])

    def inside(sw) -> bool:
        return all(a < b - 1e-9 for a, b in zip((problem.s_start, *sw), (*sw, problem.s_stop), strict=True))

    # A: every switch place of the grid at the problem's own placement
    positions = contact_positions(problem)
    coarse(positions[0])
    if progress:
        progress(f"search: {len(cells) + sum(len(t.keys) for t in tasks)} cells, {len(cells)} screened out")
    cells += _run(tasks, options, problem, second)
    # B: the other placements at the best cells' switch places (or everywhere, where no
    # cell held at the first one)
    tasks = []
    top = ranked()[:options.placement_top]
    if screening:  # the next best of the screen where few cells were solved again
        chosen = {c["key"] for c in top}
        top += sorted((c for c in cells if c.get("screen_value") is not None and c["key"] not in chosen),
                      key=lambda c: c["screen_value"])[:options.placement_top - len(top)]
    for position in positions[1:]:
        if top:
            plan(position, [tuple(c["switch_s"]) for c in top], "placement")
        else:
            coarse(position)
    cells += _run(tasks, options, problem, second)
    # C: a pattern search around the best cells: the neighbours at spacing h, moving to a
    # better one, halving h where none is better, down to fine_step / 2
    starts = ranked()[:options.refine_top]
    h = max(0.5 * options.step, 0.005)
    centres = [c for c in starts]
    while centres and h >= options.fine_step - 1e-12:
        tasks = []
        for c in centres:
            combos = [tuple(v + h * k for v, k in zip(c["switch_s"], ks, strict=True))
                      for ks in itertools.product((-1, 0, 1), repeat=n_sw) if any(ks)]
            plan(c["position"], [sw for sw in combos if inside(sw)], "refine")
        cells += _run(tasks, options, problem, second)
        best_now = ranked()[0]
        if all(best_now is not c for c in centres):
            centres = [best_now]  # moved: the same spacing around the new best
        else:
            centres = [best_now]
            h *= 0.5
    for c in cells:
        c.setdefault("stage", stages.get(c["key"], "grid"))
    feasible = [c for c in cells if c["status"] == "feasible"]
    best = min(feasible, key=lambda c: c["value"]) if feasible else None
    result = SearchResult(cells, best, objective, time.perf_counter() - started, options.nodes_per_phase,
                          options.screen_nodes if screening else 0)
    logger.info("search of %s: %d cells, %d feasible, best %s in %.2f s", problem.name, len(cells), len(feasible),
                None if best is None else f"{best['value']:.6g} at {best['switch_s']}", result.wall_time)
    return result


def cell_solution(problem: Any, cell: dict[str, Any], nodes_per_phase: int = 100, with_band: bool = False):
    """The checked Solution (solver "qp") of one cell: its placement, its switch places."""
    # the programs load when a search runs: dead_places, read by the recursion, needs none
    from optimizer.fixed_geometry.programs import build_grid, solve_on_grid

    placed = _placed(problem, cell["position"])
    grid = build_grid(placed, nodes_per_phase * len(problem.phases), switch_s=cell["switch_s"])
    return solve_on_grid(grid, problem.objective.kind, with_band=with_band)


def closest_cell(problem: Any, result: SearchResult, limit: int = 24) -> tuple[dict[str, Any] | None, str, bool]:
    """Where no cell is feasible: the cell with the largest worst margin (an LP each, on up
    to ``limit`` of the solved cells), what breaks there (the elastic LP's sentence), and
    whether a motion there holds every force row after all (the cell fell to the phase
    floors' restrictions or its cone program's end, which proves no infeasibility)."""
    # the programs load when a search runs: dead_places, read by the recursion, needs none
    from optimizer.fixed_geometry.programs import build_grid, max_margin, solve_on_grid

    pool = [c for c in result.cells if c["status"] == "infeasible"]
    if not pool:
        pool = [c for c in result.cells if c["status"] == "screened"]
        if not pool:
            return None, "no cell could be laid out", False
        c = pool[len(pool) // 2]
        return c, c["why"], False
    pick = pool if len(pool) <= limit else [pool[int(k)] for k in np.linspace(0, len(pool) - 1, limit)]
    best, best_margin = None, -math.inf
    n = len(problem.phases)
    for c in pick:
        try:
            placed = _placed(problem, c["position"])
            margin, _, _ = max_margin(placed, None, result.nodes_per_phase * n, c["switch_s"])
        except McsynthError:
            continue
        if math.isfinite(margin) and margin > best_margin:
            best, best_margin = c, margin
    if best is None:
        return pool[0], pool[0].get("why", ""), False
    placed = _placed(problem, best["position"])
    grid = build_grid(placed, result.nodes_per_phase * n, switch_s=best["switch_s"])
    sol = solve_on_grid(grid, "feasibility", with_band=False)
    if sol.is_feasible_status:
        # every row holds there: what the cell's cone program could not meet is the floors or its own end
        return best, _why_cone_failed(problem, best, result.objective), True
    return best, sol.message, False


def _why_cone_failed(problem: Any, cell: dict[str, Any], objective: str) -> str:
    """What stopped a cell whose motion holds every row (the feasibility LP) from counting as feasible."""
    floors = ", ".join(f"{ph.name} >= {ph.min_duration:g} s" for ph in problem.phases if ph.min_duration)
    if cell.get("why") == FLOORS_ONLY:
        return (f"a motion holds every force row there, but none the convex restrictions admit meets the phase "
                f"floors ({floors})")
    return f"a motion holds every force row there, but its {objective} cone program ended {cell.get('why')}"


def describe_cell(cell: dict[str, Any]) -> str:
    """"s = 0.311, 0.397 m, board at (0.05, 0.55) m" for a message."""
    text = "s = " + ", ".join(f"{v:.4g}" for v in cell["switch_s"]) + " m"
    for name, p in cell["position"].items():
        text += f", {name} at ({p[0]:.4g}, {p[1]:.4g}) m"
    return text


__all__ = ["SEARCH_OBJECTIVES", "SearchOptions", "SearchResult", "applies", "cell_solution", "closest_cell",
           "contact_positions", "dead_places", "describe_cell", "search", "switch_places"]
