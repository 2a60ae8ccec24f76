"""The tension-rate penalty of a prescribed motion: what the qp reports is what it minimises.

docs/physics.md §9: ``tension_rate_weight`` w adds w (M g)^2 int (df_t/dt)^2 dt. The tension QP
(optimizer/fixed_geometry/motion.py) minimises that, and the NLP minimises and reports it; the
qp reported w int (df_t/dt)^2 dt, without (M g)^2, so on a swing whose tension must vary the two
solvers' objectives differed by a factor of a thousand for one and the same profile
(bench_swing_variants.py --family swing --seed 3, variant 4).
"""

from __future__ import annotations

import numpy as np
import pytest

import optimizer
from problems import load_problem

# bench_swing_variants.py --family swing --seed 3, variant 4 (rounded): a fast swing with a
# slippery rung, where the least tension rises and falls by 11 N within each swing
VARIANT = {
    "body.mass": 74.29,
    "contacts.board.normal_angle_deg": 37.76,
    "contacts.board.mu": 0.745,
    "contacts.rung2.mu": 0.451,
    "contacts.rung2.position": [0.885, 0.289],
    "motion.amplitude": 0.0976,
    "motion.period": 1.205,
    "limits.tension": [209.5, 792.0],
    "objective.tension_rate_weight": 0.871,
}


def _objective_from_samples(sol, problem) -> tuple[float, float]:
    """[N^2 s] int f_t^2 dt (trapezoid) and w (M g)^2 int (df_t/dt)^2 dt, from the samples."""
    t, ft = np.asarray(sol.samples.t), np.asarray(sol.samples.tension)
    dt = np.diff(t)
    ok = dt > 0
    weight = problem.body.mass * problem.body.gravity
    tension = float(np.sum(0.5 * (ft[1:] ** 2 + ft[:-1] ** 2) * dt))
    rate = problem.objective.tension_rate_weight * weight**2 * float(np.sum(np.diff(ft)[ok] ** 2 / dt[ok]))
    return tension, rate


@pytest.mark.parametrize("solver", ["qp", "nlp"])
def test_reported_objective_is_tension_plus_weighted_rate(solver):
    problem = load_problem("swing").with_overrides(VARIANT)
    sol = optimizer.solve(problem, solver)
    assert sol.status.value == "optimal" and sol.report.passed, sol.message
    tension, rate = _objective_from_samples(sol, problem)
    # the profile must vary here, or the test could not tell the two readings apart
    assert rate > 100.0 * tension
    assert sol.objective.value == pytest.approx(tension + rate, rel=1e-6)


def test_qp_and_nlp_agree_on_the_rate_weighted_swing():
    problem = load_problem("swing").with_overrides(VARIANT)
    qp, nlp = optimizer.solve(problem, "qp"), optimizer.solve(problem, "nlp")
    # the same profile and objective, up to the grids: the rate integral of 401 samples against
    # that of 200 nodes differs by 0.4 % here (the qp reported a thousandth of the NLP's)
    assert qp.objective.value == pytest.approx(nlp.objective.value, rel=1e-2)


# bench_swing_variants.py --family swing --seed 3, variant 1 (rounded): the rate weight holds
# the tension constant, so the best profile is the least constant tension that every sample
# allows, the largest lower end of the samples' intervals
STIFF = {
    "body.mass": 81.34,
    "contacts.board.normal_angle_deg": 27.92,
    "contacts.board.mu": 0.614,
    "contacts.rung2.mu": 0.769,
    "contacts.rung2.position": [0.8956, 0.2784],
    "motion.amplitude": 0.1178,
    "motion.period": 1.975,
    "limits.tension": [87.8, 501.5],
    "objective.tension_rate_weight": 0.973,
}


def test_qp_finds_the_least_constant_tension_under_a_stiff_rate_weight():
    problem = load_problem("swing").with_overrides(STIFF)
    qp = optimizer.solve(problem, "qp")
    assert qp.status.value == "optimal" and qp.report.passed, qp.message
    lower = np.array([np.nan if v is None else v for v in qp.tension_interval["lo"]], float)
    least = float(np.nanmax(lower))  # 445.1 N; the qp answered 462.9 N before the lifted QP
    tension = np.asarray(qp.samples.tension)
    assert np.all(tension >= lower - 1e-6)
    assert float(np.max(tension)) == pytest.approx(least, abs=0.05)
    nlp = optimizer.solve(problem, "nlp")  # IPOPT on the same objective, another method
    assert qp.objective.value == pytest.approx(nlp.objective.value, rel=1e-4)
