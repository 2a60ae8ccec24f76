"""``mcsynth moments`` as a user runs it, this tree against an older revision, in one run.

    python benchmarks/bench_moments.py --old-rev REV [--runs 3] [--problems stairs brachiation]
    python benchmarks/bench_moments.py --record FILE [--problems ...]   # every number written, to FILE
    python benchmarks/bench_moments.py --check FILE [--problems ...]    # this tree's numbers against FILE
    python benchmarks/bench_moments.py --old-rev REV --traces [--runs 5]  # one moment trace, both trees
    python benchmarks/bench_moments.py --profile [--problems ...]       # CPU-time profile, one process

Each run is a fresh process (``python -m optimizer.cli moments P --out <empty folder>``),
the old code (``git archive REV`` into a temporary folder) and this tree taking turns, so
that both see the same load. Printed per problem and code: the median wall time [s], the
median CPU time of the process and its children [s], and the ratio old / new of the
wall medians. ``--traces`` times one moment trace instead (the segment poses and the moment
at every sample of the point-mass plan, ``moment_trace``), as the median CPU time of 5 in a
fresh process per tree and turn. ``--profile`` runs the command in this process (no workers:
their figures are drawn here) under cProfile with a CPU-time timer and prints its top lines.
Every number the two write (summary.json and the solution.json files, timings
left out) is compared too: the largest difference relative to the largest magnitude of the
same array (or of the number itself), and where it is.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def extract(rev: str) -> Path:
    dest = Path(tempfile.mkdtemp(prefix="mcsynth-old-"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


#: keys whose numbers are timings of the run, not answers
TIMING_KEYS = {"wall_time_s", "time_s", "solve_time_s"}


def numbers(folder: Path) -> dict[str, list[float]]:
    """Every number of every JSON file a run wrote, as flat lists keyed by file and JSON path."""
    out: dict[str, list[float]] = {}

    def walk(value, key: str) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                if k not in TIMING_KEYS:
                    walk(v, f"{key}.{k}")
        elif isinstance(value, list):
            if value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                out[key] = [float(v) for v in value]
            else:
                for i, v in enumerate(value):
                    walk(v, f"{key}[{i}]")
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = [float(value)]

    for path in sorted(folder.glob("*.json")):
        walk(json.loads(path.read_text()), path.name)
    return out


def difference(a: dict[str, list[float]], b: dict[str, list[float]]) -> tuple[float, str]:
    """(largest scaled difference, where) between two :func:`numbers`; inf where the keys or lengths differ."""
    if a.keys() != b.keys():
        return float("inf"), f"keys differ: {sorted(a.keys() ^ b.keys())[:5]}"
    worst, where = 0.0, ""
    for key in a:
        x, y = a[key], b[key]
        if len(x) != len(y):
            return float("inf"), f"{key}: {len(x)} against {len(y)} numbers"
        scale = max(max((abs(v) for v in x), default=0.0), 1e-300)
        for i, (u, v) in enumerate(zip(x, y, strict=True)):
            d = abs(u - v) / scale
            if d > worst:
                worst, where = d, f"{key}[{i}] ({u!r} against {v!r})"
    return worst, where


#: One moment trace of a problem's point-mass plan, timed in the tree on sys.path (either layout).
TRACE_SNIPPET = """
import statistics, sys, time
from problems import load_problem
try:
    from optimizer.recursion.plan import plan
    from optimizer.studies import moments
    from optimizer.figures import poses
except ImportError:  # the tree before the package move
    from optimizer.recursion import plan
    from optimizer import moments, poses
problem = load_problem(sys.argv[1])
states = poses.plan_states(problem, plan(problem).solution)
rule = poses.make_rule(problem, states.phase_spans(len(problem.phases)))
moments.moment_trace(problem, states, rule)
times = []
for _ in range(5):
    start = time.process_time()
    moments.moment_trace(problem, states, rule)
    times.append(time.process_time() - start)
print(statistics.median(times))
"""


def trace_once(tree: Path, problem: str) -> float:
    done = subprocess.run([sys.executable, "-c", TRACE_SNIPPET, problem], cwd=tree, check=True, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(tree)})
    return float(done.stdout.strip().splitlines()[-1])


def run_once(tree: Path, problem: str) -> tuple[float, float, dict]:
    out = Path(tempfile.mkdtemp(prefix="mcsynth-moments-")) / "out"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "optimizer.cli", "moments", problem, "--out", str(out)], cwd=tree,
                   check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(tree)})
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, numbers(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old-rev")
    ap.add_argument("--record", type=Path, help="write every number this tree's runs write to this file")
    ap.add_argument("--check", type=Path, help="compare this tree's numbers with a --record file")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--problems", nargs="+", default=["stairs", "brachiation"])
    ap.add_argument("--traces", action="store_true", help="time one moment trace per tree instead of the command")
    ap.add_argument("--profile", action="store_true", help="CPU-time profile of the command in this process")
    args = ap.parse_args()
    if args.profile:
        import cProfile
        import pstats

        sys.path.insert(0, str(ROOT))
        from optimizer.cli.main import main as command

        for problem in args.problems:
            profiler = cProfile.Profile(time.process_time)
            out = Path(tempfile.mkdtemp(prefix="mcsynth-moments-")) / "out"
            profiler.runcall(command, ["moments", problem, "--out", str(out)])
            print(f"{problem}: load average {os.getloadavg()}")
            pstats.Stats(profiler).sort_stats("cumulative").print_stats(30)
        return
    if args.record or args.check:
        recorded = json.loads(args.check.read_text()) if args.check else {}
        runs = {}
        for problem in args.problems:
            _, _, runs[problem] = run_once(ROOT, problem)
            if args.check:
                worst, where = difference(recorded[problem], runs[problem])
                print(f"{problem}: {sum(map(len, runs[problem].values()))} numbers, largest difference "
                      f"{worst:.3g} (relative to each array's largest magnitude) at {where or '-'}")
        if args.record:
            args.record.write_text(json.dumps(runs))
            print(f"recorded {args.record}")
        return
    if not args.old_rev:
        ap.error("--old-rev, --record or --check is needed")
    old = extract(args.old_rev)
    print(f"load average at start: {os.getloadavg()}")
    if args.traces:
        for problem in args.problems:
            runs: dict[str, list[float]] = {"old": [], "new": []}
            for _ in range(args.runs):
                for label, tree in (("old", old), ("new", ROOT)):
                    runs[label].append(trace_once(tree, problem))
            med = {k: statistics.median(v) for k, v in runs.items()}
            print(f"{problem}: moment trace {1e3 * med['old']:.1f} ms CPU old, {1e3 * med['new']:.1f} ms new: "
                  f"{med['old'] / med['new']:.2f}x (medians of {args.runs} processes each)")
        print(f"load average at end: {os.getloadavg()}")
        return
    for problem in args.problems:
        times: dict[str, list[tuple[float, float]]] = {"old": [], "new": []}
        written = {}
        for _ in range(args.runs):
            for label, tree in (("old", old), ("new", ROOT)):
                wall, cpu, found = run_once(tree, problem)
                times[label].append((wall, cpu))
                written[label] = found
        worst, where = difference(written["old"], written["new"])
        med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
        print(f"{problem}: old {med['old'][0]:.2f} s wall ({med['old'][1]:.2f} s CPU), new {med['new'][0]:.2f} s "
              f"wall ({med['new'][1]:.2f} s CPU): {med['old'][0] / med['new'][0]:.2f}x wall, "
              f"{med['old'][1] / med['new'][1]:.2f}x CPU; answers differ by at most {worst:.3g} at {where or '-'}")
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
