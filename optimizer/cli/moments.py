"""``mcsynth moments``: its arguments, the study that fits the problem, the lines it prints.

The studies themselves are :mod:`optimizer.studies.moments` (the App. A recursion, the
velocity change, the apex speeds) and :mod:`optimizer.studies.constant_tension`, their
figures :mod:`optimizer.figures.moments`; this module reads the command line, runs the one
that fits the problem and writes its folder whole.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from models.errors import MomentConvergenceError, ProblemError, SolverError
from optimizer.cli.arguments import _fraction, _positive, _positive_int
from optimizer.figures.drawing import FigurePool, spawn_is_safe
from optimizer.figures.moments import WALKING_FIGURES, draw_walking_figure, tension_figures
from optimizer.figures.moments import prepare as prepare_figures
from optimizer.figures.poses import DEFAULT_HEIGHT, rule_kind
from optimizer.io.output import check_out, write_folder
from optimizer.recursion.plan import planner_kind
from optimizer.studies.constant_tension import tension_study
from optimizer.studies.moments import WalkingStudy, _jsonable, walking_study
from problems import Problem, load_problem


def _scale(value: float | None) -> str:
    return "none found" if value is None else f"{value:.3f}"


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mcsynth moments PROBLEM [--out DIR]``."""
    parser.add_argument("problem", help="a shipped problem name (see `mcsynth list`) or a TOML path")
    parser.add_argument("--out", help="result folder (default results/<problem>/moments)")
    parser.add_argument("--height", type=float, default=DEFAULT_HEIGHT,
                        help=f"[m] body height of the segment model (default {DEFAULT_HEIGHT})")
    parser.add_argument("--epsilon", type=float, help="[s] recursion time step (overrides [baseline])")
    # checked here, before the study hands work to its worker processes
    parser.add_argument("--tolerance", type=_positive, default=0.05, help="[N m] App. A convergence threshold")
    parser.add_argument("--max-iterations", type=_positive_int, default=30, help="App. A iterations at most")
    parser.add_argument("--relaxation", type=_fraction, default=1.0, help="App. A under-relaxation in (0, 1]")
    parser.add_argument("--tensions", type=float, nargs="+", default=[-100.0, -250.0, -400.0],
                        help="[N] constant tensions of a prescribed two-contact study")
    parser.add_argument("--moment-source", choices=["problem", "segments"],
                        help="moments of a prescribed study: the file's [moment] or the segment model")
    parser.add_argument("--apex-scan", action=argparse.BooleanOptionalAction, default=None,
                        help="least apex speeds with and without moments (default: on for brachiation)")


def run(args: argparse.Namespace) -> int:
    """``mcsynth moments``: run the with/without-moments study that fits the problem; write figures and JSON.

    Walking-type problems (walking, one-hand brachiation) get the App. A recursion and the
    velocity change; prescribed two-contact motions (two-hand brachiation) the
    constant-tension study. Returns 0, or 1 where the recursion does not converge (the
    reason goes to stderr); bad input raises :class:`McsynthError` for the CLI to report.
    """
    for label, value in (("--epsilon", args.epsilon), ("--height", args.height), ("--tolerance", args.tolerance)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ProblemError(label, f"must be a finite number > 0, got {value}")
    figures = _EarlyFigures()
    try:
        problem = load_problem(args.problem)
        out = args.out if args.out is not None else f"results/{problem.name}/moments"
        check_out(out)  # before any planning
        kind = planner_kind(problem)
        # a prescribed study is quick and drawn here; a walking study's worker is a fork of this
        # process with the problem read, so that it starts its work at once (see WORKERS)
        workers = WORKERS if kind == "walking" and spawn_is_safe() else 0
        start = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        with FigurePool(workers, warm=False, start=start) as pool:
            status = 1
            try:
                # the worker takes the study's recursions that do not wait for the others, then
                # the figures, which this process shares once it has nothing else to do
                figures.pool = pool
                status = _run(args, problem, out, kind, pool, write_folder, figures)
            finally:
                if status != 0:  # bad input, a failure: the worker's work is wanted no more
                    pool.close(abandon=True)
            return status
    finally:  # the pool has stopped: no worker writes a draft any more
        figures.discard()


#: Worker processes of ``mcsynth moments``: one, forked once the problem is read (where the
#: system forks): it has this process's modules and the problem already, where a spawned one
#: spent about a second of CPU on an interpreter, the study's modules and scipy's before its
#: first recursion (benchmarks/README.md). The Eq. A.1 recursion (and brachiation's point-mass
#: scan) and the figures fill it while this process runs the full recursion (and the scan with
#: moments); a second worker would take the cores the two of them need.
WORKERS = 1

#: The walking figures from the longest to draw to the shortest: the worker takes them from
#: the front, this process (once it waits) from the back.
_LONGEST_FIRST = ("moments_overview.png", "convergence.png", "poses.png", "state_space.png",
                  "velocity_difference.png", "moment_profile.png")


class _EarlyFigures:
    """The walking figures, asked of the worker as soon as the study's recursions are done
    (drawn while the apex-speed scan runs), into a private folder, and moved into the result
    folder by their writers. Those still waiting for the worker when the result is written
    are drawn by this process (:meth:`share`); without a worker, all of them."""

    def __init__(self) -> None:
        self.pool: FigurePool | None = None
        self.drafts: Path | None = None
        self.pending: dict[str, Any] = {}

    def prepare(self) -> None:
        """The worker imports the figures' plotting stack next (behind the recursions)."""
        self.pool.run("plotting stack", prepare_figures)

    def draw(self, study: WalkingStudy) -> None:
        self.drafts = Path(tempfile.mkdtemp(prefix="mcsynth-moments-figures-"))
        for name in sorted(WALKING_FIGURES, key=_LONGEST_FIRST.index):
            self.pending[name] = self.pool.run(name, draw_walking_figure, study, name, str(self.drafts / name))

    def share(self) -> None:
        """Draw here, shortest first, every figure no worker has taken yet."""
        for name in reversed(self.pending):
            if self.pool.take_back(self.pending[name]):
                self.pending[name].result()

    def writers(self) -> dict[str, Callable[[Path], object]]:
        return {name: lambda path, name=name: _Placed(self, name, path) for name in WALKING_FIGURES
                if name in self.pending}

    def discard(self) -> None:
        """Remove the drafts folder (empty after a run that wrote its result)."""
        if self.drafts is not None:
            shutil.rmtree(self.drafts, ignore_errors=True)


class _Placed:
    """A drafted figure's move into the result folder, once it is drawn (for ``write_folder``)."""

    def __init__(self, figures: _EarlyFigures, name: str, path: Path) -> None:
        self.figures, self.name, self.path = figures, name, path

    def result(self) -> None:
        if sys.exc_info()[1] is not None:
            # write_folder abandons the folder (a Ctrl-C, a writer's error): nothing more is
            # drawn here, and no worker writes there (its drafts folder is discarded)
            return
        self.figures.share()
        self.figures.pending[self.name].result()
        shutil.move(self.figures.drafts / self.name, self.path)


def _run(args: argparse.Namespace, problem: Problem, out: str, kind: str, pool: FigurePool, write_folder,
         figures: _EarlyFigures) -> int:
    writers: dict[str, Callable[[Path], None]] = {}
    lines = []
    if kind == "walking":
        hanging = rule_kind(problem) == "hanging"
        apex_scan = hanging if args.apex_scan is None else args.apex_scan
        try:
            study = walking_study(problem, args.height, args.tolerance, args.max_iterations, args.relaxation,
                                  args.epsilon, spin_only=True, apex_scan=apex_scan, pool=pool, ready=figures.draw,
                                  queued=figures.prepare)
        except MomentConvergenceError as exc:
            print(f"mcsynth: {exc}", file=sys.stderr)
            return exc.exit_status
        summary = study.summary()
        writers.update(figures.writers())
        writers["point_mass_solution.json"] = study.point_mass.solution.write
        writers["with_moments_solution.json"] = study.iteration.plan.solution.write
        rec, ch = summary["recursion"], summary["velocity_change"]
        lines += [
            f"{problem.name}: App. A recursion converged in {rec['iterations']} iterations "
            f"(final change {rec['final_change_Nm']:.3g} N m)",
            f"  moment peak {summary['moment']['peak_abs_Nm']:.1f} N m (Eq. A.1 spin part "
            f"{summary['moment']['spin_peak_abs_Nm']:.1f} N m)",
            f"  velocity change max {ch['max_abs']:.4f} m/s ({100 * ch['max_relative']:.1f} %), "
            f"rms {ch['rms']:.4f} m/s",
        ]
        if "spin_only" in summary:
            sc = summary["spin_only"]["velocity_change"]
            lines.append(f"  with Eq. A.1 moments only: max {sc['max_abs']:.4f} m/s ({100 * sc['max_relative']:.1f} %)")
        if study.apex is not None:
            a = study.apex
            larger = "a larger" if a["needs_larger_without_moments"] else "no larger"
            lines.append(f"  least apex-speed scale: point mass {_scale(a['point_mass']['scale_min'])}, with moments "
                         f"{_scale(a['with_moments']['scale_min'])} (the point mass needs {larger} scale)")
    elif kind == "prescribed":
        study_t = tension_study(problem, args.tensions, args.moment_source, args.height, args.epsilon)
        summary = study_t.summary()
        writers.update(tension_figures(study_t))
        lines.append(f"{problem.name}: constant tensions with moments ({study_t.moment_source}, peak "
                     f"{summary['moment_peak_abs_Nm']:.1f} N m) and without")
        for label, (lo, hi) in summary["constant_tension_range_N"].items():
            blocked = summary["constant_tension_blocked_by"][label]
            if blocked is not None:
                lines.append(f"  feasible constant tensions {label} moments: none, whatever the tension: {blocked} "
                             f"(the cones and the tension limit alone allow [{lo:.1f}, {hi:.1f}] N)")
            elif lo > hi:
                lines.append(f"  feasible constant tensions {label} moments: none (the cones and the tension limit "
                             f"need at least {lo:.1f} N and allow at most {hi:.1f} N)")
            else:
                lines.append(f"  feasible constant tensions {label} moments: [{lo:.1f}, {hi:.1f}] N")
        for row in summary["tensions"]:
            w, wo = row["with"], row["without"]
            lines.append(f"  f_t = {row['tension_N']:g} N: with {'feasible' if w['feasible'] else 'infeasible'}, "
                         f"without {'feasible' if wo['feasible'] else 'infeasible'}; largest force change "
                         f"{max(row['largest_force_change_N'].values()):.1f} N")
    else:
        raise SolverError(f"mcsynth moments studies walking-type and prescribed problems; {problem.name} is a "
                          f"{kind} problem")
    text = json.dumps(_jsonable(summary), indent=2) + "\n"
    writers["summary.json"] = lambda path: path.write_text(text)
    print("\n".join(lines), flush=True)  # the answers, while the last figures are drawn
    write_folder(out, writers, verb="moments")
    print(f"  written to {out}/")
    return 0
