"""Phase curves that cross next to a polyline corner (docs/physics.md §5, §10.3): the crossing
is found on either side of the corner's velocity jump, never inside it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import optimizer
from optimizer.recursion.assembly import CORNER_NUDGE
from optimizer.recursion.transitions import exact_crossings
from problems import load_problem

DATA = Path(__file__).parent / "data"


def test_two_curves_jumping_at_one_corner_a_nudge_apart_do_not_cross_inside_the_jump():
    # Both curves lose 2.5 % of their speed at the corner c (the same rule, the same ratio), a
    # forward one from c to c + nudge, a backward one from c - nudge to c, as the recursion
    # stores them. Before the jump b is 0.016 above a, less than b's 0.030 jump: a crossing
    # taken inside the jump would lie at c. The lines cross only past the corner.
    c, ratio = 1.2, 0.975
    s_a = np.array([1.0, 1.1, c, c + CORNER_NUDGE, 1.3, 1.4])
    s_b = np.array([1.0, 1.1, c - CORNER_NUDGE, c, 1.3, 1.4])

    def line_a(s):
        return 1.184 + 0.2 * (s - c)  # 1.184 before the jump at c

    def line_b(s):
        return 1.200 - 0.1 * (s - c)  # 1.200 before it

    v_a = np.where(s_a <= c, line_a(s_a), ratio * line_a(s_a))
    v_b = np.where(s_b < c, line_b(s_b), ratio * line_b(s_b))
    crossings, _, _ = exact_crossings(s_a, v_a, s_b, v_b)
    # past the corner both are the lines times the ratio: 1.184 + 0.2 d = 1.2 - 0.1 d
    d = (1.200 - 1.184) / 0.3
    assert len(crossings) == 1
    assert abs(crossings[0][0] - (c + d)) < 1e-12
    assert abs(crossings[0][1] - ratio * line_a(c + d)) < 1e-12


def test_a_walk_whose_curves_cross_just_past_a_corner_passes_its_check():
    problem = load_problem(DATA / "corner_switch.toml")
    plan = optimizer.solve(problem, "recursion")
    qp = optimizer.solve(problem, "qp")
    assert plan.status.value == "feasible", plan.message
    assert plan.report.passed
    corner = problem.path.corners()[0].s
    # the crossing 2.8 mm past the corner, where the cone program puts the switch too
    assert 2.5e-3 < plan.transitions[0].s - corner < 3.0e-3
    assert abs(plan.transitions[0].s - qp.transitions[0].s) < 5e-4
    # x-dot is kept across the switch: the samples either side of it agree to the step's change
    k = int(np.searchsorted(plan.samples.t, plan.phases[1].t0))
    assert abs(plan.samples.xd[k] - plan.samples.xd[k - 1]) < 5e-3
