"""What the animation and the report page cost beside the standard figures (issue 12).

Solves the shipped leap with the NLP once, then, in this one process with matplotlib
warm (as in a figure worker), draws by turns the five PNG figures, the animation and the
report page, ``--repeat`` times each, and prints the medians and the ratio. Also prints
the sizes of the GIF and the page.

``--end-to-end N``: runs ``mcsynth solve leap`` N times by turns with and without the
animation and the page (the same code, its figure list cut in a wrapper), and prints the
medians of the whole command and of writing the result folder (the figures' wait).

    python benchmarks/bench_report.py --repeat 7
    python benchmarks/bench_report.py --end-to-end 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

WRAPPER = """import os, sys, time
sys.path.insert(0, {root!r})
if __name__ == "__main__":
    import optimizer.cli.main as cli
    import optimizer.io.output as out
    if os.environ.get("WITHOUT_ANIMATION"):
        import optimizer.figures.drawing as drawing
        names = drawing.figure_names
        drawing.figure_names = lambda s: [n for n in names(s) if not n.startswith(("animation.", "report."))]
    write = out.write_result
    def timed(*a, **k):
        t = time.perf_counter(); r = write(*a, **k)
        print(f"WRITE {{time.perf_counter() - t:.3f}}", file=sys.stderr); return r
    out.write_result = timed
    t0 = time.perf_counter()
    rc = cli.main(sys.argv[1:])
    print(f"TOTAL {{time.perf_counter() - t0:.3f}}", file=sys.stderr)
    sys.exit(rc)
"""


def end_to_end(runs: int, problem: str) -> None:
    import re
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    folder = Path(tempfile.mkdtemp())
    script = folder / "mcsynth.py"  # the name under which the command draws in its workers
    script.write_text(WRAPPER.format(root=str(root)))
    variants = {"without animation and page": {"WITHOUT_ANIMATION": "1"}, "with them": {}}
    found: dict[str, dict[str, list[float]]] = {k: {"TOTAL": [], "WRITE": []} for k in variants}
    for _ in range(runs):
        for name, env in variants.items():
            done = subprocess.run([sys.executable, str(script), "solve", problem, "--out", str(folder / "out")],
                                  cwd=root, capture_output=True, text=True, env={**os.environ, **env}, check=True)
            for key in found[name]:
                found[name][key].append(float(re.search(key + r" ([\d.]+)", done.stderr).group(1)))
    print(f"mcsynth solve {problem}, {runs} runs each by turns, load {os.getloadavg()}")
    for name, values in found.items():
        print(f"  {name:<28} whole command median {statistics.median(values['TOTAL']):.3f} s, writing the folder "
              f"{statistics.median(values['WRITE']):.3f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--problem", default="leap")
    parser.add_argument("--end-to-end", type=int, default=0, metavar="N",
                        help="time the whole command N times with and without the animation and page")
    args = parser.parse_args()
    if args.end_to_end:
        end_to_end(args.end_to_end, args.problem)
        return

    import matplotlib

    matplotlib.use("Agg")
    import optimizer.figures.plots as plots
    import optimizer.figures.poses  # noqa: F401  (warm, as the worker is)
    from optimizer.api import solve_output
    from optimizer.figures.animation import write_animation
    from optimizer.figures.page import check_table, write_page
    from problems import load_problem

    problem = load_problem(args.problem)
    solution = solve_output(problem, "nlp").solution
    check = check_table(solution.report)
    pngs = {n: w for n, w in plots.standard_figures(solution, tension_limits=problem.limits.tension).items()
            if n.endswith(".png")}
    folder = Path(tempfile.mkdtemp())
    times: dict[str, list[float]] = {"five PNG figures": [], "animation.gif": [], "report.html": []}
    for _ in range(args.repeat):
        start = time.perf_counter()
        for name, write in pngs.items():
            write(folder / name)
        times["five PNG figures"].append(time.perf_counter() - start)
        start = time.perf_counter()
        write_animation(folder / "animation.gif", solution)
        times["animation.gif"].append(time.perf_counter() - start)
        start = time.perf_counter()
        write_page(folder / "report.html", solution, check, problem.limits.tension)
        times["report.html"].append(time.perf_counter() - start)
    print(f"{args.problem} / nlp, {len(solution.samples.t)} samples, {args.repeat} runs, load {os.getloadavg()}")
    for name, values in times.items():
        print(f"  {name:<18} median {statistics.median(values):.3f} s  ({' '.join(f'{v:.3f}' for v in values)})")
    new = statistics.median(times["animation.gif"]) + statistics.median(times["report.html"])
    print(f"  animation + page / PNG figures: {new / statistics.median(times['five PNG figures']):.2f}")
    print(f"  sizes: animation.gif {os.path.getsize(folder / 'animation.gif') / 1e3:.0f} kB, "
          f"report.html {os.path.getsize(folder / 'report.html') / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
