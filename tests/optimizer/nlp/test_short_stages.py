"""Stages of the NLP shorter than its usual duration floor (docs/physics.md §9): an apex a few
micrometres from a spline's knot, a switch a fraction of a millimetre from one. The arc_line
walk's apex speeds fix both phase curves, so the switch is where they cross and the motion is
the one the cone program finds (benchmarks/bench_families.py --family arc_line --seed 11,
variants 5 and 9, were answered "infeasible" by the NLP alone)."""

from __future__ import annotations

import copy
import math

import pytest

import optimizer
from optimizer.nlp.options import DURATION_MIN, SDOT_MAX
from optimizer.nlp.problem import NlpOptions, build_nlp
from problems import load_problem, problem_from_dict


def arc_line_with_knot(index: int, x: float):
    """The shipped arc_line with its spline point ``index`` moved along the arc to ``x``."""
    raw = copy.deepcopy(load_problem("arc_line").raw)
    raw["path"]["points"][index] = [x, math.sqrt(0.98 ** 2 - x ** 2)]
    return problem_from_dict(raw)


def test_an_apex_micrometres_before_a_knot_gets_a_stage_as_short_as_its_length():
    # the apex over the first foot is x = 0; the knot 14 um after it (at 0.63 m/s, 2e-5 s)
    problem = arc_line_with_knot(3, 1.4e-5)
    built = build_nlp(problem, NlpOptions.from_problem(problem))
    stages = built.layout.stages
    j = next(i for i, st in enumerate(stages) if st.end_cut is not None and st.end_cut.kind == "apex")
    apex, knot = stages[j].end_cut.s, stages[j + 1].end_cut.s
    assert stages[j + 1].end_cut.kind == "break" and 1.3e-5 < knot - apex < 1.5e-5
    # the floor is what sdot <= SDOT_MAX implies anyway, far below the 2e-5 s the stage needs
    assert stages[j + 1].least_duration == pytest.approx((knot - apex) / SDOT_MAX)
    assert stages[j].least_duration == DURATION_MIN
    nlp, qp = optimizer.solve(problem, "nlp"), optimizer.solve(problem, "qp")
    assert nlp.status.value == "optimal", nlp.message
    assert nlp.report.passed
    assert abs(nlp.objective.value / qp.objective.value - 1) < 2e-4
    assert abs(nlp.metrics.duration_s - qp.metrics.duration_s) < 2e-3


@pytest.mark.parametrize("x", [0.184, 0.185])  # the switch 0.77 mm after the knot, 0.24 mm before it
def test_a_switch_a_fraction_of_a_millimetre_from_a_knot_is_where_the_curves_cross(x):
    problem = arc_line_with_knot(5, x)
    nlp, qp = optimizer.solve(problem, "nlp"), optimizer.solve(problem, "qp")
    knot = problem.path.knots[5]
    assert 2e-4 < abs(qp.transitions[0].s - knot) < 1e-3
    assert nlp.status.value == "optimal", nlp.message
    assert nlp.report.passed
    assert abs(nlp.transitions[0].s - qp.transitions[0].s) < 3e-4
    assert abs(nlp.objective.value / qp.objective.value - 1) < 2e-4
