"""The one way to solve: :func:`solve` a problem with a named solver.

    import problems, optimizer
    problem = problems.load("leap")
    solution = optimizer.solve(problem, "nlp")

:func:`solve` takes the solver from :data:`optimizer.solvers.SOLVERS`, its options from
the problem file where none are given (``<Options>.from_problem``), and re-checks the
answer once (:meth:`~optimizer.solution.Solution.check`): a "feasible" or "optimal"
answer that fails its physics check comes back "failed", naming the invariant, and
``solution.report`` holds the check; the answer then gets the feasible band of its own
geometry (docs/physics.md §8), as solution.json carries it. :func:`solve_output` keeps what a result folder
draws beside the answer (the baseline to overlay, phase curves); ``mcsynth solve`` and
``mcsynth compare`` both write what it returns.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from models.errors import SolverError
from optimizer.solution import Solution
from optimizer.solvers import SolveOutput, attach_band, get_solver, verify
from problems import Problem


def solve_output(problem: Problem, solver: str = "nlp", options: Any = None,
                 warm_start: Solution | None = None, band: bool = True, baseline_later: bool = False,
                 ) -> SolveOutput:
    """:func:`solve`, keeping what a result folder draws beside the answer: the baseline to
    overlay, phase curves (the problem's fit reference among them) and extra files.

    ``band`` False leaves the feasible band to the caller (:func:`optimizer.solvers.attach_band`):
    ``mcsynth solve`` prints its summary first (the leap's band at 300 points a phase takes
    about 0.1 s). ``baseline_later`` True returns without waiting for a baseline overlay still
    being planned beside the solve (the NLP's recursion baseline): the caller asks
    :meth:`~optimizer.solvers.SolveOutput.overlay` for it, or :meth:`~optimizer.solvers.SolveOutput.close`
    stops it; else ``output.baseline`` holds it."""
    if not isinstance(problem, Problem):
        raise SolverError(f"solve takes a Problem (problems.load(name or path) reads one), got "
                          f"{type(problem).__name__}")
    entry = get_solver(solver)
    kind = entry.Options
    if options is None:
        options = kind.from_problem(problem)
    elif not isinstance(options, kind):
        raise SolverError(f"the {solver} solver takes {kind.__name__}, got {type(options).__name__}")
    output = entry.solve(problem, options, warm_start)
    try:
        verify(output.solution)
        if band:
            attach_band(problem, output.solution)
        if problem.objective.reference is not None:  # the fit's target, for the phase portrait
            ref = np.loadtxt(problem.objective.reference, delimiter=",", skiprows=1, ndmin=2)
            output.curves = [*output.curves, {"label": "fit reference", "s": ref[:, 0], "speed": ref[:, 1]}]
        if not baseline_later:
            output.overlay()
    except BaseException:
        output.close()
        raise
    return output


def solve(problem: Problem, solver: str = "nlp", options: Any = None, warm_start: Solution | None = None) -> Solution:
    """Solve ``problem`` with the registered solver of that name.

    Parameters
    ----------
    problem: a validated :class:`problems.Problem` (:func:`problems.load`).
    solver: ``"nlp"``, ``"recursion"`` or ``"qp"`` (any name in ``optimizer.SOLVERS``).
    options: that solver's options (:class:`~optimizer.nlp.problem.NlpOptions`,
        :class:`~optimizer.solvers.RecursionOptions`, :class:`~optimizer.solvers.QpOptions`);
        None: ``Options.from_problem(problem)``, the problem file's settings.
    warm_start: a Solution the NLP starts from (None: the search's cells and the
        recursion baseline, as ``options.start`` says); other solvers take none.

    Returns the answer, re-checked once, with the feasible band of its geometry (or the
    tension interval of a prescribed motion), as ``mcsynth solve`` writes it:
    ``solution.found`` says whether it is a motion to use, ``solution.status`` and
    ``solution.message`` what happened, ``solution.report`` the physics check.
    Bad options or input raise :class:`~models.errors.McsynthError` (one line).
    """
    output = solve_output(problem, solver, options, warm_start, baseline_later=True)
    output.close()  # nothing to draw: a baseline still being planned is not waited for
    return output.solution


def figure_arguments(problem: Problem, output: SolveOutput, speed: float = 1.0) -> dict[str, Any]:
    """The keyword arguments of :func:`optimizer.figures.plots.standard_figures` (and of
    :meth:`optimizer.figures.drawing.FigurePool.figures`) for one answer of :func:`solve_output`."""
    from optimizer.figures.page import check_table  # the page and the animation load only where figures are drawn

    return {"baseline": output.overlay(), "tension_limits": problem.limits.tension, "curves": output.curves,
            "animation_speed": speed, "check": check_table(output.solution.report)}
