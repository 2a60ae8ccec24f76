"""The ``mcsynth`` command line.

Every verb here works end to end; bad input reaches the user as one line on
stderr with exit status 2 and no traceback; a solution whose physics check
fails exits with status 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from models.errors import McsynthError

log = logging.getLogger("mcsynth")

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in our one-line form."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"mcsynth: error: {message}\n")


def _cmd_list(args: argparse.Namespace) -> int:
    from problems import list_problems

    rows = list_problems()
    width = max(len(name) for name, _, _ in rows)
    for name, description, _ in rows:
        print(f"{name:<{width}}  {description}")
    return EXIT_OK


def _cmd_show(args: argparse.Namespace) -> int:
    from optimizer.report import describe_problem
    from problems import load_problem

    print(describe_problem(load_problem(args.problem)))
    return EXIT_OK


def _cmd_check_solution(args: argparse.Namespace) -> int:
    from optimizer.solution import Solution

    solution = Solution.read(args.file)
    report = solution.check(dense=args.dense)
    print(f"{solution.problem} / {solution.solver}: status {solution.status.value}")
    print(report.summary())
    return EXIT_OK if report.passed else EXIT_CHECK_FAILED


COMMANDS: dict[str, tuple[Callable[[argparse.Namespace], int], str]] = {
    "list": (_cmd_list, "list the shipped problems, one line each"),
    "show": (_cmd_show, "validate a problem and describe it"),
    "check-solution": (_cmd_check_solution, "recompute every physics invariant of a solution.json"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mcsynth", description="CoM motion planning for multi-contact maneuvers.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress and solver details")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (_, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == "show":
            p.add_argument("problem", help="a shipped problem name (see `mcsynth list`) or a TOML path")
        elif name == "check-solution":
            p.add_argument("file", help="a solution.json")
            p.add_argument("--dense", action="store_true", help="also check the refined `dense` samples")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    handler = COMMANDS[args.command][0]
    try:
        return handler(args)
    except McsynthError as exc:
        print(f"mcsynth: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("mcsynth: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
