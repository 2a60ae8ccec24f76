"""``mcsynth moments`` as a user runs it, this tree against an older revision, in one run.

    python benchmarks/bench_moments.py --old-rev REV [--runs 3] [--problems stairs brachiation]

Each run is a fresh process (``python -m optimizer.cli moments P --out <empty folder>``),
the old code (``git archive REV`` into a temporary folder) and this tree taking turns, so
that both see the same load. Printed per problem and code: the median wall time [s], the
median CPU time of the process and its children [s], and the ratio old / new of the
wall medians. The summary.json files of the two are compared too (the largest relative
difference of the transitions, durations and velocity changes).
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


def run_once(tree: Path, problem: str) -> tuple[float, float, dict]:
    out = Path(tempfile.mkdtemp(prefix="mcsynth-moments-")) / "out"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "optimizer.cli", "moments", problem, "--out", str(out)], cwd=tree,
                   check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(tree)})
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads((out / "summary.json").read_text())


def physics_difference(a: dict, b: dict) -> float:
    """Largest relative difference of the well-conditioned answers of two summaries."""
    worst = 0.0
    pairs = [(a["velocity_change"][k], b["velocity_change"][k]) for k in ("max_abs", "rms")]
    for key in ("point_mass", "with_moments"):
        pairs.append((a[key]["duration_s"], b[key]["duration_s"]))
        for x, y in zip(a[key]["transitions"], b[key]["transitions"], strict=True):
            pairs += [(x["s"], y["s"]), (x["speed"], y["speed"])]
    for x, y in pairs:
        worst = max(worst, abs(x - y) / max(abs(x), 1e-300))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old-rev", required=True)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--problems", nargs="+", default=["stairs", "brachiation"])
    args = ap.parse_args()
    old = extract(args.old_rev)
    print(f"load average at start: {os.getloadavg()}")
    for problem in args.problems:
        times: dict[str, list[tuple[float, float]]] = {"old": [], "new": []}
        summaries = {}
        for _ in range(args.runs):
            for label, tree in (("old", old), ("new", ROOT)):
                wall, cpu, summary = run_once(tree, problem)
                times[label].append((wall, cpu))
                summaries[label] = summary
        med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
        print(f"{problem}: old {med['old'][0]:.2f} s wall ({med['old'][1]:.2f} s CPU), new {med['new'][0]:.2f} s "
              f"wall ({med['new'][1]:.2f} s CPU): {med['old'][0] / med['new'][0]:.2f}x; answers differ by "
              f"{physics_difference(summaries['old'], summaries['new']):.2g} (relative)")
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
