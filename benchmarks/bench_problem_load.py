"""What reading a problem costs a fresh process: ``import problems; problems.load(name)``.

Runs that line in new interpreters, by turns for each tree given (``--tree`` twice compares
two checkouts side by side, e.g. before and after a change to problems/), and prints the
medians of the wall time and of the CPU time (user + system of the child, less sensitive
to a busy machine than the wall time), and the share of it spent importing pydantic and
building the document's models (measured in-process, ``time.process_time``). Byte code is
written on a first warm-up run, as in an installed package.

    python benchmarks/bench_problem_load.py --runs 15
    python benchmarks/bench_problem_load.py --tree /path/to/old --tree . --runs 15
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

LINE = "import problems; problems.load({name!r})"
SHARES = """import time
c0 = time.process_time()
import numpy, scipy, models.paths, models.contacts, json, difflib, csv, copy
c1 = time.process_time()
try:
    import pydantic, pydantic.main
except ImportError:
    pass
c2 = time.process_time()
import problems
c3 = time.process_time()
problems.load({name!r})
c4 = time.process_time()
print(c1 - c0, c2 - c1, c3 - c2, c4 - c3)
"""


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", action="append", help="a checkout to run in (default: this one)")
    parser.add_argument("--runs", type=int, default=11)
    parser.add_argument("--problem", default="leap")
    args = parser.parse_args()
    trees = args.tree or [os.getcwd()]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    code = LINE.format(name=args.problem)
    for tree in trees:  # warm-up: byte code written
        subprocess.run([sys.executable, "-c", code], cwd=tree, check=True, env=env)
    wall: dict[str, list[float]] = {t: [] for t in trees}
    cpu: dict[str, list[float]] = {t: [] for t in trees}
    shares: dict[str, list[list[float]]] = {t: [] for t in trees}
    for _ in range(args.runs):
        for tree in trees:
            c = _child_cpu()
            t = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], cwd=tree, check=True, env=env)
            wall[tree].append(time.perf_counter() - t)
            cpu[tree].append(_child_cpu() - c)
            out = subprocess.run([sys.executable, "-c", SHARES.format(name=args.problem)], cwd=tree, check=True,
                                 env=env, capture_output=True, text=True).stdout
            shares[tree].append([float(x) for x in out.split()])
    print(f"load average {os.getloadavg()[0]:.1f}; {args.runs} runs by turns; medians")
    for tree in trees:
        deps, pyd, imp, load = (statistics.median(col) for col in zip(*shares[tree], strict=True))
        print(f"{tree}: wall {statistics.median(wall[tree]):.3f} s, cpu {statistics.median(cpu[tree]):.3f} s "
              f"(numpy/scipy/models {deps:.3f}, pydantic import {pyd:.3f}, import problems {imp:.3f}, "
              f"load {load:.3f})")
    if len(trees) == 2:
        a, b = trees
        print(f"ratio {b} / {a}: wall {statistics.median(wall[b]) / statistics.median(wall[a]):.2f}, "
              f"cpu {statistics.median(cpu[b]) / statistics.median(cpu[a]):.2f}")


if __name__ == "__main__":
    main()
