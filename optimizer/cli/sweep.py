"""``mcsynth sweep``: its arguments, the :class:`~optimizer.studies.sweep_spec.SweepSpec` they
give, and the summary it prints (the sweep itself: :mod:`optimizer.studies.sweep`)."""

from __future__ import annotations

import argparse
import math
import os
import pathlib
from typing import Any

from models.errors import ProblemError
from optimizer.io.output import check_out
from optimizer.studies.sweep import JSON_UP_TO, PARQUET_ABOVE, has_tension, run_sweep
from optimizer.studies.sweep_spec import Axis, SweepSpec, parse_param, parse_range, read_profile


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mcsynth sweep``."""
    parser.add_argument("problem", help="a shipped problem name or a TOML path")
    parser.add_argument("--tension", metavar="LO:HI:STEP",
                        help="tension values [N] (with --profile: scale factors of the profile); a range "
                             "starting below zero needs '=': --tension=-400:-100:150; required where a phase "
                             "has two contacts, refused where none has")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=LO:HI:STEP",
                        help="a numeric problem field to sweep, set to each value (not moved by it), "
                             "e.g. contacts.board.mu=0.4:0.8:0.1, contacts.board.position[0]=-0.05:0.05:0.01 "
                             "(the swing's board stands at x = 0) (repeatable)")
    parser.add_argument("--profile", metavar="CSV", help="a tension profile (columns t, tension) to scale")
    parser.add_argument("--out", metavar="DIR", help="sweep folder (default results/<problem>/sweep)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: the number of CPUs)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster")
    parser.add_argument("--samples", type=int, default=None,
                        help="samples over a prescribed motion (default 401)")
    parser.add_argument("--grid-points", type=int, default=None, help="LP grid points (free-motion problems)")
    parser.add_argument("--switch-s", metavar="S1,S2,...",
                        help="switch points [m] where the problem frees them (default: the recursion "
                             "baseline's, as solve --solver qp)")
    parser.add_argument("--format", default="auto", metavar="FMT[,FMT]",
                        help="tables to write: parquet, csv, json (comma-separated), or auto (the default): "
                             f"cells.parquet above {PARQUET_ABOVE:,} cells, else cells.csv, and cells.json too up "
                             f"to {JSON_UP_TO:,} cells")
    parser.add_argument("--dask-timeout", type=float, default=None, metavar="SECONDS",
                        help="with --scheduler: how long to wait for the scheduler to answer and for a worker "
                             "to run cells before giving up (default 60)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def spec_from_args(args: argparse.Namespace, problem: Any = None) -> SweepSpec:
    """A :class:`SweepSpec` from parsed arguments; one-line errors on bad specs.

    With ``problem``: ``--tension`` is required where a phase has two contacts and
    refused where none has (the cells then have the one tension value 0), and
    ``--samples`` is refused on a problem without a prescribed motion.
    """
    if args.tension is None:
        if problem is None or has_tension(problem):
            where = "" if problem is None else f": a phase of {problem.name} has two contacts"
            raise ProblemError("--tension", f"is required{where} (LO:HI:STEP)")
        tension = Axis("tension", 0.0, 0.0, 1.0)
    else:
        if problem is not None and not has_tension(problem):
            raise ProblemError("--tension", f"has no effect: no phase of {problem.name} has two contacts; leave it out")
        tension = Axis("tension", *parse_range(args.tension, "--tension"))
    params = tuple(parse_param(p) for p in args.param)
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise ProblemError("--param", f"names a field twice: {', '.join(names)}")
    samples = 401 if args.samples is None else args.samples
    if samples < 2:
        raise ProblemError("--samples", f"must be >= 2, got {samples}")
    if args.samples is not None and problem is not None and problem.motion is None:
        raise ProblemError("--samples", f"has no effect: problem {problem.name} has no prescribed motion; "
                                        "its LP cells use --grid-points")
    switch = None
    if args.switch_s:
        try:
            switch = tuple(float(v) for v in args.switch_s.split(","))
        except ValueError:
            raise ProblemError("--switch-s", f"must be numbers separated by commas, got {args.switch_s!r}") from None
    profile = read_profile(args.profile) if args.profile else None
    return SweepSpec(tension, params, profile, samples, args.grid_points, switch)


def run(args: argparse.Namespace) -> int:
    """``mcsynth sweep``: run the sweep, print a summary; 0 on success."""
    # the problem document loads the models (casadi, 0.4 s): not needed to parse the arguments
    from problems import load_problem

    problem = load_problem(args.problem)
    spec = spec_from_args(args, problem)
    if args.workers is not None and args.scheduler is not None:
        raise ProblemError("--workers", "has no effect with --scheduler: the cluster's workers run the cells")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise ProblemError("--workers", f"must be >= 1, got {workers}")
    if args.dask_timeout is not None and args.scheduler is None:
        raise ProblemError("--dask-timeout", "has no effect without --scheduler")
    timeout = 60.0 if args.dask_timeout is None else args.dask_timeout
    if not (timeout > 0 and math.isfinite(timeout)):
        raise ProblemError("--dask-timeout", f"must be a finite number > 0, got {timeout}")
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    if not formats:
        raise ProblemError("--format", f"names no format, got {args.format!r}")
    out = pathlib.Path(args.out) if args.out is not None else pathlib.Path("results") / problem.name / "sweep"
    check_out(out)  # before any cell: a folder that is not ours is never written into
    res = run_sweep(problem, spec, out, workers=workers, scheduler=args.scheduler, progress=not args.no_progress,
                    formats=formats, timeout=timeout)
    print(f"{problem.name}: {res.total} cells ({res.computed} computed, {res.reused} from the store) "
          f"in {res.wall_time:.2f} s; {res.feasible} feasible")
    if not spec.params and not has_tension(problem):
        if res.feasible:
            print(f"  feasible; margin {res.best['margin_N']:.4g} N, binding {res.best['binding']}")
        elif res.best is not None:
            print(f"  infeasible; margin {res.best['margin_N']:.4g} N, binding {res.best['binding']}")
        else:
            print("  the cell could not be evaluated (see binding in the table)")
    elif not spec.params:
        unit = "" if spec.profile else " N"
        if res.feasible_range is not None:
            lo, hi = res.feasible_range
            print(f"  feasible {'scale' if spec.profile else 'tension'}: {lo:g} to {hi:g}{unit}"
                  + ("" if res.contiguous else " (not contiguous)"))
        elif res.best is not None:
            print(f"  no feasible value; best margin {res.best['margin_N']:.4g} N at {res.best['tension']:g}{unit}, "
                  f"binding {res.best['binding']}")
        else:
            print("  no feasible value; no cell could be evaluated")
    print(f"  wrote {', '.join(str(f) for f in res.files)}")
    return 0
