"""The recursion baseline (docs/physics.md §5): closed forms, shipped plans, infeasibility."""

import math

import numpy as np
import pytest

from optimizer.recursion.phase_curve import integrate
from optimizer.recursion.plan import plan
from optimizer.recursion.rules import single_contact_rule
from optimizer.solution import Limits, Status
from problems import load_problem, problem_from_dict

G = 9.81


def walking_problem(path: dict, apex_speed: float, contact=(0.0, 0.0), epsilon=1e-3) -> dict:
    return {
        "name": "one_step",
        "body": {"mass": 70.0},
        "path": path,
        "contacts": {"foot": {"position": list(contact), "normal": [0.0, 1.0], "mu": 0.8}},
        "phases": [{"name": "step", "contacts": ["foot"], "apex": {"over_contact": True, "speed": apex_speed}}],
        "baseline": {"epsilon": epsilon},
    }


def test_straight_path_phase_curve_is_first_order_in_epsilon():
    # z = 0.1 x + 0.95 over a foot at the origin: orbital energy xd^2 - beta x^2 is constant
    # with beta = g / D, D the line's height above the foot at x = 0 (docs/physics.md §4)
    d = walking_problem({"kind": "polyline", "points": [[-0.4, 0.91], [0.4, 0.99]], "corner_rule": "keep_xdot"}, 0.6)
    problem = problem_from_dict(d)
    accel = single_contact_rule(problem, problem.contacts["foot"], lambda s: 0.0)
    slope, height = 0.1, 0.95
    beta = G / height
    cos = 1 / math.hypot(1, slope)  # s is arc length: x = x0 + s cos
    s_apex = problem.apex_s(0)
    errors = []
    for eps in (2e-3, 1e-3, 5e-4):
        c = integrate(accel, s_apex, 0.6, eps, (0.0, problem.path.s_max))
        x = -0.4 + c.s * cos
        xd = c.sdot * cos
        e0 = (0.6 * cos) ** 2
        errors.append(np.max(np.abs(xd**2 - beta * x**2 - e0)))
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.1)
    assert errors[1] / errors[2] == pytest.approx(2.0, rel=0.1)
    assert errors[-1] < 2e-3


def test_arc_centred_on_contact_conserves_pendulum_energy():
    # an inverted pendulum of length 0.95 m: 1/2 v^2 + g z is constant, up to O(epsilon)
    d = walking_problem({"kind": "arc", "center": [0.0, 0.0], "radius": 0.95, "angles_deg": [115.0, 65.0]}, 0.5)
    problem = problem_from_dict(d)
    accel = single_contact_rule(problem, problem.contacts["foot"], lambda s: 0.0)
    drift = []
    for eps in (2e-3, 1e-3):
        c = integrate(accel, problem.apex_s(0), 0.5, eps, (0.0, problem.path.s_max))
        z = problem.path.position(c.s)[:, 1]
        energy = 0.5 * c.sdot**2 + G * z
        drift.append(np.max(np.abs(energy - energy[0])))
    assert drift[0] < 5e-3
    assert drift[0] / drift[1] == pytest.approx(2.0, rel=0.15)


def sinusoid_problem(apex_speed: float) -> dict:
    # crest over the foot: z = 0.95 + 0.05 cos(2 pi x / 0.8); curvature at the crest
    # A (2 pi / lambda)^2 = 3.08 1/m, so z'' = -3.08 xd^2 < -g once xd > 1.78 m/s (thesis Fig. 2.3)
    return walking_problem(
        {"kind": "sinusoid", "x_range": [-0.35, 0.35], "z0": 0.95, "amplitude": 0.05, "wavelength": 0.8,
         "phase_deg": 90.0}, apex_speed)


def test_sinusoid_too_fast_is_infeasible_at_the_crest():
    sol = plan(problem_from_dict(sinusoid_problem(2.2))).solution
    assert sol.status == Status.INFEASIBLE
    assert "unilateral of foot" in sol.message
    k = int(sol.message.split("sample ")[1].split(" ")[0])
    # the first violation is near the crest, where the vertical acceleration first drops below -g
    assert abs(sol.samples.x[k]) < 0.2
    assert sol.samples.zdd[k] < -G
    report = sol.check()
    assert report.violation("cone") is not None  # the physics check agrees


def test_sinusoid_slow_is_feasible():
    sol = plan(problem_from_dict(sinusoid_problem(1.0))).solution
    assert sol.status == Status.FEASIBLE
    assert np.all(sol.samples.zdd >= -G)
    assert sol.check().passed


def test_arc_line_transition():
    # adult geometry (problems/arc_line.toml): apex states (x 0, 0.6 m/s) and (x 0.4, 0.45 m/s);
    # the steps meet at x = 0.186 m, 0.84 m/s, where the thesis reports (0.3, 0.7) for a
    # geometry no adult has (docs/physics.md §11, README)
    problem = load_problem("arc_line")
    sol = plan(problem).solution
    assert sol.status == Status.FEASIBLE
    (tr,) = sol.transitions
    x = problem.path.position(tr.s)[0]
    assert x == pytest.approx(0.186, abs=0.005)
    assert tr.speed == pytest.approx(0.839, abs=0.01)
    assert tr.polyfit.s == pytest.approx(tr.s, abs=2e-3)
    assert sol.check().passed
    assert sol.message.startswith("planned 2 phases with one transition; ")


def test_stairs_plan_is_feasible_with_corner_impulses():
    sol = plan(load_problem("stairs")).solution
    assert sol.status == Status.FEASIBLE
    assert len(sol.transitions) == 6
    assert len(sol.corner_impulses) == 6  # one keep_xdot impulse per crossed corner
    for imp in sol.corner_impulses:
        assert imp.impulse[0] == pytest.approx(0.0, abs=1e-9)  # keep_xdot: x velocity kept
    assert sol.check().passed


def test_leap_plan_forces_in_cones():
    sol = plan(load_problem("leap")).solution
    assert sol.status == Status.FEASIBLE
    assert [t.from_phase for t in sol.transitions] == ["takeoff", "flight"]
    report = sol.check()
    assert report.passed
    assert report.residuals["cone"] <= report.tolerances["cone"]
    # starts and ends at rest, as the problem asks
    assert math.hypot(sol.samples.xd[0], sol.samples.zd[0]) == pytest.approx(0.0, abs=1e-9)
    assert math.hypot(sol.samples.xd[-1], sol.samples.zd[-1]) == pytest.approx(0.0, abs=1e-9)


def test_swing_constant_tension_band_matches_thesis_range():
    sol = plan(load_problem("swing")).solution
    assert sol.status == Status.FEASIBLE
    lo, hi = sol.extra["baseline"]["constant_tension_range_N"]
    # thesis section 5.2: tensions of 400-500 N keep the forces in the cones
    assert 400 < lo < 450 and 500 < hi < 560
    assert sol.check().passed


def test_corner_rule_that_reverses_is_refused():
    # keep_zdot onto a level segment would stop the CoM dead: refused, naming the corner
    d = walking_problem({"kind": "polyline", "points": [[-0.4, 0.90], [0.0, 0.95], [0.4, 0.95]],
                         "corner_rule": "keep_zdot"}, 0.6, contact=(-0.2, 0.0))
    d["phases"][0]["apex"] = {"x": -0.2, "speed": 0.6}
    sol = plan(problem_from_dict(d)).solution
    assert sol.status == Status.FAILED
    assert "keep_zdot" in sol.message and "vertex 1" in sol.message


@pytest.mark.parametrize("valley", [True, False])
def test_leg_impulse_pushes_at_a_valley_and_is_refused_at_a_crest(valley):
    # docs/physics.md §10.3: an impulse along the leg keeps the angular momentum about the foot; at a valley
    # corner it pushes (feasible), at a crest it would have to pull (refused, naming the cone)
    z = (1.00, 0.95, 1.00) if valley else (0.95, 1.00, 0.95)
    d = walking_problem({"kind": "polyline", "points": [[-0.4, z[0]], [0.0, z[1]], [0.4, z[2]]],
                         "corner_rule": "leg_impulse"}, 0.7, contact=(-0.1, 0.0))
    sol = plan(problem_from_dict(d)).solution
    if not valley:
        assert sol.status == Status.FAILED and "outside the cone of foot" in sol.message
        return
    assert sol.status == Status.FEASIBLE and sol.check().passed
    (imp,) = sol.corner_impulses
    leg = np.array([0.0, z[1]]) - np.array([-0.1, 0.0])
    J = np.array(imp.impulse)
    assert abs(J[0] * leg[1] - J[1] * leg[0]) < 1e-9 * np.linalg.norm(J) * np.linalg.norm(leg)  # along the leg
    assert J @ leg > 0  # pushing


def test_prescribed_swing_over_its_tension_limit_is_infeasible(tmp_path):
    """The shipped swing needs 319-428 N of tension at every instant; with [limits] tension =
    [0, 200] no tension fits any sample. The answer says infeasible, naming the rows that clash
    and the sample, and its solution.json carries the limits, so check-solution refuses the file
    if its status is edited to feasible."""
    import json

    from optimizer.cli.main import main
    from optimizer.solution import Solution

    problem = load_problem("swing").with_overrides({"limits.tension": [0.0, 200.0]})
    sol = plan(problem).solution
    assert sol.status == Status.INFEASIBLE
    assert sol.message.startswith("no tension keeps the forces in their sets at sample 0 (phase wedged, ")
    assert "tension:upper allows at most 200.0 N" in sol.message
    assert sol.limits == Limits((0.0, 200.0))
    report = sol.check()
    assert "tension_limits" in report.not_counted and report.residuals["tension_limits"] > 100.0
    path = sol.write(tmp_path / "solution.json")
    assert json.loads(path.read_text())["limits"] == {"tension": [0.0, 200.0]}
    forged = json.loads(path.read_text())
    forged["status"] = "feasible"
    path.write_text(json.dumps(forged))
    assert not Solution.read(path).check().passed
    assert main(["check-solution", str(path)]) == 1


def test_one_contact_tables_share_their_knots_per_path_and_not_across_paths():
    """The knots and the path's values on them are kept per path object and span (the App. A
    recursion replans on one path with a new moment every iteration): the same table again,
    from arrays no caller can write, and a table of a new path made afresh."""
    from optimizer.recursion.rules import _KNOTS, _moment_function, single_contact_table

    problem = load_problem("brachiation")
    contact = problem.phase_contacts(0)[0]
    moment = _moment_function(problem)
    first = single_contact_table(problem, contact, moment, 0.0, 1.0)
    again = single_contact_table(problem, contact, moment, 0.0, 1.0)
    assert again.knots is first.knots and not first.knots.flags.writeable
    for name in ("n0", "n1", "d", "d_min"):
        assert np.array_equal(getattr(first, name), getattr(again, name))
    other = load_problem("brachiation")  # the same path, built again: a path object of its own
    fresh = single_contact_table(other, other.phase_contacts(0)[0], _moment_function(other), 0.0, 1.0)
    assert fresh.knots is not first.knots and np.array_equal(fresh.knots, first.knots)
    assert np.array_equal(fresh.n0, first.n0)
    assert other.path in _KNOTS and problem.path in _KNOTS


def test_a_walks_start_speed_that_its_apex_states_miss_is_infeasible():
    """arc_line's curves from its apex states reach s = 0 at 1.132 m/s: a file asking for
    0.603 m/s there was "feasible" (the start and end speeds were never looked at)."""
    walk = load_problem("arc_line")
    free = plan(walk).solution
    v0 = math.hypot(free.samples.xd[0], free.samples.zd[0])
    assert free.status == Status.FEASIBLE and v0 == pytest.approx(1.132, abs=1e-3)
    slow = plan(walk.with_overrides({"start.speed": 0.603})).solution
    assert slow.status == Status.INFEASIBLE
    assert slow.message == ("start.speed 0.603 m/s is not met: the plan's phase curves, from the apex states "
                            f"the file gives, reach s = {free.samples.s[0]:.4g} m at 1.132 m/s (sample 0, phase "
                            "arc_step)")
    assert (slow.failure.constraint, slow.failure.sample) == ("start speed", 0)
    assert slow.failure.value == pytest.approx(v0 - 0.603, rel=1e-12)
    # the speed the curves lead to, as a file would give it (to the mm/s), is met
    met = plan(walk.with_overrides({"start.speed": round(v0, 3), "end.speed": 1.1})).solution
    assert met.status == Status.FEASIBLE, met.message


def test_a_leap_starts_and_ends_at_the_speeds_the_file_gives():
    """The takeoff was integrated from rest and the landing back from rest whatever
    [start] and [end] said: a leap starting at 0.3 m/s began at 0."""
    leap = load_problem("leap").with_overrides({"start.speed": 0.3, "end.speed": 0.15})
    sol = plan(leap).solution
    assert sol.status == Status.FEASIBLE and sol.check().passed
    assert math.hypot(sol.samples.xd[0], sol.samples.zd[0]) == pytest.approx(0.3, rel=1e-12)
    assert math.hypot(sol.samples.xd[-1], sol.samples.zd[-1]) == pytest.approx(0.15, rel=1e-12)
