"""``mcsynth compare``: its arguments, and the table it prints (:mod:`optimizer.studies.compare`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from models.errors import ProblemError
from optimizer.cli.arguments import add_figure_arguments
from optimizer.io.output import check_out
from optimizer.solvers import SOLVERS, get_solver
from optimizer.studies.compare import compare, markdown
from problems import load_problem


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mcsynth compare PROBLEM [--solvers A,B] [--out DIR]``."""
    parser.add_argument("problem", help="a shipped problem name (see `mcsynth list`) or a TOML path")
    parser.add_argument("--solvers", default=None, metavar="A,B",
                        help="solvers to compare (default: recursion and the NLP where it exists, else qp)")
    parser.add_argument("--out", help="folder (default results/<problem>/compare)")
    add_figure_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """``mcsynth compare``: print the table; 0 where every solver's answer passes its check."""
    problem = load_problem(args.problem)
    if args.solvers is not None:
        solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
        if not solvers:
            raise ProblemError("--solvers", f"must name at least one solver (available: {', '.join(SOLVERS)}), "
                                            f"got {args.solvers!r}")
        for s in solvers:
            get_solver(s)
        if len(set(solvers)) != len(solvers):
            raise ProblemError("--solvers", f"names a solver twice, got {args.solvers!r}")
    else:
        solvers = ["recursion", "nlp" if "nlp" in SOLVERS else "qp"]
    out = Path(args.out) if args.out is not None else Path(f"results/{problem.name}/compare")
    check_out(out)  # before any solving
    rows = compare(problem, solvers, out, figures=args.figures, speed=args.speed)
    print(markdown(problem, rows).rstrip())
    print(f"\nwritten to {out}/")
    return 0 if all(r["check_passed"] for r in rows) else 1
