"""CPU time of each step of `mcsynth solve leap`, in one process, for this tree and another in turns.

The steps as ``mcsynth solve`` runs them (optimizer/solvers.py): the imports (in the command's
start-up, ``optimizer.cli.main._start_up``, where the tree has one), the search with
every cell in this process (``workers=1``: the CPU of the cells, not their split over two
cores), the best cell's motion (the NLP's start), the NLP built and solved from it, the
check and the band. Each run is a fresh process; with ``--old-rev REV`` the code of REV
(``git archive``) runs in turns with this tree. Prints each run and the medians, and how
many scipy modules the run loaded. CPU time (``time.process_time``), so that a shared
machine's load matters less than to wall times; the load average is printed. Byte code is
written and read (``__pycache__``) as an installed command does, whatever
``PYTHONDONTWRITEBYTECODE`` says (``--source`` keeps it: every module compiled afresh in
each run, 0.15-0.2 s of the search's step and more of the imports'). The search's step
includes the first use of its modules (their import and Clarabel's), as a command's does.

With ``--split`` each run is the search alone as ``mcsynth solve`` runs it, on two processes:
its wall time, this process's CPU over it (the critical path where both cores are free) and
its helper's.

Run by hand:  python benchmarks/bench_leap_steps.py [--old-rev REV] [--runs 3] [--source] [--split]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

#: The steps, timed in a fresh process of the tree given as its first argument.
CHILD = r'''
import sys, time, os, dataclasses
tree = sys.argv[1]
sys.path.insert(0, tree)
os.chdir(tree)
import contextlib
start = time.process_time()
marks = []
import optimizer.cli.main as M
start_up = getattr(M, "_start_up", None)  # the command's start-up (its garbage collection), where the tree has one
with start_up(True) if start_up is not None else contextlib.nullcontext():
    import numpy as np
    import optimizer.solvers as S
    from problems import load_problem
    from optimizer.nlp.problem import solve_problem, NlpOptions
    from optimizer.search import search, cell_solution
marks.append(("imports", time.process_time()))
p = load_problem("leap")
opts = NlpOptions.from_problem(p)
found = search(p, dataclasses.replace(S._search_options(opts), workers=1))
marks.append(("search", time.process_time()))
warm = cell_solution(p, found.best, found.nodes_per_phase)
marks.append(("start", time.process_time()))
if hasattr(S, "SEARCH_ATTEMPT_CPU"):  # each start capped as _search_and_polish caps it, in either tree
    cap = min(float(opts.ipopt.get("max_cpu_time", float("inf"))), S.SEARCH_ATTEMPT_CPU)
    capped = opts.replace(ipopt={**opts.ipopt, "max_cpu_time": cap}, multistart=False)
else:
    capped = opts.replace(max_wall_time=min(opts.max_wall_time, S.SEARCH_ATTEMPT_WALL), multistart=False)
sol = solve_problem(p, capped, warm_start=warm)
marks.append(("nlp", time.process_time()))
S.verify(sol)
S.attach_band(p, sol)
marks.append(("check+band", time.process_time()))
prev = start
for name, t in marks:
    print(name, t - prev)
    prev = t
print("scipy_modules", sum(m.split(".")[0] == "scipy" for m in sys.modules))
print("objective", repr(sol.objective.value))
print("best_cell", found.best["switch_s"], repr(found.best["value"]))
rec = found.summary()
print("search_cells", f"{rec.cells_tried} laid out, {rec.cells_on_screen} on the screen, {rec.cells_solved} at full "
      f"resolution")
'''


#: What a run prints that is not a time.
TEXT = ("objective", "best_cell", "scipy_modules", "search_cells")


#: The search alone as ``mcsynth solve`` runs it (two processes), in a fresh process: its wall
#: time, this process's CPU (the critical path on two free cores) and the helper's.
SPLIT = r'''
import sys, time, os
tree = sys.argv[1]
sys.path.insert(0, tree)
os.chdir(tree)
import contextlib
import optimizer.cli.main as M
start_up = getattr(M, "_start_up", None)  # the command's start-up (its garbage collection), where the tree has one
with start_up(True) if start_up is not None else contextlib.nullcontext():
    import optimizer.solvers as S
    from problems import load_problem
    from optimizer.nlp.problem import NlpOptions
    from optimizer.search import search
p = load_problem("leap")
options = S._search_options(NlpOptions.from_problem(p))
before, wall = os.times(), time.perf_counter()
found = search(p, options)
wall, after = time.perf_counter() - wall, os.times()
print("search_wall", wall)
print("search_parent_cpu", after.user + after.system - before.user - before.system)
print("search_helper_cpu", after.children_user + after.children_system - before.children_user - before.children_system)
print("best_cell", found.best["switch_s"], repr(found.best["value"]))
'''


def run(tree: str, bytecode: bool = True, split: bool = False) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": tree}
    if bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    done = subprocess.run([sys.executable, "-c", SPLIT if split else CHILD, tree], capture_output=True, text=True,
                          check=True, env=env)
    return dict(line.split(" ", 1) for line in done.stdout.splitlines())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old-rev", help="also time the code of this git revision, in turns")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--split", action="store_true",
                        help="the search alone on two processes (its default): wall, this process's CPU, the helper's")
    parser.add_argument("--source", action="store_true",
                        help="as PYTHONDONTWRITEBYTECODE says (default: byte code written and read)")
    args = parser.parse_args(argv)
    bytecode = not args.source
    root = str(Path(__file__).resolve().parents[1])
    trees = [("this tree", root)]
    if args.old_rev:
        old = tempfile.mkdtemp(prefix="mcsynth-steps-")
        archive = subprocess.run(["git", "-C", root, "archive", args.old_rev], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", old], input=archive, check=True)
        trees.insert(0, (args.old_rev, old))
    for _, tree in trees:  # byte-compiled once (with byte code), left out
        run(tree, bytecode, args.split)
    print(f"load average at start {os.getloadavg()[0]:.2f}")
    got: dict[str, list[dict[str, str]]] = {label: [] for label, _ in trees}
    for k in range(args.runs):
        for label, tree in trees if k % 2 == 0 else trees[::-1]:
            got[label].append(run(tree, bytecode, args.split))
            print(label, {key: (f"{float(v):.3f}" if key not in TEXT else v)
                          for key, v in got[label][-1].items()})
    for label, rows in got.items():
        steps = [k for k in rows[0] if k not in TEXT]
        med = ", ".join(f"{k} {statistics.median(float(r[k]) for r in rows):.3f} s" for k in steps)
        print(f"{label}: medians of {len(rows)}: {med}; scipy modules {rows[0].get('scipy_modules', '?')}; "
              f"search cells {rows[0].get('search_cells', '?')}")
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
