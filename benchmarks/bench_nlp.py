"""Benchmark of the collocation NLP (issue 4): build and solve times, iterations.

Measures, for the leap with free switch points and the board free in its box:

1. build and solve wall times and IPOPT iterations against nodes per phase
   (25, 50, 100, 200), SX against MX expression graphs, cold start (the NLP's own
   guess) against a warm start from the recursion baseline; medians of ``--runs``
   solves of one built NLP (the first solve of a built NLP is reported apart: it may
   create the warm-restart IPOPT instance);
2. re-solves from the NLP's own previous answer (the sweep use case);
3. ``--brute``: a brute-force search over the two switch points with fixed-switch
   solves, against the free-switch answer;
4. ``--e2e``: ``mcsynth solve leap`` end to end (start-up, build, solve, check,
   plots) in a fresh process; with ``--old-rev REV``, this tree against the code of REV
   (``git archive``) in fresh processes taking turns, with and without figures: the time
   to the summary line (its first line on stdout), to the end, and the CPU time of the
   process and its children (one warm-up run of each tree first, left out). The runs
   write and read byte code (``__pycache__``) as an installed command does, whatever
   ``PYTHONDONTWRITEBYTECODE`` says (``--source`` keeps it: every module compiled afresh,
   about 0.2 s of each start-up here).
5. ``--cell``: the warm solve ``mcsynth solve leap`` makes, from the search's best cell
   (issue 14): one NLP built on the cell's motion, solved ``--runs`` times from it after one
   solve left out; medians of the wall and CPU time of ``solve_nlp`` (IPOPT, the dense
   re-check, its refinement round, the Solution and its check), the CPU of its parts and the
   IPOPT iterations of each attempt, and the CPU of the NLP's build (the process's first, as
   the command makes it, and a second). With ``--old-rev REV``, this tree against REV's code in
   fresh processes taking turns (``--rounds`` each, every one building its own NLP), and
   the ratios of the medians.
6. ``--overlap``: whether the NLP's build could hide behind the search (issue 14): the wall
   time of the search (its default two processes) then the build on the best cell, against
   the build on a thread of this process while the search runs, ``--runs`` rounds taking
   turns after one of each left out, with each alone for reference. (The command cannot do
   this as it stands: the build's stage layout comes from the best cell.)

7. ``--hessian``: the Lagrangian's Hessian node by node (``build._separable_hessian``) against
   CasADi's factory on the whole graph, in one process taking turns, on the best cell's NLP:
   the build's CPU, the warm solve's CPU and the Hessian's evaluation (``--runs`` rounds).

Targets (issue 4): the warm-started solve at 100 nodes per phase under 0.2 s median
on this 2-core machine; end to end under 3 s; the free-switch objective no worse
than the brute force. Timings depend on the machine's load: the load average is
printed first.

Run by hand:  python benchmarks/bench_nlp.py [--runs 5] [--brute] [--e2e]
              python benchmarks/bench_nlp.py --cell --runs 9 [--old-rev main --rounds 4]
              python benchmarks/bench_nlp.py --overlap --runs 4
              python benchmarks/bench_nlp.py --hessian --runs 8
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from optimizer.nlp.problem import NlpOptions, build_nlp, solve_nlp, solve_problem
from problems import load_problem

TARGET_SOLVE_S = 0.2
#: [s] issue 14: the warm solve from the search's best cell, 100 nodes per phase
TARGET_CELL_S = 0.1
TARGET_E2E_S = 3.0


def _median(values):
    return statistics.median(values) if values else float("nan")


def time_config(problem, nodes: int, graph: str, warm, runs: int) -> dict:
    """Build once (timed) and solve ``runs`` + 1 times from the same start."""
    options = NlpOptions.from_problem(problem, nodes_per_phase=nodes, graph=graph)
    started = time.perf_counter()
    built = build_nlp(problem, options, guide=warm)
    build = time.perf_counter() - started
    solves = []
    first = None
    for k in range(runs + 1):
        sol = solve_nlp(built, warm)
        entry = (sol.solve.wall_time_s, sol.solve.iterations, sol.solve.ipopt_wall_time_s)
        if k == 0:
            first = entry
        else:
            solves.append(entry)
    own = []
    previous = sol
    for _ in range(runs):
        again = solve_nlp(built, previous)
        own.append((again.solve.wall_time_s, again.solve.iterations))
        previous = again
    return {
        "nodes": nodes, "graph": graph, "start": "recursion" if warm is not None else "cold",
        "build_s": build, "n_var": built.n_variables, "n_con": built.n_constraints,
        "first_s": first[0], "first_it": first[1],
        "solve_s": _median([s[0] for s in solves]), "ipopt_s": _median([s[2] for s in solves]),
        "it": int(_median([s[1] for s in solves])),
        "own_s": _median([o[0] for o in own]), "own_it": int(_median([o[1] for o in own])),
        "objective": sol.objective.value, "status": sol.status.value,
        "rounds": sol.metrics.refinement_rounds,
    }


def brute_force(problem, nodes: int, warm=None) -> tuple[float, tuple[float, float], int, float]:
    """Best objective over a grid of fixed switch points (s1, s2): value, place, solves, time.

    Each fixed-switch solve starts where ``mcsynth solve`` starts (the recursion plan,
    ``warm``), else from the NLP's own guess.
    """
    s_max = float(problem.path.s_max)
    best, place, count = np.inf, (np.nan, np.nan), 0
    started = time.perf_counter()
    # The shipped leap asks its flight to last 0.15 s or more (leap.toml): at the baseline's
    # speeds, 0.5-0.9 m/s, that is 0.07-0.14 m of path, so the gaps cover 0.05-0.14 m; s1
    # every centimetre (the flight can only start in the 2 cm after the board's singular
    # point at s = 0.310, see leap.toml).
    for s1 in np.arange(0.02, s_max - 0.04, 0.01):
        for gap in (0.05, 0.08, 0.11, 0.14):
            s2 = s1 + gap
            if s2 >= s_max - 0.01:
                continue
            fixed = problem.with_overrides({
                "search.switch_points": False, "phases[0].s_end": float(s1), "phases[1].s_end": float(s2),
            })
            count += 1
            sol = solve_problem(fixed, NlpOptions.from_problem(fixed, nodes_per_phase=nodes, max_wall_time=30.0),
                                warm_start=warm)
            if sol.is_feasible_status and sol.objective.value < best:
                best, place = sol.objective.value, (float(s1), float(s2))
    return best, place, count, time.perf_counter() - started


def end_to_end(runs: int) -> tuple[str, list[float]]:
    """Wall times of a fresh process running ``mcsynth solve leap`` (result folder included)."""
    times = []
    label = "mcsynth solve leap --solver nlp"
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(runs):
            out = os.path.join(tmp, f"run{k}")
            cmd = [sys.executable, "-m", "optimizer.cli", "solve", "leap", "--solver", "nlp", "--out", out]
            started = time.perf_counter()
            done = subprocess.run(cmd, capture_output=True, text=True)
            times.append(time.perf_counter() - started)
            if done.returncode != 0:
                raise SystemExit(f"end-to-end run failed:\n{done.stdout}\n{done.stderr}")
    return label, times


def _timed_run(cmd: list[str], cwd: str, bytecode: bool = True) -> tuple[float, float, float]:
    """(seconds to the first line on stdout, to the end, CPU seconds of the process tree)."""
    import resource

    env = {**os.environ, "PYTHONPATH": cwd}
    if bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    first = proc.stdout.readline()
    to_summary = time.perf_counter() - started
    rest, err = proc.communicate()
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0 or not first:
        raise SystemExit(f"end-to-end run failed in {cwd}:\n{first}{rest}\n{err}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return to_summary, wall, cpu


def against(rev: str, runs: int, bytecode: bool = True) -> None:
    """``mcsynth solve leap`` of this tree against REV's, interleaved (see the module docstring)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    old = tempfile.mkdtemp(prefix="mcsynth-old-")
    archive = subprocess.run(["git", "-C", str(root), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", old], input=archive, check=True)
    how = "written and read" if bytecode else "not written"
    print(f"load average at start {os.getloadavg()[0]:.2f}; byte code {how}")
    trees = (("old", old), ("new", str(root)))
    with tempfile.TemporaryDirectory() as tmp:
        for figures in ((), ("--no-figures",)):
            got: dict[str, list[tuple[float, float, float]]] = {"old": [], "new": []}
            for k in range(runs + 1):
                for label, tree in trees if k % 2 == 0 else trees[::-1]:
                    cmd = [sys.executable, "-m", "optimizer.cli", "solve", "leap", *figures,
                           "--out", os.path.join(tmp, f"{label}{k}")]
                    timing = _timed_run(cmd, tree, bytecode)
                    if k:
                        got[label].append(timing)
            what = "solve leap " + " ".join(figures)
            for label, _ in trees:
                rows = got[label]
                print(f"{what:<27} {label} ({rev if label == 'old' else 'this tree'}): to the summary "
                      f"{_median([r[0] for r in rows]):.2f} s, to the end {_median([r[1] for r in rows]):.2f} s, "
                      f"CPU {_median([r[2] for r in rows]):.2f} s (medians of {len(rows)})")
            ratio = _median([r[0] for r in got["old"]]) / _median([r[0] for r in got["new"]])
            cpu = _median([r[2] for r in got["old"]]) / _median([r[2] for r in got["new"]])
            print(f"{'':<27} to the summary {ratio:.2f}x faster, CPU {cpu:.2f}x less")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


def cell_solves(runs: int) -> dict:
    """The warm solve from the search's best cell (see the module docstring, 5.): per solve,
    wall and CPU seconds, IPOPT iterations per attempt and CPU seconds of the parts."""
    import optimizer.nlp.problem as nlp_problem
    from optimizer.nlp.program import IpoptRun
    from optimizer.search import cell_solution, search
    from optimizer.solution import Solution
    from optimizer.solvers import _distinct_cells, _search_options

    problem = load_problem("leap")
    options = NlpOptions.from_problem(problem)
    found = search(problem, _search_options(options))
    cell = _distinct_cells(found)[0]
    warm = cell_solution(problem, cell, found.nodes_per_phase)
    builds = []
    for _ in range(2):  # the first as the command makes it (IPOPT's plugin loads), then one more
        cpu = time.process_time()
        built = build_nlp(problem, options, guide=warm)
        builds.append(time.process_time() - cpu)
    parts: dict[str, float] = {}

    def timed(owner, name, key):
        inner = getattr(owner, name)

        def call(*args, **kwargs):
            started = time.process_time()
            try:
                return inner(*args, **kwargs)
            finally:
                parts[key] = parts.get(key, 0.0) + time.process_time() - started
        setattr(owner, name, call)
        return inner

    # the parts an older tree has (it may make the node points inside _evaluate)
    wrapped = ((IpoptRun, "run", "ipopt"), (nlp_problem, "_evaluate", "dense re-check"),
               (nlp_problem, "_with_nodes", "node points"), (Solution, "check", "check"))
    originals = [(owner, name, timed(owner, name, key)) for owner, name, key in wrapped if hasattr(owner, name)]
    rows = []
    try:
        for k in range(runs + 1):
            parts.clear()
            wall, cpu = time.perf_counter(), time.process_time()
            sol = solve_nlp(built, warm)
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            if k:
                attempts = [a["iterations"] for a in sol.solve.attempts or ()]
                rows.append({"wall": wall, "cpu": cpu, "iterations": sol.solve.iterations,
                             "first": attempts[0] if attempts else sol.solve.iterations,
                             "rounds": sol.metrics.refinement_rounds, "parts": dict(parts),
                             "objective": sol.objective.value, "status": sol.status.value})
    finally:
        for owner, name, inner in originals:
            setattr(owner, name, inner)
    for row in rows:
        row["build_cpu"] = builds
    return {"cell": cell["key"], "build_s": built.build_time_s, "rows": rows}


def _cell_summary(label: str, rows: list[dict]) -> str:
    parts = {k: _median([r["parts"].get(k, 0.0) for r in rows]) for k in rows[0]["parts"]}
    rest = _median([r["cpu"] - sum(r["parts"].values()) for r in rows])
    last = rows[-1]
    return (f"{label}: wall {_median([r['wall'] for r in rows]):.3f} s, CPU {_median([r['cpu'] for r in rows]):.3f} s "
            f"(" + ", ".join(f"{k} {v * 1e3:.1f}" for k, v in parts.items()) + f", rest {rest * 1e3:.1f} ms), "
            f"IPOPT iterations {last['first']} + {last['iterations'] - last['first']} in {last['rounds']} "
            f"refinement round(s), effort {last['objective']!r} N^2 s, {last['status']} "
            f"(medians of {len(rows)}); the NLP's build, CPU: first "
            f"{_median([r['build_cpu'][0] for r in rows]):.3f} s, "
            f"second {_median([r['build_cpu'][1] for r in rows]):.3f} s")


def overlap(runs: int) -> None:
    """The search then the build, against the build on a thread during the search (see 6.)."""
    import threading

    from optimizer.search import cell_solution, search
    from optimizer.solvers import _search_options

    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}, {os.cpu_count()} cores")
    problem = load_problem("leap")
    options = NlpOptions.from_problem(problem)
    found = search(problem, _search_options(options))
    warm = cell_solution(problem, found.best, found.nodes_per_phase)

    def build() -> None:
        build_nlp(problem, options, guide=warm)

    def searched() -> None:
        search(problem, _search_options(options))

    def both() -> None:
        thread = threading.Thread(target=build)
        thread.start()
        searched()
        thread.join()

    ways = {"search alone": searched, "build alone": build, "search, then build": lambda: (searched(), build()),
            "both at once": both}
    times: dict[str, list[float]] = {k: [] for k in ways}
    for k in range(runs + 1):
        for label, way in ways.items() if k % 2 == 0 else reversed(ways.items()):
            started = time.perf_counter()
            way()
            if k:
                times[label].append(time.perf_counter() - started)
    for label, values in times.items():
        print(f"{label:<20} wall median {_median(values):.3f} s of {len(values)} "
              f"({', '.join(f'{v:.2f}' for v in values)})")
    print(f"both at once: {_median(times['search, then build']) / _median(times['both at once']):.2f}x "
          f"the wall of one after the other; load average at end {os.getloadavg()[0]:.2f}")


def hessians(runs: int) -> None:
    """The Hessian node by node against the factory's, in one process (see 7.)."""
    import casadi as ca

    import optimizer.nlp.build as build
    from optimizer.search import cell_solution, search
    from optimizer.solvers import _distinct_cells, _search_options

    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}, {os.cpu_count()} cores")
    problem = load_problem("leap")
    options = NlpOptions.from_problem(problem)
    found = search(problem, _search_options(options))
    warm = cell_solution(problem, _distinct_cells(found)[0], found.nodes_per_phase)
    derivatives = build._derivatives
    ways = {"node by node": True, "factory": False}
    builds: dict[str, list[float]] = {k: [] for k in ways}
    solves: dict[str, list[float]] = {k: [] for k in ways}
    evaluations: dict[str, list[float]] = {k: [] for k in ways}
    built = {}
    try:
        for k in range(runs + 1):
            for label, node in ways.items() if k % 2 == 0 else reversed(ways.items()):
                build._derivatives = (derivatives if node else (lambda nlp, lifted=None: derivatives(nlp)))
                cpu = time.process_time()
                built[label] = build_nlp(problem, options, guide=warm)
                spent = time.process_time() - cpu
                sol = solve_nlp(built[label], warm)
                cpu = time.process_time()
                sol = solve_nlp(built[label], warm)
                solved = time.process_time() - cpu
                hessian = built[label].ipopt.solver.get_function("nlp_hess_l")
                x = ca.DM(built[label].ipopt.last[1]["x"])
                lam = ca.DM(built[label].ipopt.last[1]["lam_g"])
                cpu = time.process_time()
                for _ in range(200):
                    hessian(x, 1.0, 1.0, lam)
                evaluated = (time.process_time() - cpu) / 200
                if k:
                    builds[label].append(spent)
                    solves[label].append(solved)
                    evaluations[label].append(evaluated)
                    last = (sol.objective.value, sol.solve.iterations)
                print(f"{label:<13} build {spent:.3f} s, warm solve {solved:.4f} s, an evaluation "
                      f"{evaluated * 1e3:.3f} ms, effort {sol.objective.value!r}, {sol.solve.iterations} iterations"
                      + ("" if k else " (left out)"), flush=True)
    finally:
        build._derivatives = derivatives
    for label in ways:
        print(f"{label:<13} medians of {runs}: build CPU {_median(builds[label]):.3f} s, warm solve CPU "
              f"{_median(solves[label]):.4f} s, the Hessian {_median(evaluations[label]) * 1e3:.3f} ms an evaluation")
    print(f"load average at end {os.getloadavg()[0]:.2f}; last effort and iterations {last}")


def cell_against(rev: str | None, runs: int, rounds: int) -> None:
    """The cell's warm solve here, or here against REV in fresh processes taking turns."""
    import json
    from pathlib import Path

    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}, {os.cpu_count()} cores")
    if rev is None:
        got = cell_solves(runs)
        print(f"search's best cell {got['cell']}, NLP built in {got['build_s']:.2f} s")
        print(_cell_summary("this tree", got["rows"]))
        verdict = "meets" if _median([r["cpu"] for r in got["rows"]]) < TARGET_CELL_S else "MISSES"
        print(f"target: the warm solve < {TARGET_CELL_S} s (CPU): {verdict}")
        return
    root = Path(__file__).resolve().parents[1]
    old = tempfile.mkdtemp(prefix="mcsynth-old-")
    archive = subprocess.run(["git", "-C", str(root), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", old], input=archive, check=True)
    here = Path(__file__).resolve()
    trees = (("old", old), ("new", str(root)))
    rows: dict[str, list[dict]] = {"old": [], "new": []}
    for k in range(rounds):
        for label, tree in trees if k % 2 == 0 else trees[::-1]:
            # this file's cell_solves, run on the tree's code (its cwd and PYTHONPATH come first)
            code = (f"import json, runpy, sys; sys.argv = ['bench_nlp']; "
                    f"ns = runpy.run_path({str(here)!r}, run_name='bench'); "
                    f"print(json.dumps(ns['cell_solves']({runs})))")
            done = subprocess.run([sys.executable, "-c", code], cwd=tree, capture_output=True, text=True,
                                  env={**os.environ, "PYTHONPATH": tree})
            if done.returncode != 0:
                raise SystemExit(f"the cell's solves failed in {tree}:\n{done.stderr[-2000:]}")
            rows[label].extend(json.loads(done.stdout.strip().splitlines()[-1])["rows"])
    for label, _ in trees:
        print(_cell_summary(f"{label} ({rev if label == 'old' else 'this tree'})", rows[label]))
    for what in ("wall", "cpu"):
        ratio = _median([r[what] for r in rows["old"]]) / _median([r[what] for r in rows["new"]])
        print(f"  {what}: {ratio:.2f}x less here")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="solves per configuration (median)")
    parser.add_argument("--nodes", type=int, nargs="+", default=[25, 50, 100, 200])
    parser.add_argument("--graphs", nargs="+", default=["sx", "mx"])
    parser.add_argument("--brute", action="store_true", help="brute force over fixed switch points")
    parser.add_argument("--e2e", action="store_true", help="end-to-end runs in a fresh process")
    parser.add_argument("--old-rev", help="with --e2e or --cell: this tree against the code of this git revision")
    parser.add_argument("--source", action="store_true",
                        help="with --old-rev: as PYTHONDONTWRITEBYTECODE says (default: byte code written and read)")
    parser.add_argument("--cell", action="store_true", help="the warm solve from the search's best cell (issue 14)")
    parser.add_argument("--rounds", type=int, default=4, help="with --cell --old-rev: processes of each tree")
    parser.add_argument("--overlap", action="store_true", help="the build on a thread during the search (issue 14)")
    parser.add_argument("--hessian", action="store_true", help="the Hessian node by node against the factory's")
    args = parser.parse_args(argv)
    if args.hessian:
        hessians(args.runs)
        return 0
    if args.overlap:
        overlap(args.runs)
        return 0
    if args.cell:
        cell_against(args.old_rev, args.runs, args.rounds)
        return 0
    if args.e2e and args.old_rev:
        against(args.old_rev, args.runs, bytecode=not args.source)
        return 0

    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}, {os.cpu_count()} cores")
    problem = load_problem("leap")
    from optimizer.recursion.plan import plan

    started = time.perf_counter()
    warm = plan(problem).solution
    print(f"recursion baseline (warm start): {warm.status.value} in {time.perf_counter() - started:.2f} s\n")

    header = (f"{'nodes':>5} {'graph':>5} {'start':>9} {'vars':>6} {'cons':>6} {'build s':>8} {'1st s':>7} "
              f"{'1st it':>6} {'solve s':>8} {'ipopt s':>8} {'it':>4} {'own s':>7} {'own it':>6} "
              f"{'objective':>12} status")
    print(header)
    rows = []
    for nodes in args.nodes:
        for graph in args.graphs:
            for start in (None, warm):
                r = time_config(problem, nodes, graph, start, args.runs)
                rows.append(r)
                print(f"{r['nodes']:>5} {r['graph']:>5} {r['start']:>9} {r['n_var']:>6} {r['n_con']:>6} "
                      f"{r['build_s']:>8.3f} {r['first_s']:>7.3f} {r['first_it']:>6} {r['solve_s']:>8.3f} "
                      f"{r['ipopt_s']:>8.3f} {r['it']:>4} {r['own_s']:>7.3f} {r['own_it']:>6} "
                      f"{r['objective']:>12.1f} {r['status']}", flush=True)
    target = next((r for r in rows if r["nodes"] == 100 and r["graph"] == "sx" and r["start"] == "recursion"), None)
    if target is not None:
        verdict = "meets" if target["solve_s"] < TARGET_SOLVE_S else "MISSES"
        print(f"\ntarget: leap, free switch points, 100 nodes/phase, SX, warm from the recursion: median solve "
              f"{target['solve_s']:.3f} s ({target['it']} iterations) {verdict} the {TARGET_SOLVE_S} s target; "
              f"from its own answer {target['own_s']:.3f} s ({target['own_it']} iterations)")

    if args.brute:
        default = solve_problem(problem, warm_start=warm)
        free = solve_problem(problem)
        multi = solve_problem(problem, NlpOptions.from_problem(problem, multistart=True), warm)
        best, place, count, wall = brute_force(problem, 100, warm)
        print(f"\nbrute force, 100 nodes/phase: {count} fixed-switch solves in {wall:.1f} s, best effort "
              f"{best:.1f} N^2 s at s1 = {place[0]:.3f}, s2 = {place[1]:.3f} m")
        for label, sol in (("free switch points, recursion warm start (mcsynth solve leap)", default),
                           ("free switch points, built-in guess", free),
                           ("free switch points, recursion warm start + multistart", multi)):
            cmp = "no worse than" if sol.objective.value <= best * (1 + 1e-9) else "WORSE than"
            print(f"  {label}: {sol.objective.value:.1f} N^2 s ({cmp} the brute force), switches at "
                  + ", ".join(f"{t.s:.4f}" for t in sol.transitions))

    if args.e2e:
        label, times = end_to_end(max(3, args.runs))
        verdict = "meets" if _median(times) < TARGET_E2E_S else "MISSES"
        print(f"\nend to end ({label}): median {_median(times):.2f} s over {len(times)} runs "
              f"(min {min(times):.2f}, max {max(times):.2f}) {verdict} the {TARGET_E2E_S} s target")
    return 0


if __name__ == "__main__":
    sys.exit(main())
