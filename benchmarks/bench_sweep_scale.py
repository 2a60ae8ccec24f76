"""Sweeps at scale (issue 15): whole commands old against new, memory, files; Dask workers.

Run from the repository root:

    python benchmarks/bench_sweep_scale.py --old-rev REV [--runs 3] [--max-old-cells 1000000]
    python benchmarks/bench_sweep_scale.py --dask [--lp-cells 96]

1. ``mcsynth sweep swing ...`` as a user runs it (a fresh process, an empty
   folder, default workers and formats, no progress bar) under
   ``/usr/bin/time -v``: wall time, peak resident memory (the largest process),
   files written. The same command for the code of ``--old-rev`` (extracted
   with ``git archive`` into a temporary folder) and for this tree, one after
   the other for each size, ``--runs`` times; medians. Sizes: 10^5, 10^6 and
   10^7 tension values, and a 10^7-cell map (tension x contacts.board.mu,
   3126 x 3001). The old code runs only up to ``--max-old-cells`` (its memory
   grows about 2 GB per million cells).
2. The core alone for the same shapes: :func:`optimizer.studies.sweep_cells.evaluate_task`
   on one process, no store, no files (cells/s of one core).
3. ``--dask``: a LocalCluster of 1 and 2 single-threaded worker processes
   running (a) the leap with one LP per cell and (b) the closed-form swing map,
   through the same streaming store; cells/s against workers, and what 64
   workers would give from the measured per-cell cost of one worker and the
   rate at which the driver stores and exports cells.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent

CASES = [  # (label, sweep arguments, cells)
    ("tension 10^5", ["--tension", "0:1000:0.01"], 100_001),
    ("tension 10^6", ["--tension", "0:1000:0.001"], 1_000_001),
    ("tension 10^7", ["--tension", "0:1000:0.0001"], 10_000_001),
    ("tension x mu 10^7", ["--tension", "0:1000:0.32", "--param", "contacts.board.mu=0.3:0.9:0.0002"], 9_381_126),
]


def load() -> str:
    return os.getloadavg().__repr__()


def run_cli(tree: pathlib.Path, args: list[str]) -> dict:
    out = pathlib.Path(tempfile.mkdtemp(prefix="bench_scale_")) / "sweep"
    cmd = ["/usr/bin/time", "-v", sys.executable, "-m", "optimizer.cli", "sweep", "swing", *args,
           "--out", str(out), "--no-progress"]
    proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: {' '.join(args)} failed:\n{proc.stderr[-2000:]}")
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", proc.stderr).group(1)
    parts = [float(p) for p in wall.split(":")]
    seconds = sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
    rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr).group(1))
    files = {p.name: p.stat().st_size for p in sorted(out.iterdir()) if p.is_file() and not p.name.startswith(".")}
    shutil.rmtree(out.parent, ignore_errors=True)
    return {"wall": seconds, "rss_mb": rss_kb / 1024, "files": files}


def extract(rev: str) -> pathlib.Path:
    dest = pathlib.Path(tempfile.mkdtemp(prefix=f"mcsynth_{rev[:8]}_"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def core_rate(tree: pathlib.Path, args: list[str]) -> float:
    """cells/s of evaluate_task alone on one process, for the shape of a case (a sample of it)."""
    code = r"""
import sys, time
import numpy as np
from optimizer.studies.sweep import Axis, Part, SweepSpec, Task, evaluate_task, parse_param, parse_range
from problems import load_problem
args = sys.argv[1:]
p = load_problem("swing")
tension = Axis("tension", *parse_range(args[1], "--tension"))
params = [parse_param(args[3])] if len(args) > 2 else []
tv = tension.values if tension.size <= 1_000_000 else tension.window(0, 1_000_000)
groups = params[0].values[:200] if params else [None]
t0 = time.perf_counter()
n = 0
for i, v in enumerate(groups):
    part = Part(f"core{i}", {} if v is None else {params[0].name: float(v)}, tv)
    (cells,) = evaluate_task(Task(p.raw, str(p.source), (part,), None, 401, None, None))
    n += len(cells)
print(n / (time.perf_counter() - t0))
"""
    proc = subprocess.run([sys.executable, "-c", code, *args], cwd=tree, capture_output=True, text=True, check=True)
    return float(proc.stdout.split()[-1])


def commands(args: argparse.Namespace) -> None:
    old = extract(args.old_rev) if args.old_rev else None
    trees = [("new", ROOT)] + ([("old", old)] if old else [])
    print(f"# whole command, median of {args.runs}; load before: {load()}")
    print("| case | code | cells | wall [s] | cells/s | peak memory [MB] | files (MB) |")
    print("|---|---|---:|---:|---:|---:|---|")
    try:
        for label, cli, cells in CASES:
            results: dict[str, list[dict]] = {name: [] for name, _ in trees}
            for _ in range(args.runs):
                for name, tree in trees:
                    if name == "old" and cells > args.max_old_cells:
                        continue
                    results[name].append(run_cli(tree, cli))
            for name, _ in trees:
                runs = results[name]
                if not runs:
                    print(f"| {label} | {name} | {cells:,} | not run (memory) | | | |")
                    continue
                wall = statistics.median(r["wall"] for r in runs)
                rss = statistics.median(r["rss_mb"] for r in runs)
                files = ", ".join(f"{k} {v / 1e6:.1f}" for k, v in runs[0]["files"].items() if v > 100_000)
                print(f"| {label} | {name} | {cells:,} | {wall:.2f} | {cells / wall:,.0f} | {rss:.0f} | {files} |",
                      flush=True)
        print(f"\n# the core alone (evaluate_task, one process, no store); load: {load()}")
        for label, cli, _ in CASES:
            print(f"  {label}: {core_rate(ROOT, cli):,.0f} cells/s")
    finally:
        if old:
            shutil.rmtree(old, ignore_errors=True)
    print(f"load after: {load()}")


def dask_workers(args: argparse.Namespace) -> None:
    sys.path.insert(0, str(ROOT))
    import distributed

    from optimizer.studies.sweep import run_sweep
    from optimizer.studies.sweep_spec import Axis, SweepSpec
    from problems import load_problem

    leap, swing = load_problem("leap"), load_problem("swing")
    n_t = max(1, args.lp_cells // 3)
    lp = SweepSpec(Axis("tension", 0.0, 1500.0, 1500.0 / max(n_t - 1, 1)), (Axis("contacts.board.mu", 0.6, 0.8, 0.1),),
                   grid_points=600, switch_s=(0.34, 0.42))
    closed = SweepSpec(Axis("tension", 0.0, 1000.0, 0.32), (Axis("contacts.board.mu", 0.3, 0.9, 0.002),))
    print(f"# Dask LocalCluster, single-threaded worker processes; load before: {load()}")
    print("| sweep | workers | cells | wall [s] | cells/s |")
    print("|---|---:|---:|---:|---:|")
    rates: dict[tuple[str, int], float] = {}
    store_rate = None
    for workers in (1, 2):
        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
            warm = pathlib.Path(tempfile.mkdtemp(prefix="bench_warm_"))
            try:  # each worker imports the solvers once, before the clock starts
                run_sweep(leap, SweepSpec(Axis("tension", 0.0, 100.0 * (2 * workers - 1), 100.0), grid_points=600,
                                          switch_s=(0.34, 0.42)), warm, scheduler=client, progress=False, plots=False)
            finally:
                shutil.rmtree(warm, ignore_errors=True)
            for label, prob, spec in (("leap, LP per cell", leap, lp), ("swing map, closed form", swing, closed)):
                out = pathlib.Path(tempfile.mkdtemp(prefix="bench_dask_"))
                try:
                    t = time.perf_counter()
                    res = run_sweep(prob, spec, out, scheduler=client, progress=False, plots=False)
                    wall = time.perf_counter() - t
                    if label.startswith("swing") and workers == 1:
                        # the driver alone: the same cells again come from the store (export only)
                        t = time.perf_counter()
                        run_sweep(prob, spec, out, scheduler=client, progress=False, plots=False)
                        store_rate = res.total / (time.perf_counter() - t)
                finally:
                    shutil.rmtree(out, ignore_errors=True)
                rates[(label, workers)] = res.total / wall
                print(f"| {label} | {workers} | {res.total:,} | {wall:.2f} | {res.total / wall:,.1f} |", flush=True)
    import numpy as np

    from optimizer.studies.sweep import LP_CHUNK, _Committer
    from optimizer.studies.sweep_cells import Part, Task, evaluate_task
    from optimizer.studies.sweep_store import CellBatch, CellStore

    class NoBar:
        def update(self, n: int) -> None:
            pass

    folder = pathlib.Path(tempfile.mkdtemp(prefix="bench_store_"))
    try:  # what the driver commits per second when LP results arrive, LP_CHUNK cells a result
        with CellStore(folder / "cells.sqlite") as store:
            committer = _Committer(store, NoBar(), False)
            t = time.perf_counter()
            for i in range(20000):
                tensions = np.arange(LP_CHUNK) + LP_CHUNK * i
                cells = CellBatch.from_labels(tensions, np.ones(LP_CHUNK, bool), np.ones(LP_CHUNK),
                                              ["board:friction+@s=0.1"] * LP_CHUNK, ["feasible"] * LP_CHUNK, np.inf)
                committer.add(Task({}, None, (Part("bench", {}, tensions),), None, 401, None, None), [cells])
            committer.flush()
            commit_rate = 20000 * LP_CHUNK / (time.perf_counter() - t)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    # the CPU time of an LP cell in this process: what a worker with a core of its own takes
    task = Task(leap.raw, str(leap.source), (Part("cpu", {}, np.arange(0.0, 1600.0, 100.0)),), None, 401, 600,
                (0.34, 0.42))
    evaluate_task(task)
    c = time.process_time()
    (cells,) = evaluate_task(Task(task.raw, task.source, (Part("cpu2", {}, task.parts[0].tensions),), None, 401,
                                  600, (0.34, 0.42)))
    cpu = (time.process_time() - c) / len(cells)
    per_cell = 1.0 / rates[("leap, LP per cell", 1)]
    print(f"\nleap LP cells: {1e3 * per_cell:.1f} ms a cell of wall time on one Dask worker (store included), "
          f"{1e3 * cpu:.1f} ms of CPU in one process; 2 workers: "
          f"{rates[('leap, LP per cell', 2)] / rates[('leap, LP per cell', 1)]:.2f}x one")
    print(f"the driver exports (a rerun reading every cell back, closed-form map): {store_rate:,.0f} cells/s")
    print(f"the driver commits LP results ({LP_CHUNK} cells each, batched per 0.5 s) at {commit_rate:,.0f} cells/s")
    limit = min(commit_rate, store_rate)
    for label, cost in (("as measured here", per_cell), ("a core each", cpu)):
        print(f"64 workers, LP cells, {label}: about {min(64 / cost, limit):,.0f} cells/s = min(64 x "
              f"{1 / cost:.1f}, {limit:,.0f}): {'the workers' if 64 / cost < limit else 'the store'} set the rate")
    print(f"load after: {load()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old-rev", help="git revision of the code to compare with (e.g. the commit before issue 15)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--max-old-cells", type=int, default=1_000_001)
    ap.add_argument("--dask", action="store_true", help="the Dask workers benchmark instead")
    ap.add_argument("--lp-cells", type=int, default=96)
    args = ap.parse_args()
    dask_workers(args) if args.dask else commands(args)


if __name__ == "__main__":
    main()
