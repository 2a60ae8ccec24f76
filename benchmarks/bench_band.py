"""The feasible band (optimizer.fixed_geometry.band) against TOPP-RA on the same constraints.

Run: /work/venv/bin/python benchmarks/bench_band.py [--repeat 5]

A one-phase two-contact stance (the body wedged between a board and a rung,
rising on an arc from rest). Both codes get the same per-point constraints in
(u, b): the cone rows with the tension eliminated exactly (Fourier-Motzkin,
optimizer.fixed_geometry.tension.eliminate_tension), the speed cap as bounds on b, and the
same collocation discretisation (b_{i+1} = b_i + 2 delta u_i). TOPP-RA
(`toppra`, seidel solver wrapper, its fastest) computes the controllable and
the reachable sets; ours computes the same two sets (stage polygons, vectorised,
and two passes, compiled: the band's passes run as Python in a process that has
not yet passed optimizer.fixed_geometry.band.COMPILE_AFTER_POINTS points through them, and the
"python passes" column times that tier). Timings are medians over --repeat runs,
after one warm-up run (numba loads the compiled passes on first use; that time is
printed apart). The band's
numbers include the elimination of the tension from the ForceRows; TOPP-RA's
exclude it (its constraint object returns the precomputed arrays).

With --backends it also times the fixed-geometry LP and QP on the leap (fixed
switch points 0.34 and 0.42 m) with Clarabel and with OSQP at 10^3 and 10^4
grid points: the measurement behind optimizer.fixed_geometry.programs.DEFAULT_BACKEND.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from optimizer.fixed_geometry.band import _KERNELS, reachability, stages_from_rows
from optimizer.fixed_geometry.programs import build_grid
from problems import problem_from_dict

WEDGE = {
    "name": "wedge", "description": "wedged between a board and a rung, rising on an arc from rest",
    "body": {"mass": 70.0},
    "path": {"kind": "arc", "center": [0.45, 1.60], "radius": 0.55, "angles_deg": [-120.0, -60.0]},
    "contacts": {
        "board": {"position": [0.0, 0.45], "normal_angle_deg": 30.0, "mu": 0.7},
        "rung": {"position": [0.85, 0.30], "normal": [0.0, 1.0], "mu": 0.8},
    },
    "phases": [{"name": "wedged", "contacts": ["board", "rung"]}],
    "limits": {"tension": [-1500.0, 1500.0]},
    "start": {"s": 0.2, "speed": 0.0},
    "end": {"s": 0.4},
}
CAP = 4.0  # b cap [m^2/s^2] for both codes


def ours(grid, weight, limits):
    st = stages_from_rows(grid.rows, [0.0], np.zeros(grid.n), np.full(grid.n, CAP), weight, limits)
    st.b_hi[0] = 0.0  # start at rest, as TOPP-RA's reachable set below
    X, L, K = reachability(st, grid.delta)
    return st, L, K


def toppra_sets(st, grid):
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    q = st.a0.shape[1]

    class Eliminated(constraint.LinearConstraint):
        def __init__(self):
            super().__init__()
            self.identical = True

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            return (-st.au, -st.ab, -st.a0, np.eye(q), np.zeros(q), None,
                    np.column_stack([np.zeros(grid.n), np.full(grid.n, CAP)]))

    path = toppra.SplineInterpolator(grid.s, np.column_stack([grid.s, grid.s]))
    inst = algo.TOPPRA([Eliminated()], path, gridpoints=grid.s, solver_wrapper="seidel")
    K = inst.compute_controllable_sets(0.0, np.sqrt(CAP))
    L = inst.compute_reachable_sets(0.0, 0.0)
    return L, K


def median_time(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--backends", action="store_true", help="also time the LP/QP backends")
    args = ap.parse_args()
    problem = problem_from_dict(WEDGE)
    weight = problem.body.mass * problem.body.gravity
    limits = problem.limits.tension
    t = time.perf_counter()
    with _KERNELS.forced(True):
        ours(build_grid(problem, 50), weight, limits)
    print(f"numba compile / cache load on first call: {time.perf_counter() - t:.2f} s")
    print(f"{'points':>7} {'band [ms]':>10} {'toppra [ms]':>12} {'speed-up':>9} {'max |dK| [b]':>13} "
          f"{'max |dL| [b]':>13} {'rows+band [ms]':>15} {'python passes [ms]':>19}")
    for n in (100, 1000, 10000):
        grid = build_grid(problem, n)
        with _KERNELS.forced(True):
            t_band, (st, L, K) = median_time(lambda grid=grid: ours(grid, weight, limits), args.repeat)
        with _KERNELS.forced(False):
            t_py, (_, L_py, K_py) = median_time(lambda grid=grid: ours(grid, weight, limits),
                                                max(1, args.repeat if n < 10000 else 1))
        assert np.array_equal(L_py, L, equal_nan=True) and np.array_equal(K_py, K, equal_nan=True)
        reps = max(1, args.repeat if n < 10000 else 3)
        t_top, (L_ref, K_ref) = median_time(lambda st=st, grid=grid: toppra_sets(st, grid), reps)
        with _KERNELS.forced(True):
            t_full, _ = median_time(lambda n=n: ours(build_grid(problem, n), weight, limits), reps)
        # point 0 is the start, fixed at rest on our side: compare the controllable sets after it
        ok_k = np.isfinite(K).all(axis=1) & np.isfinite(K_ref).all(axis=1)
        ok_k[0] = False
        ok_l = np.isfinite(L).all(axis=1) & np.isfinite(L_ref).all(axis=1)
        dk = float(np.max(np.abs(K[ok_k] - K_ref[ok_k]))) if ok_k.any() else float("nan")
        dl = float(np.max(np.abs(L[ok_l] - L_ref[ok_l]))) if ok_l.any() else float("nan")
        print(f"{grid.n:>7} {1e3 * t_band:>10.2f} {1e3 * t_top:>12.1f} {t_top / t_band:>8.0f}x {dk:>13.2e} "
              f"{dl:>13.2e} {1e3 * t_full:>15.1f} {1e3 * t_py:>19.1f}")
    if args.backends:
        backends()


def backends() -> None:
    from optimizer.fixed_geometry.programs import solve_fixed_geometry
    from problems import load_problem

    leap = load_problem("leap")
    print("\nleap, fixed switch points (0.34, 0.42) m: backend, objective, points -> status, wall time")
    for n in (1000, 10000):
        for objective in ("feasibility", "effort"):
            for backend in ("clarabel", "osqp"):
                t = time.perf_counter()
                sol = solve_fixed_geometry(leap, objective, grid_points=n, backend=backend,
                                           switch_s=(0.34, 0.42), with_band=False)
                wall = time.perf_counter() - t
                print(f"  {backend:<9} {objective:<12} {sol.solve['grid_points']:>6} -> {sol.status.value:<15}"
                      f" {wall:7.2f} s  ({sol.solve['backend_status']})")


if __name__ == "__main__":
    main()
