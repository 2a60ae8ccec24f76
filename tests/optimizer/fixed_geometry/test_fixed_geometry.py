"""The fixed-geometry LP/QP (docs/physics.md §8): answers rechecked, statuses, errors, cross-checks."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
from builders import wedge_dict

from models.errors import CornerRuleError, SolverError
from optimizer.fixed_geometry.band import band_on_grid
from optimizer.fixed_geometry.motion import sample_motion
from optimizer.fixed_geometry.programs import build_grid, max_margin, solve_fixed_geometry
from optimizer.solution import Status
from problems import load_problem, problem_from_dict

SWITCH = [0.34, 0.42]

WEDGE = wedge_dict(start={"s": 0.2, "speed": 0.0}, end={"s": 0.4})


@pytest.fixture(scope="module")
def leap():
    return load_problem("leap")


@pytest.fixture(scope="module")
def wedge():
    return problem_from_dict(WEDGE, pathlib.Path("wedge.toml"))


@pytest.fixture(scope="module")
def leap_feasible(leap):
    return solve_fixed_geometry(leap, "feasibility", switch_s=SWITCH)


def test_feasible_answer_is_rechecked_and_complete(leap, leap_feasible):
    sol = leap_feasible
    assert sol.status == Status.FEASIBLE, sol.message
    assert sol.solver == "qp"
    report = sol.check()
    assert report.passed
    assert report.residuals["cone"] < 1e-6 * 70 * 9.81
    smp = sol.samples
    assert smp.s[0] == 0.0 and smp.s[-1] == pytest.approx(leap.path.s_max)
    assert np.hypot(smp.xd[0], smp.zd[0]) == 0.0 and np.hypot(smp.xd[-1], smp.zd[-1]) == pytest.approx(0.0)
    assert [tr.s for tr in sol.transitions] == pytest.approx(SWITCH)
    assert [p.name for p in sol.phases] == ["takeoff", "flight", "landing"]
    assert sol.phases[0].t1 == sol.phases[1].t0 > 0
    # every two-contact sample's tension lies in its closed-form interval
    ti = sol.tension_interval
    for k, (t, lo, hi) in enumerate(zip(smp.tension, ti["lo"], ti["hi"], strict=True)):
        if np.isnan(t):
            assert lo is None
            continue
        assert lo - 1e-6 <= t <= hi + 1e-6, k
    assert len(sol.band["s"]) == len(smp.s)
    assert sol.metrics.duration_s == pytest.approx(smp.t[-1])
    # the JSON round trip keeps the answer (a warm start for the NLP reads it back)
    again = type(sol).from_dict(sol.to_dict())
    assert again.samples == sol.samples and again.status == sol.status


@pytest.mark.slow
def test_path_effort_value_is_the_sum_along_s(leap):
    sol = solve_fixed_geometry(leap, "path_effort", switch_s=SWITCH)
    assert sol.status == Status.OPTIMAL, sol.message
    smp = sol.samples
    total = 0.0
    for k in range(3):
        m = smp.phase == k
        f2 = sum(np.sum(f[m] ** 2, axis=1) for f in smp.forces.values())
        total += float(np.sum(0.5 * (f2[1:] + f2[:-1]) * np.diff(smp.s[m])))
    assert sol.objective.value == pytest.approx(total, rel=1e-9)
    feas = solve_fixed_geometry(leap, "feasibility", switch_s=SWITCH, with_band=False)
    f2 = sum(np.sum(f**2, axis=1) for f in feas.samples.forces.values())
    other = sum(float(np.sum(0.5 * (f2[m][1:] + f2[m][:-1]) * np.diff(feas.samples.s[m])))
                for m in (feas.samples.phase == k for k in range(3)))
    assert sol.objective.value <= other * (1 + 1e-9)


@pytest.mark.slow
def test_max_speed_converges_at_first_order(leap):
    free = leap.with_overrides({"end": {}})
    speeds = []
    for n in (750, 1500, 3000):
        sol = solve_fixed_geometry(free, "max_speed", grid_points=n, switch_s=SWITCH, with_band=False)
        speeds.append(sol.objective.value)
    d1, d2 = speeds[1] - speeds[0], speeds[2] - speeds[1]
    assert d1 > 0 and d2 > 0
    assert d1 / d2 == pytest.approx(2.0, rel=0.15)
    assert sol.status == Status.OPTIMAL
    assert abs(speeds[-1] - 1.3) < 0.01


@pytest.mark.slow
def test_lp_and_nlp_agree_on_feasibility_and_largest_final_speed(leap):
    """docs/physics.md §8: the layers' efforts differ; feasibility and the largest final speed must agree."""
    nlp = pytest.importorskip("optimizer.nlp.problem")
    fixed = leap.with_overrides({"search.switch_points": False, "search.contacts": {},
                                 "phases[0].s_end": SWITCH[0], "phases[1].s_end": SWITCH[1]})
    lp = solve_fixed_geometry(fixed.with_overrides({"end": {}}), "max_speed")
    assert lp.status == Status.OPTIMAL
    v_max = lp.objective.value
    below = fixed.with_overrides({"end": {"speed": round(0.97 * v_max, 4)}})
    above = fixed.with_overrides({"end": {"speed": round(1.06 * v_max, 4)}})
    assert solve_fixed_geometry(below, "feasibility").status == Status.FEASIBLE
    assert solve_fixed_geometry(above, "feasibility").status == Status.INFEASIBLE
    assert nlp.solve_problem(below).status in (Status.OPTIMAL, Status.FEASIBLE)
    # IPOPT may prove the infeasibility or run out of its budget: either way, not an answer
    budget = nlp.NlpOptions(max_iterations=300, max_wall_time=10.0)
    assert nlp.solve_problem(above, budget).status not in (Status.OPTIMAL, Status.FEASIBLE)


@pytest.mark.slow
def test_infeasible_answer_names_constraint_contact_and_sample(leap):
    slippery = leap.with_overrides({"contacts.rung2.mu": 0.2})
    sol = solve_fixed_geometry(slippery, "feasibility", switch_s=SWITCH)
    assert sol.status == Status.INFEASIBLE
    assert "of rung2 at sample" in sol.message and "short by" in sol.message
    assert "phase takeoff" in sol.message
    # the same, typed: the row, contact, sample and phase that broke, and by how much [N]
    failure = sol.failure
    assert failure.constraint in ("friction+", "friction-") and failure.contact == "rung2"
    assert failure.phase == "takeoff" and f"sample {failure.sample} " in sol.message
    assert failure.value > 1e-6 * slippery.body.mass * slippery.body.gravity
    report = sol.check()
    assert report.passed  # cones are not counted on an infeasible answer; the rest holds
    assert report.violation("cone") is not None and report.violation("cone").contact == "rung2"
    assert all(v is None for v in sol.band["speed_hi"])


def test_reach_limit_makes_it_infeasible(leap):
    short_legs = leap.with_overrides({"contacts.board.max_reach": 0.95})
    sol = solve_fixed_geometry(short_legs, "feasibility", grid_points=600, switch_s=SWITCH)
    assert sol.status == Status.INFEASIBLE
    assert "reach of board" in sol.message and "max_reach 0.95 m" in sol.message
    assert (sol.failure.constraint, sol.failure.contact) == ("reach", "board") and sol.failure.value > 1e-6


def test_bad_requests(leap, wedge):
    with pytest.raises(SolverError, match="needs fixed switch points"):
        solve_fixed_geometry(leap)
    with pytest.raises(SolverError, match="unknown objective 'fastest'"):
        solve_fixed_geometry(leap, "fastest", switch_s=SWITCH)
    with pytest.raises(SolverError, match="fixes it"):
        solve_fixed_geometry(leap, "max_speed", switch_s=SWITCH)
    # the command line offers --objective tension (a prescribed motion's program): on a free
    # motion it is refused as such, not as an unknown objective
    with pytest.raises(SolverError, match=r"objective 'tension' needs a prescribed motion \(\[motion\]\); "
                                          r"problem leap plans its own, which takes feasibility, max_speed"):
        solve_fixed_geometry(leap, "tension", switch_s=SWITCH)
    with pytest.raises(SolverError, match="needs 2 values"):
        solve_fixed_geometry(leap, switch_s=[0.3])
    with pytest.raises(SolverError, match="strictly between"):
        solve_fixed_geometry(leap, switch_s=[0.4, 0.3])
    with pytest.raises(SolverError, match="unknown backend 'cplex'"):
        solve_fixed_geometry(wedge, backend="cplex")
    with pytest.raises(SolverError, match="at least 3"):
        solve_fixed_geometry(wedge, grid_points=2)
    timed = wedge.with_overrides({"moment": {"kind": "table", "over": "t", "at": [0.0, 5.0], "value": [0.0, 1.0]}})
    with pytest.raises(SolverError, match="moment given over s only"):
        solve_fixed_geometry(timed)


def test_one_phase_wedge_every_objective(wedge):
    feas = solve_fixed_geometry(wedge, "feasibility", grid_points=1000)
    fast = solve_fixed_geometry(wedge, "max_speed", grid_points=1000)
    effort = solve_fixed_geometry(wedge, "effort", grid_points=1000)
    for sol in (feas, fast, effort):
        assert sol.is_feasible_status, sol.message
        assert sol.check().passed
    top = band_on_grid(build_grid(wedge, 1000)).speed_hi[-1]
    assert fast.objective.value == pytest.approx(top, rel=1e-6)
    assert np.hypot(feas.samples.xd[-1], feas.samples.zd[-1]) <= top + 1e-6


@pytest.mark.slow
def test_osqp_backend_is_rechecked(wedge):
    sol = solve_fixed_geometry(wedge, "path_effort", grid_points=300, backend="osqp")
    ref = solve_fixed_geometry(wedge, "path_effort", grid_points=300, backend="clarabel")
    assert sol.solve.backend == "osqp"
    # whatever OSQP reports, a found answer passed the check or was downgraded to failed
    assert sol.status in (Status.OPTIMAL, Status.FAILED, Status.MAX_ITERATIONS)
    if sol.status == Status.OPTIMAL:
        assert sol.check().passed
    elif sol.status == Status.FAILED:
        assert "fails its residual check" in sol.message
    if sol.objective is not None:
        assert sol.objective.value == pytest.approx(ref.objective.value, rel=1e-3)


def test_corner_rule_on_a_polyline():
    """A sharp corner crossed with keep_xdot: two samples share its instant, x_dot is kept."""
    d = dict(WEDGE)
    d["path"] = {"kind": "polyline", "points": [[0.36, 1.06], [0.46, 1.045], [0.56, 1.07]],
                 "corner_rule": "keep_xdot"}
    d["start"] = {"s": 0.0, "speed": 0.0}
    d.pop("end")
    problem = problem_from_dict(d)
    sol = solve_fixed_geometry(problem, "feasibility", grid_points=1000)
    assert sol.status == Status.FEASIBLE, sol.message
    assert sol.check().passed
    (imp,) = sol.corner_impulses
    smp = sol.samples
    j = int(np.flatnonzero(np.isclose(smp.s, imp.s))[0])
    assert smp.t[j] == smp.t[j + 1]
    assert smp.xd[j] == pytest.approx(smp.xd[j + 1], rel=1e-9)
    assert smp.zd[j] != pytest.approx(smp.zd[j + 1], rel=1e-3)
    pts = np.array(d["path"]["points"])
    t_in, t_out = (np.diff(pts, axis=0).T / np.linalg.norm(np.diff(pts, axis=0), axis=1)).T
    assert imp.speed_after / imp.speed_before == pytest.approx(t_in[0] / t_out[0], rel=1e-9)
    assert imp.impulse[1] == pytest.approx(70.0 * (smp.zd[j + 1] - smp.zd[j]))
    d["path"]["corner_rule"] = "leg_impulse"
    with pytest.raises(CornerRuleError, match=r"leg_impulse at vertex 1 .* needs one active contact, got 2"):
        build_grid(problem_from_dict(d), 100)


def test_max_margin_with_a_held_tension(leap):
    free_margin, _, status = max_margin(leap, None, 600, SWITCH)
    assert status == Status.OPTIMAL and free_margin > 0
    held, binding, status = max_margin(leap, 500.0, 600, SWITCH)
    assert status == Status.OPTIMAL and 0 <= held <= free_margin + 1e-6
    low, binding, status = max_margin(leap, 0.0, 600, SWITCH)
    assert status == Status.INFEASIBLE and low < 0 and ":" in binding
    # beyond the strength limit the limit itself is the binding row
    over, binding, status = max_margin(leap, 1600.0, 600, SWITCH)
    assert over <= -100.0 + 1e-6 and status == Status.INFEASIBLE


SWING = {**{k: v for k, v in WEDGE.items() if k not in ("start", "end")},
         "name": "swing_test", "phases": [{"name": "swing", "contacts": ["board", "rung"]}],
         "motion": {"kind": "oscillation", "center_s": 0.29, "amplitude": 0.1, "period": 1.6, "cycles": 2}}


def test_prescribed_motion_tension_profiles():
    problem = problem_from_dict(SWING)
    feas = solve_fixed_geometry(problem, "feasibility", grid_points=201)
    assert feas.status == Status.FEASIBLE, feas.message
    assert feas.check().passed
    ms = sample_motion(problem, 201)
    np.testing.assert_allclose(feas.samples.t, ms.t)
    lo = np.array(feas.tension_interval["lo"], float)
    hi = np.array(feas.tension_interval["hi"], float)
    assert np.all(feas.samples.tension >= lo - 1e-6) and np.all(feas.samples.tension <= hi + 1e-6)
    rough = solve_fixed_geometry(problem, "effort", grid_points=201)
    smooth = solve_fixed_geometry(problem.with_overrides({"objective.tension_rate_weight": 1.0}), "effort",
                                  grid_points=201)
    for sol in (rough, smooth):
        assert sol.status == Status.OPTIMAL, sol.message
        assert sol.check().passed
        assert np.all(sol.samples.tension >= lo - 1e-6) and np.all(sol.samples.tension <= hi + 1e-6)
    variation = lambda s: float(np.sum(np.abs(np.diff(s.samples.tension))))  # noqa: E731
    assert variation(smooth) < 0.5 * variation(rough)
    # the QP beats the middle of the intervals on its own objective
    f2 = sum(np.sum(f**2, axis=1) for f in feas.samples.forces.values())
    mid_effort = float(np.sum(0.5 * (f2[1:] + f2[:-1]) * np.diff(feas.samples.t)))
    assert rough.objective.value < mid_effort
    least = solve_fixed_geometry(problem, "tension", grid_points=201)
    assert least.status == Status.OPTIMAL and least.check().passed
    # least tension effort: the tension sits on the lower end of its interval wherever that is > 0
    np.testing.assert_allclose(least.samples.tension, np.maximum(lo, np.minimum(0.0, hi)), atol=1e-3)
    with pytest.raises(SolverError, match="max_speed needs a free motion"):
        solve_fixed_geometry(problem, "max_speed")


def test_prescribed_motion_without_a_tension():
    problem = problem_from_dict({**SWING, "motion": {**SWING["motion"], "amplitude": 0.2}})
    sol = solve_fixed_geometry(problem, "feasibility", grid_points=201)
    assert sol.status == Status.INFEASIBLE
    assert sol.message.startswith("infeasible: no tension works at t = ")
    assert "needs at least" in sol.message and "allows at most" in sol.message
    assert math.isfinite(sol.samples.tension[0])


def test_one_contact_speeds_that_cannot_all_be_met():
    """An inverted pendulum's speed follows from its start (docs/physics.md §4): fixing the end too
    over-determines it, and the answer says which speeds are fixed."""
    d = {
        "name": "pendulum", "description": "one foot, level CoM path", "body": {"mass": 70.0},
        "path": {"kind": "polyline", "points": [[-0.3, 1.0], [0.3, 1.0]], "corner_rule": "keep_xdot"},
        "contacts": {"foot": {"position": [0.0, 0.0], "normal": [0.0, 1.0], "mu": 1.0}},
        "phases": [{"name": "stance", "contacts": ["foot"]}],
        "start": {"s": 0.0, "speed": 1.2},
        "end": {"speed": 0.5},
    }
    sol = solve_fixed_geometry(problem_from_dict(d), grid_points=200)
    assert sol.status == Status.INFEASIBLE
    assert "the start (s = 0 m, 1.2 m/s), the end (s = 0.6 m, 0.5 m/s) cannot all be met" in sol.message
    assert sol.message.endswith("without them a motion exists")
    d["end"] = {}
    free = solve_fixed_geometry(problem_from_dict(d))
    assert free.status == Status.FEASIBLE
    # orbital energy: the end speed equals the start speed on this symmetric path, to first order
    assert np.hypot(free.samples.xd[-1], free.samples.zd[-1]) == pytest.approx(1.2, rel=0.01)


# --------------------------------------------------------------------------- fixed apex speeds


def _fixed_apex(name: str):
    """A shipped walk with its apex speeds fixed (the ``[search] apex_speed`` bounds removed)."""
    problem = load_problem(name)
    raw = {k: v for k, v in problem.raw.items()}
    raw["search"] = {k: v for k, v in raw.get("search", {}).items() if k != "apex_speed"}
    return problem_from_dict(raw, problem.source)


@pytest.mark.parametrize("name", ["arc_line", "brachiation"])
@pytest.mark.slow
def test_fixed_apex_walk_agrees_with_the_converged_recursion(name):
    """Two one-contact phases with fixed apex speeds fix both phase curves: the switch lies where
    they cross. The qp settles the baseline's estimate onto its own (fourth-order) curves, and its
    transition agrees with the recursion's, whose first-order error shrinks tenfold with epsilon."""
    from optimizer.fixed_geometry.programs import BASELINE_SWITCH_WINDOW
    from optimizer.recursion.plan import plan

    problem = _fixed_apex(name) if name == "brachiation" else load_problem(name)
    coarse = plan(problem).solution
    switch = [tr.s for tr in coarse.transitions]
    sol = solve_fixed_geometry(problem, "feasibility", switch_s=switch, switch_window=BASELINE_SWITCH_WINDOW,
                               with_band=False)
    assert sol.status == Status.FEASIBLE, sol.message
    assert sol.check().passed
    # the apex nodes hold their speeds
    speed = np.hypot(sol.samples.xd, sol.samples.zd)
    for i, ph in enumerate(problem.phases):
        j = int(np.argmin(np.abs(sol.samples.s - problem.apex_s(i)) + 10.0 * (sol.samples.phase != i)))
        assert speed[j] == pytest.approx(ph.apex.speed, rel=2e-6)
    fine = plan(problem, epsilon=1e-4).solution
    for tq, tc, tf in zip(sol.transitions, coarse.transitions, fine.transitions, strict=True):
        err_coarse, err_fine = abs(tc.speed - tq.speed), abs(tf.speed - tq.speed)
        assert err_fine < 3e-4 * tq.speed
        assert 5.0 < err_coarse / err_fine < 20.0  # first order in epsilon, toward the qp's value
        assert tq.s == pytest.approx(tf.s, abs=5e-5)
    assert sol.metrics.duration_s == pytest.approx(fine.metrics.duration_s, rel=1e-3)


def test_fixed_apex_speeds_with_a_wrong_switch_are_infeasible_and_say_so():
    """Held exactly where given (no window), a switch 4 cm from the crossing cannot be met."""
    problem = load_problem("arc_line")
    sol = solve_fixed_geometry(problem, "feasibility", switch_s=[0.45], with_band=False)
    assert sol.status == Status.INFEASIBLE
    assert "the apex of arc_step (s = 0.3048 m, 0.6 m/s), the apex of line_step" in sol.message
    margin, binding, status = max_margin(problem, None, None, [0.45])
    assert status == Status.INFEASIBLE and math.isnan(margin)
    assert binding.startswith("the speeds fixed at the apex of arc_step") and "0.45 m" in binding


def test_one_contact_stage_maps_are_fourth_order():
    """The one-contact stages step the phase curve by Runge-Kutta: on a smooth path (an arc, a
    leg swinging about a foot off its centre) halving the spacing cuts the speed reached from a
    fixed apex about sixteenfold (forward Euler: twofold)."""
    from optimizer.fixed_geometry.grid import _step_curve

    d = {
        "name": "swing_leg", "description": "one foot below an arc", "body": {"mass": 70.0},
        "path": {"kind": "arc", "center": [0.0, 0.0], "radius": 1.0, "angles_deg": [115.0, 65.0]},
        "contacts": {"foot": {"position": [0.1, 0.0], "normal": [0.0, 1.0], "mu": 1.0}},
        "phases": [{"name": "stance", "contacts": ["foot"], "apex": {"x": -0.2, "speed": 0.5}}],
    }
    problem = problem_from_dict(d)

    def end_speed(points):
        grid = build_grid(problem, points)
        ((j0, speed),) = grid.apex_pins
        b = (speed / grid.speed_scale[j0]) ** 2
        for j in range(j0, grid.n - 1):
            b = _step_curve(grid, j, b, True)
        return math.sqrt(b) * grid.speed_scale[-1]

    ref = end_speed(3200)
    e1, e2 = abs(end_speed(20) - ref), abs(end_speed(40) - ref)
    assert e1 > 1e-12 and 12.0 < e1 / e2 < 20.0


def test_sweep_over_an_apex_speed_is_feasible_where_the_curves_cross():
    """A sweep cell of a problem that frees its switch points settles the given estimate onto the
    crossing: every apex speed of the line step gives a finite margin (the qp used to say
    'backend PrimalInfeasible' on every cell, the file's own value included)."""
    from optimizer.studies.sweep_spec import apply_params

    problem = load_problem("arc_line")
    for v in (0.1, 0.45, 1.0):
        cell = apply_params(problem, {"phases[1].apex.speed": v})
        margin, binding, status = max_margin(cell, None, 600, [0.4906], switch_window=math.inf)
        assert status == Status.OPTIMAL and margin > 0.0, (v, binding)


def test_qp_effort_on_a_walk_with_fixed_apex_speeds_is_the_only_motion():
    """arc_line's two steps are pinned by their apex speeds: one motion is all the dynamics
    leave, and the effort cone program (no interior there) used to end PrimalInfeasible.
    qp now answers with that motion, its effort within 0.1 % of the NLP's (2.2 of issue 10)."""
    from optimizer import solve
    from optimizer.search import applies
    from problems import load

    problem = load("arc_line")
    assert not applies(problem)  # a walk with its apex speeds given switches where its steps' curves cross
    qp = solve(problem, "qp")
    nlp = solve(problem, "nlp")
    assert qp.status.value == "optimal" and qp.report.passed, qp.message
    assert "the only motion" in qp.message
    assert qp.objective.value == pytest.approx(nlp.objective.value, rel=1e-3)
    assert qp.transitions[0].s == pytest.approx(nlp.transitions[0].s, abs=1e-4)


def test_qp_answers_a_pinned_walk_where_both_cone_programs_stop_short():
    """A redrawn arc_line (bench_families.py, arc_line variant 2, rounded): its steps are still
    pinned by their apex speeds, but Clarabel ends both the effort and the time program
    PrimalInfeasible, and qp used to report "failed" (9 of 10 such variants). The elastic LP
    finds the motion with every row held: qp answers it, as the NLP does."""
    from optimizer import solve
    from problems import load

    base = load("arc_line")
    points = [[-0.2945, 0.93646], [-0.19562, 0.96621], [-0.10844, 0.96733], [-0.00073, 0.9703],
              [0.10974, 0.98154], [0.20845, 0.96098], [0.29993, 0.93202], [0.39894, 0.92191],
              [0.49144, 0.89226], [0.6062, 0.87198], [0.69706, 0.86233]]
    raw = {**base.raw, "body": {**base.raw["body"], "mass": 56.8713}, "path": {**base.raw["path"], "points": points}}
    raw["contacts"] = {"foot1": {**base.raw["contacts"]["foot1"], "mu": 0.61432},
                       "foot2": {**base.raw["contacts"]["foot2"], "mu": 0.57836, "position": [0.40615, 0.0]}}
    raw["phases"] = [{**base.raw["phases"][0], "apex": {"x": 0.0, "speed": 0.46814}},
                     {**base.raw["phases"][1], "apex": {"x": 0.40615, "speed": 0.57361}}]
    from problems import problem_from_dict

    problem = problem_from_dict(raw)
    qp, nlp = solve(problem, "qp"), solve(problem, "nlp")
    assert qp.status.value == "optimal" and qp.report.passed, qp.message
    assert nlp.status.value == "optimal" and nlp.report.passed, nlp.message
    assert qp.objective.value == pytest.approx(nlp.objective.value, rel=1e-3)
    assert qp.metrics.duration_s == pytest.approx(nlp.metrics.duration_s, rel=1e-3)


def test_qp_on_a_walk_with_free_apex_speeds_takes_its_switch_points_from_the_search():
    """A redrawn brachiation (bench_families.py, brachiation variant 5, its holds moved by a
    few cm; apex speeds free in [1.0, 2.5] m/s): at the recursion baseline's switch points,
    planned with the file's apex speeds, hold2 is out of reach before the switch, so qp
    without the search finds no motion there, and says its verdict is of those switch
    points only; with the search (the default) qp answers, checked, within 0.2 % of the NLP,
    which also starts from the search's best cell."""
    import copy

    from optimizer import solve
    from optimizer.solvers import QpOptions
    from problems import load, problem_from_dict

    raw = copy.deepcopy(load("brachiation").raw)
    raw["body"]["mass"] = 75.97
    for name, at in {"hold1": [-0.0118, 2.1588], "hold2": [0.7363, 2.3204], "hold3": [1.5105, 2.2386]}.items():
        raw["contacts"][name]["position"] = at
    for phase, speed in zip(raw["phases"], (1.576, 1.679, 1.327), strict=True):
        phase["apex"]["speed"] = speed
    problem = problem_from_dict(raw)
    qp, nlp = solve(problem, "qp"), solve(problem, "nlp")
    assert nlp.status.value == "optimal" and nlp.report.passed, nlp.message
    assert qp.status.value == "optimal" and qp.report.passed, qp.message
    assert nlp.solve.warm_start_from.startswith("search cell")
    # the NLP frees what qp fixes (the switch points): no worse, and qp is close behind
    assert nlp.objective.value <= qp.objective.value <= nlp.objective.value * 1.002
    assert qp.solve.search.best_cell.switch_s == pytest.approx([t.s for t in qp.transitions], abs=1e-9)
    kept = solve(problem, "qp", QpOptions.from_problem(problem, search=False))
    assert kept.status.value == "infeasible" and kept.failure.constraint == "reach" and kept.failure.contact == "hold2"
    assert "at the recursion baseline's switch points s = " in kept.message
    assert kept.message.endswith("which qp keeps (the nlp solver chooses them)")


@pytest.mark.parametrize("low", [0.0, 0.5])
def test_an_apex_range_keeps_the_speed_floor_of_its_point(low):
    """[search] apex_speed = [low, 2.5] m/s bounds b at each apex by the range, but never below
    the grid's speed floor (SPEED_FLOOR, which keeps the time 1/s_dot finite): a range from
    0 m/s used to set the apex's lower bound to 0."""
    import copy

    from optimizer.fixed_geometry.grid import SPEED_FLOOR
    from problems import load, problem_from_dict

    raw = copy.deepcopy(load("brachiation").raw)
    raw["search"]["apex_speed"] = [low, 2.5]
    grid = build_grid(problem_from_dict(raw), 240, [0.7816, 1.4937])
    scale = np.linalg.norm(grid.dp, axis=1)
    for i in range(3):
        j = int(np.argmin(np.abs(grid.s - grid.problem.apex_s(i))))
        assert grid.s[j] == pytest.approx(grid.problem.apex_s(i), abs=1e-9)
        assert grid.b_lo[j] == pytest.approx(max(SPEED_FLOOR, low) ** 2 / scale[j] ** 2, rel=1e-12)
        assert grid.b_hi[j] <= 2.5**2 / scale[j] ** 2 * (1 + 1e-12)
