"""The recursion's "infeasible" is a verdict on the apex speeds and contact positions the file
gives, which it keeps; where the problem frees them for the other solvers its message says so
(a user should not read it as "the motion is impossible")."""

from __future__ import annotations

import optimizer
from problems import load_problem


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
