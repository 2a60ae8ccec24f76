"""Moments about the CoM (optimizer/studies/moments.py and its neighbours): closed forms, App. A, App. B-C."""

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from models.contacts import Contact
from models.errors import MomentConvergenceError, ProblemError, SolverError
from models.force_rows import phase_rows
from models.multicontact import planar_reaction_forces
from optimizer.cli.moments import configure_parser, run
from optimizer.figures.poses import MotionStates, make_rule, plan_states
from optimizer.fixed_geometry.tension import tension_interval
from optimizer.recursion.plan import plan
from optimizer.solution import Status
from optimizer.studies.constant_tension import tension_study
from optimizer.studies.moments import _lowest, _scaled_apexes, iterate_moments, velocity_change, walking_study
from optimizer.studies.segment_moments import (
    MomentProfile,
    cell_averages,
    moment_trace,
    motion_states,
    trace_of_plan,
    without_moment,
)
from problems import load_problem, problem_from_dict

G = 9.81
M = 70.0


def _states_equal(a, b) -> None:
    for name in ("t", "s", "x", "z", "xd", "zd", "xdd", "zdd", "moment"):
        assert np.array_equal(getattr(a.samples, name), getattr(b.samples, name)), name
    for name in a.samples.forces:
        assert np.array_equal(a.samples.forces[name], b.samples.forces[name]), name


# --------------------------------------------------------------------------- a zero moment is a point mass


def test_zero_moment_profile_reproduces_the_point_mass_plan_exactly():
    problem = load_problem("brachiation")
    point_mass = plan(problem).solution
    zero = plan(MomentProfile.zeros(problem).apply(problem)).solution
    assert zero.status == point_mass.status == Status.FEASIBLE
    _states_equal(point_mass, zero)
    assert [t.s for t in zero.transitions] == [t.s for t in point_mass.transitions]


def test_a_profile_applied_is_the_problem_the_builder_makes_of_its_table():
    problem = load_problem("brachiation")
    zeros = MomentProfile.zeros(problem)
    profile = MomentProfile(zeros.s, 30.0 * np.sin(2.0 * np.pi * zeros.s / zeros.s[-1]) - 5.0)
    fast = profile.apply(problem)  # the frozen problem copied with the new Moment
    built = problem.with_overrides({"moment": profile.table()})  # the document validated again
    assert fast.moment == built.moment and fast.raw == built.raw
    assert np.array_equal(fast.moment.value_at(zeros.s), built.moment.value_at(zeros.s))
    _states_equal(plan(fast).solution, plan(built).solution)
    # a table the builder has to judge goes to it: one that stops short of the path's end
    with pytest.raises(ProblemError, match="moment.at"):
        MomentProfile(zeros.s[:20], profile.value[:20]).apply(problem)


def test_zero_moment_table_reproduces_the_point_mass_forces_of_a_prescribed_motion():
    problem = load_problem("brachiation_two_hand")
    raw = dict(problem.raw)
    raw["moment"] = {"kind": "table", "over": "t", "at": [0.0, 0.5, 1.0], "value": [0.0, 0.0, 0.0]}
    zero = tension_study(problem_from_dict(raw, problem.source), tensions=[-250.0])
    for name in zero.forces["with"][-250.0]:
        assert np.array_equal(zero.forces["with"][-250.0][name], zero.forces["without"][-250.0][name])
    assert zero.constant_range["with"] == zero.constant_range["without"]


# --------------------------------------------------------------------------- constant moment, straight path


def _one_step(moment: dict | None, epsilon: float) -> dict:
    d = {
        "name": "one_step", "body": {"mass": M},
        "path": {"kind": "polyline", "points": [[-0.4, 0.91], [0.4, 0.99]], "corner_rule": "keep_xdot"},
        "contacts": {"foot": {"position": [0.0, 0.0], "normal": [0.0, 1.0], "mu": 0.8}},
        "phases": [{"name": "step", "contacts": ["foot"], "apex": {"over_contact": True, "speed": 0.6}}],
        "baseline": {"epsilon": epsilon},
    }
    if moment is not None:
        d["moment"] = moment
    return d


def test_constant_moment_on_a_straight_path_matches_the_closed_form():
    # z = 0.1 x + 0.95 over a foot at the origin: x'' = beta (x - c_x) - m / (M D), D = 0.95,
    # beta = g / D, so x'' = beta (x - x0) with x0 = c_x + m / (M g) and
    # x'^2 - beta (x - x0)^2 is constant (docs/physics.md §4)
    m = 25.0
    beta, x0 = G / 0.95, m / (M * G)
    errors = []
    steps = (2e-3, 1e-3, 5e-4)
    for eps in steps:
        sol = plan(problem_from_dict(_one_step({"kind": "constant", "value": m}, eps))).solution
        smp = sol.samples
        energy = smp.xd**2 - beta * (smp.x - x0) ** 2
        start = (0.6 / math.hypot(1, 0.1)) ** 2 - beta * x0**2  # at the apex x = 0, |v| = 0.6
        errors.append(float(np.max(np.abs(energy - start))))
        # the acceleration of every sample is the closed form itself
        assert smp.xdd == pytest.approx(beta * (smp.x - x0), abs=1e-9)
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.1)  # first order in epsilon
    assert errors[1] / errors[2] == pytest.approx(2.0, rel=0.1)
    # O(epsilon) with a constant of about 4 (m/s)^2 per second of step
    assert all(err < 5.0 * eps for err, eps in zip(errors, steps, strict=True))
    # the same moment as a table over s gives the same plan
    table = plan(problem_from_dict(_one_step({"kind": "table", "over": "s", "at": [0.0, 0.4, 0.8041],
                                              "value": [m, m, m]}, 5e-4))).solution
    assert table.samples.xd == pytest.approx(sol.samples.xd, abs=1e-12)


# --------------------------------------------------------------------------- two contacts, by hand


def _grasp(name, x, z, t_box):
    return Contact(name, np.array([x, z]), np.array([0.0, -1.0]), kind="grasp",
                   normal_force=(-900.0, 0.0), tangential_force=t_box)


def test_moment_shifts_the_force_split_and_the_feasible_tensions_as_worked_by_hand():
    c1, c2 = _grasp("left", 0.0, 2.2, (-600.0, 20.0)), _grasp("right", 0.6, 2.4, (-20.0, 600.0))
    p = np.array([0.25, 1.3])
    a = np.array([0.8, -0.5])
    F = M * (a + [0.0, G])
    e = (c2.position - c1.position) / np.linalg.norm(c2.position - c1.position)
    L = float(np.linalg.norm(c2.position - c1.position))
    r2 = c2.position - p

    def by_hand(m, T):
        # f1 + f2 = F; (c1 - p) x f1 + (c2 - p) x f2 = m; e . (f1 - f2) = T. With f2 = F - f1 and
        # c1 - c2 = -L e: e . f1 = (T + e . F)/2 =: A and e x f1 = (r2 x F - m)/L =: B, so
        # f1 = (e_x A + e_z B, e_z A - e_x B)
        A = 0.5 * (T + e @ F)
        B = ((r2[1] * F[0] - r2[0] * F[1]) - m) / L
        f1 = np.array([e[0] * A + e[1] * B, e[1] * A - e[0] * B])
        return f1, F - f1

    for m in (0.0, 60.0, -45.0):
        for T in (-100.0, -250.0):
            f1, f2 = planar_reaction_forces(c1, c2, p, M, G, a, m, T)
            h1, h2 = by_hand(m, T)
            assert f1 == pytest.approx(h1, abs=1e-9) and f2 == pytest.approx(h2, abs=1e-9)
            # balance: the summed forces, and so the x-forces' work, do not see the moment
            assert f1 + f2 == pytest.approx(F, abs=1e-9)
    # the moment moves force perpendicular to the holds' line: f1 by (m / L) (-e_z, e_x)
    f1_m, _ = planar_reaction_forces(c1, c2, p, M, G, a, 60.0, -250.0)
    f1_0, _ = planar_reaction_forces(c1, c2, p, M, G, a, 0.0, -250.0)
    assert f1_m - f1_0 == pytest.approx(60.0 / L * np.array([-e[1], e[0]]), abs=1e-9)

    def tensions_by_hand(m):
        # each box bound is a bound on T: f1 = f1(T=0) + (T/2) e and f2 = f2(T=0) - (T/2) e
        lo, hi = -math.inf, math.inf
        base1, base2 = by_hand(m, 0.0)
        for contact, base, sign in ((c1, base1, 1.0), (c2, base2, -1.0)):
            for direction, (b_lo, b_hi) in ((contact.tangent, contact.tangential_force),
                                            (contact.normal, contact.normal_force)):
                slope = sign * 0.5 * (direction @ e)
                value = direction @ base
                if abs(slope) < 1e-12:
                    continue
                ends = sorted(((b_lo - value) / slope, (b_hi - value) / slope))
                lo, hi = max(lo, ends[0]), min(hi, ends[1])
        return lo, hi

    # the same interval from the force rows the planners use (u = 0.8, b = 1 on a path with
    # p' = (1, 0), p'' = (0, -0.5): the CoM acceleration a above)
    rows = phase_rows(p[None], np.array([[1.0, 0.0]]), np.array([[0.0, -0.5]]), (c1, c2), M, G)
    intervals = {}
    for m in (0.0, 60.0):
        t_lo, t_hi, _, _ = tension_interval(rows, 0.8, 1.0, m, None)
        lo, hi = tensions_by_hand(m)
        assert (t_lo[0], t_hi[0]) == pytest.approx((lo, hi), abs=1e-7)
        intervals[m] = (lo, hi)
    # here the holds are not level: the moment's perpendicular shift has an x-part, and a
    # tension feasible as a point mass is not with the moment
    assert intervals[60.0] != pytest.approx(intervals[0.0], abs=1.0)
    lo0, hi0 = intervals[0.0]
    lo60, hi60 = intervals[60.0]
    only_point_mass = [T for T in np.linspace(lo0, hi0, 101) if not lo60 <= T <= hi60]
    assert only_point_mass


def test_two_hand_study_forces_work_balance_and_tensions():
    problem = load_problem("brachiation_two_hand")
    study = tension_study(problem)
    peak = float(np.max(np.abs(study.moment)))
    assert peak == pytest.approx(88.2, abs=0.1)  # the file's table, interpolated
    closed = study.summary()["x_work_from_kinematics_J"]
    for T in study.tensions:
        fw, fo = study.forces["with"][T], study.forces["without"][T]
        fx_sum = fw["left"][:, 0] + fw["right"][:, 0]
        assert fx_sum == pytest.approx(M * study.acceleration[:, 0], abs=1e-9)
        assert fx_sum == pytest.approx(fo["left"][:, 0] + fo["right"][:, 0], abs=1e-9)
        # the thesis's check: the x-forces' external work is the same with and without moments,
        # and it is M [x'^2 / 2] between the ends
        assert study.external_work["with"][T] == pytest.approx(study.external_work["without"][T], abs=1e-9)
        assert study.external_work["with"][T] == pytest.approx(closed, abs=1e-6)
        # level holds: the moment only moves force vertically, by m / 0.6 m
        change = max(np.max(np.abs(fw[n] - fo[n])) for n in fw)
        assert change == pytest.approx(peak / 0.6, rel=1e-6)
        assert fw["left"][:, 0] == pytest.approx(fo["left"][:, 0], abs=1e-9)
    feasible = {T: study.violations["with"][T] is None for T in study.tensions}
    assert feasible == {-100.0: False, -250.0: True, -400.0: True}
    assert "tangential" in study.violations["with"][-100.0]
    lo, hi = study.constant_range["with"]
    assert (lo, hi) == pytest.approx(study.constant_range["without"])
    assert hi == pytest.approx(-158.2, abs=0.5) and lo == pytest.approx(-600.0)


def test_two_hand_study_reports_no_feasible_tension_where_a_hold_is_out_of_reach(tmp_path, capsys):
    # A redrawn two-hand swing (bench_families --family two_hand --seed 101, variant 4) moved its
    # right hold 4 cm away: out of reach at t = 0 whatever the tension, while the cones and the
    # tension limit alone still leave a range of constant tensions. The study printed that range
    # as "feasible constant tensions" beside three in-range tensions each reported infeasible.
    problem = load_problem("brachiation_two_hand")
    states = motion_states(problem)
    hold = np.array(problem.contacts["right"].position)
    p, _, _ = problem.path.evaluate(states.s)
    farthest = float(np.max(np.linalg.norm(p - hold, axis=1)))
    raw = dict(problem.raw)
    raw["contacts"] = {**raw["contacts"], "right": {**raw["contacts"]["right"], "max_reach": farthest - 0.005}}
    short = problem_from_dict(raw, problem.source)
    study = tension_study(short)
    lo, hi = study.constant_range["with"]
    assert lo < -250.0 < hi  # the cones alone would allow -250 N and -400 N
    for label in ("with", "without"):
        assert study.constant_blocked[label].startswith("reach of right exceeded")
        assert all(study.violations[label][T].startswith("reach of right exceeded") for T in (-250.0, -400.0))
    assert tension_study(problem).constant_blocked == {"with": None, "without": None}
    head, tail = Path(problem.source).read_text().split("[contacts.right]")
    assert "max_reach = 1.15" in tail
    path = tmp_path / "short.toml"
    tail = tail.replace("max_reach = 1.15", f"max_reach = {farthest - 0.005!r}", 1)
    path.write_text(head + "[contacts.right]" + tail)
    assert run(_args(str(path), "--out", str(tmp_path / "out"))) == 0
    text = capsys.readouterr().out
    assert "feasible constant tensions with moments: none, whatever the tension: reach of right exceeded" in text
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["constant_tension_blocked_by"]["without"].startswith("reach of right exceeded")


# --------------------------------------------------------------------------- the App. A recursion


@pytest.fixture(scope="module")
def stairs_runs():
    problem = load_problem("stairs")
    point_mass = plan(problem).solution
    full = iterate_moments(problem)
    spin = iterate_moments(problem, form="spin")
    return problem, point_mass, full, spin


@pytest.fixture(scope="module")
def brachiation_runs():
    problem = load_problem("brachiation")
    return problem, plan(problem).solution, iterate_moments(problem)


@pytest.mark.slow
def test_app_a_converges_on_stairs_with_a_moderate_velocity_change(stairs_runs):
    problem, point_mass, full, spin = stairs_runs
    assert full.final_change <= full.tolerance
    assert full.iterations <= 12
    assert full.plan.solution.status == Status.FEASIBLE
    # the contacts' moments about the CoM balance the fed m_y, the forces stay in their cones, and
    # the kinematics hold (here a transition falls on a corner: it switches just before it, and the
    # corner's velocity jump stays in the samples)
    report = full.plan.solution.check()
    assert report.passed, report.summary()
    assert len(full.plan.solution.corner_impulses) == 6
    # a fixed point: the moment computed again from the final plan is the one fed to it
    again = trace_of_plan(full.problem, full.plan.solution).profile_over_s(full.problem)
    assert np.max(np.abs(again.value - full.profile.value)) <= full.tolerance
    # the full form (docs/physics.md §10.7) peaks near 50 N m; its Eq. A.1 spin part near 5 (thesis: about 3)
    assert 35.0 < np.max(np.abs(full.trace.moment)) < 70.0
    assert np.max(np.abs(full.trace.spin)) < 8.0
    change = velocity_change(point_mass, full.plan.solution)
    assert change["max_abs"] == pytest.approx(0.110, abs=0.02)
    # with Eq. A.1 moments, as the thesis computed them: about 1 % and 0.01 m/s, its App. A numbers
    spin_change = velocity_change(point_mass, spin.plan.solution)
    assert spin_change["max_relative"] < 0.02
    assert spin_change["max_abs"] < 0.02


#: The App. A answers of stairs and brachiation as the code gave them before it was made faster
#: (commit e67b48b): transitions (s [m], speed [m/s]) and duration [s] of the plan with moments,
#: the velocity change (max, rms) [m/s] against the point mass, with full and Eq. A.1 moments.
#: Stairs' plan with full moments since the recursion stopped taking a crossing inside a corner's
#: velocity jump (its second switch was 1e-7 m before the corner at s = 1.21208 m, inside the
#: jump, and its samples' x-dot drift 0.0189 of range against the check's 0.02; now 1.8 mm past
#: the corner, where the curves cross, and 0.0021): the rest as before.
PINNED = {
    "stairs": {
        "transitions": [(0.5990639697766498, 0.9620531146491906), (1.2138955083262708, 0.9702870039679646),
                        (1.8065902721794875, 0.9480553908187864), (2.4184847346039384, 0.986362478416562),
                        (3.009935137406572, 0.9779036774179095), (3.6242151261377917, 0.9899752108688625)],
        "duration": 6.924307957120472, "change": (0.1099797209763087, 0.053406872532891045),
        "spin_change": (0.011513282452856988, 0.005889277186876968), "iterations": (7, 3),
        "peak": 52.20580942372866,
    },
    "brachiation": {
        "transitions": [(0.79992750279461, 0.8832975401489321), (1.485679845270724, 0.9273463551561844)],
        "duration": 1.6991835814416067, "change": (0.24765758488758682, 0.07269129913565558),
        "peak": 92.96493927135268, "iterations": (7,),
    },
}


def _assert_pinned(name, point_mass, full, spin=None):
    pin = PINNED[name]
    sol = full.plan.solution
    got = [(t.s, t.speed) for t in sol.transitions]
    assert np.allclose(got, pin["transitions"], rtol=1e-9, atol=0.0)
    assert sol.metrics.duration_s == pytest.approx(pin["duration"], rel=1e-9)
    change = velocity_change(point_mass, sol)
    assert (change["max_abs"], change["rms"]) == pytest.approx(pin["change"], rel=1e-9)
    # the moment itself comes from second differences of the pose over 1e-4 m of s: a change in
    # the last bit of a segment angle moves it by about 1e-8 of its size
    assert np.max(np.abs(full.trace.moment)) == pytest.approx(pin["peak"], rel=1e-6)
    assert full.iterations == pin["iterations"][0]
    if spin is not None:
        spin_change = velocity_change(point_mass, spin.plan.solution)
        assert (spin_change["max_abs"], spin_change["rms"]) == pytest.approx(pin["spin_change"], rel=1e-9)
        assert spin.iterations == pin["iterations"][1]


@pytest.mark.slow
def test_app_a_answers_stay_those_of_the_code_before_it_was_made_faster(stairs_runs, brachiation_runs):
    _, stairs_pm, stairs_full, stairs_spin = stairs_runs
    _assert_pinned("stairs", stairs_pm, stairs_full, stairs_spin)
    _, brachiation_pm, brachiation_full = brachiation_runs
    _assert_pinned("brachiation", brachiation_pm, brachiation_full)


@pytest.mark.slow
def test_walking_study_gives_the_same_answers_with_its_recursions_in_a_worker(stairs_runs):
    from optimizer.figures.drawing import FigurePool

    problem, point_mass, full, spin = stairs_runs
    ready = []  # the command draws the figures from here on
    with FigurePool(workers=1) as pool:
        study = walking_study(problem, pool=pool, ready=ready.append)
    assert ready == [study] and study.apex is None
    assert study.spin_only.changes == spin.changes  # made in the worker: the same numbers, bit for bit
    assert np.array_equal(study.spin_only.trace.moment, spin.trace.moment)
    assert study.iteration.changes == full.changes
    _assert_pinned("stairs", study.point_mass.solution, study.iteration, study.spin_only)


def test_app_a_on_brachiation_changes_the_speeds_much_more_than_in_walking(stairs_runs, brachiation_runs):
    _, stairs_pm, stairs_full, _ = stairs_runs
    problem, point_mass, full = brachiation_runs
    assert full.final_change <= full.tolerance
    assert full.plan.solution.check().passed  # the hand's moment about the CoM is the fed m_y
    assert 70.0 < np.max(np.abs(full.trace.moment)) < 120.0
    walking = velocity_change(stairs_pm, stairs_full.plan.solution)
    swinging = velocity_change(point_mass, full.plan.solution)
    assert swinging["max_abs"] == pytest.approx(0.25, abs=0.04)
    assert swinging["max_relative"] > 1.5 * walking["max_relative"]
    # the hand switches come slower with the moments
    for a, b in zip(point_mass.transitions, full.plan.solution.transitions, strict=True):
        assert b.speed < a.speed - 0.1


def test_moment_is_the_rate_of_the_angular_momentum_along_a_motion(brachiation_runs):
    # an exact motion s(t) in the second swing of the converged plan's layout: finite differences
    # in time of H (from the segment angles and rates) match m_y to second order in the time step
    problem, _, full = brachiation_runs
    rule = make_rule(full.problem, full.trace.states.phase_spans(3))
    misses = []
    for dt in (1e-3, 2.5e-4):
        t = np.arange(0.0, 0.06, dt)
        states = MotionStates(1.07 + t, 1.43 + 0.93 * t - 1.3 * t**2, 0.93 - 2.6 * t, np.full_like(t, -2.6),
                              np.ones(len(t), int))
        tr = moment_trace(full.problem, states, rule)
        rate = np.diff(tr.angular_momentum) / dt
        misses.append(np.max(np.abs(rate - 0.5 * (tr.moment[1:] + tr.moment[:-1]))))
        assert np.max(np.abs(tr.moment)) > 50.0  # a real moment, not a trivial zero
    assert misses[0] < 1e-3
    assert misses[0] / misses[1] > 8.0  # second order: 16 for a quartered step
    # along the plan itself the first-order recursion adds O(epsilon) where m_y changes fast
    tr = full.trace
    t, s = tr.states.t, tr.states.s
    k = np.nonzero(np.diff(t) > 0)[0]
    rate = np.diff(tr.angular_momentum)[k] / np.diff(t)[k]
    mid = 0.5 * (tr.moment[k] + tr.moment[k + 1])
    # m_y jumps at the hand switches and where the path's curvature jumps (blend ends): skip those steps
    breaks = problem.path.breakpoints()
    smooth = np.array([not np.any((breaks > s[i] - 1e-3) & (breaks < s[i + 1] + 1e-3)) for i in k])
    smooth &= tr.states.phase[k] == tr.states.phase[k + 1]
    assert smooth.mean() > 0.9
    assert np.max(np.abs(rate - mid)[smooth]) < 0.3
    assert np.median(np.abs(rate - mid)[smooth]) < 0.02


@pytest.mark.slow
def test_least_apex_speeds_with_and_without_moments():
    # App. B asked whether the point mass needs larger apex speeds than the body with moments.
    # As a point mass the file's speeds can drop to 74 % (1.19 m/s at the first hold) ...
    problem = load_problem("brachiation")
    point_mass = without_moment(problem)
    assert plan(_scaled_apexes(point_mass, 0.75)).solution.status != Status.FAILED
    assert plan(_scaled_apexes(point_mass, 0.735)).solution.status == Status.FAILED
    # ... but with this body's moments not: at 77 % the phase curves no longer meet
    with pytest.raises(MomentConvergenceError, match="plan of iteration"):
        iterate_moments(_scaled_apexes(problem, 0.77))
    assert iterate_moments(_scaled_apexes(problem, 0.85)).final_change <= 0.05


def test_the_scan_with_moments_takes_the_full_recursion_as_its_first_trial(brachiation_runs, monkeypatch):
    import optimizer.studies.moments as moments

    problem, _, full = brachiation_runs
    # the first trial (the file's speeds times 1, no seed) is the full recursion, bit for bit ...
    again = iterate_moments(_scaled_apexes(problem, 1.0))
    assert again.changes == full.changes and np.array_equal(again.profile.value, full.profile.value)
    # ... so a scan handed that recursion does not run it again and seeds the next trial with it
    seen = []
    real = moments.iterate_moments

    def spy(trial, height, seed, *args):
        seen.append((trial.phases[0].apex.speed / problem.phases[0].apex.speed, seed))
        return real(trial, height, seed, *args)

    monkeypatch.setattr(moments, "iterate_moments", spy)
    assert moments.apex_scan_of(problem, "with_moments", step=0.1, lowest=0.9, resolution=0.1,
                                known=full) == (pytest.approx(0.9), None)
    assert len(seen) == 1 and seen[0][0] == pytest.approx(0.9) and seen[0][1] is full.profile


def test_lowest_scale_search():
    good, bad = _lowest(lambda x: x >= 0.637, 0.05, 0.3, 2.0, 0.005)
    assert good - 0.637 == pytest.approx(0.0, abs=0.005) and good >= 0.637 > bad
    good, bad = _lowest(lambda x: x >= 1.3, 0.1, 0.3, 2.0, 0.005)  # the given speeds fail
    assert good == pytest.approx(1.3, abs=1e-9) and 1.295 <= bad < 1.3
    assert _lowest(lambda x: False, 0.5, 0.3, 2.0, 0.005) == (None, 2.0)


# --------------------------------------------------------------------------- tabulating a moment


def test_cell_averages_are_exact_for_lines_and_move_continuously_with_a_jump():
    s = np.linspace(0.0, 1.0, 11)
    grid = np.linspace(0.0, 1.0, 21)
    _, mean = cell_averages(s, 3.0 * s + 1.0, grid)
    assert mean[1:-1] == pytest.approx(3.0 * grid[1:-1] + 1.0, abs=1e-12)
    knot = grid[10]  # cell [0.475, 0.525]
    values = []
    for jump in (0.48, 0.49, 0.50):
        xs = np.array([0.0, jump, jump, 1.0])
        _, m = cell_averages(xs, np.array([0.0, 0.0, 1.0, 1.0]), grid)
        values.append(m[10])
        assert m[10] == pytest.approx((knot + 0.025 - jump) / 0.05, abs=1e-12)
    assert np.diff(values) == pytest.approx([-0.2, -0.2], abs=1e-12)


# --------------------------------------------------------------------------- misuse


def test_recursion_refuses_what_it_cannot_do():
    problem = load_problem("brachiation")
    with pytest.raises(MomentConvergenceError, match=r"did not converge in 1 iterations.*history: 8\d\.\d"):
        iterate_moments(problem, max_iterations=1)
    with pytest.raises(MomentConvergenceError, match="the plan of iteration 1 failed"):
        iterate_moments(_scaled_apexes(problem, 0.5))
    with pytest.raises(SolverError, match="prescribed problem: use tension_study"):
        iterate_moments(load_problem("brachiation_two_hand"))
    with pytest.raises(SolverError, match=r"relaxation must be in \(0, 1\]"):
        iterate_moments(problem, relaxation=1.5)
    with pytest.raises(SolverError, match="no pose rule for this problem"):
        tension_study(load_problem("swing"), moment_source="segments")
    with pytest.raises(SolverError, match="has no \\[motion\\]"):
        tension_study(problem)
    empty = plan(_scaled_apexes(problem, 0.5)).solution
    with pytest.raises(Exception, match="has no samples"):
        plan_states(problem, empty)


# --------------------------------------------------------------------------- the command


def _args(*argv):
    parser = argparse.ArgumentParser()
    configure_parser(parser)
    return parser.parse_args(list(argv))


@pytest.mark.parametrize(("option", "value", "rule"), [("--relaxation", "0", "must be in (0, 1], got 0"),
                                                       ("--relaxation", "1.5", "must be in (0, 1], got 1.5"),
                                                       ("--tolerance", "0", "must be a finite number > 0"),
                                                       ("--max-iterations", "0", "must be >= 1, got 0")])
def test_moments_command_refuses_bad_recursion_settings_before_any_work(option, value, rule, capsys):
    # `mcsynth moments walk_101_1.toml --relaxation 0` (bench_families --family walk --seed 101)
    # hung with no CPU: the study's check ran in the main process after the Eq. A.1 recursion and
    # the point-mass scan were queued on the worker pool, and the refusal left them waiting.
    with pytest.raises(SystemExit) as exc:
        _args("stairs", option, value)
    assert exc.value.code == 2
    assert f"argument {option}: {rule}" in capsys.readouterr().err


@pytest.mark.slow
def test_moments_command_writes_the_two_hand_study(tmp_path, capsys):
    out = tmp_path / "two_hand"
    assert run(_args("brachiation_two_hand", "--out", str(out))) == 0
    names = {p.name for p in out.iterdir()}
    assert {"summary.json", "forces_with_without.png", "forces_per_tension.png", "moment_profile.png"} <= names
    summary = json.loads((out / "summary.json").read_text())
    rows = {r["tension_N"]: r for r in summary["tensions"]}
    assert rows[-250.0]["with"]["feasible"] and not rows[-100.0]["with"]["feasible"]
    assert "feasible constant tensions with moments" in capsys.readouterr().out


@pytest.mark.slow
def test_moments_command_writes_the_brachiation_study(tmp_path, monkeypatch):
    import tempfile

    drafts = tmp_path / "temp"  # where the figures are drawn before they move into the result
    drafts.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(drafts))
    out = tmp_path / "one_hand"
    assert run(_args("brachiation", "--out", str(out), "--no-apex-scan")) == 0
    assert not any(drafts.iterdir())
    # a recursion that does not converge writes nothing and leaves no drafts
    assert run(_args("brachiation", "--out", str(tmp_path / "short"), "--no-apex-scan", "--max-iterations", "1")) == 1
    assert not (tmp_path / "short").exists() and not any(drafts.iterdir())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recursion"]["final_change_Nm"] <= 0.05
    assert summary["velocity_change"]["max_abs"] == pytest.approx(0.25, abs=0.04)
    assert {"moments_overview.png", "state_space.png", "velocity_difference.png", "convergence.png",
            "with_moments_solution.json"} <= {p.name for p in out.iterdir()}


def _command(*argv: str, cwd, **kwargs):
    """``python -m optimizer.cli`` as a user runs it: with its figure worker, temporary files in
    ``cwd/tmp`` (where the figures are drafted)."""
    import os
    import subprocess
    import sys

    from builders import REPO

    (cwd / "tmp").mkdir(exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg", "TMPDIR": str(cwd / "tmp")}
    return subprocess.Popen([sys.executable, "-m", "optimizer.cli", *argv], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs)


@pytest.mark.slow
def test_moments_command_with_its_worker_writes_the_answers_made_in_one_process(tmp_path, stairs_runs):
    # the worker makes the Eq. A.1 recursion and some of the figures, this process the rest
    proc = _command("moments", "stairs", "--out", "o", cwd=tmp_path)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0 and err == "", err
    lines = out.splitlines()
    assert lines[0].startswith("stairs: App. A recursion converged in 7 iterations") and lines[-1] == "  written to o/"
    _, point_mass, full, spin = stairs_runs
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["recursion"]["changes_Nm"] == full.changes and summary["spin_only"]["final_change_Nm"] == \
        spin.final_change  # bit for bit
    assert [t["speed"] for t in summary["with_moments"]["transitions"]] == [
        t.speed for t in full.plan.solution.transitions]
    names = {p.name for p in (tmp_path / "o").iterdir()}
    assert {"moments_overview.png", "state_space.png", "velocity_difference.png", "moment_profile.png", "poses.png",
            "convergence.png", "summary.json", "point_mass_solution.json", "with_moments_solution.json"} <= names
    assert not list((tmp_path / "tmp").iterdir())  # no drafts left


@pytest.mark.slow
def test_ctrl_c_during_the_apex_scan_is_one_line_and_leaves_nothing(tmp_path):
    import os
    import signal
    import time

    proc = _command("-v", "moments", "brachiation", "--out", "o", cwd=tmp_path, start_new_session=True)
    seen = 0
    for line in proc.stderr:  # the full recursion's seven iterations, then the scan's
        seen += "App. A iteration" in line
        if seen == 10:
            break
    assert seen == 10, proc.communicate()
    sent = time.perf_counter()
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C does: the whole group, the worker too
    _, err = proc.communicate(timeout=120)
    assert time.perf_counter() - sent < 15.0
    assert proc.returncode == 130, err
    assert err.splitlines()[-1:] == ["mcsynth: interrupted"] and "Traceback" not in err, err
    assert not (tmp_path / "o").exists() and not list((tmp_path / "tmp").iterdir())


@pytest.mark.parametrize("delay", [0.3, 1.0, 2.5])
@pytest.mark.slow
def test_ctrl_c_at_any_moment_of_the_command_is_one_line_and_writes_nothing(tmp_path, delay):
    """Start-up, the worker starting while the problem is read, the recursions: exit 130 (or
    killed by the signal before Python handles it), one line at most, nothing written."""
    import os
    import signal
    import time

    from builders import interrupted_before_the_command

    proc = _command("moments", "stairs", "--out", "o", cwd=tmp_path, start_new_session=True)
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (130, -2), (proc.returncode, err)
    assert err in ("", "mcsynth: interrupted\n") or interrupted_before_the_command(err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tmp"] and not list((tmp_path / "tmp").iterdir())


def test_the_least_apex_speed_scale_prints_to_three_digits():
    from optimizer.cli.moments import _scale

    assert _scale(0.7437499999999998) == "0.744" and _scale(0.8031249999999999) == "0.803"
    assert _scale(None) == "none found"


def test_moments_command_refuses_the_leap(tmp_path):
    with pytest.raises(SolverError, match="leap problem"):
        run(_args("leap", "--out", str(tmp_path / "leap")))
    assert not (tmp_path / "leap").exists()


def test_wrapping_angles_gives_the_remainders_bits():
    """Differences of nearby angles are wrapped without a remainder where none is needed:
    the same numbers as ``(a + pi) % (2 pi) - pi``, jumps of 2 pi among them or not."""
    from optimizer.figures.poses import _wrap

    rng = np.random.default_rng(7)
    for spread in (1e-4, 3.0, 7.0):
        a = rng.uniform(-spread, spread, 10_000)
        a[:3] = [np.pi, -np.pi, 0.0]
        got, want = _wrap(a), (a + np.pi) % (2 * np.pi) - np.pi
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
