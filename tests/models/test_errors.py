"""The one exception hierarchy (models/errors.py): field errors, exit statuses, one home."""

from __future__ import annotations

import ast
import pickle

import pytest
from builders import REPO as ROOT

import models.errors as errors
from models.errors import (
    BAD_INPUT,
    FAILED,
    FieldError,
    McsynthError,
    MomentConvergenceError,
    NoTransitionError,
    PlanningError,
    ProblemError,
    SolutionFormatError,
)


def test_a_field_error_formats_its_one_line_from_the_field_and_the_rule():
    err = ProblemError("contacts.board.mu", "must be > 0, got 0")
    assert str(err) == "contacts.board.mu must be > 0, got 0"
    assert (err.field, err.rule) == ("contacts.board.mu", "must be > 0, got 0")
    assert str(SolutionFormatError("", "is not JSON")) == "is not JSON"
    named = ProblemError("contacts.board", "unknown key 'muu' in contacts.board", lead=False)
    assert str(named) == "unknown key 'muu' in contacts.board" and named.field == "contacts.board"


@pytest.mark.parametrize("err", [
    ProblemError("phases.takeoff.apex.speed", "must be >= 0, got -1"),
    ProblemError("contacts.board", "unknown key 'muu'", lead=False),
    SolutionFormatError("samples.t", "must be a list of numbers, got str"),
    NoTransitionError("takeoff and flight do not cross", 0.25, 0.31),
    MomentConvergenceError("did not converge in 3 iterations", [5.0, 2.0, 1.5]),
])
def test_an_error_raised_in_a_worker_comes_back_whole(err):
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and str(back) == str(err) and vars(back) == vars(err)


def test_each_class_says_its_exit_status():
    # 2: the input cannot be run as given; 1: valid input, the physics or a solver failed
    bad_input = {"McsynthError", "FieldError", "ProblemError", "SolutionFormatError", "PathError", "SolverError",
                 "OutputError", "CornerRuleError", "SingularConfigurationError"}
    failed = {"PlanningError", "NoTransitionError", "AccelerationUnavailable", "MomentConvergenceError"}
    classes = {name: obj for name, obj in vars(errors).items()
               if isinstance(obj, type) and issubclass(obj, BaseException)}
    assert set(classes) == bad_input | failed
    assert all(issubclass(c, McsynthError) for c in classes.values())
    assert {n for n, c in classes.items() if c.exit_status == BAD_INPUT} == bad_input
    assert {n for n, c in classes.items() if c.exit_status == FAILED} == failed
    assert issubclass(ProblemError, FieldError) and issubclass(SolutionFormatError, FieldError)


def test_the_command_exits_with_the_errors_status(monkeypatch, capsys):
    from optimizer.cli import main as cli

    for err, status in ((PlanningError("no flight seed"), 1), (ProblemError("name", "must be a string"), 2)):
        def raising(args, err=err):
            raise err

        monkeypatch.setitem(cli.COMMANDS, "list", (raising, "list"))
        assert cli.main(["list"]) == status
        assert capsys.readouterr().err == f"mcsynth: error: {err}\n"


@pytest.mark.slow
def test_every_exception_class_of_the_project_lives_in_models_errors():
    homes = {}
    for package in ("models", "problems", "optimizer"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.ClassDef) and any(
                    (getattr(b, "id", None) or getattr(b, "attr", "")).endswith(("Error", "Exception", "Unavailable"))
                    for b in node.bases
                ):
                    homes[node.name] = str(path.relative_to(ROOT))
    assert homes and set(homes.values()) == {"models/errors.py"}, homes
