"""The search's cells keep every contact within its reach on the cell's own grid (docs/physics.md
§8): a cell whose phase starts where its hand cannot reach the hold is no cell, whatever its
cone program says."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import optimizer
from optimizer.search import SearchOptions, search
from problems import load_problem

DATA = Path(__file__).parent / "data"


def _into_reach(problem, contact: str, lo: float, hi: float) -> float:
    """[m] the s in [lo, hi] where the path comes within the contact's reach (bisection)."""
    c = problem.contacts[contact]
    hold = np.asarray(c.position, dtype=float)

    def out(s: float) -> bool:
        p = np.asarray(problem.path.evaluate(np.array([s]))[0]).reshape(-1)
        return float(np.hypot(*(p - hold))) > c.max_reach

    assert out(lo) and not out(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if out(mid) else (lo, mid)
    return hi


def test_no_feasible_cell_starts_a_phase_out_of_reach_and_qp_answers():
    problem = load_problem(DATA / "brachiation_reach_edge.toml")
    edge = _into_reach(problem, "hold2", 0.70, 0.85)
    assert 0.7801 < edge < 0.7803  # 0.16 mm past the search's place at s = 0.78 m
    found = search(problem, SearchOptions())
    feasible = [c for c in found.ranked()]
    assert feasible and min(c["switch_s"][0] for c in feasible) >= edge
    out_of_reach = [c for c in found.cells if c["status"] == "infeasible" and c["switch_s"][0] < edge
                    and "reach of hold2" in str(c.get("why"))]
    assert out_of_reach  # the cells at s = 0.78 m, named for what breaks
    qp = optimizer.solve(problem, "qp")
    assert qp.status.value == "optimal", qp.message
    assert qp.report.passed
    assert qp.transitions[0].s >= edge


def test_qp_where_no_cell_holds_and_the_baseline_has_no_switch_points_answers_infeasible():
    problem = load_problem(DATA / "brachiation_no_cell.toml")
    qp = optimizer.solve(problem, "qp")
    assert qp.status.value == "infeasible"
    assert qp.message.startswith("infeasible: no cell of the search (")
    assert "closest cell s = " in qp.message and "hold2" in qp.message
    assert qp.solve.search is not None and qp.solve.search.cells_feasible == 0
    nlp = optimizer.solve(problem, "nlp")  # the same verdict
    assert nlp.status.value == "infeasible"
    assert nlp.message.startswith("infeasible: no cell of the search (")
