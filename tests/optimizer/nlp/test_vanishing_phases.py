"""An optimum that all but removes a phase says so (a leap without its flight)."""

from __future__ import annotations

import pytest

import optimizer
import problems
from optimizer.nlp.problem import SHORT_PHASE


def _solve(problem):
    return optimizer.solve(problem, "nlp", optimizer.NlpOptions.from_problem(problem, nodes_per_phase=40,
                                                                             search=False))


@pytest.mark.slow
def test_a_flight_least_effort_shrinks_to_nothing_is_named_with_its_floor():
    leap = problems.load("leap")
    free = leap.with_overrides({"phases[1].min_duration": None})
    sol = _solve(free)
    assert sol.found, sol.message
    flight = next(p for p in sol.phases if p.name == "flight")
    lasts = flight.t1 - flight.t0
    assert lasts < SHORT_PHASE  # two contacts share the load better than one: the flight all but goes
    assert f"phase flight lasts {1e3 * lasts:.3g} ms" in sol.message
    assert "min_duration [s] sets a floor" in sol.message
    kept = _solve(leap)  # the shipped leap's flight lasts at least its 0.15 s floor: no note
    assert kept.found and "lasts" not in kept.message
    flight = next(p for p in kept.phases if p.name == "flight")
    assert flight.t1 - flight.t0 >= 0.15 - 1e-6
