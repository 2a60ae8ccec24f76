"""The command's end without the interpreter's teardown, side by side with the teardown.

    python benchmarks/bench_exit.py [--runs 5] -- solve leap --no-figures
    python benchmarks/bench_exit.py --runs 5 -- moments stairs

Each run is a fresh process running one verb, the two ways taking turns: ``main(argv)``
returns its status and the interpreter then frees every module as usual (``sys.exit``);
``main()`` (the ``mcsynth`` command) ends with ``os._exit`` once its output is written and
its exit hooks have run (optimizer/cli/main.py ``_end_without_teardown``). Printed: the
median wall time of each and the median CPU time of the process and its children.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WAYS = {
    "with the teardown": "import sys; from optimizer.cli.main import main; sys.exit(main(sys.argv[1:]))",
    "without it": "import sys; from optimizer.cli.main import main; sys.exit(main())",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("verb", nargs="+", help="the verb and its arguments, after --")
    args = ap.parse_args()
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in WAYS}
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    print(f"load {os.getloadavg()[0]:.2f}: mcsynth {' '.join(args.verb)}, {args.runs} runs each, in turns")
    for _ in range(args.runs):
        for name, code in WAYS.items():
            with tempfile.TemporaryDirectory() as home:
                before = os.times()
                start = time.perf_counter()
                done = subprocess.run([sys.executable, "-c", code, *args.verb], cwd=home, env=env,
                                      capture_output=True, text=True)
                wall = time.perf_counter() - start
                after = os.times()
            if done.returncode != 0:
                raise SystemExit(f"{name}: exit {done.returncode}: {done.stderr.strip()[-300:]}")
            times[name].append((wall, after.children_user + after.children_system
                                - before.children_user - before.children_system))
    for name, runs in times.items():
        print(f"{name:18s} wall {statistics.median(w for w, _ in runs):.3f} s, "
              f"CPU {statistics.median(c for _, c in runs):.3f} s")
    print(f"load {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
