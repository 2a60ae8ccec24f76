"""The cone programs and the search of issue 11: cell time, search time, agreement with the NLP.

Run: python benchmarks/bench_convex.py [--repeat 7] [--agreement 5] [--no-search]

1. One fixed-switch cell of the shipped leap (switches 0.3148, 0.4038 m, the flight's floor
   exact) at 300 grid points (100 a phase) and at 90 (30 a phase, the search's cells):
   Clarabel's setup and solve, and a data update of the same structure (the switch moved
   by 0.2 mm), medians of ``--repeat``.
2. The whole search of the shipped leap with 1 and 2 local workers (medians of 3).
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


def search_times() -> None:
    from optimizer.search import SearchOptions, search

    leap = load_problem("leap")
    for workers in (1, 2):
        walls = []
        for _ in range(3):
            t = time.perf_counter()
            # pool_cells=0: the two workers' pool even for the leap's few cells (the search
            # itself runs them in this process below SearchOptions.pool_cells)
            found = search(leap, SearchOptions(workers=workers, pool_cells=0 if workers > 1 else 200))
            walls.append(time.perf_counter() - t)
        s = found.summary()
        print(f"search of the leap, {workers} worker(s): {statistics.median(walls):.2f} s median "
              f"({min(walls):.2f}-{max(walls):.2f}); {s['cells_tried']} cells, {s['cells_solved']} solved, "
              f"{s['cells_feasible']} feasible, best {s['best_value']:.6g} at {s['best_cell']['switch_s']}")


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
        n, va, vb = nlp.objective["value"], a.objective["value"], b.objective["value"]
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
        search_times()
    if args.agreement:
        agreement(args.agreement)


if __name__ == "__main__":
    main()
