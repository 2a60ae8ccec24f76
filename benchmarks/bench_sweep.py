"""Tension sweeps: cells per second with 1 and 2 workers; closed form against one LP per cell.

Run: /work/venv/bin/python benchmarks/bench_sweep.py [--problem swing] [--lp-cells 200]

1. A 10^4-cell tension sweep of a prescribed motion (the shipped swing, 401
   samples), evaluated by closed-form intervals: every margin of the motion is
   a line in the tension, one lower envelope answers every cell
   (optimizer.studies.sweep_cells.evaluate_task, timed alone: no store, no files).
2. The same cells by one LP per cell (Clarabel through qpsolvers): per sample
   a tension variable held at the cell's value, maximise the worst margin delta
   subject to every row >= delta. Run on --lp-cells cells and extrapolated to
   10^4; the margins of both are compared.
3. Whole sweeps (store, export, no plots) with 1 and 2 local workers, cells per
   second from an empty folder each time: tension x contacts.board.mu of the
   swing (closed-form cells: the store and the export dominate), and tension x
   contacts.board.mu of the leap with fixed switch points (one max-margin LP
   per cell, 600 grid points: the computation dominates).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
import warnings

import numpy as np
import qpsolvers
import scipy.sparse as sp

from optimizer.fixed_geometry.motion import motion_lines
from optimizer.studies.sweep import run_sweep
from optimizer.studies.sweep_cells import Part, Task, evaluate_task
from optimizer.studies.sweep_spec import Axis, SweepSpec
from problems import load_problem


def lp_margin(lines, tension: float) -> float:
    """max delta s.t. intercept + ct * t_k >= delta for every line, t_k = tension (an LP)."""
    samples = np.unique(lines.sample)
    k = samples.size
    col = np.searchsorted(samples, lines.sample)
    n_lines = lines.intercept.size
    # variables: t_1..t_K, delta; minimise -delta
    G = sp.hstack([sp.csr_matrix((-lines.slope, (np.arange(n_lines), col)), shape=(n_lines, k)),
                   sp.csr_matrix(np.ones((n_lines, 1)))]).tocsc()
    h = lines.intercept.copy()
    A = sp.hstack([sp.eye(k), sp.csr_matrix((k, 1))]).tocsc()
    b = np.full(k, tension)
    q = np.zeros(k + 1)
    q[-1] = -1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = qpsolvers.solve_problem(qpsolvers.Problem(sp.csc_matrix((k + 1, k + 1)), q, G, h, A, b),
                                      solver="clarabel")
    return float(sol.x[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="swing")
    ap.add_argument("--lp-cells", type=int, default=200)
    args = ap.parse_args()
    problem = load_problem(args.problem)
    lo, hi = problem.limits.tension or (-1500.0, 1500.0)
    step = (hi - lo) / 9999
    spec = SweepSpec(Axis("tension", lo, hi, step), samples=401)
    tensions = spec.tension.values
    times = []
    for rep in range(6):  # the first is a warm-up (imports)
        # a new key each time: the worker's cache of margin lines must not answer
        task = Task(problem.raw, str(problem.source), (Part(f"bench{rep}", {}, tensions),), None, 401, None, None)
        t = time.perf_counter()
        (cells,) = evaluate_task(task)
        times.append(time.perf_counter() - t)
    times = times[1:]
    t_closed = float(np.median(times))
    print(f"{problem.name}: {len(cells)} tension cells by closed-form intervals: {1e3 * t_closed:.1f} ms "
          f"(median of 5; {len(cells) / t_closed:,.0f} cells/s)")

    lines = motion_lines(problem, 401)
    pick = np.linspace(0, len(tensions) - 1, args.lp_cells).astype(int)
    t = time.perf_counter()
    lp = [lp_margin(lines, tensions[i]) for i in pick]
    t_lp = time.perf_counter() - t
    diff = max(abs(lp[j] - cells.margin[i]) for j, i in enumerate(pick))
    per_cell = t_lp / len(pick)
    print(f"  one LP per cell (clarabel, {lines.intercept.size} rows, {np.unique(lines.sample).size} tension "
          f"variables): {1e3 * per_cell:.2f} ms/cell on {len(pick)} cells -> {per_cell * len(cells):.1f} s for "
          f"{len(cells)} cells ({per_cell * len(cells) / t_closed:,.0f}x the closed form); "
          f"max margin difference {diff:.2e} N")

    grid = SweepSpec(Axis("tension", lo, hi, (hi - lo) / 999), (Axis("contacts.board.mu", 0.40, 0.90, 0.01),),
                     samples=401)
    leap = load_problem("leap")
    lp_grid = SweepSpec(Axis("tension", 0.0, 1500.0, 100.0), (Axis("contacts.board.mu", 0.6, 0.8, 0.1),),
                        grid_points=600, switch_s=(0.34, 0.42))
    for label, prob, spec in ((f"{problem.name} closed form", problem, grid), ("leap LP per cell", leap, lp_grid)):
        for workers in (1, 2):
            out = tempfile.mkdtemp(prefix="bench_sweep_")
            try:
                t = time.perf_counter()
                res = run_sweep(prob, spec, out, workers=workers, progress=False, plots=False)
                wall = time.perf_counter() - t
            finally:
                shutil.rmtree(out, ignore_errors=True)
            print(f"  sweep {label}, tension x contacts.board.mu, {res.total} cells, {workers} worker(s): "
                  f"{wall:.2f} s, {res.total / wall:,.1f} cells/s (store and export included)")


if __name__ == "__main__":
    main()
