"""``mcsynth moments`` as a user runs it, this tree against an older revision, in one run.

    python benchmarks/bench_moments.py --old-rev REV [--runs 3] [--problems stairs brachiation]
    python benchmarks/bench_moments.py --record FILE [--problems ...]   # every number written, to FILE
    python benchmarks/bench_moments.py --check FILE [--problems ...]    # this tree's numbers against FILE
    python benchmarks/bench_moments.py --check FILE --perturb 1         # the same, the CoM nudged by 1 ulp
    python benchmarks/bench_moments.py --old-rev REV --traces [--runs 5]  # one moment trace, both trees
    python benchmarks/bench_moments.py --old-rev REV --iterations [--runs 3]  # CPU per App. A iteration, both trees
    python benchmarks/bench_moments.py --profile [--problems ...]       # CPU-time profile, one process
    python benchmarks/bench_moments.py --stages [--old-rev REV]         # CPU time of each stage, one process
    python benchmarks/bench_moments.py --timeline [--old-rev REV]       # the stages in each process, wall and CPU

Each run is a fresh process (``python -m optimizer.cli moments P --out <empty folder>``),
the old code (``git archive REV`` into a temporary folder) and this tree taking turns, so
that both see the same load. Printed per problem and code: the median wall time [s], the
median CPU time of the process and its children [s], and the ratio old / new of the
wall medians. ``--traces`` times one moment trace instead (the segment poses and the moment
at every sample of the point-mass plan, ``moment_trace``), as the median CPU time of 5 in a
fresh process per tree and turn. ``--iterations`` times the App. A recursion in a fresh process
per tree and turn (:data:`ITERATION_SNIPPET`): three recursions first (so that each tree's
loops are in the tier its budgets give a long run: compiled where the tree compiles them), then
the median over five recursions of their CPU time per iteration. ``--profile`` runs the command
in this process (no workers: their figures are drawn here) under cProfile with a CPU-time timer
and prints its top lines.
Every number the two write (summary.json and the solution.json files, timings
left out) is compared too: the largest difference relative to the largest magnitude of the
same array (or of the number itself), and where it is, for the answers and for the numbers
at the method's noise floor apart (:data:`NOISE_FLOOR`).

``--stages`` runs the command in a fresh process of this tree (no workers) with its stages
wrapped by timers (:data:`STAGES_SNIPPET`): the CPU time of the imports, of the recursion
plans, the moment traces and their pose placements, the figures and their ``savefig``, the
problem rebuilt with each moment profile; without the profiler's overhead on small calls.

``--timeline`` runs the command as a user does (its worker included) with a ``sitecustomize``
(:data:`TIMELINE_SNIPPET`) that has every process note its start, its exit and the study's
stages with the wall time since the command started and its own CPU time: which process
waits for which, and where each one's CPU goes.

``--perturb N`` runs the command (in this process's interpreter, without figure workers)
with the planned CoM that the pose rules place the body on nudged by N units in the last
place (``p (1 + N 2^-52)``, N = 1, -1, ...): the old code against itself so perturbed measures
the noise floor of the moment's second differences, against which a change of the
arithmetic is judged.
"""

from __future__ import annotations

import argparse
import json
import os
import re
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


#: Numbers written that sit at the noise floor of the moment's second differences (the pose
#: over 1e-4 m of s magnifies the last bit of an angle 1e8 times): peaks of the sampled
#: moment, differences of two nearly equal profiles (the recursion's changes), the
#: transitions' polynomial-fit diagnostics, the placement's rounding-level CoM error.
#: Everything else written is an answer (transitions, durations, velocity changes, the
#: converged profiles and the plans made with them, the apex speeds).
NOISE_FLOOR = re.compile(r"summary\.json\.(moment\.|segment_model\.(peak|spin_peak)|pose\.com_error"
                         r"|(recursion|spin_only)\.(changes_Nm|final_change_Nm))|\.polyfit\.")


def difference(a: dict[str, list[float]], b: dict[str, list[float]], keys=None) -> tuple[float, str]:
    """(largest scaled difference, where) between two :func:`numbers` over ``keys`` (default all);
    inf where the keys or lengths differ."""
    if a.keys() != b.keys():
        return float("inf"), f"keys differ: {sorted(a.keys() ^ b.keys())[:5]}"
    worst, where = 0.0, ""
    for key in a if keys is None else keys:
        x, y = a[key], b[key]
        if len(x) != len(y):
            return float("inf"), f"{key}: {len(x)} against {len(y)} numbers"
        scale = max(max((abs(v) for v in x), default=0.0), 1e-300)
        for i, (u, v) in enumerate(zip(x, y, strict=True)):
            d = abs(u - v) / scale
            if d > worst:
                worst, where = d, f"{key}[{i}] ({u!r} against {v!r})"
    return worst, where


def compared(a: dict[str, list[float]], b: dict[str, list[float]]) -> str:
    """The answers' and the noise-floor numbers' largest differences, one line each, and the
    noise-floor keys that moved."""
    if a.keys() != b.keys():
        return difference(a, b)[1]
    noise = [k for k in a if NOISE_FLOOR.search(k)]
    answers = [k for k in a if not NOISE_FLOOR.search(k)]
    groups = (("answers of the summary", [k for k in answers if k.startswith("summary.json")]),
              ("converged moment profiles (samples.moment)", [k for k in answers if k.endswith("samples.moment")]),
              ("the rest of the plans (samples, transitions)",
               [k for k in answers if not k.startswith("summary.json") and not k.endswith("samples.moment")]),
              ("noise-floor numbers", noise))
    lines = []
    for label, keys in groups:
        worst, where = difference(a, b, keys)
        lines.append(f"  {label}: {sum(len(a[k]) for k in keys)} numbers, largest difference {worst:.3g} "
                     f"at {where or '-'}")
    for key in noise:
        worst, _ = difference(a, b, [key])
        if worst > 0:
            lines.append(f"    {key}: {worst:.3g}")
    return "\n".join(lines)


#: The command with the planned CoM of the pose rules nudged by one unit in the last place.
PERTURB_SNIPPET = """
import sys
import numpy as np
import models.poses as poses
plain = poses._path_points
ulps = int(sys.argv[1])
poses._path_points = lambda path, s: plain(path, s) * (1.0 + ulps * np.finfo(float).eps)
from optimizer.cli.main import main
sys.exit(main(sys.argv[2:]))
"""


#: One moment trace of a problem's point-mass plan, timed in the tree on sys.path (either layout).
TRACE_SNIPPET = """
import statistics, sys, time
from problems import load_problem
try:
    from optimizer.recursion.plan import plan
    from optimizer.figures import poses
    try:
        from optimizer.studies import segment_moments as moments
    except ImportError:  # the tree before optimizer/studies/moments.py was split
        from optimizer.studies import moments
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


#: CPU time per App. A iteration of a problem in steady state, in the tree on sys.path.
ITERATION_SNIPPET = """
import statistics, sys, time
from problems import load_problem
from optimizer.studies.moments import iterate_moments
problem = load_problem(sys.argv[1])
for _ in range(3):
    iterate_moments(problem)
times = []
for _ in range(5):
    start = time.process_time()
    done = iterate_moments(problem)
    times.append((time.process_time() - start) / done.iterations)
print(statistics.median(times))
"""


#: The command in one process (no workers), its stages timed by wrapping the functions that make them.
STAGES_SNIPPET = """
import collections, functools, sys, tempfile, time
from pathlib import Path
start = time.process_time()
import models.poses as poses
import optimizer.cli.moments as cli
import optimizer.studies.moments as moments
import problems
try:
    import optimizer.figures.moments as figures
    import optimizer.studies.segment_moments as segment_moments
except ImportError:  # the tree before optimizer/studies/moments.py was split
    figures = segment_moments = moments
from optimizer.cli.main import main
imports = time.process_time() - start
spent, calls = collections.defaultdict(float), collections.Counter()
labels = []

def timed(owner, name, label):
    real = getattr(owner, name)
    labels.append(label)

    @functools.wraps(real)
    def wrapper(*args, **kwargs):
        begin = time.process_time()
        try:
            return real(*args, **kwargs)
        finally:
            spent[label] += time.process_time() - begin
            calls[label] += 1
    setattr(owner, name, wrapper)

timed(moments, "plan", "recursion plans")
timed(segment_moments, "moment_trace", "moment traces")
timed(poses._Rule, "_place", "  of which pose placements")
timed(cli, "draw_walking_figure", "walking figures")
timed(figures, "_save", "  of which savefig")
timed(segment_moments.MomentProfile, "apply", "problem with a moment profile")
timed(problems.Problem, "with_overrides", "Problem.with_overrides")
out = Path(tempfile.mkdtemp()) / "out"
begin = time.process_time()
main(["moments", sys.argv[1], "--out", str(out)])
total = time.process_time() - begin
print(f"imports {imports:.2f} s CPU, the command {total:.2f} s CPU (matplotlib's import among them)")
for label in labels:
    print(f"  {label:32s} {spent[label]:6.2f} s  {calls[label]:4d} calls")
rest = total - sum(spent[label] for label in labels if not label.startswith(" "))
print(f"  {'the rest (matplotlib, writing, ...)':32s} {rest:6.2f} s")
"""


#: A ``sitecustomize`` for ``--timeline``: every process of the command (this one, its workers)
#: notes, in one file, the wall time since the command started, its own CPU time and its pid
#: at its start and exit, and around the study's stages (wrapped when their module is imported).
TIMELINE_SNIPPET = r"""
import atexit, functools, importlib.abc, importlib.util, os, sys, time
_t0 = float(os.environ["TIMELINE_T0"])
_log = open(os.environ["TIMELINE_FILE"], "a", buffering=1)

def _mark(what):
    _log.write(f"{time.time() - _t0:8.3f} {time.process_time():7.2f} {os.getpid():>7} {what}\n")

_mark("start")
atexit.register(_mark, "exit (atexit)")
_TARGETS = {"optimizer.studies.moments": ["iterate_moments", "apex_scan_of"],
            "optimizer.figures.moments": ["draw_walking_figure", "prepare"],
            "optimizer.io.output": ["write_folder"], "problems.loader": ["load_problem"]}

def _wrap(module, name):
    real = getattr(module, name, None)
    if real is None:  # a tree without this stage
        return

    @functools.wraps(real)
    def wrapper(*args, **kwargs):
        label = name
        if name == "draw_walking_figure":
            label += f" {args[1]}"
        elif name == "iterate_moments":
            label += f" ({kwargs.get('form', args[8] if len(args) > 8 else 'full')})"
        elif name == "apex_scan_of":
            label += f" ({args[1]})"
        _mark("> " + label)
        try:
            return real(*args, **kwargs)
        finally:
            _mark("< " + label)
    setattr(module, name, wrapper)

class _Hook(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname not in _TARGETS:
            return None
        sys.meta_path.remove(self)
        try:
            spec = importlib.util.find_spec(fullname)
        finally:
            sys.meta_path.insert(0, self)
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            for name in _TARGETS[fullname]:
                _wrap(module, name)
            _mark(f"imported {fullname}")
        spec.loader.exec_module = exec_module
        return spec

sys.meta_path.insert(0, _Hook())
"""


def timeline(tree: Path, problem: str) -> str:
    """The command's events in every process, in the order of their wall time (``--timeline``)."""
    hooks = Path(tempfile.mkdtemp(prefix="mcsynth-timeline-"))
    (hooks / "sitecustomize.py").write_text(TIMELINE_SNIPPET)
    log = hooks / "events.txt"
    out = Path(tempfile.mkdtemp(prefix="mcsynth-moments-")) / "out"
    env = {**os.environ, "PYTHONPATH": f"{hooks}{os.pathsep}{tree}", "TIMELINE_FILE": str(log),
           "TIMELINE_T0": repr(time.time())}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "optimizer.cli", "moments", problem, "--out", str(out)], cwd=tree,
                   check=True, capture_output=True, env=env)
    wall = time.perf_counter() - start
    lines = sorted(log.read_text().splitlines(), key=lambda line: float(line.split()[0]))
    return "\n".join(["    wall [s]  CPU [s]     pid  event", *lines, f"{wall:8.3f}  (the command returned)"])


def trace_once(tree: Path, problem: str, snippet: str = TRACE_SNIPPET) -> float:
    done = subprocess.run([sys.executable, "-c", snippet, problem], cwd=tree, check=True, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(tree)})
    return float(done.stdout.strip().splitlines()[-1])


def run_once(tree: Path, problem: str, perturb: int | None = None) -> tuple[float, float, dict]:
    out = Path(tempfile.mkdtemp(prefix="mcsynth-moments-")) / "out"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    command = ["-c", PERTURB_SNIPPET, str(perturb)] if perturb else ["-m", "optimizer.cli"]
    subprocess.run([sys.executable, *command, "moments", problem, "--out", str(out)], cwd=tree,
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
    ap.add_argument("--iterations", action="store_true",
                    help="CPU per App. A iteration (steady state) per tree instead of the command")
    ap.add_argument("--profile", action="store_true", help="CPU-time profile of the command in this process")
    ap.add_argument("--stages", action="store_true", help="CPU time of the command's stages, one process")
    ap.add_argument("--timeline", action="store_true",
                    help="the command's stages in each of its processes, by wall and CPU time (--old-rev: both trees)")
    ap.add_argument("--perturb", type=int, metavar="ULPS",
                    help="with --record/--check: the pose rules' planned CoM nudged by ULPS ulps (the noise floor)")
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
    if args.timeline:
        trees = [("old", extract(args.old_rev)), ("new", ROOT)] if args.old_rev else [("this tree", ROOT)]
        for problem in args.problems:
            for label, tree in trees:
                print(f"{problem}, {label} (load average {os.getloadavg()[0]:.1f}):")
                print(timeline(tree, problem))
        return
    if args.stages:
        trees = [("old", extract(args.old_rev)), ("new", ROOT)] if args.old_rev else [("this tree", ROOT)]
        for problem in args.problems:
            for label, tree in trees:
                done = subprocess.run([sys.executable, "-c", STAGES_SNIPPET, problem], cwd=tree, check=True,
                                      capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(tree)})
                print(f"{problem}, {label} (load average {os.getloadavg()[0]:.1f}):")
                lines = done.stdout.splitlines()
                print("\n".join(lines[next(i for i, line in enumerate(lines) if line.startswith("imports")):]))
        return
    if args.record or args.check:
        recorded = json.loads(args.check.read_text()) if args.check else {}
        runs = {}
        for problem in args.problems:
            _, _, runs[problem] = run_once(ROOT, problem, args.perturb)
            if args.check:
                print(f"{problem}: differences relative to each array's largest magnitude"
                      f"{f' (CoM nudged by {args.perturb} ulp)' if args.perturb else ''}")
                print(compared(recorded[problem], runs[problem]))
        if args.record:
            args.record.write_text(json.dumps(runs))
            print(f"recorded {args.record}")
        return
    if not args.old_rev:
        ap.error("--old-rev, --record or --check is needed")
    old = extract(args.old_rev)
    print(f"load average at start: {os.getloadavg()}")
    if args.traces or args.iterations:
        what, snippet = ("moment trace", TRACE_SNIPPET) if args.traces else ("App. A iteration", ITERATION_SNIPPET)
        for problem in args.problems:
            runs: dict[str, list[float]] = {"old": [], "new": []}
            for _ in range(args.runs):
                for label, tree in (("old", old), ("new", ROOT)):
                    runs[label].append(trace_once(tree, problem, snippet))
            med = {k: statistics.median(v) for k, v in runs.items()}
            print(f"{problem}: {what} {1e3 * med['old']:.1f} ms CPU old, {1e3 * med['new']:.1f} ms new: "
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
        med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
        print(f"{problem}: old {med['old'][0]:.2f} s wall ({med['old'][1]:.2f} s CPU), new {med['new'][0]:.2f} s "
              f"wall ({med['new'][1]:.2f} s CPU): {med['old'][0] / med['new'][0]:.2f}x wall, "
              f"{med['old'][1] / med['new'][1]:.2f}x CPU")
        print(compared(written["old"], written["new"]))
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
