"""Recursion baseline timings (issue 3): plans against epsilon, and the compiled inner loop
against the plain Python loop, side by side in one run.

    python benchmarks/bench_recursion.py [--repeats 5]
    python benchmarks/bench_recursion.py --old-rev REV [--rounds 5]

Prints medians of several runs and the machine; nothing here is a test. With
``--old-rev``: only the stairs plan at epsilon 1e-3 (compiled stepper), this tree against
the code of REV (``git archive``), in fresh processes taking turns, each timing 15 plans
(median of wall and of CPU time); the medians over the rounds and their ratio.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from optimizer.recursion.phase_curve import _KERNELS, integrate, integrate_table
from optimizer.recursion.plan import plan, plan_walking, single_contact_rule, single_contact_table
from problems import load_problem


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


ROOT = Path(__file__).resolve().parents[1]

_ONE_TREE = """
import statistics, time
from optimizer.recursion.phase_curve import _KERNELS
from optimizer.recursion.plan import plan_walking
from problems import load_problem
stairs = load_problem("stairs")
with _KERNELS.forced(True):
    for _ in range(3):
        plan_walking(stairs)
    wall, cpu = [], []
    for _ in range(15):
        t, c = time.perf_counter(), time.process_time()
        plan_walking(stairs)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
print(statistics.median(wall), statistics.median(cpu))
"""


def against(rev: str, rounds: int) -> None:
    old = Path(tempfile.mkdtemp(prefix="mcsynth-old-"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
    print(f"load average at start: {os.getloadavg()}")
    got: dict[str, list[tuple[float, float]]] = {"old": [], "new": []}
    for _ in range(rounds):
        for label, tree in (("old", old), ("new", ROOT)):
            out = subprocess.run([sys.executable, "-c", _ONE_TREE], cwd=tree, capture_output=True, text=True,
                                 check=True, env={**os.environ, "PYTHONPATH": str(tree)}).stdout.split()
            got[label].append((float(out[0]), float(out[1])))
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in got.items()}
    print(f"stairs plan, epsilon 1e-3: {rev} {1e3 * med['old'][0]:.1f} ms wall ({1e3 * med['old'][1]:.1f} ms CPU), "
          f"this tree {1e3 * med['new'][0]:.1f} ms wall ({1e3 * med['new'][1]:.1f} ms CPU): "
          f"{med['old'][0] / med['new'][0]:.2f}x wall, {med['old'][1] / med['new'][1]:.2f}x CPU")
    print(f"load average at end: {os.getloadavg()}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--old-rev", help="compare the stairs plan with the code of this git revision")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    if args.old_rev:
        against(args.old_rev, args.rounds)
        return
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")

    stairs, leap = load_problem("stairs"), load_problem("leap")
    with _KERNELS.forced(True):
        plan_walking(stairs)  # load the compiled stepper once
    print("\nplan wall time [s], median of", args.repeats)
    print(f"{'epsilon [s]':>12} {'stairs':>10} {'stairs (python loop)':>22} {'leap':>10}")
    for eps in (4e-3, 2e-3, 1e-3, 5e-4):
        t_s = median_time(lambda eps=eps: plan_walking(stairs, eps), args.repeats)
        t_p = median_time(lambda eps=eps: plan_walking(stairs, eps, tabulated=False), max(1, args.repeats // 2))
        t_l = median_time(lambda eps=eps: plan(leap, epsilon=eps), max(1, args.repeats // 2))
        print(f"{eps:>12g} {t_s:>10.3f} {t_p:>22.3f} {t_l:>10.3f}")

    # the inner loop alone: one step's phase curve of the stairs, both steppers, same states
    contact = stairs.contacts["s3"]
    accel = single_contact_rule(stairs, contact, lambda s: 0.0)
    lo, hi = stairs.apex_s(1), stairs.apex_s(3)
    table = single_contact_table(stairs, contact, lambda s: 0.0, lo, hi)
    s0, v0 = stairs.apex_s(2), 0.40
    eps = 1e-5  # many steps, so the loop dominates
    t_python = median_time(lambda: integrate(accel, s0, v0, eps, (lo, hi)), 3)
    def tabled():
        return integrate_table(table.knots, table.n0, table.n1, table.d, table.d_min, s0, v0, eps, (lo, hi))

    with _KERNELS.forced(True):
        t_compiled = median_time(tabled, args.repeats)
        b = tabled()
    with _KERNELS.forced(False):
        t_table_py = median_time(tabled, 3)
    a = integrate(accel, s0, v0, eps, (lo, hi))
    n = len(a)
    gap = float(np.max(np.abs(np.interp(a.s, b.s, b.sdot) - a.sdot)))
    print(f"\ninner loop, {n} steps of {eps:g} s (one stairs step):")
    print(f"  python loop (closed form per step): {t_python:.3f} s ({1e6 * t_python / n:.2f} us/step)")
    print(f"  table loop as python (first tier):  {t_table_py:.3f} s ({1e6 * t_table_py / n:.2f} us/step)")
    print(f"  compiled table loop:                {t_compiled:.4f} s ({1e6 * t_compiled / n:.3f} us/step)")
    print(f"  speed-up {t_python / t_compiled:.0f}x; largest s_dot difference {gap:.2e}")


if __name__ == "__main__":
    main()
