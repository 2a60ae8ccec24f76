"""The feasible band (optimizer.fixed_geometry.band) against TOPP-RA on the same constraints.

Run: python benchmarks/bench_band.py [--repeat 5] [--old-rev REV] [--sizes 100,1000,10000]

A one-phase two-contact stance (the body wedged between a board and a rung,
rising on an arc from rest). Both codes get the same per-point constraints in
(u, b): the cone rows with the tension eliminated exactly (Fourier-Motzkin,
optimizer.fixed_geometry.tension.eliminate_tension), the speed cap as bounds on b, and the
same collocation discretisation (b_{i+1} = b_i + 2 delta u_i). TOPP-RA
(`toppra`, seidel solver wrapper, its fastest) computes the controllable and
the reachable sets; ours computes the same two sets (elimination, stage polygons and
two passes, compiled; the "python tier" column times one call of the tier a process
runs before it has put optimizer.fixed_geometry.band_kernels.COMPILE_AFTER_POINTS points
through the band). Timings are CPU time per call (time.process_time: the machine is
shared), the median of --repeat rounds in which the band, the band of git revision
--old-rev (imported beside this tree's, its sets asserted equal to the bit) and
TOPP-RA take turns; a round of the band is the mean of as many calls as fill 5 ms.
numba loads the compiled kernels on first use; that time is printed apart. The band's
numbers include the elimination of the tension from the ForceRows; TOPP-RA's
exclude it (its constraint object returns the precomputed arrays).

With --backends it also times the fixed-geometry LP and QP on the leap (fixed
switch points 0.34 and 0.42 m) with Clarabel and with OSQP at 10^3 and 10^4
grid points: the measurement behind optimizer.fixed_geometry.backends.DEFAULT_BACKEND.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's code, not the installed one

from optimizer.fixed_geometry.band import _KERNELS, reachability, sets_from_rows, stages_from_rows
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


def cap(n):
    """The bounds on b: below the cap, and at rest at the start (as TOPP-RA's reachable set below)."""
    b_hi = np.full(n, CAP)
    b_hi[0] = 0.0
    return b_hi


def ours(grid, weight, limits):
    """The band's reachable and controllable sets, from the rows (one compiled call)."""
    _, L, K = sets_from_rows(grid.rows, [0.0], np.zeros(grid.n), cap(grid.n), weight, grid.delta, limits)
    return L, K


def stages(grid, weight, limits):
    """The band's stages (the constraints TOPP-RA gets) and, from them, its sets."""
    st = stages_from_rows(grid.rows, [0.0], np.zeros(grid.n), cap(grid.n), weight, limits)
    _, L, K = reachability(st, grid.delta)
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


def old_band(rev: str):
    """The band module of git revision ``rev``, imported beside this tree's: its kernels
    module too where it has one (optimizer/fixed_geometry/band_kernels.py), and its imports
    of the modules around it pointed at where they live now."""
    import tempfile

    text = _source(rev, "optimizer/fixed_geometry/band.py", "optimizer/band.py")
    if text is None:
        raise SystemExit(f"no band module at revision {rev}")
    for old, new in (("optimizer.tension import", "optimizer.fixed_geometry.tension import"),
                     ("optimizer.tiered import", "optimizer.runtime.tiered import")):
        text = text.replace(old, new)
    folder = Path(tempfile.gettempdir()) / f"mcsynth_band_{rev}"
    folder.mkdir(exist_ok=True)
    kernels = _source(rev, "optimizer/fixed_geometry/band_kernels.py")
    if kernels is not None:
        name = _load(folder, f"band_kernels_old_{rev}", kernels).__name__
        text = text.replace("from optimizer.fixed_geometry.band_kernels import", f"from {name} import")
    return _load(folder, f"band_old_{rev}", text)


def _source(rev: str, *paths: str) -> str | None:
    """The text of the first of ``paths`` that revision ``rev`` has, or None."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    for path in paths:
        run = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=root, capture_output=True, text=True)
        if run.returncode == 0:
            return run.stdout
    return None


def _load(folder: Path, name: str, text: str):
    """``text`` imported as the module ``name`` (written to ``folder``, where numba caches it)."""
    import importlib.util

    file = folder / f"{name}.py"
    if not file.exists() or file.read_text() != text:
        file.write_text(text)
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # numba's cache finds the module's globals by its name
    spec.loader.exec_module(module)
    return module


def run_ours(module, grid, weight, limits):
    """The sets of ``module`` (the band of another revision), from its stages."""
    st = module.stages_from_rows(grid.rows, [0.0], np.zeros(grid.n), np.full(grid.n, CAP), weight, limits)
    st.b_hi[0] = 0.0
    return module.reachability(st, grid.delta)


def cpu_time(fn, least: float = 0.005) -> float:
    """CPU seconds per call of fn: the mean of as many back-to-back calls as fill ``least``."""
    t = time.process_time()
    fn()
    once = max(time.process_time() - t, 1e-6)
    calls = max(1, int(least / once))
    t = time.process_time()
    for _ in range(calls):
        fn()
    return (time.process_time() - t) / calls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--old-rev", default=None, help="also time optimizer/band.py of this git revision, interleaved")
    ap.add_argument("--sizes", default="100,1000,10000", help="grid points, comma-separated")
    ap.add_argument("--backends", action="store_true", help="also time the LP/QP backends")
    ap.add_argument("--profile", action="store_true", help="time the band's stages apart instead (no TOPP-RA)")
    args = ap.parse_args()
    problem = problem_from_dict(WEDGE)
    weight = problem.body.mass * problem.body.gravity
    limits = problem.limits.tension
    if args.profile:
        profile(problem, weight, limits, [int(v) for v in args.sizes.split(",")])
        return
    old = old_band(args.old_rev) if args.old_rev else None
    t = time.perf_counter()
    with _KERNELS.forced(True):
        ours(build_grid(problem, 50), weight, limits)
    print(f"numba compile / cache load on first call: {time.perf_counter() - t:.2f} s")
    if old is not None:
        with old._KERNELS.forced(True):
            run_ours(old, build_grid(problem, 50), weight, limits)
    print(f"CPU time per call, median of {args.repeat} rounds (band, old band, TOPP-RA taking turns)")
    head = f"{'points':>7} {'band [ms]':>10} {'toppra [ms]':>12} {'speed-up':>9}"
    if old is not None:
        head += f" {args.old_rev[:10] + ' [ms]':>16} {'its speed-up':>13} {'old/new':>8}"
    print(head + f" {'max |dK| [b]':>13} {'max |dL| [b]':>13} {'rows+band [ms]':>15} {'python tier [ms]':>17}")
    for n in (int(v) for v in args.sizes.split(",")):
        grid = build_grid(problem, n)
        with _KERNELS.forced(True):
            L, K = ours(grid, weight, limits)
            st, L_st, K_st = stages(grid, weight, limits)
        with _KERNELS.forced(False):
            t = time.process_time()
            L_py, K_py = ours(grid, weight, limits)
            t_py = time.process_time() - t
        for got_l, got_k in ((L_py, K_py), (L_st, K_st)):  # the Python tier; the two calls, compiled
            assert np.array_equal(got_l, L, equal_nan=True) and np.array_equal(got_k, K, equal_nan=True)
        if old is not None:
            with old._KERNELS.forced(True):
                _, L_old, K_old = run_ours(old, grid, weight, limits)
            assert np.array_equal(L_old, L, equal_nan=True) and np.array_equal(K_old, K, equal_nan=True)
        L_ref, K_ref = toppra_sets(st, grid)
        times: dict[str, list[float]] = {"new": [], "old": [], "toppra": [], "full": []}
        for _ in range(args.repeat):
            with _KERNELS.forced(True):
                times["new"].append(cpu_time(lambda grid=grid: ours(grid, weight, limits)))
            if old is not None:
                with old._KERNELS.forced(True):
                    times["old"].append(cpu_time(lambda grid=grid: run_ours(old, grid, weight, limits)))
            times["toppra"].append(cpu_time(lambda st=st, grid=grid: toppra_sets(st, grid), 0.0))
        with _KERNELS.forced(True):
            times["full"].append(cpu_time(lambda n=n: ours(build_grid(problem, n), weight, limits), 0.0))
        med = {k: statistics.median(v) for k, v in times.items() if v}
        # point 0 is the start, fixed at rest on our side: compare the controllable sets after it
        ok_k = np.isfinite(K).all(axis=1) & np.isfinite(K_ref).all(axis=1)
        ok_k[0] = False
        ok_l = np.isfinite(L).all(axis=1) & np.isfinite(L_ref).all(axis=1)
        dk = float(np.max(np.abs(K[ok_k] - K_ref[ok_k]))) if ok_k.any() else float("nan")
        dl = float(np.max(np.abs(L[ok_l] - L_ref[ok_l]))) if ok_l.any() else float("nan")
        line = f"{grid.n:>7} {1e3 * med['new']:>10.3f} {1e3 * med['toppra']:>12.1f} {med['toppra'] / med['new']:>8.0f}x"
        if old is not None:
            line += (f" {1e3 * med['old']:>16.3f} {med['toppra'] / med['old']:>12.0f}x"
                     f" {med['old'] / med['new']:>7.2f}x")
        print(line + f" {dk:>13.2e} {dl:>13.2e} {1e3 * med['full']:>15.1f} {1e3 * t_py:>17.1f}")
    if args.backends:
        backends()


def stage_calls(kernels, grid, weight, limits):
    """Each stage of the band on ``grid`` as a call of its compiled kernel alone (on the
    stage arrays and the polygons the stages before it leave), the one call from the rows
    to the sets, and the whole of :func:`ours`."""
    from optimizer.fixed_geometry import band

    n, rows, lo, hi, d = grid.n, grid.rows[0], np.zeros(grid.n), cap(grid.n), grid.delta
    st = stages_from_rows(grid.rows, [0.0], lo, hi, weight, limits)
    cls, _ = band._first_classes(kernels, rows, limits)
    moment, ratio, offset, shut = np.zeros(n), np.ones(n - 1), np.zeros(n - 1), np.zeros(n, bool)
    size = 2 * (st.a0.shape[1] + 4) + 4
    X, start, count = np.full((n, 2), np.nan), np.empty(n, np.int64), np.empty(n, np.int64)
    poly = (st.mode, st.au, st.ab, st.a0, st.ua, st.ub, st.b_lo, st.b_hi, d, band.FORCE_TOL, band.B_TOL, size, start,
            count, X)
    vx, vy = kernels["_polygons_flat"](*poly)
    L, K, out = np.full((n, 2), np.nan), np.full((n, 2), np.nan), np.full((3, n, 2), np.nan)
    row_args = (rows.c0, rows.cu, rows.cb, rows.ct, rows.cm, moment, limits[0], limits[1])
    return {
        "elimination": lambda: kernels["_stage_rows"](*row_args, cls, weight, st.au, st.ab, st.a0, 0),
        "polygons": lambda: kernels["_polygons_flat"](*poly),
        "passes": lambda: kernels["_passes_flat"](start, count, vx, vy, X, d, ratio, offset, band.B_TOL, size + 4,
                                                  L, K),
        "one call": lambda: kernels["_band_rows"](*row_args, True, weight, shut, lo, hi, d, ratio, offset,
                                                  band.FORCE_TOL, band.B_TOL, out),
        "sets_from_rows": lambda: ours(grid, weight, limits),
    }


def profile(problem, weight, limits, sizes) -> None:
    """CPU time of each stage of the band (:func:`stage_calls`, min of 15 rounds), the
    Python around the one call, and a cProfile of calls of :func:`ours`."""
    import cProfile
    import pstats

    print("CPU ns per grid point, min of 15 rounds; compiled tier")
    print(f"{'points':>7} {'elimination':>12} {'polygons':>9} {'passes':>7} {'one call':>9} {'sets_from_rows':>15}"
          f" {'fixed [us]':>11}")
    with _KERNELS.forced(True):
        kernels = _KERNELS.select(0)
        for n in sizes:
            grid = build_grid(problem, n)
            calls = stage_calls(kernels, grid, weight, limits)
            best = {k: min(cpu_time(f) for _ in range(15)) for k, f in calls.items()}
            per = {k: 1e9 * v / grid.n for k, v in best.items()}
            print(f"{grid.n:>7} {per['elimination']:>12.0f} {per['polygons']:>9.0f} {per['passes']:>7.0f}"
                  f" {per['one call']:>9.0f} {per['sets_from_rows']:>15.0f}"
                  f" {1e6 * (best['sets_from_rows'] - best['one call']):>11.1f}")
        grid = build_grid(problem, sizes[min(1, len(sizes) - 1)])
        prof = cProfile.Profile()
        prof.runcall(lambda: [ours(grid, weight, limits) for _ in range(2000)])
    print(f"\ncProfile of 2000 calls at {grid.n} points (sets_from_rows; the compiled call is one line):")
    pstats.Stats(prof).sort_stats("tottime").print_stats(8)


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
                print(f"  {backend:<9} {objective:<12} {sol.solve.detail('grid_points'):>6} -> {sol.status.value:<15}"
                      f" {wall:7.2f} s  ({sol.solve.detail('backend_status')})")


if __name__ == "__main__":
    main()
