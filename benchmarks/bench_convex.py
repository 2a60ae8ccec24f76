"""The cone programs and the search of issue 11: cell time, search time, agreement with the NLP.

Run: python benchmarks/bench_convex.py [--repeat 7] [--agreement 5] [--no-search]

1. One fixed-switch cell of the shipped leap (switches 0.3148, 0.4038 m, the flight's floor
   exact) at 300 grid points (100 a phase) and at 90 (30 a phase, the search's cells):
   Clarabel's setup and solve, and a data update of the same structure (the switch moved
   by 0.2 mm), medians of ``--repeat``.
2. The whole search of the shipped leap: with and without the coarse screen, in one process
   and split over two (medians of ``--repeat``, taking turns, CPU time with the children's).
3. With the switch points pinned and the board fixed, the convex effort against the NLP's
   on ``--agreement`` seeded variants (mass, board tilt, friction, switch places), both
   trapezoidal at 100 nodes a phase, and the convex one at 400 a phase (the finer).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from optimizer.fixed_geometry.convex import ConvexProgram
from optimizer.fixed_geometry.programs import build_grid
from problems import load_problem


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def cells(repeat: int) -> None:
    leap = load_problem("leap")
    for per in (100, 30):
        grid = build_grid(leap, switch_s=[0.3148, 0.4038], phase_points=[per] * 3)
        moved = build_grid(leap, switch_s=[0.3150, 0.4038], phase_points=[per] * 3)
        prog = ConvexProgram(grid)
        first = prog.solve()
        fresh = median_time(lambda g=grid: ConvexProgram(g).solve(), repeat)
        solve_only = []
        update = []
        for _ in range(repeat):
            res = prog.update(moved)
            update.append(res.solve_time)
            res = prog.update(grid)
            solve_only.append(res.solve_time)
        print(f"cell, {grid.n} points: {first.status.value}, effort {first.value:.6g} N^2 s, {first.iterations} "
              f"iterations; build + setup + solve {1e3 * fresh:.1f} ms; data update + solve "
              f"{1e3 * statistics.median(update):.1f} ms (Clarabel's own time)")


def _cpu() -> float:
    """CPU seconds of this process and its waited-for children (the search's forked halves)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def search_times(repeat: int = 5) -> None:
    """The search of the leap four ways, taking turns (medians of ``repeat``): every grid cell
    at full resolution in this process (the code before the screen), the screen alone, the
    split alone, both (the default)."""
    from optimizer.search import SearchOptions, search

    leap = load_problem("leap")
    ways = {
        "full grid, one process": SearchOptions(screen_nodes=0, split_cells=10**9),
        "screen, one process": SearchOptions(split_cells=10**9),
        "full grid, split": SearchOptions(screen_nodes=0),
        "screen, split (default)": SearchOptions(),
    }
    search(leap, SearchOptions())  # warm-up: imports, first-call costs
    got: dict[str, list[tuple[float, float]]] = {k: [] for k in ways}
    found = {}
    for _ in range(repeat):
        for name, opts in ways.items():
            t, c = time.perf_counter(), _cpu()
            found[name] = search(leap, opts)
            got[name].append((time.perf_counter() - t, _cpu() - c))
    base = statistics.median(c for _, c in got["full grid, one process"])
    for name in ways:
        wall = statistics.median(w for w, _ in got[name])
        cpu = statistics.median(c for _, c in got[name])
        s = found[name].summary()
        print(f"search of the leap, {name}: {wall:.2f} s wall, {cpu:.2f} s CPU ({cpu / base:.2f} of the full grid's); "
              f"{s.cells_solved} cells at full resolution, {s.cells_on_screen} on the screen, "
              f"{s.cells_feasible} feasible, best {s.best_value:.10g} at {list(s.best_cell.switch_s)}")


def agreement(count: int) -> None:
    from optimizer.fixed_geometry.programs import solve_on_grid
    from optimizer.nlp.problem import NlpOptions, solve_problem

    leap = load_problem("leap")
    rng = np.random.default_rng(5)
    print("| variant | s1, s2 [m] | NLP 100/phase [N^2 s] | convex 100/phase | diff | convex 400/phase | diff |")
    print("|---|---|---:|---:|---:|---:|---:|")
    done = 0
    while done < count:
        over = {"search.switch_points": False, "search.contacts": {}, "phases[1].min_duration": 0.0,
                "body.mass": float(rng.uniform(55, 85)),
                "contacts.board.normal_angle_deg": float(rng.uniform(26, 34)),
                "contacts.board.mu": float(rng.uniform(0.6, 0.85)),
                "phases[0].s_end": float(rng.uniform(0.32, 0.34)), "phases[1].s_end": float(rng.uniform(0.40, 0.43))}
        problem = leap.with_overrides(over)
        nlp = solve_problem(problem, NlpOptions.from_problem(problem, nodes_per_phase=100))
        if not nlp.is_feasible_status:
            continue
        a = solve_on_grid(build_grid(problem, 300), "effort", with_band=False)
        b = solve_on_grid(build_grid(problem, 1200), "effort", with_band=False)
        if not (a.is_feasible_status and b.is_feasible_status):
            continue
        n, va, vb = nlp.objective.value, a.objective.value, b.objective.value
        print(f"| {done} | {over['phases[0].s_end']:.4f}, {over['phases[1].s_end']:.4f} | {n:.1f} | {va:.1f} | "
              f"{100 * (va / n - 1):+.3f} % | {vb:.1f} | {100 * (vb / n - 1):+.3f} % |", flush=True)
        done += 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--agreement", type=int, default=5)
    ap.add_argument("--no-search", action="store_true")
    args = ap.parse_args()
    print(f"# load average {os.getloadavg()[0]:.1f}")
    cells(args.repeat)
    if not args.no_search:
        search_times(args.repeat)
    if args.agreement:
        agreement(args.agreement)


if __name__ == "__main__":
    main()
