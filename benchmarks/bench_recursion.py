"""Recursion baseline timings (issue 3): plans against epsilon, and the compiled inner loop
against the plain Python loop, side by side in one run.

    python benchmarks/bench_recursion.py [--repeats 5]

Prints medians of several runs and the machine; nothing here is a test.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from optimizer.phase_curve import _KERNELS, integrate, integrate_table
from optimizer.recursion import plan, plan_walking, single_contact_rule, single_contact_table
from problems import load_problem


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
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
