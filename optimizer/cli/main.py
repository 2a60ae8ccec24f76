"""The ``mcsynth`` command line.

Every verb here works end to end; bad input reaches the user as one line on
stderr with exit status 2 and no traceback; a solution whose physics check
fails, or that is no usable motion (infeasible, failed), exits with status 1.
An error ending a verb exits with its class's ``exit_status`` (models/errors.py).
A Ctrl-C stops any verb within about a second, with one line and status 130
(optimizer/runtime/interrupt.py); a closed output pipe is one line and status 141.
"""

from __future__ import annotations

import os
import signal
import sys

if __name__ == "__main__":  # a Ctrl-C before main() runs: one line, no traceback
    signal.signal(signal.SIGINT, lambda *_: (sys.stderr.write("mcsynth: interrupted\n"), os._exit(130)))

import argparse  # noqa: E402
import contextlib  # noqa: E402
import gc  # noqa: E402
import importlib  # noqa: E402
import logging  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402

from models.errors import BAD_INPUT, FAILED, McsynthError, ProblemError  # noqa: E402
from optimizer.cli.arguments import _float_list, _positive, _positive_int, add_figure_arguments  # noqa: E402

log = logging.getLogger("mcsynth")

EXIT_OK = 0
EXIT_CHECK_FAILED = FAILED  # a physics check or a solver failed on valid input
EXIT_BAD_INPUT = BAD_INPUT
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports a command stopped by Ctrl-C
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE

#: ``solve --solver``'s choices: the names of :data:`optimizer.solvers.SOLVERS`, in its order
#: (a test keeps the two equal). Spelled here so that the parser does not import the solvers:
#: ``solve`` starts its figure workers first, and they warm up while it imports them.
SOLVER_NAMES = ("nlp", "recursion", "qp")


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in our one-line form."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"mcsynth: error: {message}\n")


def _cmd_list(args: argparse.Namespace) -> int:
    # loaded when the verb runs: `import optimizer.cli` stays free of numpy and casadi
    from problems import list_problems

    rows = list_problems()
    width = max(len(name) for name, _, _ in rows)
    for name, description, _ in rows:
        print(f"{name:<{width}}  {description}")
    return EXIT_OK


def _cmd_show(args: argparse.Namespace) -> int:
    # loaded when the verb runs: `import optimizer.cli` stays free of numpy and casadi
    from optimizer.cli.show import describe_problem
    from problems import load_problem

    print(describe_problem(load_problem(args.problem)))
    return EXIT_OK


def _cmd_schema(args: argparse.Namespace) -> int:
    # loaded when the verb runs: `import optimizer.cli` stays free of numpy and pydantic
    import json

    from problems import json_schema

    print(json.dumps(json_schema(), indent=2))
    return EXIT_OK


def _cmd_check_solution(args: argparse.Namespace) -> int:
    # loaded when the verb runs: `import optimizer.cli` stays free of numpy and casadi
    from optimizer.solution import Solution

    solution = Solution.read(args.file)
    report = solution.check(dense=args.dense)
    print(f"{solution.problem} / {solution.solver}: status {solution.status.value}")
    print(report.summary())
    # one rule for every solver, as `solve`'s: 0 only for a motion one can use
    if not solution.is_feasible_status:
        print(f"not a usable motion: the {solution.solver} solver's answer is {solution.status.value}")
        return EXIT_CHECK_FAILED
    return EXIT_OK if report.passed else EXIT_CHECK_FAILED


def _cmd_view(args: argparse.Namespace) -> int:
    """Open a result folder's report page in the default browser, or print its path where
    there is none (no display and no $BROWSER)."""
    import webbrowser  # webbrowser and pathlib cost 15 ms of every start: only `view` needs them
    from pathlib import Path

    target = Path(args.folder)
    page = target
    if target.is_dir():  # a result folder, or a comparison's (its page is in comparison/)
        page = next((p for p in (target / "report.html", target / "comparison" / "report.html") if p.is_file()),
                    target / "report.html")
    if not page.is_file():
        raise McsynthError(f"view: {page} does not exist (a solve writes report.html into its folder unless "
                          f"--no-figures; `mcsynth compare` into its comparison/ folder)")
    url = page.resolve().as_uri()
    graphical = sys.platform in ("darwin", "win32") or any(
        os.environ.get(k) for k in ("BROWSER", "DISPLAY", "WAYLAND_DISPLAY"))
    if graphical and webbrowser.open(url):
        print(f"opened {page}")
    else:
        print(page.resolve())
    return EXIT_OK


def _cmd_solve(args: argparse.Namespace) -> int:
    # loaded when the verb runs: `import optimizer.cli` stays free of numpy and casadi
    from optimizer.figures.drawing import DEFAULT_WORKERS, FigurePool, spawn_is_safe

    started = time.perf_counter()
    # first of all: the figure workers import matplotlib while this process loads and solves
    with FigurePool(DEFAULT_WORKERS if spawn_is_safe() and args.figures else 0) as pool:
        with _start_up(args.own_process):  # numpy, pydantic, casadi: 0.4 s, the workers' warm-up beside it
            from optimizer.api import figure_arguments, solve_output
            from optimizer.io.output import check_out, write_result
            from optimizer.solvers import attach_band, default_solver
            from problems import load_problem

        problem = load_problem(args.problem)
        solver_name = args.solver or default_solver()
        options = solver_options(args, solver_name, problem)  # refuses what the solver does not read
        out = args.out if args.out is not None else f"results/{problem.name}/{solver_name}"
        check_out(out)  # before any solving: a folder that is not ours is never replaced
        _progress(args, f"solving {problem.name} with {solver_name} ...")
        output = solve_output(problem, solver_name, options, band=False, baseline_later=True)
        solution, report = output.solution, output.solution.report
        # the answer is known: say it now, then add its band and draw the figures (the
        # folder still appears whole, once they are done, or not at all)
        print(_summary(solution, report, out, time.perf_counter() - started), flush=True)
        if not (len(solution.samples.t) and args.figures):
            output.close()  # the recursion overlay, if still planning, has nothing to be drawn on
        attach_band(problem, solution)
        figures = pool.figures(solution, **figure_arguments(problem, output, args.speed)) if (
            len(solution.samples.t) and args.figures) else {}
        _progress(args, f"writing {out} ...")
        write_result(out, solution, figures, extra_files=output.files)
    print(f"  written    {out}/ ({time.perf_counter() - started:.2f} s in all)")
    return EXIT_OK if solution.is_feasible_status else EXIT_CHECK_FAILED


#: options of ``solve`` -> (the field of the solver's options class they set, the solvers that
#: read them); any other solver refuses them. ``--no-search`` sets ``search`` False.
SOLVER_OPTIONS = {
    "epsilon": ("epsilon", ("recursion",)), "rule": ("rule", ("recursion",)),
    "tolerance": ("tolerance", ("nlp",)), "max_iterations": ("max_iterations", ("nlp",)),
    "max_wall_time": ("max_wall_time", ("nlp",)), "nodes": ("nodes_per_phase", ("nlp",)),
    "transcription": ("transcription", ("nlp",)), "ipopt_log": ("verbose", ("nlp",)),
    "warm_start": ("start", ("nlp",)),
    "objective": ("objective", ("qp",)), "grid_points": ("grid_points", ("qp",)), "switch_s": ("switch_s", ("qp",)),
    "scheduler": ("scheduler", ("nlp", "qp")), "no_search": ("search", ("nlp", "qp")),
}


def solver_options(args: argparse.Namespace, solver: str, problem):
    """The options object of ``solver`` for ``problem``: the problem file's settings with the
    command line's flags on top (flags not given are None/False and leave the file's value);
    a flag the solver does not read is refused."""
    # loaded when the verb runs: `import optimizer.cli` stays free of numpy and casadi
    from optimizer.solvers import get_solver

    _refuse_unused_options(args, solver, problem)
    if solver == "nlp" and args.nodes is not None:
        from problems import check_node_budget

        check_node_budget(args.nodes, len(problem.phases), "--nodes")
    overrides = {}
    for dest, (name, readers) in SOLVER_OPTIONS.items():
        value = getattr(args, dest, None)
        if value is None or value is False or solver not in readers:
            continue
        overrides[name] = not value if dest == "no_search" else value
    return get_solver(solver).Options.from_problem(problem, **overrides)


def _refuse_unused_options(args: argparse.Namespace, solver: str, problem) -> None:
    """An option the chosen solver would not read is an error, never silently ignored."""
    for dest, (_, readers) in SOLVER_OPTIONS.items():
        value = getattr(args, dest, None)
        if value is None or value is False or solver in readers:
            continue
        flag = "--" + dest.replace("_", "-")
        raise ProblemError(flag, f"is an option of --solver {' or '.join(readers)}; the {solver} solver does not "
                                 "use it")
    if args.switch_s is not None:
        if problem.motion is not None:
            raise ProblemError("--switch-s", f"does not apply: {problem.name} is a prescribed motion (its phases "
                                             "end at t_end)")
        if not problem.search.switch_points:
            raise ProblemError("--switch-s", f"does not apply: {problem.name} fixes its switch points "
                                             "(phases[].s_end); free them with [search] switch_points = true "
                                             "to choose them here")


def _progress(args: argparse.Namespace, text: str) -> None:
    if sys.stderr.isatty() or args.verbose:
        print(text, file=sys.stderr, flush=True)


def _summary(solution, report, out: str, wall: float) -> str:
    lines = [f"{solution.problem} / {solution.solver}: {solution.status.value}", f"  {solution.message}"]
    if solution.objective is not None:
        lines.append(f"  objective  {solution.objective.name} = {solution.objective.value:.6g}")
    if solution.metrics.duration_s is not None:
        lines.append(f"  duration   {solution.metrics.duration_s:.3f} s")
    for tr in solution.transitions:
        poly = tr.polyfit
        extra = f" (polyfit s = {poly.s:.4f}, {poly.speed:.3f} m/s)" if poly else ""
        lines.append(f"  transition {tr.from_phase} -> {tr.to_phase} at s = {tr.s:.4f} m, {tr.speed:.3f} m/s{extra}")
    if solution.corner_impulses:
        lines.append(f"  corners    {len(solution.corner_impulses)} crossed with rule "
                     f"{solution.corner_impulses[0].rule}")
    it = solution.solve.iterations
    solve_time = solution.solve.wall_time_s
    lines.append("  solve      " + ", ".join(
        x for x in (f"{it} iterations" if it is not None else "", f"{solve_time:.3f} s" if solve_time else "") if x
    ))
    attempts = solution.solve.attempts or ()
    if len(attempts) > 1:
        lines.append("  attempts   " + "; ".join(
            f"{a['settings']} IPOPT settings: {a['return_status']} after {a['iterations']} iterations"
            for a in attempts))
    found = solution.solve.search
    if found is not None:
        best = found.best_value
        text = (f"  search     {found.cells_tried} cells ({found.cells_screened} screened out), "
                f"{found.cells_feasible} feasible")
        if best is not None and found.best_cell is not None:
            text += f", best {best:.6g} at s = " + ", ".join(f"{v:.4f}" for v in found.best_cell.switch_s)
        if found.nlp_improvement is not None:
            gain = found.nlp_improvement  # (best cell - NLP answer) / best cell
            text += f"; NLP {100 * abs(gain):.2f} % {'below' if gain >= 0 else 'above'} it"
        text += f" ({found.wall_time_s:.2f} s)"
        lines.append(text)
    lines.append(f"  check      {'passed' if report.passed else 'FAILED: ' + ', '.join(report.failed)}")
    lines.append(f"  wall time  {wall:.2f} s to the answer; writing {out}/")
    return "\n".join(lines)


COMMANDS: dict[str, tuple[Callable[[argparse.Namespace], int], str]] = {
    "list": (_cmd_list, "list the shipped problems, one line each"),
    "show": (_cmd_show, "validate a problem and describe it"),
    "schema": (_cmd_schema, "print the JSON Schema of problem files, for an editor to complete and check them "
                            "(docs/PROBLEM_FORMAT.md)"),
    "check-solution": (_cmd_check_solution, "recompute every physics invariant of a solution.json (exit 0: a "
                                            "feasible or optimal motion that checks out)"),
    "view": (_cmd_view, "open a result folder's report.html in the default browser (or print its path)"),
    "solve": (_cmd_solve, "solve a problem and write solution.json and figures"),
    "moments": (lambda args: _module_verb("optimizer.cli.moments", args),
                "plan with and without moments about the CoM (thesis App. A-C) and compare"),
    "sweep": (lambda args: _module_verb("optimizer.cli.sweep", args),
              "feasibility maps over tension and any numeric problem field"),
    "compare": (lambda args: _module_verb("optimizer.cli.compare", args),
                "run several solvers on one problem and tabulate their answers side by side"),
}

#: verbs whose parser and handler live in their own module (configure_parser, run)
MODULE_VERBS = {"moments": "optimizer.cli.moments", "sweep": "optimizer.cli.sweep", "compare": "optimizer.cli.compare"}


def _module_verb(module: str, args: argparse.Namespace) -> int:
    return importlib.import_module(module).run(args)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; verbs that live in their own modules are configured only when ``command``
    names them (or is None), so that starting one verb does not import the others."""
    parser = _Parser(prog="mcsynth", description="CoM motion planning for multi-contact maneuvers.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress and solver details")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (_, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == "show":
            p.add_argument("problem", help="a shipped problem name (see `mcsynth list`) or a TOML path")
        elif name == "solve":
            p.add_argument("problem", help="a shipped problem name (see `mcsynth list`) or a TOML path")
            p.add_argument("--solver", choices=SOLVER_NAMES, help="which solver (default: the best available)")
            p.add_argument("--out", help="result folder (default results/<problem>/<solver>)")
            add_figure_arguments(p)
            p.add_argument("--epsilon", type=_positive, help="[s] recursion time step (overrides [baseline])")
            p.add_argument("--rule", choices=["fastest", "least_effort"], help="recursion two-contact rule")
            p.add_argument("--tolerance", type=_positive, help="NLP: IPOPT tolerance (overrides [solver])")
            p.add_argument("--max-iterations", type=_positive_int, help="NLP: IPOPT iteration budget")
            p.add_argument("--max-wall-time", type=_positive, help="[s] NLP: IPOPT wall-time budget")
            p.add_argument("--nodes", type=_positive_int, help="NLP: collocation nodes per phase")
            p.add_argument("--transcription", choices=["trapezoidal", "hermite_simpson"], help="NLP transcription")
            p.add_argument("--ipopt-log", action="store_true", help="NLP: let IPOPT print its iteration log")
            p.add_argument("--warm-start", choices=["recursion", "qp", "none"],
                           help="NLP: where the initial guess comes from (default recursion)")
            p.add_argument("--objective", choices=["feasibility", "max_speed", "effort", "time", "tension",
                                                   "path_effort"],
                           help="qp objective (default from [objective]): effort [N^2 s] and time [s] are "
                                "cone programs; path_effort is the integral of |f|^2 over s [N^2 m]")
            p.add_argument("--grid-points", type=_positive_int, help="qp grid points (default per phase)")
            p.add_argument("--scheduler", metavar="ADDRESS",
                           help="Dask scheduler for the search's cells (default: a local process pool)")
            p.add_argument("--no-search", action="store_true",
                           help="skip the search over switch places and placements (the NLP from the baseline)")
            p.add_argument("--switch-s", type=_float_list, metavar="S1,S2,...",
                           help="[m] fixed switch points for the qp solver (default: the baseline's transitions)")
        elif name in MODULE_VERBS and command in (None, name):
            importlib.import_module(MODULE_VERBS[name]).configure_parser(p)
        elif name == "view":
            p.add_argument("folder", help="a result folder (or its report.html)")
        elif name == "check-solution":
            p.add_argument("file", help="a solution.json")
            p.add_argument("--dense", action="store_true", help="also check the refined `dense` samples")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one verb; returns the exit status. ``argv`` None: this process is the command."""
    # not at the top: each figure worker imports this module (the command's __main__) and never runs main
    from optimizer.runtime import interrupt

    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if in_main_thread else None
    seen = interrupt.count()
    try:  # from the handler's first instant on: a Ctrl-C anywhere below is one line
        if in_main_thread:
            interrupt.install()
        if argv is None:  # the command itself: a Ctrl-C stops it within a second or so, whatever runs
            interrupt.start_watchdog()
        status = _run(list(sys.argv[1:] if argv is None else argv), own_process=argv is None)
    except SystemExit:  # argparse: usage errors and --help
        raise
    except KeyboardInterrupt:
        return _interrupted(argv is None)
    except BrokenPipeError:
        return _broken_pipe()
    except BaseException:
        if interrupt.count() != seen:  # e.g. a module left half-imported by the Ctrl-C
            return _interrupted(argv is None)
        raise
    finally:
        if in_main_thread:
            # the command itself: a second Ctrl-C while the interpreter winds down prints nothing
            signal.signal(signal.SIGINT, signal.SIG_IGN if argv is None else previous)
    if argv is None and in_main_thread:
        _end_without_teardown(status)
    return status


def _end_without_teardown(status: int) -> None:
    """End the command, all its output written, without the interpreter's teardown.

    Freeing the ~1100 modules a verb loads (CasADi's, numpy's, matplotlib's) takes 0.1-0.5 s
    of CPU after the last line: `moments stairs` 4.81 s against 4.35 s of wall, `solve leap
    --no-figures` 1.64 against 1.52 s (benchmarks/bench_exit.py, benchmarks/README.md). What the teardown
    does that matters is done first, in its order: the threads that are not daemons are
    joined and the executors' exit hooks run (``threading._shutdown``), then the ``atexit``
    handlers (logging's flush, multiprocessing's finalizers, Dask's clusters closed), then
    the streams are flushed.
    """
    try:
        threading._shutdown()  # what Py_FinalizeEx runs first
        import atexit

        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        status = _broken_pipe()
        with contextlib.suppress(Exception):
            sys.stderr.flush()
    os._exit(status)


def _run(argv: list[str], own_process: bool = False) -> int:
    command = next((a for a in argv if not a.startswith("-")), None)
    with _start_up(own_process):
        parser = build_parser(command if command in COMMANDS else None)
        args = parser.parse_args(argv, namespace=argparse.Namespace(own_process=own_process))
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    if sys.stderr.isatty():
        # the long iterative verbs report each round on a terminal (sweeps draw their own bar)
        logging.getLogger("optimizer.studies.moments").setLevel(logging.INFO)
    handler = COMMANDS[args.command][0]
    try:
        status = handler(args)
        sys.stdout.flush()  # a closed pipe is seen here, not while the interpreter exits
        return status
    except McsynthError as exc:  # one line; the error's class says bad input (2) or a failure (1)
        print(f"mcsynth: error: {exc}", file=sys.stderr)
        return exc.exit_status


@contextlib.contextmanager
def _start_up(own_process: bool):
    """The command's start-up (its parser and the modules its verb's parser imports; in
    ``solve``, the solvers' modules, imported once its figure workers have started) with
    the garbage collector off, then every object made so far frozen (``gc.freeze``): the
    modules' objects live as long as the process, and a full collection during the solve
    no longer walks them (on `solve leap`: 20 ms of collections during the imports, and one
    full collection of 25 ms in the search). Only where this process is the command
    (``own_process``, on the parsed arguments), not in a script's or a test's process
    calling :func:`main`."""
    if not own_process:
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.enable()


def _interrupted(command: bool) -> int:
    """One line; the command then ends at once (what it wrote is gone, its workers stopped)."""
    from optimizer.runtime import interrupt  # see main()

    interrupt.announce()
    if command:
        interrupt.exit_now()
    return EXIT_INTERRUPTED


def _broken_pipe() -> int:
    """The reader of our output went away (``mcsynth list | head -2``): say so once, and
    send what is left of the output nowhere, so that the interpreter's own flush at exit
    does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
    print("mcsynth: standard output was closed before everything was printed", file=sys.stderr)
    return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
