"""The search over switch places and placements, and the NLP polishing from it (optimizer/search.py)."""


import collections

import numpy as np
import pytest
from builders import REPO

from optimizer.fixed_geometry.convex import solve_with_floors
from optimizer.fixed_geometry.programs import build_grid
from optimizer.fixed_geometry.screen import feasibility_map
from optimizer.search import SearchOptions, applies, contact_positions, search
from optimizer.solution import Status
from problems import load_problem


@pytest.fixture(scope="module")
def leap():
    return load_problem("leap")


@pytest.fixture(scope="module")
def found(leap):
    return search(leap, SearchOptions(workers=1))


def test_the_search_applies_to_free_leaps_and_to_walks_with_free_apex_speeds(leap):
    assert applies(leap)
    assert not applies(load_problem("stairs")) and not applies(load_problem("swing"))
    # a walk of three swings whose apex speeds [search] frees; with them fixed (or on the
    # arc_line walk, whose apex speeds are given) each switch is where two curves cross
    brachiation = load_problem("brachiation")
    assert applies(brachiation)
    assert not applies(brachiation.with_overrides({"search.apex_speed": None}))
    assert not applies(load_problem("arc_line"))
    assert not applies(leap.with_overrides({"search.switch_points": False, "phases[0].s_end": 0.33,
                                            "phases[1].s_end": 0.42}))
    # the board's box: its corners and centre (the problem's own placement is the centre)
    places = contact_positions(leap)
    assert len(places) == 5 and places[0] == {"board": [0.0, 0.45]}
    assert {tuple(p["board"]) for p in places[1:]} == {(-0.05, 0.35), (0.05, 0.35), (-0.05, 0.55), (0.05, 0.55)}


@pytest.mark.slow
def test_search_of_the_leap_finds_the_flight_after_the_singular_point(leap, found):
    summary = found.summary()
    assert summary.cells_feasible > 10
    assert summary.cells_tried == summary.cells_screened + summary.cells_solved
    # the grid's 30 cells on the screen at 10 points a phase, its best again at 30
    assert summary.screen_nodes_per_phase == 10 and summary.cells_on_screen == 30
    s1, s2 = found.best["switch_s"]
    # the board alone carries the CoM only after its leg lies along the path (s = 0.310)
    assert 0.30 < s1 < 0.33 and 0.38 < s2 < 0.43
    # every feasible cell's flight lasts at least its floor (the exact one-contact bound)
    assert all(c["phase_durations"][1] >= 0.15 * (1 - 1e-6) for c in found.feasible)
    # the map: as many values as cells at the best placement, blank where infeasible
    m = summary.map
    assert len(m.switch_s) == len(m.value) and min(v for v in m.value if v is not None) == found.best["value"]


@pytest.mark.slow
def test_the_coarse_screen_finds_the_best_cell_of_the_full_grid(leap):
    """Screening the grid at 10 points a phase and solving only its best cells again at 30
    ends at the same best cell, to the bit, as solving every cell at 30: on the leap and on
    the first and third variants of bench_leap_variants.py (seed 11), whose best cells lie
    elsewhere (s = 0.327, 0.327 m and 0.1325, 0.135 m)."""
    import importlib.util

    from problems import problem_from_dict

    path = REPO / "benchmarks" / "bench_leap_variants.py"
    spec = importlib.util.spec_from_file_location("bench_leap_variants", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rng = np.random.default_rng(11)
    drawn = [problem_from_dict(bench.variant(leap.raw, rng, False)[0], leap.source) for _ in range(3)]
    variants = [leap, drawn[0], drawn[2]]
    bests = set()
    for problem in variants:
        screened = search(problem, SearchOptions(workers=1))
        full = search(problem, SearchOptions(workers=1, screen_nodes=0))
        bests.add(tuple(full.best["switch_s"]))
        assert screened.best["switch_s"] == full.best["switch_s"]
        assert screened.best["position"] == full.best["position"]
        assert screened.best["value"] == full.best["value"]
        # fewer cone programs at full resolution
        assert screened.summary().cells_solved < full.summary().cells_solved
    assert len(bests) == 3


@pytest.mark.slow
def test_the_screen_leaves_out_only_cells_without_a_motion(leap):
    # property: a cell the feasibility map rules out has no motion on a finer cell grid either
    fmap = feasibility_map(leap, np.linspace(leap.s_start, leap.s_stop, 316))
    rng = np.random.default_rng(7)
    checked = 0
    while checked < 16:
        s1, s2 = np.sort(rng.uniform(leap.s_start + 0.02, leap.s_stop - 0.02, 2))
        if s2 - s1 < 0.02 or fmap.why_not(leap, [s1, s2]) is None:
            continue
        grid = build_grid(leap, switch_s=[s1, s2], phase_points=[80, 80, 80])
        res, _ = solve_with_floors(grid)
        assert res.status != Status.OPTIMAL, (s1, s2, fmap.why_not(leap, [s1, s2]))
        checked += 1


@pytest.mark.slow
@pytest.mark.parametrize("apex_speed", [(1.0, 2.5), (1.2, 1.5)])
def test_a_walks_screens_leave_out_only_cells_without_a_motion(apex_speed):
    """Property over random cells of the brachiation (three swings, one hand each), its apex
    speeds free in the file's range and in a narrow one: a cell the screens leave out (a
    hold out of reach, a phase that misses its apex, no speed the map lets through) is one
    where the qp, solving it directly on a finer grid with reach checked, finds no motion."""
    from models.errors import McsynthError
    from optimizer.fixed_geometry.programs import solve_on_grid
    from optimizer.fixed_geometry.screen import dead_places, screen_cells

    problem = load_problem("brachiation").with_overrides({"search.apex_speed": list(apex_speed)})
    s_fine = np.linspace(problem.s_start, problem.s_stop, 2276)
    dead = dead_places(problem, s_fine)
    fmap = feasibility_map(problem, np.linspace(problem.s_start, problem.s_stop, 1138))
    rng = np.random.default_rng(3)
    cells = np.column_stack([rng.uniform(0.35, 0.95, 40), rng.uniform(1.3, 1.75, 40)])
    on_dead = screen_cells(problem, cells, dead, s_fine)
    on_map = fmap.why_not_many(problem, cells)
    seen = collections.Counter()
    for cell, a, b in zip(cells, on_dead, on_map, strict=True):
        why = a or b
        try:
            sol = solve_on_grid(build_grid(problem, 180, switch_s=list(cell)), "effort", with_band=False)
        except McsynthError as exc:  # a cell's grid holds each phase's apex
            assert why is not None and "misses its apex" in why, (cell, exc)
            continue
        assert why is None or not sol.is_feasible_status, (cell, why, sol.message)
        seen["dead" if a else "map" if b else "held" if sol.is_feasible_status else "passed, no motion"] += 1
    print(apex_speed, dict(seen))
    # both screens and the programs had cells to decide
    assert seen["dead"] > 5 and seen["held"] > 0
    assert seen["map"] > 0 if apex_speed == (1.2, 1.5) else True
    if apex_speed == (1.0, 2.5):
        # the map's last set is the one controllable to the free end (it was the one reachable
        # from the path's start, empty where hold3 is out of reach): qp's own switch points pass
        assert fmap.why_not(problem, [0.7816, 1.4937]) is None


def test_a_walks_grid_leaves_out_only_cells_the_screen_leaves_out():
    """The brachiation's grid is cut, switch by switch, to the places where the phases on
    either side hold and which lie between their apexes: of its 30 000 pairs about 4 000
    remain, and every pair cut is one the dead-place screen leaves out."""
    import itertools
    import math

    from optimizer.fixed_geometry.screen import dead_places, screen_cells
    from optimizer.search import _combinations, switch_places

    problem = load_problem("brachiation")
    s_fine = np.linspace(problem.s_start, problem.s_stop,
                         int(math.ceil((problem.s_stop - problem.s_start) / 1e-3)) + 1)
    dead = dead_places(problem, s_fine)
    places = switch_places(problem, SearchOptions(), dead, s_fine)
    every = list(itertools.combinations(places, 2))
    kept = _combinations(problem, places, 2, dead, s_fine)
    assert len(every) > 25000 and 1000 < len(kept) < len(every) / 6
    assert set(kept) <= set(every)
    cut = np.array(sorted(set(every) - set(kept)))
    assert all(why is not None for why in screen_cells(problem, cut, dead, s_fine))
    # and what is kept is what the screen keeps, besides cells it leaves out for a dead place
    # inside the middle phase
    passed = {sw for sw, why in zip(every, screen_cells(problem, np.array(every), dead, s_fine), strict=True)
              if why is None}
    assert passed <= set(kept)


def nlp(problem, **options):
    """The NLP's answer through optimizer.solve (options over the problem file's)."""
    import optimizer

    return optimizer.solve(problem, "nlp", optimizer.NlpOptions.from_problem(problem, **options))


@pytest.mark.slow
def test_solve_polishes_the_best_cell_and_records_the_search(leap, tmp_path):
    from optimizer.figures.names import figure_names
    from optimizer.figures.plots import search_map

    sol = nlp(leap)
    assert sol.status == Status.OPTIMAL, sol.message
    assert sol.check().passed
    rec = sol.solve.search
    assert rec.cells_feasible > 0 and rec.best_value is not None
    assert sol.solve.warm_start_from.startswith("search cell")
    # the NLP frees what the cells fix: it is no worse than the best cell (within the grids' difference)
    assert sol.objective.value <= rec.best_value * 1.005
    assert rec.nlp_improvement == pytest.approx(1 - sol.objective.value / rec.best_value)
    assert sol.objective.value == pytest.approx(381914.0, rel=2e-3)  # benchmarks/README.md
    # the heat map of the cells is one of the solve's figures, and is written
    assert "search.png" in figure_names(sol)
    search_map(tmp_path / "search.png", sol)
    assert (tmp_path / "search.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "search.png" not in figure_names(nlp(leap, search=False))


@pytest.mark.slow
def test_a_slippery_board_is_infeasible_and_names_the_board(leap):
    slippery = leap.with_overrides({"contacts.board.mu": 0.05})
    sol = nlp(slippery)
    assert sol.status == Status.INFEASIBLE, sol.message
    assert "board" in sol.message and "closest cell" in sol.message
    assert sol.solve.search.cells_feasible == 0
    # the NLP's last iterate names the row, the contact and the sample that broke
    failure = sol.failure
    assert failure is not None and failure.contact == "board", failure
    assert failure.constraint in {*slippery.contacts["board"].row_names, "reach", "attack"}
    assert failure.value > 0 and failure.phase in {ph.name for ph in slippery.phases}
    assert sol.samples.phase[failure.sample] == [ph.name for ph in slippery.phases].index(failure.phase)


def test_the_recursion_seeds_its_own_flight(leap):
    import copy

    from optimizer.recursion.plan import flight_seeds, plan
    from problems import problem_from_dict

    raw = copy.deepcopy(leap.raw)
    raw["baseline"].pop("flight_seed_s")
    unseeded = problem_from_dict(raw)
    seeds = flight_seeds(unseeded)
    # the board alone carries the CoM after its singular point (s = 0.310) and near the start
    assert seeds and 0.31 < seeds[0] < 0.5
    sol = plan(unseeded).solution
    assert sol.is_feasible_status, sol.message
    s1, s2 = (tr.s for tr in sol.transitions)
    given = plan(leap).solution  # flight_seed_s = 0.34 in the file: an override
    g1, g2 = (tr.s for tr in given.transitions)
    assert abs(s1 - g1) < 0.02 and abs(s2 - g2) < 0.02  # another seed, another greedy takeoff


#: A leap drawn by benchmarks/bench_leap_variants.py (seed 11, variant 3), rounded: without
#: the search, the NLP says "infeasible" (IPOPT Infeasible_Problem_Detected at the flight's
#: angle of attack), though a quarter of the screened cells hold a motion.
NLP_ALONE_FAILS = {
    "body.mass": 55.0881, "contacts.board.position": [0.0144, 0.4317], "contacts.board.normal_angle_deg": 22.9907,
    "contacts.board.mu": 0.6166, "contacts.rung2.position": [0.8832, 0.2745], "contacts.rung2.mu": 0.5825,
    "contacts.rung3.position": [0.8506, 0.5982], "contacts.rung3.mu": 0.5563, "limits.tension": [-1292.9751, 1292.9751],
    "path.points": [[0.4591, 0.9997], [0.4141, 1.1387], [0.4526, 1.3303], [0.6391, 1.3176]],
    "path.corner_radius": 0.0502, "search.contacts.board.position_box": [[-0.0356, 0.3317], [0.0644, 0.5317]],
}


@pytest.mark.slow
def test_a_leap_the_nlp_alone_gets_wrong_is_solved_from_the_search(leap):
    import copy

    from problems import problem_from_dict

    raw = copy.deepcopy(leap.with_overrides(NLP_ALONE_FAILS).raw)
    raw.pop("baseline")
    raw["phases"][1].pop("min_duration")
    problem = problem_from_dict(raw)
    alone = nlp(problem, search=False)
    assert alone.status == Status.INFEASIBLE  # the false verdict this issue is about
    assert "a local one, not a proof" in alone.message and "--no-search" in alone.message
    sol = nlp(problem)
    assert sol.status == Status.OPTIMAL, sol.message
    assert sol.check().passed
    rec = sol.solve.search
    assert rec.cells_feasible > 0
    assert sol.objective.value <= rec.best_value * 1.005


#: Variant 26 of benchmarks/bench_leap_variants.py (seed 11), rounded: the best cells put the
#: board at a corner of its box, and rung 2 carries nothing on the takeoff's last piece of path
#: (both its friction rows bind), so the takeoff's end and the flight are the same motion and
#: the switch slides along a valley flat but for the grids' error: IPOPT polishes the best
#: cell in about 60 iterations (1.3 s of CPU), where a wall-time cap of 4 s a start cut off
#: every start at load 14 and the solve answered "feasible" (the best cell's own motion).
FLAT_SWITCH = {
    "body.mass": 85.2157, "contacts.board.position": [-0.0127, 0.4264], "contacts.board.normal_angle_deg": 27.5833,
    "contacts.board.mu": 0.6718, "contacts.rung2.position": [0.8853, 0.3552], "contacts.rung2.mu": 0.8451,
    "contacts.rung3.position": [0.8674, 0.5913], "contacts.rung3.mu": 0.5659, "limits.tension": [-1888.4846, 1888.4846],
    "path.points": [[0.4395, 0.9872], [0.4097, 1.1696], [0.4784, 1.3501], [0.6366, 1.3195]],
    "path.corner_radius": 0.0566, "search.contacts.board.position_box": [[-0.0627, 0.3264], [0.0373, 0.5264]],
}


@pytest.mark.slow
def test_a_leap_whose_switch_slides_on_a_flat_valley_is_polished_from_its_best_cell(leap):
    import copy

    from problems import problem_from_dict

    raw = copy.deepcopy(leap.with_overrides(FLAT_SWITCH).raw)
    raw.pop("baseline")
    raw["phases"][1].pop("min_duration")
    problem = problem_from_dict(raw)
    sol = nlp(problem)
    assert sol.status == Status.OPTIMAL, sol.message
    assert sol.check().passed
    rec = sol.solve.search
    (lo_x, _), (_, hi_z) = FLAT_SWITCH["search.contacts.board.position_box"]
    assert rec.best_cell.position["board"] == pytest.approx((lo_x, hi_z))  # a corner of the box
    # the first start, the best cell's, answers within its CPU cap; no other is tried
    first = rec.starts[0]
    assert first.start.startswith("search cell") and first.status == "optimal"
    assert len(rec.starts) == 1 and sol.solve.warm_start_from == first.start
    assert sol.objective.value <= rec.best_value * 1.005
    assert sol.objective.value == pytest.approx(547732, rel=1e-3)  # benchmarks/README.md
    # the physics of the flat valley: rung 2 pushes nothing in the last centimetre before the flight
    s1 = sol.transitions[0].s
    samples = sol.samples
    near = (samples.s > s1 - 0.005) & (samples.s < s1) & (samples.t < sol.transitions[0].t)
    assert near.any()
    assert np.abs(samples.forces["rung2"][near]).max() < 1e-3 * problem.body.mass * problem.body.gravity


@pytest.mark.slow
def test_a_start_that_fails_gives_way_to_the_next_cell_before_the_recursion(leap, found, monkeypatch):
    """The polish's starts (optimizer/solvers.py): each IPOPT run capped in CPU time, not wall
    time; after a failed first start the next cell (ready at once) before the recursion
    baseline (which may still be planning), and the baseline not waited for once a start answers."""
    import optimizer.nlp.problem as nlp_problem
    import optimizer.search as search_module
    from optimizer.nlp.options import NlpOptions
    from optimizer.solvers import SEARCH_ATTEMPT_CPU, _search_and_polish

    real = nlp_problem.solve_problem
    calls = []

    def solve_problem(problem, options, warm_start=None):
        calls.append((options, warm_start))
        sol = real(problem, options, warm_start=warm_start)
        if len(calls) == 1:  # the first start runs out of its cap
            sol.status = Status.TIME_LIMIT
        return sol

    def baseline():
        raise AssertionError("the recursion baseline was asked for although a cell answered")

    monkeypatch.setattr(nlp_problem, "solve_problem", solve_problem)
    monkeypatch.setattr(search_module, "search", lambda problem, options=None: found)
    options = NlpOptions.from_problem(leap)
    sol = _search_and_polish(leap, options, baseline)
    assert [c[0].ipopt["max_cpu_time"] for c in calls] == [SEARCH_ATTEMPT_CPU] * 2
    assert all(c[0].max_wall_time == options.max_wall_time for c in calls)  # the problem's own budget
    starts = sol.solve.search.starts
    assert [s.status for s in starts] == ["time_limit", "optimal"]
    assert all(s.start.startswith("search cell") for s in starts)
    assert sol.status == Status.OPTIMAL and sol.solve.warm_start_from == starts[1].start
    assert sol.objective.value <= found.best["value"] * 1.005


def _every_start_stalls(leap, found, monkeypatch) -> list:
    """The NLP runs out of its cap from every start (it returns the best cell's motion as a
    time limit) and the search finds ``found``; returns the list of starts it is given."""
    import copy

    import optimizer.nlp.problem as nlp_problem
    import optimizer.search as search_module
    from optimizer.search import cell_solution

    stalled = cell_solution(leap, found.best, found.nodes_per_phase)
    stalled.status = Status.TIME_LIMIT
    tried = []

    def solve_problem(problem, options, warm_start=None):
        tried.append(warm_start)
        return copy.deepcopy(stalled)

    monkeypatch.setattr(nlp_problem, "solve_problem", solve_problem)
    monkeypatch.setattr(search_module, "search", lambda problem, options=None: found)
    return tried


def test_where_the_nlp_fails_from_every_start_the_best_cells_motion_is_the_answer(leap, found, monkeypatch):
    """No start answers (each runs out of its cap): the answer is the best cell's own checked
    motion, "feasible", naming every start tried and how it ended."""
    from optimizer.nlp.options import NlpOptions
    from optimizer.search import cell_solution
    from optimizer.solvers import _search_and_polish

    tried = _every_start_stalls(leap, found, monkeypatch)
    sol = _search_and_polish(leap, NlpOptions.from_problem(leap), lambda: None)  # no recursion plan
    assert sol.status == Status.FEASIBLE and sol.check().passed
    assert "not proven optimal" in sol.message
    starts = sol.solve.search.starts
    assert [s.status for s in starts] == ["time_limit"] * 3  # two cells and the NLP's own guess
    assert tried[-1] is None and all(f"{s.start}: time_limit" in sol.message for s in starts)
    cells = [cell_solution(leap, c, found.nodes_per_phase).objective.value for c in found.ranked()[:1]]
    assert sol.objective.value <= min(cells) * (1 + 1e-12)


def test_once_the_polish_budget_is_spent_a_cells_motion_ends_the_starts(leap, found, monkeypatch):
    """No start answers and the first one spends the CPU budget: the best cell's checked
    motion is the answer, without the other starts (a leap with floors on all three phases
    spent 24 s of CPU on four starts, each a fast and a default IPOPT attempt)."""
    import optimizer.solvers as solvers
    from optimizer.nlp.options import NlpOptions
    from optimizer.search import cell_solution

    tried = _every_start_stalls(leap, found, monkeypatch)
    monkeypatch.setattr(solvers, "SEARCH_POLISH_BUDGET", 0.0)
    sol = solvers._search_and_polish(leap, NlpOptions.from_problem(leap), lambda: None)
    assert len(tried) == 1 and [s.status for s in sol.solve.search.starts] == ["time_limit"]
    assert sol.status == Status.FEASIBLE and sol.check().passed and "not proven optimal" in sol.message
    assert sol.objective.value == cell_solution(leap, found.best, found.nodes_per_phase).objective.value


def test_where_only_the_floors_restrictions_keep_every_cell_out_the_nlp_failed_not_infeasible(monkeypatch):
    """Floors of 0.32, 0.39 and 0.33 s on the leap's phases (bench_features.py --features mindur):
    every cell that solves has a motion holding every force row, but none the floors' convex
    restrictions admit. The closest cell's feasibility LP holds; the message said "infeasible
    ...: feasible: a feasible motion, duration 1.607 s". Where the NLP fails from every start
    too, that proves nothing: failed, naming the floors."""
    import optimizer.nlp.problem as nlp_problem
    import optimizer.search as search_module
    from optimizer.nlp.options import NlpOptions
    from optimizer.search import cell_solution, closest_cell
    from optimizer.solvers import _search_and_polish

    floors = load_problem(REPO / "tests/optimizer/data/leap_floors_only.toml")
    found = search(floors, SearchOptions(workers=1))
    assert found.best is None and not found.feasible
    whys = collections.Counter(c["why"] for c in found.cells if c["status"] == "infeasible")
    assert whys[search_module.FLOORS_ONLY] > 0
    cell, why, holds = closest_cell(floors, found)
    assert holds and why == ("a motion holds every force row there, but none the convex restrictions admit meets "
                             "the phase floors (takeoff >= 0.32 s, flight >= 0.39 s, landing >= 0.33 s)")
    assert cell_solution(floors, cell, found.nodes_per_phase).check().passed

    def solve_problem(problem, options, warm_start=None):  # every start runs out of its cap
        sol = cell_solution(floors, cell, found.nodes_per_phase)
        sol.status = Status.TIME_LIMIT
        return sol

    monkeypatch.setattr(nlp_problem, "solve_problem", solve_problem)
    monkeypatch.setattr(search_module, "search", lambda problem, options=None: found)
    sol = _search_and_polish(floors, NlpOptions.from_problem(floors), lambda: None)
    assert sol.status == Status.FAILED
    assert sol.message.startswith(f"failed: no cell of the search ({len(found.cells)} cells) holds and the NLP "
                                  "fails from every start; closest cell s = ")
    assert sol.message.endswith(why)


@pytest.mark.slow
def test_the_search_on_a_dask_cluster_and_a_pool_gives_the_cells_of_this_process(leap, found):
    distributed = pytest.importorskip("distributed")

    def cells(result):
        return {c["key"]: (c["status"], None if c["value"] is None else round(c["value"], 3)) for c in result.cells}

    pooled = search(leap, SearchOptions(workers=2))
    assert cells(pooled) == cells(found)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        on_dask = search(leap, SearchOptions(scheduler=client))
    assert cells(on_dask) == cells(found)


def test_the_dead_place_test_of_many_points_at_once_is_the_scalar_test_of_each():
    from optimizer.fixed_geometry.screen import _some_b, _some_b_each

    rng = np.random.default_rng(5)
    for _ in range(400):
        n, r = int(rng.integers(1, 6)), int(rng.integers(1, 8))
        c0, cb = rng.normal(size=(n, r)), rng.normal(size=(n, r))
        cb[rng.random((n, r)) < 0.2] = 0.0  # rows that do not depend on b
        c0[rng.random((n, r)) < 0.05] = np.nan
        assert np.array_equal(_some_b_each(c0, cb, 1e-9), [_some_b(c0[j], cb[j], 1e-9) for j in range(n)])


class _SlowHelper:
    """A stand-in for the search's second process: it answers a job only after ``lag``
    questions (the process it stands for busy for that long), and records what it got."""

    def __init__(self, problem, lag):
        self.problem, self.lag, self.jobs, self._job, self._asked = problem, lag, [], None, 0

    def submit(self, job):
        assert self._job is None
        self._job, self._asked = job, 0
        self.jobs.append([k for t in job for k in t.keys])

    def ready(self):
        self._asked += 1
        return self._job is not None and self._asked > self.lag

    def result(self):
        from optimizer.search import _evaluate_all

        job, self._job = self._job, None
        return _evaluate_all(self.problem, job)


@pytest.mark.parametrize("lag", [0, 1, 3, 100])
def test_cells_shared_out_as_they_go_are_each_solved_once_and_as_in_one_process(leap, lag):
    from optimizer.search import SearchTask, _evaluate_all, _shared

    sws = [(0.313803527, 0.41), (0.313803527, 0.4025), (0.3163, 0.405), (0.35, 0.41), (0.3138, 0.39),
           (0.32, 0.42), (0.313803527, 0.415)]
    tasks = [SearchTask(leap.raw, None, {}, tuple(sws[:4]), "effort", 10, tuple(f"a{k}" for k in range(4))),
             SearchTask(leap.raw, None, {}, tuple(sws[4:]), "effort", 10, tuple(f"b{k}" for k in range(3)))]
    helper = _SlowHelper(leap, lag)
    got = _shared(leap, tasks, helper)
    alone = _evaluate_all(leap, tasks)
    assert sorted(c["key"] for c in got) == sorted(c["key"] for c in alone)  # each cell once
    by_key = {c["key"]: c for c in alone}
    for c in got:
        assert c == by_key[c["key"]]  # the same answer, whoever solved it
    theirs = [k for job in helper.jobs for k in job]
    assert theirs and len(theirs) < 7  # both took a share
    assert theirs == ["a0", "a1", "a2", "a3", "b0", "b1", "b2"][:len(theirs)]  # from the front, in order
    if lag == 100:  # a helper that never answers before the end gets its first third only
        assert helper.jobs == [["a0", "a1"]]


def test_the_search_on_two_processes_is_the_search_on_one_to_the_bit(leap, found, monkeypatch):
    import optimizer.search as search_module

    made_here = []
    real = search_module.feasibility_map
    monkeypatch.setattr(search_module, "feasibility_map", lambda *a: made_here.append(1) or real(*a))
    two = search(leap, SearchOptions(workers=2))
    assert not made_here  # the grid's map came from the second process
    assert two.cells == found.cells and two.best == found.best
