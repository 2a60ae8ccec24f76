"""The solver registry behind ``mcsynth solve``.

Each solver takes a validated Problem and the command-line options and returns a
:class:`SolveOutput`. Whatever the solver claims, its Solution is re-checked here
(:meth:`optimizer.solution.Solution.check`); a "feasible" or "optimal" answer that
fails its own physics check is reported as "failed", naming the invariant.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from models.errors import SolverError
from optimizer.solution import CheckReport, Solution, Status
from problems import Problem

log = logging.getLogger(__name__)


@dataclass
class SolveOutput:
    """A solver's answer: the Solution, optional baseline to overlay, raw phase curves."""

    solution: Solution
    baseline: Solution | None = None
    curves: list[dict] = field(default_factory=list)
    files: dict[str, str] = field(default_factory=dict)


SolverFunction = Callable[[Problem, argparse.Namespace], SolveOutput]


def _recursion(problem: Problem, args: argparse.Namespace) -> SolveOutput:
    from optimizer.recursion import plan

    result = plan(problem, epsilon=getattr(args, "epsilon", None), rule=getattr(args, "rule", None))
    return SolveOutput(result.solution, curves=result.curve_dicts(problem))


#: name -> (function, one line of help); filled at import, in order of preference
SOLVERS: dict[str, tuple[SolverFunction, str]] = {
    "recursion": (_recursion, "the thesis's phase-curve recursion baseline (SPEC section 5)"),
}


def default_solver() -> str:
    """The solver ``mcsynth solve`` uses without --solver: the NLP where it exists."""
    return "nlp" if "nlp" in SOLVERS else "recursion"


def get_solver(name: str) -> SolverFunction:
    try:
        return SOLVERS[name][0]
    except KeyError:
        raise SolverError(f"unknown solver {name!r} (available: {', '.join(SOLVERS)})") from None


def verify(solution: Solution) -> CheckReport:
    """Re-check a solver's answer; a feasible/optimal one that fails becomes "failed"."""
    report = solution.check(dense=solution.dense is not None)
    if solution.is_feasible_status and not report.passed:
        worst = report.worst
        solution.message = (
            f"the {solution.solver} solver reported {solution.status.value}, but its answer fails the "
            f"physics check: {worst.message if worst else ', '.join(report.failed)}"
        )
        solution.status = Status.FAILED
    return report
