"""The recursion's "infeasible" is a verdict on the apex speeds and contact positions the file
gives, which it keeps; where the problem frees them for the other solvers its message says so
(a user should not read it as "the motion is impossible")."""

from __future__ import annotations

from pathlib import Path

import pytest

import optimizer
from problems import load_problem

DATA = Path(__file__).parent / "data"


def test_an_infeasible_brachiation_names_the_fixed_apex_speeds_the_qp_frees():
    # hand1's swing at 1.0 m/s instead of 1.6: hold2 is out of reach where the curves cross
    problem = load_problem("brachiation").with_overrides({"phases[0].apex.speed": 1.0})
    plan = optimizer.solve(problem, "recursion")
    assert plan.status.value == "infeasible"
    assert plan.message.startswith("reach of hold2 exceeded at sample")
    assert ("this holds for the apex speeds the file gives (hand1 1, hand2 1.5, hand3 1.6 m/s), which "
            "[search] apex_speed frees in [1, 2.5] m/s: the recursion keeps them, the qp and nlp solvers "
            "choose them") in plan.message
    qp = optimizer.solve(problem, "qp")  # free to choose them, it answers
    assert qp.status.value == "optimal" and qp.report.passed


def test_curves_that_do_not_cross_on_a_walk_that_frees_nothing_say_nothing_more():
    problem = load_problem("arc_line").with_overrides({"phases[0].apex.speed": 2.0})
    plan = optimizer.solve(problem, "recursion")
    assert plan.status.value == "failed"
    assert plan.message == ("phase curves of arc_step and line_step do not cross: the smallest gap is 0.6943 "
                            "(path-parameter rate) at s = 0.3048")


def test_a_leap_the_recursion_cannot_plan_names_the_board_it_keeps():
    # the leap frees the board's position; with 0.35 of friction its takeoff slips at the file's
    problem = load_problem("leap").with_overrides({"contacts.board.mu": 0.35})
    plan = optimizer.solve(problem, "recursion")
    assert plan.status.value in ("infeasible", "failed")
    # (its [search] apex_speed bounds no apex: the leap has none)
    assert plan.message.endswith("; this holds for the contact positions the file gives, which [search.contacts] "
                                 "frees for board: the recursion keeps them, the qp and nlp solvers choose them")


def test_a_leap_no_flight_seed_plans_is_a_failure_not_an_infeasible_when_qp_answers_there():
    # bench_leap_variants.py --seed 5, variant 0, with the board kept where the file puts it
    # (no [search.contacts]): each of the recursion's plans breaks friction+ of the board in
    # its flight, yet qp, free in the switch points only, finds a motion that checks out
    problem = load_problem(DATA / "leap_no_seed_plan.toml")
    assert not problem.search.contacts
    plan = optimizer.solve(problem, "recursion")
    assert plan.status.value == "failed"
    assert plan.message.startswith("friction+ of board violated at sample")
    assert "flight seeds gave a feasible plan: a verdict on the recursion's own flight seeds" in plan.message
    qp = optimizer.solve(problem, "qp")
    assert qp.status.value == "optimal" and qp.report.passed
    assert qp.objective.value == pytest.approx(551507, rel=1e-3)  # N^2 s
    # it switches 0.14 m past the recursion's first plan's takeoff (s = 0.2977)
    assert qp.transitions[0].s == pytest.approx(0.4378, abs=2e-3)
