"""The Python entry point: optimizer.solve, the solver registry and its options classes,
problems.load, and the README's Python block (run here, so CI runs it)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest
from builders import REPO as ROOT

import optimizer
import problems
from models.errors import McsynthError, ProblemError, SolverError
from optimizer.cli.main import build_parser, solver_options
from optimizer.solution import Solution, Status


def readme_python() -> str:
    blocks = re.findall(r"^```python\n(.*?)^```", (ROOT / "README.md").read_text(), re.S | re.M)
    assert len(blocks) == 1, "the README has one Python block, the main job"
    return blocks[0]


@pytest.mark.slow
def test_the_readme_block_solves_the_leap_as_the_command_does(tmp_path, monkeypatch, capsys):
    code = readme_python()
    assert len(code.strip().splitlines()) <= 5
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    solution = scope["solution"]
    assert solution.status == Status.OPTIMAL and solution.found, solution.message
    assert solution.report.passed and solution.check(dense=True).passed
    # the minimum effort of benchmarks/README.md, and what the block printed
    assert solution.objective.value == pytest.approx(381914.0, rel=2e-3)
    status, value, passed = capsys.readouterr().out.split()
    assert (status, float(value), passed) == ("optimal", solution.objective.value, "True")
    written = Solution.read(tmp_path / "leap_solution.json")
    assert written == solution and written.band is not None  # the band, as `mcsynth solve` writes it


@pytest.mark.parametrize("solver", ["recursion", "qp", "nlp"])
def test_an_answer_is_checked_once(monkeypatch, solver):
    """The NLP's own check of its answer is handed on; the others are checked in solve."""
    problem = problems.load("brachiation_two_hand")
    calls = []
    check = Solution.check

    def counted(self, dense=False):
        calls.append((self.solver, dense))
        return check(self, dense)

    monkeypatch.setattr(Solution, "check", counted)
    sol = optimizer.solve(problem, solver)
    assert sol.found, sol.message
    mine = [c for c in calls if c[0] == solver]
    assert mine == [(solver, sol.dense is not None)]
    assert sol.report is not None and sol.report.passed


def test_an_answer_that_fails_its_check_comes_back_failed(monkeypatch):
    """Whatever the solver claims: a recursion plan whose forces are tampered with."""
    problem = problems.load("swing")
    solver = optimizer.SOLVERS["recursion"]
    plain = solver.solve

    def tampered(problem, options, warm_start=None):
        out = plain(problem, options, warm_start)
        for f in out.solution.samples.forces.values():
            f[:, 1] *= 1.5
        return out

    monkeypatch.setattr(solver, "solve", tampered)
    sol = optimizer.solve(problem, "recursion")
    assert sol.status == Status.FAILED and not sol.found
    assert "fails the physics check" in sol.message and "balance" in sol.message
    assert not sol.report.passed


def test_options_come_from_the_file_and_take_overrides():
    leap = problems.load("leap")
    nlp = optimizer.NlpOptions.from_problem(leap)
    assert (nlp.nodes_per_phase, nlp.tolerance) == (leap.solver.nodes_per_phase, leap.solver.tolerance)
    assert nlp.start == "recursion" and nlp.search
    assert optimizer.NlpOptions.from_problem(leap, nodes_per_phase=40, tolerance=None).nodes_per_phase == 40
    rec = optimizer.RecursionOptions.from_problem(leap)
    assert (rec.epsilon, rec.rule) == (leap.baseline.epsilon, leap.baseline.two_contact_rule)
    assert optimizer.QpOptions.from_problem(leap).objective == "effort"  # the file's objective
    assert optimizer.QpOptions.from_problem(problems.load("stairs")).objective == "feasibility"  # a fit
    with pytest.raises(SolverError, match="unknown RecursionOptions option nodes"):
        optimizer.RecursionOptions.from_problem(leap, nodes=3)
    with pytest.raises(SolverError, match="qp option objective must be one of"):
        optimizer.QpOptions(objective="speed")
    with pytest.raises(SolverError, match="solver option start must be one of"):
        optimizer.NlpOptions(start="cold")
    with pytest.raises(SolverError, match="recursion option epsilon must be a finite number > 0"):
        optimizer.RecursionOptions(epsilon=0.0)
    with pytest.raises(AttributeError):
        rec.epsilon = 1.0  # frozen


def test_solve_refuses_what_its_solver_does_not_take():
    swing = problems.load("swing")
    with pytest.raises(SolverError, match="the qp solver takes QpOptions, got NlpOptions"):
        optimizer.solve(swing, "qp", optimizer.NlpOptions.from_problem(swing))
    with pytest.raises(SolverError, match="unknown solver 'ipopt' .available: nlp, recursion, qp"):
        optimizer.solve(swing, "ipopt")
    with pytest.raises(SolverError, match="solve takes a Problem"):
        optimizer.solve("swing", "recursion")
    baseline = optimizer.solve(swing, "recursion")
    with pytest.raises(SolverError, match="the qp solver takes no warm start"):
        optimizer.solve(swing, "qp", warm_start=baseline)


def test_the_nlp_starts_from_a_given_solution():
    problem = problems.load("brachiation_two_hand")
    baseline = optimizer.solve(problem, "recursion")
    sol = optimizer.solve(problem, "nlp", warm_start=baseline)
    assert sol.found and sol.solve.warm_start_from == "given"
    alone = optimizer.solve(problem, "nlp")
    assert sol.objective.value == pytest.approx(alone.objective.value, rel=1e-6)


def test_every_registered_solver_keeps_the_protocol():
    assert list(optimizer.SOLVERS) == ["nlp", "recursion", "qp"]
    for name, solver in optimizer.SOLVERS.items():
        assert isinstance(solver, optimizer.Solver) and solver.name == name and solver.summary
        assert hasattr(solver.Options, "from_problem")


def test_the_command_line_maps_its_flags_onto_the_options():
    leap = problems.load("leap")

    def options(*flags):
        args = build_parser("solve").parse_args(["solve", "leap", *flags])
        return solver_options(args, args.solver, leap)

    nlp = options("--solver", "nlp", "--nodes", "50", "--no-search", "--warm-start", "qp", "--ipopt-log")
    assert isinstance(nlp, optimizer.NlpOptions)
    assert (nlp.nodes_per_phase, nlp.search, nlp.start, nlp.verbose) == (50, False, "qp", True)
    assert nlp.tolerance == leap.solver.tolerance  # not given: the file's
    qp = options("--solver", "qp", "--objective", "time", "--switch-s", "0.3,0.5", "--grid-points", "90")
    assert (qp.objective, qp.switch_s, qp.grid_points, qp.search) == ("time", (0.3, 0.5), 90, True)
    rec = options("--solver", "recursion", "--epsilon", "0.002", "--rule", "least_effort")
    assert (rec.epsilon, rec.rule) == (0.002, "least_effort")


def test_load_is_load_problem_with_its_one_line_errors(tmp_path):
    assert problems.load("leap").raw == problems.load_problem("leap").raw
    with pytest.raises(ProblemError, match="unknown problem 'lepa' .did you mean leap") as err:
        problems.load("lepa")
    assert "\n" not in str(err.value) and isinstance(err.value, McsynthError)
    bad = tmp_path / "bad.toml"
    bad.write_text(json.dumps("x"))
    with pytest.raises(ProblemError):
        problems.load(bad)


@pytest.mark.slow
def test_importing_the_command_line_loads_no_solver():
    """The face is lazy: ``import optimizer.cli`` (each figure worker's ``optimizer`` too)
    pulls in neither CasADi nor the solvers; ``optimizer.solve`` loads the registry, not the
    NLP; ``optimizer.NlpOptions`` loads the NLP's options, still not the program."""
    code = ("import sys, optimizer.cli, optimizer.cli.main, optimizer; assert 'casadi' not in sys.modules; "
            "assert 'optimizer.solvers' not in sys.modules; optimizer.solve; "
            "assert 'optimizer.api' in sys.modules and 'optimizer.nlp.problem' not in sys.modules; "
            "optimizer.NlpOptions; "
            "assert 'optimizer.nlp.options' in sys.modules and 'optimizer.nlp.problem' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


def _slow_baseline(seconds: float, solution: Solution):
    import time

    time.sleep(seconds)
    return solution


def _an_answer() -> Solution:
    return optimizer.solve(problems.load("leap"), "recursion")


def test_a_baseline_still_planned_is_waited_for_only_by_the_overlay():
    from optimizer.runtime.executor import Background
    from optimizer.solvers import SolveOutput

    answer = _an_answer()
    assert len(answer.samples.t)
    quick = SolveOutput(answer, pending_baseline=Background(_slow_baseline, 0.2, answer))
    assert quick.baseline is None  # not waited for until asked
    assert quick.overlay(wait=30.0) is not None and quick.baseline is quick.overlay()
    assert quick.pending_baseline is None
    late = Background(_slow_baseline, 60.0, answer)
    slow = SolveOutput(answer, pending_baseline=late)
    assert slow.overlay(wait=0.2) is None  # not planned in time: drawn without it, and stopped
    assert late._proc is None
    stopped = Background(_slow_baseline, 60.0, answer)
    SolveOutput(answer, pending_baseline=stopped).close()
    assert stopped._proc is None


def test_qp_says_what_of_the_files_objective_it_left_out():
    """qp minimised effort (or found a feasible motion) and called it optimal where the file
    also asked for a tension-rate penalty or an objective it has no program for: a leap with
    tension_rate_weight 0.0041 read "optimal: effort 385734 N^2 s" where the NLP, which takes
    the rate, answered 401838."""
    fixed = problems.load("leap").with_overrides({"search.switch_points": False, "phases[0].s_end": 0.33,
                                                  "phases[1].s_end": 0.42})
    plain = optimizer.solve(fixed, "qp")
    assert plain.status == Status.OPTIMAL and plain.message.endswith("s")  # nothing left out
    rated = optimizer.solve(fixed.with_overrides({"objective.tension_rate_weight": 0.01}), "qp")
    assert rated.status == Status.OPTIMAL and rated.objective.value == plain.objective.value
    assert rated.message.endswith("; objective.tension_rate_weight is left out: qp's cone programs on a free "
                                  "motion have no tension-rate term (the nlp solver takes it)")
    smooth = optimizer.solve(fixed.with_overrides({"objective.kind": "acceleration"}), "qp")
    assert smooth.status == Status.FEASIBLE
    assert smooth.message.endswith("; the file's objective (acceleration) is not one of qp's programs, which "
                                   "found a feasible motion: the nlp solver minimises it")
    asked = optimizer.solve(fixed, "qp", optimizer.SOLVERS["qp"].Options.from_problem(fixed, objective="feasibility"))
    assert asked.status == Status.FEASIBLE and "not one of qp's programs" not in asked.message
