"""Tests of optimizer/solution/ (the face): the Solution type, its JSON form and check().

Two hand-built solutions are valid by construction: a linear inverted pendulum
on a straight path (closed form, docs/physics.md §4) and a static two-contact
stance whose forces solve the planar 4x4 balance with a given tension
(docs/physics.md §2 and §6). check() must pass on both and fail, naming the
invariant, contact and sample, on each kind of corruption.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from models.contacts import Contact, unit_normal
from models.errors import SolutionFormatError
from models.paths import CircularArc, Polyline
from optimizer.solution import (
    INVARIANTS,
    CheckReport,
    CornerImpulse,
    Limits,
    Metrics,
    Objective,
    Phase,
    Polyfit,
    Samples,
    SearchCell,
    SearchMap,
    SearchRecord,
    Solution,
    SolveInfo,
    Start,
    Status,
    Transition,
)

MASS = 70.0  # [kg]
GRAVITY = 9.81  # [m/s^2]
WEIGHT = MASS * GRAVITY  # [N]
FORCE_TOL = 1e-6 * WEIGHT  # [N]

# Straight path z = SLOPE x + OFFSET over x in [-0.5, 0.5]; foot at the origin.
SLOPE, OFFSET = 0.1, 1.0
FOOT = Contact("foot", np.array([0.0, 0.0]), np.array([0.0, 1.0]), mu=0.8, max_reach=1.2)
HAND = Contact("hand", np.array([0.6, 1.8]), np.array([0.0, -1.0]), mu=0.5)
# Pendulum motion x(t) = c_x + A cosh(w t) + B sinh(w t): passes over the foot.
LIP_A, LIP_B, LIP_DURATION = -0.3, 0.35, 0.8

# Static stance: CoM on an arc through (0.3, 1.0), a board leaning behind.
BOARD = Contact("board", np.array([0.9, 0.9]), unit_normal(160.0), mu=0.7)
STANCE_COM = np.array([0.3, 1.0])


def lip_line() -> Polyline:
    return Polyline([[-0.5, -0.5 * SLOPE + OFFSET], [0.5, 0.5 * SLOPE + OFFSET]])


def lip_closed_form(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, xd, xdd [m, m/s, m/s^2] of the pendulum: xdd = (g/D)(x - c_x), docs/physics.md §4."""
    height = OFFSET + SLOPE * FOOT.position[0] - FOOT.position[1]  # D
    w = math.sqrt(GRAVITY / height)
    x = FOOT.position[0] + LIP_A * np.cosh(w * t) + LIP_B * np.sinh(w * t)
    xd = w * (LIP_A * np.sinh(w * t) + LIP_B * np.cosh(w * t))
    xdd = w**2 * (x - FOOT.position[0])
    return x, xd, xdd


def lip_solution(
    n: int = 201,
    split: bool = False,
    with_hand: bool = False,
    status: str = "optimal",
    dense_factor: int = 0,
) -> Solution:
    """One contact, straight path, closed-form inverted-pendulum motion."""
    line = lip_line()

    def samples(count: int, phase_of) -> Samples:
        t = np.linspace(0.0, LIP_DURATION, count)
        x, xd, xdd = lip_closed_form(t)
        stretch = math.hypot(1.0, SLOPE)  # ds/dx on the line
        forces = {"foot": MASS * np.column_stack([xdd, SLOPE * xdd + GRAVITY])}
        if with_hand:
            forces["hand"] = np.zeros((count, 2))
        return Samples.from_path_motion(
            line, t, (x + 0.5) * stretch, xd * stretch, xdd * stretch, phase_of(t), forces
        )

    half = LIP_DURATION / 2
    if split:
        phases = [
            {"name": "early", "contacts": ["foot"], "t0": 0.0, "t1": half},
            {"name": "late", "contacts": ["foot"], "t0": half, "t1": LIP_DURATION},
        ]

        def phase_of(t):
            return (t > half).astype(int)
    else:
        phases = [{"name": "stance", "contacts": ["foot"], "t0": 0.0, "t1": LIP_DURATION}]

        def phase_of(t):
            return np.zeros(t.shape, int)

    contacts = {"foot": FOOT.to_dict()}
    if with_hand:
        contacts["hand"] = HAND.to_dict()
    return Solution(
        problem="lip",
        problem_file=None,
        solver="closed_form",
        status=status,
        message="linear inverted pendulum in closed form",
        mass=MASS,
        gravity=GRAVITY,
        path=line.to_dict(),
        contacts=contacts,
        phases=phases,
        samples=samples(n, phase_of),
        dense=samples(dense_factor * (n - 1) + 1, phase_of) if dense_factor else None,
    )


def stance_forces(com: np.ndarray, tension: float) -> tuple[np.ndarray, np.ndarray]:
    """Foot and board forces [N] (2,) holding the CoM at rest with tension f_t [N].

    Rows: x force, z force, y moment about the CoM, tension (docs/physics.md §2 and §6).
    """
    c1, c2 = FOOT.position, BOARD.position
    e12 = (c2 - c1) / np.linalg.norm(c2 - c1)
    r1, r2 = c1 - com, c2 - com
    A = np.array(
        [
            [1.0, 0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0, 1.0],
            [r1[1], -r1[0], r2[1], -r2[0]],
            [e12[0], e12[1], -e12[0], -e12[1]],
        ]
    )
    f = np.linalg.solve(A, np.array([0.0, WEIGHT, 0.0, tension]))
    return f[:2], f[2:]


def stance_solution(
    tension=500.0, n: int = 11, com: np.ndarray = STANCE_COM, status: str = "optimal", arc: bool = True
) -> Solution:
    """CoM at rest between the foot and the board; ``tension`` [N] scalar or (n,)."""
    tension = np.broadcast_to(np.asarray(tension, float), (n,)).copy()
    if arc:
        path = CircularArc((0.3, 0.0), 1.0, (120.0, 60.0))
        s_com = math.radians(30.0)
    else:
        path = Polyline([[com[0] - 0.2, com[1]], [com[0] + 0.2, com[1]]])
        s_com = 0.2
    foot = np.empty((n, 2))
    board = np.empty((n, 2))
    for k in range(n):
        foot[k], board[k] = stance_forces(com, tension[k])
    samples = Samples.from_path_motion(
        path,
        np.linspace(0.0, 1.0, n),
        np.full(n, s_com),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n, int),
        {"foot": foot, "board": board},
        tension=tension,
    )
    return Solution(
        problem="stance",
        problem_file="problems/stance.toml",
        solver="closed_form",
        status=status,
        message="static two-contact stance",
        mass=MASS,
        gravity=GRAVITY,
        path=path.to_dict(),
        contacts={"foot": FOOT.to_dict(), "board": BOARD.to_dict()},
        phases=[{"name": "stance", "contacts": ["foot", "board"], "t0": 0.0, "t1": 1.0}],
        samples=samples,
    )


def corner_solution(shift: float = 0.0) -> Solution:
    """Constant speed through a polyline corner: two samples share the corner's t.

    The second copy of the corner sample is moved ``shift`` [m] along the path.
    """
    path = Polyline([[0.0, 1.0], [0.5, 1.0], [1.0, 1.2]], corner_rule="leg_impulse")
    speed = 0.8  # [m/s]
    s = np.concatenate([np.linspace(0.0, 0.5, 11), np.linspace(0.5, path.s_max, 11)])
    t = s / speed
    s[11] += shift
    corner = path.corners()[0]
    direction = np.vstack([np.tile(corner.t_in, (11, 1)), np.tile(corner.t_out, (11, 1))])
    p = path.position(s)
    v = speed * direction
    n = s.size
    foot = Contact("foot", np.array([0.5, 0.0]), np.array([0.0, 1.0]), mu=0.8)
    force = np.tile([0.0, WEIGHT], (n, 1))
    r = foot.position - p
    moment = r[:, 1] * force[:, 0] - r[:, 0] * force[:, 1]
    samples = Samples(
        t=t, s=s, x=p[:, 0], z=p[:, 1], xd=v[:, 0], zd=v[:, 1], xdd=np.zeros(n), zdd=np.zeros(n),
        phase=np.zeros(n, int), moment=moment, tension=np.full(n, np.nan), forces={"foot": force},
    )
    impulse = MASS * speed * (corner.t_out - corner.t_in)
    return Solution(
        problem="corner", problem_file=None, solver="closed_form", status=Status.FEASIBLE,
        message="constant speed through a corner", mass=MASS, gravity=GRAVITY, path=path.to_dict(),
        contacts={"foot": foot.to_dict()},
        phases=[{"name": "walk", "contacts": ["foot"], "t0": 0.0, "t1": float(t[-1])}],
        samples=samples,
        corner_impulses=[{"s": 0.5, "speed_before": speed, "speed_after": speed, "impulse": impulse}],
    )


def leg_direction(sol: Solution, k: int) -> np.ndarray:
    """Unit vector from the CoM at sample k towards the foot."""
    r = FOOT.position - sol.samples.position[k]
    return r / np.linalg.norm(r)


# ---------------------------------------------------------------------------
# the valid solutions


def test_from_path_motion_reproduces_the_closed_form():
    sol = lip_solution()
    smp = sol.samples
    x, xd, xdd = lip_closed_form(smp.t)
    np.testing.assert_allclose(smp.x, x, atol=1e-12)
    np.testing.assert_allclose(smp.z, SLOPE * x + OFFSET, atol=1e-12)
    np.testing.assert_allclose(smp.xd, xd, atol=1e-12)
    np.testing.assert_allclose(smp.zd, SLOPE * xd, atol=1e-12)
    np.testing.assert_allclose(smp.xdd, xdd, atol=1e-12)
    np.testing.assert_allclose(smp.zdd, SLOPE * xdd, atol=1e-12)
    assert np.isnan(smp.tension).all() and not smp.moment.any()
    # The pendulum force M(a + g) lies along the leg: its moment about the CoM
    # vanishes because (g/D) D = g (docs/physics.md §4).
    r = FOOT.position - smp.position
    f = smp.forces["foot"]
    torque = r[:, 1] * f[:, 0] - r[:, 0] * f[:, 1]
    assert np.max(np.abs(torque)) < 1e-11 * WEIGHT
    assert np.ptp(smp.x) > 0.5 and np.ptp(np.abs(f[:, 0])) > 100  # a real motion, forces far from vertical


def test_pendulum_passes_every_invariant():
    report = lip_solution().check()
    assert report.passed, report.summary()
    assert list(report.residuals) == list(INVARIANTS)
    assert report.violations == [] and report.worst is None
    assert report.residuals["balance_force"] < 1e-10
    assert report.residuals["balance_moment"] < 1e-10
    assert report.residuals["cone"] == 0.0 and report.residuals["reach"] == 0.0
    assert report.residuals["path"] < 1e-12
    assert 0 < report.residuals["kinematics"] < 1e-3
    assert report.tolerances["balance_force"] == pytest.approx(1e-6 * WEIGHT)
    assert report.tolerances["balance_moment"] == pytest.approx(1e-6 * WEIGHT * 1.0)
    assert report.tolerances["kinematics"] == 0.02
    assert report.units["balance_moment"] == "N m"


def test_kinematic_residual_converges_at_second_order():
    # The accumulated trapezoid error of exact samples is -(dt^2/12) [q''(t)]:
    # halving dt divides the worst kinematic residual by 4.
    coarse = lip_solution(n=101).check().residuals["kinematics"]
    fine = lip_solution(n=201).check().residuals["kinematics"]
    assert coarse / fine == pytest.approx(4.0, rel=0.05)


def test_static_stance_passes_with_its_tension():
    sol = stance_solution(tension=500.0)
    report = sol.check()
    assert report.passed, report.summary()
    assert report.residuals["tension"] < 1e-9
    assert report.residuals["balance_force"] < 1e-9
    assert report.residuals["balance_moment"] < 1e-9
    assert report.residuals["kinematics"] == 0.0
    f1, f2 = sol.samples.forces["foot"][0], sol.samples.forces["board"][0]
    np.testing.assert_allclose(f1 + f2, [0.0, WEIGHT], atol=1e-9)
    assert np.all(FOOT.margins(f1) > 100) and np.all(BOARD.margins(f2) > 40)


def test_shared_time_at_a_corner_is_skipped_but_positions_must_match():
    good = corner_solution().check()
    assert good.passed, good.summary()
    assert good.residuals["kinematics"] < 1e-12
    bad = corner_solution(shift=1e-4).check()
    assert bad.failed == ["kinematics"]
    v = bad.violation("kinematics")
    assert v.sample == 10 and v.value == pytest.approx(1e-4, rel=1e-6) and v.tolerance == 1e-6
    assert "share a time" in v.message


# ---------------------------------------------------------------------------
# each corruption fails its invariant and only that one


def test_force_balance_error_is_named():
    sol = lip_solution()
    # A push along the leg changes no moment: only the force balance breaks.
    sol.samples.forces["foot"][17] += 5.0 * leg_direction(sol, 17)
    report = sol.check()
    assert not report.passed and report.failed == ["balance_force"]
    v = report.violation("balance_force")
    assert (v.sample, v.phase, v.contact) == (17, "stance", None)
    assert v.value == pytest.approx(5.0, rel=1e-9)
    assert "sample 17 (phase stance" in v.message and "off by 5 N" in v.message


def test_moment_balance_error_is_named():
    sol = lip_solution()
    sol.samples.moment[40] = 3.0
    report = sol.check()
    assert report.failed == ["balance_moment"]
    v = report.worst
    assert v.invariant == "balance_moment" and v.sample == 40
    assert v.value == pytest.approx(3.0, abs=1e-9)


def test_friction_violation_names_contact_row_and_sample():
    tension = np.full(11, 500.0)
    tension[6] = 2000.0  # pushes the board so hard along its surface that friction gives
    sol = stance_solution(tension=tension)
    report = sol.check()
    assert report.failed == ["cone"]
    v = report.violation("cone")
    margins = BOARD.margins(sol.samples.forces["board"][6])
    row = BOARD.row_names[int(np.argmin(margins))]
    assert row == "friction+"
    assert (v.contact, v.sample, v.phase) == ("board", 6, "stance")
    assert v.value == pytest.approx(-margins.min(), rel=1e-12)
    expected = f"friction+ of board at sample 6 (phase stance, t = 0.6 s) short by {-margins.min():.1f} N"
    assert v.message == expected


def test_wrong_tension_is_named():
    sol = stance_solution()
    sol.samples.tension[3] += 50.0
    report = sol.check()
    assert report.failed == ["tension"]
    v = report.violation("tension")
    assert (v.sample, v.contact) == (3, "foot,board")
    assert v.value == pytest.approx(50.0, rel=1e-9)


def test_tension_outside_the_embedded_limits_is_named():
    """limits.tension is an invariant of the check (SOLUTION_SCHEMA.md): a feasible answer whose
    tension leaves it fails, naming sample and contacts; an infeasible one reports it uncounted."""
    sol = stance_solution(tension=np.linspace(450.0, 550.0, 11))
    sol.limits = Limits((0.0, 520.0))
    report = sol.check()
    assert report.failed == ["tension_limits"]
    v = report.violation("tension_limits")
    assert (v.sample, v.contact) == (10, "foot,board") and v.value == pytest.approx(30.0, rel=1e-9)
    assert "is 550.0 N, above its upper limit 520.0 N (limits.tension) by 30 N" in v.message
    sol.limits = Limits((460.0, 600.0))
    assert sol.check().violation("tension_limits").sample == 0  # 450 N, below 460 N
    sol.limits = Limits(None)
    assert sol.check().passed
    infeasible = stance_solution(tension=600.0, status="infeasible")
    infeasible.limits = Limits((0.0, 520.0))
    report = infeasible.check()
    assert report.passed and "tension_limits" in report.not_counted
    assert report.residuals["tension_limits"] == pytest.approx(80.0)


def test_limits_round_trip_and_old_files_without_them_load():
    sol = stance_solution()
    sol.limits = {"tension": [-100.0, 900.0]}
    d = sol.to_dict()
    assert d["limits"] == {"tension": [-100.0, 900.0]}
    assert list(d).index("limits") == list(d).index("phases") + 1
    assert Solution.from_dict(d) == sol
    old = {k: v for k, v in d.items() if k != "limits"}
    loaded = Solution.from_dict(old)
    assert loaded.limits is None and loaded.check().passed
    for bad, match in (([1.0], r"^limits\.tension must be \[lo, hi\] or null"),
                       ([5.0, 1.0], r"^limits\.tension must have lo <= hi"),
                       (["a", 1.0], r"^limits\.tension\[0\] ")):
        with pytest.raises(SolutionFormatError, match=match):
            Solution.from_dict({**d, "limits": {"tension": bad}})


def test_scaled_velocity_breaks_kinematics():
    sol = lip_solution()
    sol.samples.xd *= 1.1
    report = sol.check()
    assert report.failed == ["kinematics"]
    v = report.violation("kinematics")
    # x drifts from the integral of 1.1 xd by about a tenth of its travel.
    assert 0.08 < v.value < 0.12
    assert v.message.startswith("x drifts from the integral of xd")


def test_time_running_backwards_is_named():
    sol = lip_solution()
    sol.samples.t[50] = sol.samples.t[48]
    v = sol.check().violation("kinematics")
    assert v.sample == 49 and "backwards" in v.message


def test_force_on_an_inactive_contact_is_named():
    sol = lip_solution(with_hand=True)
    assert sol.check().passed
    # Move 3 N from the foot to the idle hand, along the line between them:
    # force and moment balance still hold, the foot stays inside its cone.
    d = HAND.position - FOOT.position
    f = 3.0 * d / np.linalg.norm(d)
    sol.samples.forces["hand"][25] += f
    sol.samples.forces["foot"][25] -= f
    report = sol.check()
    assert report.failed == ["phases"]
    v = report.violation("phases")
    assert (v.contact, v.sample) == ("hand", 25)
    assert v.value == pytest.approx(3.0, rel=1e-12)
    assert "hand is not active at sample 25" in v.message


def test_sample_off_the_path_is_named():
    sol = lip_solution()
    # Moving the CoM along the leg keeps the moment balance: only the path breaks.
    shift = 1e-4 * -leg_direction(sol, 17)
    sol.samples.x[17] += shift[0]
    sol.samples.z[17] += shift[1]
    report = sol.check()
    assert report.failed == ["path"]
    v = report.violation("path")
    line_dir = np.array([1.0, SLOPE]) / math.hypot(1.0, SLOPE)
    off_line = abs(shift[0] * line_dir[1] - shift[1] * line_dir[0])
    assert v.sample == 17 and v.value == pytest.approx(1e-4, rel=1e-6)
    assert off_line > 0.9e-4  # the closest-point distance, checked by the same invariant
    assert "from p(s" in v.message


def test_sample_outside_its_phase_time_range_is_named():
    sol = lip_solution(split=True)
    assert sol.check().passed
    sol.samples.phase[150] = 0  # t = 0.6 s, but "early" ends at 0.4 s
    report = sol.check()
    assert report.failed == ["phases"]
    v = report.violation("phases")
    assert (v.sample, v.phase) == (150, "early")
    assert v.value == pytest.approx(0.2, rel=1e-9)


def test_invalid_phase_index_is_named():
    sol = lip_solution()
    sol.samples.phase[5] = 3
    v = sol.check().violation("phases")
    assert v.sample == 5 and v.phase is None and "outside 0..0" in v.message


def test_infeasible_answer_reports_cones_without_failing_on_them():
    tension = np.full(11, 500.0)
    tension[6] = 2000.0
    report = stance_solution(tension=tension, status="infeasible").check()
    assert report.passed
    assert "cone" in report.not_counted and "reach" in report.not_counted
    assert report.violation("cone").sample == 6
    assert report.residuals["cone"] > 200
    assert "not counted" in report.summary()
    # Balance still counts on an infeasible answer.
    sol = stance_solution(status="infeasible")
    sol.samples.moment[2] = 1.0
    assert not sol.check().passed


def test_summary_lists_every_invariant_and_the_worst():
    tension = np.full(11, 500.0)
    tension[6] = 2000.0
    report = stance_solution(tension=tension).check()
    text = report.summary()
    for name in INVARIANTS:
        assert name in text
    assert "FAILED: cone" in text
    assert "worst: friction+ of board at sample 6" in text
    assert isinstance(report, CheckReport)


def test_dense_block_is_checked_on_request():
    sol = lip_solution(n=51, dense_factor=4)
    report = sol.check(dense=True)
    assert report.passed, report.summary()
    assert report.residuals["dense.cone"] == 0.0 and report.residuals["dense.balance_force"] < 1e-10
    sol.dense.forces["foot"][30] += [700.0, 0.0]
    assert sol.check().passed  # the nodes are untouched
    report = sol.check(dense=True)
    assert set(report.failed) == {"dense.balance_force", "dense.balance_moment", "dense.cone"}
    assert report.violation("dense.cone").sample == 30
    assert "dense sample 30" in report.violation("dense.cone").message
    with pytest.raises(SolutionFormatError, match="dense is absent"):
        lip_solution().check(dense=True)


@settings(max_examples=40, deadline=None)
@given(
    com_x=st.floats(0.05, 0.7),
    com_z=st.floats(0.6, 1.3),
    tension=st.floats(-600.0, 2500.0),
)
def test_cone_verdict_agrees_with_the_direct_force_check(com_x, com_z, tension):
    com = np.array([com_x, com_z])
    sol = stance_solution(tension=tension, n=3, com=com, arc=False)
    report = sol.check()
    assert report.residuals["balance_force"] < 1e-9 * WEIGHT
    assert report.residuals["balance_moment"] < 1e-9 * WEIGHT
    assert report.residuals["tension"] < 1e-9 * WEIGHT
    f1, f2 = stance_forces(com, tension)
    worst_foot, worst_board = -FOOT.margins(f1).min(), -BOARD.margins(f2).min()
    shortfall = max(worst_foot, worst_board)
    overreach = np.linalg.norm(com - FOOT.position) - FOOT.max_reach
    assume(abs(shortfall - FORCE_TOL) > 0.01 * FORCE_TOL and abs(overreach - 1e-6) > 1e-8)
    expected = {name for name, bad in (("cone", shortfall > FORCE_TOL), ("reach", overreach > 1e-6)) if bad}
    assert set(report.failed) == expected
    if "cone" in expected:
        v = report.violation("cone")
        assert v.contact == ("foot" if worst_foot > worst_board else "board")
        assert v.value == pytest.approx(shortfall, rel=1e-9, abs=1e-9)
    if "reach" in expected:
        assert report.violation("reach").value == pytest.approx(overreach, rel=1e-9)


# ---------------------------------------------------------------------------
# JSON


def rich_solution() -> Solution:
    sol = stance_solution()
    sol.transitions = [{"from": "a", "to": "b", "s": 0.3, "speed": 1.1, "method": "exact"}]
    sol.objective = {"name": "effort", "value": np.float64(1234.5)}
    sol.metrics = {"max_cone_violation_N": 0.0, "duration_s": 1.0}
    sol.solve = {"backend": "ipopt", "iterations": np.int64(37), "converged": True}
    sol.band = {"s": np.array([0.0, 0.5]), "speed_lo": [0.0, 0.1], "speed_hi": [1.0, 1.2], "phase": [0, 0]}
    sol.extra = {"notes": {"seed": 3, "tags": ["a", "b"]}, "git": "abc123"}
    sol.samples.extra = {"speed": np.zeros(11)}
    sol.validate()
    return sol


def test_round_trip_preserves_everything():
    for sol in (rich_solution(), lip_solution(dense_factor=2, n=21), corner_solution()):
        d = sol.to_dict()
        assert next(iter(d)) == "schema" and d["schema"] == "mcsynth.solution/1"
        text = json.dumps(d, allow_nan=False)  # JSON-safe: no numpy, no NaN
        back = Solution.from_dict(json.loads(text))
        assert back == sol
        assert back.to_dict() == d
        np.testing.assert_array_equal(back.samples.t, sol.samples.t)
    rich = Solution.from_dict(rich_solution().to_dict())
    assert rich.extra == {"notes": {"seed": 3, "tags": ["a", "b"]}, "git": "abc123"}
    assert rich.samples.extra == {"speed": [0.0] * 11}
    assert rich.solve.iterations == 37 and rich.status is Status.OPTIMAL


def test_nan_tension_becomes_null_and_back():
    sol = lip_solution(n=11)
    d = sol.to_dict()
    assert d["samples"]["tension"] == [None] * 11
    back = Solution.from_dict(d)
    assert np.isnan(back.samples.tension).all() and back.samples.tension.shape == (11,)


def test_written_file_round_trips_and_has_no_nan_tokens(tmp_path):
    sol = lip_solution(n=11)
    sol.metrics = {"worst_margin_N": float("nan")}
    target = sol.write(tmp_path / "solution.json")
    text = target.read_text()
    for token in ("NaN", "Infinity"):
        assert token not in text
    assert json.loads(text)["metrics"]["worst_margin_N"] is None
    assert text.lstrip().startswith('{\n "schema": "mcsynth.solution/1"')
    back = Solution.read(target)
    assert back.samples == sol.samples and back.check().passed
    assert sol.write(tmp_path) == tmp_path / "solution.json"  # a folder takes solution.json
    assert Solution.read(tmp_path).problem == "lip"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["solution.json"]


def test_infinity_is_refused_naming_the_field(tmp_path):
    sol = lip_solution(n=11)
    sol.metrics = {"max_cone_violation_N": float("inf")}
    with pytest.raises(SolutionFormatError, match=r"metrics\.max_cone_violation_N is inf"):
        sol.to_dict()
    with pytest.raises(SolutionFormatError, match="metrics"):
        sol.write(tmp_path / "solution.json")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("failing", ["replace", "fsync"])
def test_write_is_atomic(tmp_path, monkeypatch, failing):
    target = tmp_path / "solution.json"
    first = lip_solution(n=11)
    first.write(target)
    before = target.read_text()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, failing, boom)
    second = stance_solution()
    with pytest.raises(OSError, match="disk full"):
        second.write(target)
    assert target.read_text() == before  # the old file is untouched
    with pytest.raises(OSError, match="disk full"):
        second.write(tmp_path / "new.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["solution.json"]  # no temp, no new file


def _broken(case: str) -> dict:
    d = lip_solution(n=11).to_dict()
    if case.startswith("stance"):
        d = stance_solution().to_dict()
    smp = d["samples"]
    edits = {
        "no samples": lambda: d.pop("samples"),
        "schema": lambda: d.update(schema="other/2"),
        "status": lambda: d.update(status="great"),
        "mass": lambda: d.update(mass=-1.0),
        "x length": lambda: smp.update(x=smp["x"][:-1]),
        "x null": lambda: smp["x"].__setitem__(3, None),
        "x text": lambda: smp["x"].__setitem__(3, "a"),
        "phase float": lambda: smp["phase"].__setitem__(0, 0.5),
        "force pair": lambda: smp["forces"]["foot"].__setitem__(2, [1.0]),
        "tension one contact": lambda: smp["tension"].__setitem__(0, 5.0),
        "stance tension null": lambda: smp["tension"].__setitem__(0, None),
        "mu": lambda: d["contacts"]["foot"].update(mu=0.0),
        "position": lambda: d["contacts"]["foot"].pop("position"),
        "phase contact": lambda: d["phases"][0].update(contacts=["nobody"]),
        "phase t1": lambda: d["phases"][0].update(t1="late"),
        "path": lambda: d["path"].update(points=[[0.0, 0.0]]),
        "forces unknown": lambda: smp["forces"].update(ghost=smp["forces"]["foot"]),
        "dense": lambda: d.update(dense={"t": []}),
    }
    edits[case]()
    return d


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("no samples", r"^samples is missing"),
        ("schema", r"^schema must be 'mcsynth.solution/1'"),
        ("status", r"^status must be one of optimal, "),
        ("mass", r"^mass must be > 0"),
        ("x length", r"^samples\.x has 10 values, expected 11"),
        ("x null", r"^samples\.x\[3\] must be finite"),
        ("x text", r"^samples\.x\[3\] must be a number or null"),
        ("phase float", r"^samples\.phase\[0\] must be an integer"),
        ("force pair", r"^samples\.forces\.foot\[2\] must be a pair"),
        ("tension one contact", r"^samples\.tension\[0\] must be null"),
        ("stance tension null", r"^samples\.tension\[0\] is null, but phase 'stance' has two contacts"),
        ("mu", r"^contacts\.foot\.mu must be > 0"),
        ("position", r"^contacts\.foot\.position is missing"),
        ("phase contact", r"^phases\[0\]\.contacts names 'nobody'"),
        ("phase t1", r"^phases\[0\]\.t1 must be a number"),
        ("path", r"^path\.points needs at least 2 points"),
        ("forces unknown", r"^samples\.forces names contacts \['ghost'\]"),
        ("dense", r"^dense\.s is missing"),
    ],
)
def test_from_dict_names_the_broken_field(case, message):
    with pytest.raises(SolutionFormatError, match=message) as info:
        Solution.from_dict(_broken(case))
    assert info.value.field  # the dotted field, for tools


def test_read_rejects_nan_tokens_and_non_json(tmp_path):
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(lip_solution(n=3).to_dict()).replace("null", "NaN", 1))
    with pytest.raises(SolutionFormatError, match="holds the token NaN"):
        Solution.read(bad)
    bad.write_text("{ not json")
    with pytest.raises(SolutionFormatError, match="is not JSON"):
        Solution.read(bad)
    with pytest.raises(SolutionFormatError, match="cannot be read"):
        Solution.read(tmp_path / "missing.json")


def test_construction_refuses_bad_samples():
    sol = lip_solution(n=11)
    smp = sol.samples
    with pytest.raises(SolutionFormatError, match=r"samples\.x\[2\] must be finite, got inf"):
        Samples(
            t=smp.t, s=smp.s, x=np.where(np.arange(11) == 2, np.inf, smp.x), z=smp.z, xd=smp.xd,
            zd=smp.zd, xdd=smp.xdd, zdd=smp.zdd, phase=smp.phase, moment=smp.moment,
            tension=smp.tension, forces=smp.forces,
        )
    with pytest.raises(SolutionFormatError, match=r"samples\.sdot has 3 values, expected 11"):
        Samples.from_path_motion(lip_line(), smp.t, smp.s, np.zeros(3), np.zeros(11), smp.phase, smp.forces)
    with pytest.raises(SolutionFormatError, match="samples is empty, but the status is optimal"):
        empty = Samples(*(np.zeros(0) for _ in range(11)), forces={"foot": np.zeros((0, 2))})
        Solution(
            problem="x", problem_file=None, solver="t", status="optimal", message="", mass=MASS,
            gravity=GRAVITY, path=lip_line().to_dict(), contacts={"foot": FOOT.to_dict()},
            phases=[{"name": "p", "contacts": ["foot"], "t0": 0.0, "t1": 1.0}], samples=empty,
        )
    assert lip_solution(status="failed").is_feasible_status is False
    assert lip_solution(status="feasible").is_feasible_status is True


# ---------------------------------------------------------------------------
# typed blocks: each record's JSON form reads back to the same record

_finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
_name = st.text("abcdefgh_", min_size=1, max_size=8)
_optional = st.one_of(st.none(), _finite)
_plain_json = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-1000, 1000), _finite, _name),
                           lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                   st.dictionaries(_name, inner, max_size=3)), max_leaves=6)


def _unknown_keys(known):
    """Further keys a newer writer might add: any JSON value, under names the block does not know."""
    return st.dictionaries(_name.filter(lambda k: k not in known), _plain_json, max_size=3)


_transitions = st.builds(
    Transition, from_phase=_name, to_phase=_name, s=_finite, speed=_finite,
    method=st.sampled_from(["exact", "fixed", "nlp"]), t=_optional, speed_after=_optional,
    polyfit=st.one_of(st.none(), st.builds(Polyfit, _finite, _finite, st.booleans())),
    extra=_unknown_keys(Transition._KEYS),
)
_phases = st.builds(Phase, name=_name, contacts=st.lists(_name, min_size=1, max_size=2).map(tuple), t0=_finite,
                    t1=_finite, extra=_unknown_keys(Phase._KEYS))
_corner_impulses = st.builds(
    CornerImpulse, s=_finite, speed_before=_finite, speed_after=_finite, impulse=st.tuples(_finite, _finite),
    t=_optional, vertex=st.one_of(st.none(), st.integers(0, 99)),
    rule=st.one_of(st.none(), st.sampled_from(["keep_xdot", "keep_zdot", "leg_impulse"])),
    extra=_unknown_keys(CornerImpulse._KEYS),
)
_objectives = st.builds(Objective, _name, _finite, st.one_of(st.none(), st.sampled_from(["N^2 s", "s"])),
                        _unknown_keys(("name", "value", "unit")))
_metrics = st.builds(Metrics, max_cone_violation_N=_optional, duration_s=_optional, epsilon_s=_optional,
                     refinement_rounds=st.one_of(st.none(), st.integers(0, 9)),
                     objective_terms=st.one_of(st.none(), st.dictionaries(_name, _finite, max_size=3)),
                     details=_unknown_keys({f.name for f in dataclasses.fields(Metrics)}))
_starts = st.lists(st.one_of(
    st.builds(Start, _name, st.sampled_from(["optimal", "infeasible"]), objective=_finite, wall_time_s=_optional),
    st.builds(Start, _name, st.just("error"), message=_name)), max_size=3).map(tuple)
_pair = st.tuples(_finite, _finite)
_search = st.builds(
    SearchRecord, objective=st.sampled_from(["effort", "time"]), cells_tried=st.integers(0, 99),
    cells_solved=st.integers(0, 99), cells_screened=st.integers(0, 99), cells_feasible=st.integers(0, 99),
    nodes_per_phase=st.integers(1, 99), wall_time_s=_finite,
    screen_nodes_per_phase=st.one_of(st.none(), st.integers(0, 20)), cells_on_screen=st.one_of(st.none(),
                                                                                           st.integers(0, 99)),
    best_value=_optional,
    best_cell=st.one_of(st.none(), st.builds(SearchCell, st.lists(_finite, max_size=3).map(tuple),
                                             st.dictionaries(_name, _pair, max_size=2))),
    map=st.one_of(st.none(), st.integers(0, 4).flatmap(lambda n: st.builds(
        SearchMap, st.dictionaries(_name, _pair, max_size=2), st.lists(_pair, min_size=n, max_size=n).map(tuple),
        st.lists(_optional, min_size=n, max_size=n).map(tuple),
        st.lists(st.sampled_from(["grid", "refine"]), min_size=n, max_size=n).map(tuple),
        st.one_of(st.none(), st.lists(_optional, min_size=n, max_size=n).map(tuple))))),
    starts=st.one_of(st.none(), _starts), nlp_improvement=_optional,
)
_solve_infos = st.builds(
    SolveInfo, backend=st.sampled_from(["ipopt", "recursion", "clarabel-socp"]),
    iterations=st.one_of(st.none(), st.integers(0, 999)), wall_time_s=_optional, converged=st.booleans(),
    return_status=st.one_of(st.none(), _name), warm_start_from=st.one_of(st.none(), _name),
    attempts=st.one_of(st.none(), st.lists(st.dictionaries(_name, _plain_json, max_size=2), max_size=2).map(tuple)),
    starts=st.one_of(st.none(), _starts), search=st.one_of(st.none(), _search),
    # a backend's figures, schema-known (program_value may be null) or not
    details=st.dictionaries(
        st.sampled_from(["grid_points", "program_value", "switch_s", "min_duration"])
        | _name.filter(lambda k: k not in {f.name for f in dataclasses.fields(SolveInfo)}), _plain_json, max_size=4),
)
_limits = st.builds(Limits, st.one_of(st.none(), _pair.map(sorted).map(tuple)))


@settings(max_examples=60, deadline=None)
@given(block=st.one_of(_phases, _transitions, _corner_impulses, _objectives, _metrics, _solve_infos, _search, _limits))
def test_every_block_reads_back_from_its_json_form(block):
    text = json.dumps(block.to_dict(), allow_nan=False)
    back = type(block).from_dict(json.loads(text))
    assert back == block
    assert json.dumps(back.to_dict()) == text  # the same keys in the same order


def test_the_solve_block_writes_the_schema_order_whatever_the_order_given():
    info = SolveInfo(backend="clarabel-socp", iterations=24, wall_time_s=0.5, converged=True,
                     search=SearchRecord("effort", 3, 2, 1, 2, 30, 0.1),
                     details={"min_duration": {"floors": {"flight": 0.15}}, "grid_points": 90})
    assert list(info.to_dict()) == ["backend", "iterations", "wall_time_s", "converged", "grid_points",
                                    "min_duration", "search"]
    assert SolveInfo().to_dict() == {}  # a hand-made solution's empty block stays empty
    later = info.with_(warm_start_from="recursion", switch_s_given=[0.3])
    assert later.warm_start_from == "recursion" and later.detail("switch_s_given") == [0.3]
    assert info.warm_start_from is None  # records are frozen: with_ makes a copy
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.backend = "osqp"


@settings(max_examples=25, deadline=None)
@given(transitions=st.lists(_transitions, max_size=3), objective=st.one_of(st.none(), _objectives),
       metrics=_metrics, solve=_solve_infos)
def test_a_solution_with_any_blocks_round_trips_through_its_file(tmp_path_factory, transitions, objective,
                                                                  metrics, solve):
    sol = stance_solution()
    sol.transitions, sol.objective, sol.metrics, sol.solve = transitions, objective, metrics, solve
    target = sol.write(tmp_path_factory.mktemp("blocks") / "solution.json")
    back = Solution.read(target)
    assert back == sol
    assert (back.transitions, back.objective, back.metrics, back.solve) == (transitions, objective, metrics, solve)
    again = back.write(target.with_name("again.json"))
    assert again.read_bytes() == target.read_bytes()


def test_a_block_given_in_its_json_form_is_read_naming_the_field():
    sol = stance_solution()
    sol.transitions = [{"from": "a", "to": "b", "s": 0.3, "speed": 1.1, "method": "fixed"}]
    assert sol.transitions == [Transition("a", "b", 0.3, 1.1, "fixed")]
    with pytest.raises(SolutionFormatError, match=r"transitions\[0\]\.speed is missing"):
        sol.transitions = [{"from": "a", "to": "b", "s": 0.3}]
    sol.phases = [{"name": ph.name, "contacts": list(ph.contacts), "t0": ph.t0, "t1": ph.t1} for ph in sol.phases]
    assert all(isinstance(ph, Phase) for ph in sol.phases)
    with pytest.raises(SolutionFormatError, match=r"phases\[0\]\.contacts must be a list of contact names"):
        sol.phases = [{"name": "p", "contacts": "foot", "t0": 0.0, "t1": 1.0}]
    sol.corner_impulses = [{"s": 0.5, "t": 1.2, "vertex": 1, "rule": "keep_xdot", "speed_before": 1.0,
                            "speed_after": 0.9, "impulse": [0.0, -7.0]}]
    assert sol.corner_impulses == [CornerImpulse(0.5, 1.0, 0.9, (0.0, -7.0), t=1.2, vertex=1, rule="keep_xdot")]
    with pytest.raises(SolutionFormatError, match=r"corner_impulses\[0\]\.impulse must be a pair"):
        sol.corner_impulses = [{"s": 0.5, "speed_before": 1.0, "speed_after": 0.9, "impulse": 7.0}]
    with pytest.raises(SolutionFormatError, match=r"solve\.search\.cells_tried must be a number"):
        sol.solve = {"backend": "qp", "search": {"objective": "effort", "cells_tried": "many"}}
    with pytest.raises(SolutionFormatError, match=r"limits\.tension must have lo <= hi"):
        sol.limits = {"tension": [5.0, 1.0]}
    with pytest.raises(SolutionFormatError, match="objective must be an object or null"):
        sol.objective = 3.0


@pytest.mark.parametrize("name", [n for n, _, _ in __import__("problems").list_problems()])
def test_every_shipped_baseline_answer_round_trips_byte_for_byte(tmp_path, name):
    """The recursion's answer of each shipped problem: written, read, equal, written again the same."""
    from optimizer.recursion.plan import plan
    from problems import load_problem

    sol = plan(load_problem(name)).solution
    first = sol.write(tmp_path / "solution.json")
    back = Solution.read(first)
    assert back == sol and back.transitions == sol.transitions and back.solve == sol.solve
    assert back.write(tmp_path / "again.json").read_bytes() == first.read_bytes()
