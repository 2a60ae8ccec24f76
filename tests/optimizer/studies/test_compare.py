"""The comparison table: what its check column says for each kind of row."""

from __future__ import annotations

from optimizer.studies.compare import markdown
from problems import load_problem


def _row(solver: str, status: str, passed: bool, duration: float | None) -> dict:
    return {"solver": solver, "status": status, "check_passed": passed, "message": "", "objective": None,
            "effort_N2s": None if duration is None else 1.0e5, "duration_s": duration, "transitions": [],
            "worst_cone_margin": None, "solve_time_s": 0.1, "wall_time_s": 0.1}


def test_a_solver_without_a_motion_is_not_shown_as_checked() -> None:
    rows = [_row("recursion", "failed", True, None), _row("qp", "optimal", True, 1.2),
            _row("nlp", "failed", False, 1.3)]
    lines = markdown(load_problem("leap"), rows).splitlines()
    cells = {line.split("|")[1].strip(): line.split("|")[3].strip() for line in lines[4:]}
    assert cells == {"recursion": "no motion", "qp": "passed", "nlp": "FAILED"}
