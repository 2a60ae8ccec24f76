"""What the animation and the report page cost beside the standard figures (issue 12).

Solves the shipped leap with the NLP once, then, in this one process with matplotlib
warm (as in a figure worker), draws by turns the five PNG figures, the animation and the
report page, ``--repeat`` times each, and prints the medians and the ratio. Also prints
the sizes of the GIF and the page.

    python benchmarks/bench_report.py --repeat 7
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--problem", default="leap")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import optimizer.plots as plots
    import optimizer.poses  # noqa: F401  (warm, as the worker is)
    from optimizer.animation import write_animation
    from optimizer.cli import build_parser
    from optimizer.page import check_table, write_page
    from optimizer.solvers import attach_band, get_solver, verify
    from problems import load_problem

    problem = load_problem(args.problem)
    cli = build_parser("solve").parse_args(["solve", args.problem])
    solution = get_solver("nlp")(problem, cli).solution
    check = check_table(verify(solution))
    attach_band(problem, solution)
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
