"""The cone programs of a fixed geometry: exact effort [N^2 s] and time [s] (optimizer/fixed_geometry/convex.py)."""

import numpy as np
import pytest

from optimizer.fixed_geometry.convex import ConvexProgram, phase_durations, speed_caps, structure_of
from optimizer.fixed_geometry.programs import build_grid, solve_fixed_geometry, solve_on_grid
from optimizer.solution import Status
from problems import load_problem

PINNED = {"search.switch_points": False, "phases[0].s_end": 0.33, "phases[1].s_end": 0.42,
          "search.contacts": {}, "phases[1].min_duration": 0.0}


@pytest.fixture(scope="module")
def pinned():
    """The leap with its switch points pinned at 0.33 and 0.42 m, the board fixed, no floor."""
    return load_problem("leap").with_overrides(PINNED)


def time_effort(sol):
    f2 = sum(np.sum(f**2, axis=1) for f in sol.samples.forces.values())
    return float(np.sum(0.5 * (f2[1:] + f2[:-1]) * np.diff(sol.samples.t)))


def test_effort_is_the_integral_over_time_and_second_order(pinned):
    values = []
    for n in (40, 80, 160):
        sol = solve_on_grid(build_grid(pinned, 3 * n), "effort", with_band=False)
        assert sol.status == Status.OPTIMAL, sol.message
        assert sol.check().passed
        assert sol.objective.unit == "N^2 s"
        # the value is the trapezoid in time of the returned samples, and the program's own value
        assert sol.objective.value == pytest.approx(time_effort(sol), rel=1e-9)
        assert sol.objective.value == pytest.approx(sol.solve.detail("program_value"), rel=1e-4)
        values.append(sol.objective.value)
    # halving the spacing shrinks the error about four times (trapezoidal dynamics)
    ratio = (values[1] - values[0]) / (values[2] - values[1])
    assert 2.5 < ratio < 6.0, values


def test_convex_effort_agrees_with_the_nlp_on_pinned_switches(pinned):
    from optimizer.nlp.problem import NlpOptions, solve_problem

    nlp = solve_problem(pinned, NlpOptions.from_problem(pinned, nodes_per_phase=60))
    cone = solve_on_grid(build_grid(pinned, 3 * 60), "effort", with_band=False)
    assert nlp.status == Status.OPTIMAL and cone.status == Status.OPTIMAL, (nlp.message, cone.message)
    assert cone.objective.value == pytest.approx(nlp.objective.value, rel=5e-3)
    assert cone.metrics.duration_s == pytest.approx(nlp.metrics.duration_s, rel=5e-3)


def test_least_time_is_no_longer_than_least_effort_and_data_updates_match(pinned):
    grid = build_grid(pinned, 150)
    fastest = ConvexProgram(grid, "time").solve()
    effort = ConvexProgram(grid, "effort").solve()
    assert fastest.status == effort.status == Status.OPTIMAL
    assert fastest.value == pytest.approx(fastest.duration, rel=1e-4)
    assert fastest.value < effort.duration
    # a data update of the same structure gives what a fresh setup gives
    other = build_grid(pinned, switch_s=None, phase_points=[50, 50, 50])
    moved = build_grid(pinned.with_overrides({"phases[0].s_end": 0.3302}), phase_points=[50, 50, 50])
    assert structure_of(other) == structure_of(moved)
    prog = ConvexProgram(other)
    prog.solve()
    solver = prog._solver
    again = prog.update(moved)
    assert prog._solver is solver  # the same pattern: a data update of the same solver
    fresh = ConvexProgram(moved).solve()
    assert again.status == fresh.status == Status.OPTIMAL
    assert again.value == pytest.approx(fresh.value, rel=1e-6)  # both solved to a gap of 1e-9 W^2 s


def phase_time(sol, k):
    t = sol.samples.t[sol.samples.phase == k]
    return t[-1] - t[0]


def test_floors_are_met_exactly_on_one_contact_and_by_restriction_on_two(pinned):
    free = solve_on_grid(build_grid(pinned, 240), "effort", with_band=False)
    assert phase_time(free, 1) < 0.15  # without a floor the flight lasts 0.145 s
    # one contact: the floor is a bound on the entry speed, exact
    grid = build_grid(pinned.with_overrides({"phases[1].min_duration": 0.15}), 240)
    sol = solve_on_grid(grid, "effort", with_band=False)
    assert sol.status == Status.OPTIMAL, sol.message
    assert sol.solve.detail("min_duration")["restriction"] == "exact"
    assert 0.15 <= phase_time(sol, 1) < 0.15 * (1 + 1e-4)  # met, and tight
    assert free.objective.value < sol.objective.value < 1.02 * free.objective.value
    # the tangent-plane restriction of the same floor is no better than the exact bound
    b_free = np.hypot(free.samples.xd, free.samples.zd) ** 2  # |p'| = 1 on the rounded path
    res = ConvexProgram(build_grid(pinned, 240), "effort", {"flight": 0.15}, reference_b=b_free).solve()
    assert res.status == Status.OPTIMAL
    assert res.value >= sol.solve.detail("program_value") * (1 - 1e-6)
    # two contacts: a floor 20 % above the free takeoff, by the tangent plane (or the speed cap)
    floor = 1.2 * phase_time(free, 0)
    grid = build_grid(pinned.with_overrides({"phases[0].min_duration": floor}), 240)
    slow = solve_on_grid(grid, "effort", with_band=False)
    assert slow.status == Status.OPTIMAL, slow.message
    assert slow.solve.detail("min_duration")["restriction"] in ("tangent", "cap")
    assert floor * (1 - 1e-6) <= phase_time(slow, 0) < 1.05 * floor
    cap = speed_caps(grid, {"takeoff": floor})
    assert np.all(np.isfinite(cap[grid.slices[0]])) and np.all(np.isinf(cap[grid.slices[1]]))
    capped = ConvexProgram(grid, "effort", {"takeoff": floor}).solve()
    assert capped.status == Status.OPTIMAL
    assert phase_durations(grid, capped.x[grid.n:2 * grid.n])[0] >= floor * (1 - 1e-6)


def test_qp_effort_of_a_fixed_leap_is_a_physical_duration(pinned):
    sol = solve_fixed_geometry(pinned, "effort", grid_points=300, with_band=False)
    assert sol.status == Status.OPTIMAL, sol.message
    assert 0.5 < sol.metrics.duration_s < 2.0
    path = solve_fixed_geometry(pinned, "path_effort", grid_points=1500, with_band=False)
    assert path.metrics.duration_s > 10 * sol.metrics.duration_s  # the integral over s creeps


@pytest.mark.parametrize("objective", ["effort", "time"])
def test_the_reduced_program_answers_every_row_it_leaves_out(pinned, objective):
    """The program substitutes u on one contact, leaves out the unilateral rows the friction
    rows imply and writes b >= b_lo as y >= sqrt(b_lo): its answer must still hold every
    force row (the unilateral ones included), the trapezoidal dynamics and the speed floor,
    and its value must be the effort (or duration) of that motion with y = sqrt(b)."""
    grid = build_grid(pinned, 150)
    res = ConvexProgram(grid, objective).solve()
    assert res.status == Status.OPTIMAL
    n = grid.n
    u, b = res.x[:n], res.x[n:2 * n]
    t_index, _ = grid.tension_columns()
    weight = pinned.body.mass * pinned.body.gravity
    tau = np.where(t_index >= 0, res.x[np.maximum(t_index, 0)], 0.0)
    assert np.all(b >= grid.b_lo * (1 - 1e-9) - 1e-12)  # 0 at the ends: an equality, to its rounding
    np.testing.assert_allclose(b[1:], grid.ratio * b[:-1] + grid.delta * (u[:-1] + u[1:]), rtol=0, atol=1e-9)
    f2 = np.zeros(n)
    for rows, sl in zip(grid.rows, grid.slices, strict=True):
        m = grid.moment[sl]
        margins = rows.margins(u[sl], b[sl], tau[sl] * weight, m)
        assert margins.min() > -1e-6 * weight, rows.names[int(np.argmin(margins.min(axis=0)))]
        assert any(name.endswith(":unilateral") for name in rows.names)
        f2[sl] = sum(np.sum(f**2, axis=1) for f in rows.forces(u[sl], b[sl], tau[sl] * weight, m).values())
    moving = grid.delta > 0
    r = np.sqrt(np.maximum(b, 0.0))
    w = (r[:-1] + r[1:])[moving]
    d = grid.delta[moving]
    if objective == "effort":
        value = float(np.sum(d * (f2[:-1][moving] + f2[1:][moving]) / w))
    else:
        value = float(np.sum(2.0 * d / w))
    assert res.value == pytest.approx(value, rel=1e-8), (res.value - value) / value


def test_the_one_motion_fixed_speeds_allow_is_the_answer_where_it_lasts_its_floors():
    """arc_line's apex speeds leave one motion (0.6705 s and 0.8527 s a phase): with floors it
    lasts (bench_features.py --features mindur, seed 11: 0.294 and 0.301 s) qp read "failed:
    clarabel-socp stopped with status PrimalInfeasible, yet an elastic LP holds every row", and
    with a floor it cannot last the same "failed"; the first is that motion, the second infeasible."""
    import optimizer

    walk = load_problem("arc_line")
    free = optimizer.solve(walk, "qp")
    assert free.status == Status.OPTIMAL
    kept = optimizer.solve(walk.with_overrides({"phases[0].min_duration": 0.294,
                                                "phases[1].min_duration": 0.301}), "qp")
    assert kept.status == Status.OPTIMAL and kept.check().passed
    assert kept.objective.value == pytest.approx(free.objective.value, rel=1e-5)
    assert kept.metrics.duration_s == pytest.approx(free.metrics.duration_s, rel=1e-5)
    short = optimizer.solve(walk.with_overrides({"phases[1].min_duration": 1.2}), "qp")
    assert short.status == Status.INFEASIBLE
    assert short.message.startswith("infeasible: the only motion the fixed speeds allow holds every row but lasts "
                                    "line_step 0.8527 s, under its min_duration 1.2 s; at the recursion baseline's")
