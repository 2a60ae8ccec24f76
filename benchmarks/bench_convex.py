"""The cone programs and the search of issue 11: cell time, search time, agreement with the NLP.

Run: python benchmarks/bench_convex.py [--repeat 7] [--agreement 5] [--no-search] [--old-rev REV] [--scaling]

1. One fixed-switch cell of the shipped leap (switches 0.3148, 0.4038 m, the flight's floor
   exact) at 300 grid points (100 a phase) and at 90 (30 a phase, the search's cells):
   the program's size (variables, constraints, nonzeros of A and of Clarabel's KKT matrix
   and its factor), Clarabel's iterations, CPU time of build + setup + solve and of a data
   update of the same structure (the switch moved by 0.2 mm) + solve, medians of
   ``--repeat``. With ``--old-rev REV`` the cone programs of REV
   (optimizer/fixed_geometry/convex.py there) are timed beside this tree's, in turns, on the
   same grids, and their values compared.
   With ``--scaling``, Clarabel's work against the cell's size (10 to 200 points a phase):
   KKT nonzeros, iterations, CPU an iteration.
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
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's code, not the installed one's

import numpy as np  # noqa: E402

from optimizer.fixed_geometry.programs import build_grid  # noqa: E402
from problems import load_problem  # noqa: E402


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def old_convex(rev: str):
    """optimizer/fixed_geometry/convex.py of git revision ``rev``, imported beside this tree's."""
    import importlib.util
    import subprocess
    import tempfile

    root = Path(__file__).resolve().parents[1]
    text = subprocess.run(["git", "-C", str(root), "show", f"{rev}:optimizer/fixed_geometry/convex.py"],
                          capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.gettempdir()) / f"mcsynth_convex_{rev}.py"
    path.write_text(text)
    name = f"convex_old_{rev}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module


def _size(prog) -> str:
    """Variables, constraints, nonzeros of A, of Clarabel's KKT matrix and of its factor L."""
    info = prog._solver.get_info().linsolver
    return f"{prog._A.shape[1]} x {prog._A.shape[0]}, nnz(A) {prog._A.nnz}, KKT {info.nnzA}, L {info.nnzL}"


def _cell(module, grid, moved, repeat: int) -> dict:
    """One tree's cell: its size, first answer, and CPU of fresh solves and of data updates."""
    prog = module.ConvexProgram(grid)
    first = prog.solve()
    fresh, update = [], []
    for _ in range(repeat):
        t = time.process_time()
        module.ConvexProgram(grid).solve()
        fresh.append(time.process_time() - t)
        prog.update(moved)
        t = time.process_time()
        prog.update(grid)  # same structure: Clarabel's data update, no new setup
        update.append(time.process_time() - t)
    return {"size": _size(prog), "res": first, "fresh": statistics.median(fresh), "update": statistics.median(update)}


def cells(repeat: int, old_rev: str | None = None) -> None:
    from optimizer.fixed_geometry import convex

    trees = [("this tree", convex)]
    if old_rev:
        trees.insert(0, (old_rev, old_convex(old_rev)))
    leap = load_problem("leap")
    for per in (100, 30):
        grid = build_grid(leap, switch_s=[0.3148, 0.4038], phase_points=[per] * 3)
        moved = build_grid(leap, switch_s=[0.3150, 0.4038], phase_points=[per] * 3)
        got: dict[str, list[dict]] = {name: [] for name, _ in trees}
        for _ in range(3):  # the trees in turns, ``repeat`` solves each a turn
            for name, module in trees:
                got[name].append(_cell(module, grid, moved, repeat))
        for name, _ in trees:
            runs = got[name]
            res = runs[0]["res"]
            fresh = statistics.median(r["fresh"] for r in runs)
            update = statistics.median(r["update"] for r in runs)
            print(f"cell, {grid.n} points, {name}: {runs[0]['size']}; {res.status.value}, effort {res.value!r} "
                  f"N^2 s, {res.iterations} iterations; CPU build + setup + solve {1e3 * fresh:.1f} ms, data "
                  f"update + solve {1e3 * update:.1f} ms ({1e3 * update / max(res.iterations, 1):.2f} ms an "
                  "iteration)")
        if old_rev:
            a, b = got[old_rev][0]["res"], got["this tree"][0]["res"]
            ratio = (statistics.median(r["update"] for r in got[old_rev])
                     / statistics.median(r["update"] for r in got["this tree"]))
            print(f"  {old_rev} / this tree: {ratio:.2f}x the CPU of a data update + solve; values differ by "
                  f"{(b.value - a.value) / a.value:+.2e} relative")


def scaling(repeat: int) -> None:
    """Clarabel's work against the cell's size: KKT nonzeros, iterations and CPU per iteration
    of a data update + solve of the leap's cell at 10 to 200 points a phase (medians of ``repeat``)."""
    from optimizer.fixed_geometry.convex import ConvexProgram

    leap = load_problem("leap")
    print("| points | rows + columns | KKT nonzeros | iterations | CPU a solve [ms] | an iteration [ms] "
          "| a KKT nonzero an iteration [ns] |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for per in (10, 30, 60, 100, 200):
        grid = build_grid(leap, switch_s=[0.3148, 0.4038], phase_points=[per] * 3)
        prog = ConvexProgram(grid)
        res = prog.solve()
        cpu = []
        for _ in range(repeat):
            t = time.process_time()
            prog._solver.solve()  # the same data again: the solve alone
            cpu.append(time.process_time() - t)
        info = prog._solver.get_info().linsolver
        rows = prog._A.shape[0] + prog._A.shape[1]
        c = statistics.median(cpu)
        per_it = c / res.iterations
        print(f"| {grid.n} | {rows} | {info.nnzA} | {res.iterations} | {1e3 * c:.1f} | {1e3 * per_it:.2f} | "
              f"{1e9 * per_it / info.nnzA:.0f} |")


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
    ap.add_argument("--scaling", action="store_true", help="also Clarabel's work against the cell's size")
    ap.add_argument("--old-rev", default=None, help="also time the cone programs of this git revision, in turns")
    args = ap.parse_args()
    print(f"# load average {os.getloadavg()[0]:.1f}")
    cells(args.repeat, args.old_rev)
    if args.scaling:
        scaling(args.repeat)
    if not args.no_search:
        search_times(args.repeat)
    if args.agreement:
        agreement(args.agreement)


if __name__ == "__main__":
    main()
