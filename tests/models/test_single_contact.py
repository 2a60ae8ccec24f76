"""Tests of models.single_contact (docs/physics.md §4 and §7)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from models.contacts import Contact
from models.errors import McsynthError, ProblemError, SingularConfigurationError
from models.single_contact import (
    AccelerationInterval,
    angle_of_attack,
    attack_denominator,
    board_acceleration_interval,
    com_acceleration,
    path_acceleration,
    reaction_force,
    single_contact_violation,
    straight_segment_acceleration,
)

MASS = 70.0
G = 9.81
FAST = settings(max_examples=60, deadline=None)
coord = st.floats(-2.0, 2.0, allow_nan=False)


def foot(position=(0.0, 0.0), normal=(0.0, 1.0), mu=0.6, **kw) -> Contact:
    return Contact("foot", np.asarray(position, float), np.asarray(normal, float), mu=mu, **kw)


# ---------------------------------------------------------------------------
# Inline path geometry (independent of models.paths)
# ---------------------------------------------------------------------------


def line_by_x(slope: float, intercept: float):
    """z = a x + b with s = x: p' = (1, a), p'' = 0."""

    def geometry(s):
        return np.array([s, slope * s + intercept]), np.array([1.0, slope]), np.zeros(2)

    return geometry


def line_by_arc_length(slope: float, intercept: float, x_start: float):
    """z = a x + b with s the arc length from x = x_start."""
    unit = np.array([1.0, slope]) / math.hypot(1.0, slope)
    start = np.array([x_start, slope * x_start + intercept])

    def geometry(s):
        return start + s * unit, unit, np.zeros(2)

    return geometry


def circle(center, radius: float, theta0: float, by_arc_length: bool):
    """p = c + R (cos th, sin th); th = th0 + s/R (arc length) or th = th0 + s."""
    center = np.asarray(center, float)
    k = 1.0 / radius if by_arc_length else 1.0

    def geometry(s):
        th = theta0 + k * s
        e = np.array([math.cos(th), math.sin(th)])
        t = np.array([-math.sin(th), math.cos(th)])
        return center + radius * e, radius * k * t, -radius * k * k * e

    return geometry


def integrate(geometry, contact, s0, sdot0, t_end, moment=0.0):
    def rhs(_t, y):
        p, dp, ddp = geometry(y[0])
        return [y[1], path_acceleration(p, dp, ddp, y[1] ** 2, contact, MASS, G, moment, s=y[0])]

    t = np.linspace(0.0, t_end, 41)
    sol = solve_ivp(rhs, (0.0, t_end), [s0, sdot0], t_eval=t, method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.t, sol.y[0], sol.y[1]


# ---------------------------------------------------------------------------
# Closed forms on a straight path (docs/physics.md §4, T2.14)
# ---------------------------------------------------------------------------

SLOPE, INTERCEPT = 0.25, 0.95
CONTACT = np.array([0.1, 0.05])
HEIGHT = INTERCEPT + SLOPE * CONTACT[0] - CONTACT[1]  # D of T2.14
BETA = G / HEIGHT


@pytest.mark.parametrize("moment", [0.0, 12.0, -30.0])
@pytest.mark.parametrize("parametrisation", ["x", "arc_length"])
def test_straight_path_orbital_energy_and_closed_form(parametrisation, moment):
    x_start, xdot_start = -0.25, 0.9
    stretch = math.hypot(1.0, SLOPE)
    if parametrisation == "x":
        geometry, s0, sdot0 = line_by_x(SLOPE, INTERCEPT), x_start, xdot_start
    else:
        geometry, s0, sdot0 = line_by_arc_length(SLOPE, INTERCEPT, x_start), 0.0, xdot_start * stretch
    t, s, sdot = integrate(geometry, CONTACT, s0, sdot0, 0.5, moment)
    x = np.array([geometry(si)[0][0] for si in s])
    xdot = sdot * (1.0 if parametrisation == "x" else 1.0 / stretch)

    centre = CONTACT[0] + moment / (MASS * G)  # shifted centre x0 (docs/physics.md §4)
    energy = xdot**2 - BETA * (x - centre) ** 2
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * abs(energy[0])

    omega = math.sqrt(BETA)
    exact = centre + (x_start - centre) * np.cosh(omega * t) + xdot_start / omega * np.sinh(omega * t)
    np.testing.assert_allclose(x, exact, rtol=0, atol=1e-10)


def test_moment_shifts_the_centre_to_an_equilibrium():
    # at x0 = c_x + m_y/(M g) the CoM at rest stays at rest
    moment = 25.0
    x0 = CONTACT[0] + moment / (MASS * G)
    p, dp, ddp = line_by_x(SLOPE, INTERCEPT)(x0)
    assert abs(path_acceleration(p, dp, ddp, 0.0, CONTACT, MASS, G, moment)) < 1e-13
    p, dp, ddp = line_by_x(SLOPE, INTERCEPT)(CONTACT[0])
    assert path_acceleration(p, dp, ddp, 0.0, CONTACT, MASS, G, moment) == pytest.approx(
        -moment / (MASS * HEIGHT), rel=1e-12
    )


@FAST
@given(
    slope=st.floats(-2.0, 2.0),
    intercept=st.floats(-1.0, 2.0),
    cx=coord,
    cz=coord,
    x=coord,
    sdot_sq=st.floats(0.0, 9.0),
    moment=st.floats(-100.0, 100.0),
)
def test_path_acceleration_equals_T2_14_on_a_segment(slope, intercept, cx, cz, x, sdot_sq, moment):
    height = intercept + slope * cx - cz
    assume(abs(height) > 0.05 and abs(x - cx) + abs(slope * x + intercept - cz) > 0.05)
    expected = straight_segment_acceleration(x, (cx, cz), slope, intercept, MASS, G, moment)
    p, dp, ddp = line_by_x(slope, intercept)(x)
    u = path_acceleration(p, dp, ddp, sdot_sq, (cx, cz), MASS, G, moment)
    assert u == pytest.approx(expected, rel=1e-9, abs=1e-9)
    # arc length: the same motion, u scaled by |(1, a)|
    p, dp, ddp = line_by_arc_length(slope, intercept, x)(0.0)
    u_arc = path_acceleration(p, dp, ddp, sdot_sq, (cx, cz), MASS, G, moment)
    assert u_arc == pytest.approx(expected * math.hypot(1.0, slope), rel=1e-9, abs=1e-9)


def test_straight_segment_through_the_contact_raises():
    with pytest.raises(SingularConfigurationError, match="angle of attack zero on the segment"):
        straight_segment_acceleration(0.3, (0.5, 1.0), 0.5, 0.75, MASS, G)


# ---------------------------------------------------------------------------
# Circular arcs centred on the contact: pendulums (T2.15-T2.18)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "theta0, sdot0, by_arc_length",
    [(math.radians(70.0), 1.2, True), (math.radians(-80.0), 2.0, False)],
    ids=["inverted_arc_length", "hanging_by_angle"],
)
def test_arc_about_the_contact_conserves_pendulum_energy(theta0, sdot0, by_arc_length):
    radius = 0.9
    contact = np.array([0.2, 0.1])
    geometry = circle(contact, radius, theta0, by_arc_length)
    _, s, sdot = integrate(geometry, contact, 0.0, sdot0, 0.6)
    speed = sdot * (1.0 if by_arc_length else radius)
    z = np.array([geometry(si)[0][1] for si in s])
    energy = 0.5 * speed**2 + G * z
    assert np.ptp(energy) < 1e-10 * abs(energy[0])
    assert np.ptp(s) > 0.1  # it really moved

    # the reaction force is along the leg (no moment about the CoM)
    for si, sdi in zip(s, sdot, strict=True):
        p, dp, ddp = geometry(si)
        u = path_acceleration(p, dp, ddp, sdi**2, contact, MASS, G)
        f = reaction_force(MASS, G, com_acceleration(dp, ddp, u, sdi**2))
        r = contact - p
        assert abs(r[1] * f[0] - r[0] * f[1]) < 1e-12 * np.linalg.norm(r) * np.linalg.norm(f)


# ---------------------------------------------------------------------------
# General properties
# ---------------------------------------------------------------------------


@FAST
@given(
    p=st.tuples(coord, coord),
    dp=st.tuples(coord, coord),
    ddp=st.tuples(coord, coord),
    c=st.tuples(coord, coord),
    sdot_sq=st.floats(0.0, 10.0),
    moment=st.floats(-50.0, 50.0),
)
def test_moment_balance_holds_for_random_configurations(p, dp, ddp, c, sdot_sq, moment):
    p, dp, ddp, c = map(np.array, (p, dp, ddp, c))
    r = c - p
    assume(np.linalg.norm(r) > 0.05 and np.linalg.norm(dp) > 0.05)
    assume(abs(attack_denominator(p, dp, c)) > 0.05)
    u = path_acceleration(p, dp, ddp, sdot_sq, c, MASS, G, moment)
    f = reaction_force(MASS, G, com_acceleration(dp, ddp, u, sdot_sq))
    balance = r[1] * f[0] - r[0] * f[1]
    assert balance == pytest.approx(moment, abs=1e-9 * (1.0 + np.linalg.norm(r) * np.linalg.norm(f)))


@FAST
@given(p=st.tuples(coord, coord), dp=st.tuples(coord, coord), c=st.tuples(coord, coord))
def test_attack_denominator_is_the_sine_of_the_angle_of_attack(p, dp, c):
    p, dp, c = map(np.array, (p, dp, c))
    assume(np.linalg.norm(p - c) > 1e-3 and np.linalg.norm(dp) > 1e-3)
    alpha = angle_of_attack(p, dp, c)
    assert -math.pi < alpha <= math.pi
    assert attack_denominator(p, dp, c) == pytest.approx(math.sin(alpha), abs=1e-12)
    expected = math.atan2(dp[1], dp[0]) - math.atan2(p[1] - c[1], p[0] - c[0])
    wrapped = math.remainder(expected, 2 * math.pi)
    assert math.cos(alpha - wrapped) == pytest.approx(1.0, abs=1e-12)


def test_angle_of_attack_reference_values():
    contact = np.zeros(2)
    # walking: CoM above the foot moving forward, tangent 90 deg clockwise of the leg
    assert angle_of_attack(np.array([0.0, 1.0]), np.array([1.0, 0.0]), contact) == pytest.approx(-math.pi / 2)
    # tangent antiparallel to p - c: pi, never -pi
    for com, tangent in (([1.0, 0.0], [-1.0, 0.0]), ([-1.0, 0.0], [1.0, 0.0]), ([0.0, -1.0], [0.0, 1.0])):
        assert angle_of_attack(np.array(com), np.array(tangent), contact) == math.pi
    assert angle_of_attack(np.array([1.0, 0.0]), np.array([2.0, 0.0]), contact) == 0.0


def test_singular_tangent_raises_with_the_place():
    contact = foot()
    p, dp, ddp = np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.zeros(2)  # rising along the leg
    with pytest.raises(SingularConfigurationError, match=r"angle of attack zero at s = 0\.25 \(foot"):
        path_acceleration(p, dp, ddp, 1.0, contact, MASS, G, s=0.25)
    # a tangent off the leg by 1e-12 rad is round-off, still singular
    tilted = np.array([1e-12, 1.0])
    with pytest.raises(SingularConfigurationError, match="angle of attack zero"):
        path_acceleration(p, tilted, ddp, 1.0, contact, MASS, G)
    with pytest.raises(SingularConfigurationError, match="CoM on the contact"):
        path_acceleration(np.zeros(2), np.array([1.0, 0.0]), ddp, 1.0, contact, MASS, G, s=0.5)
    with pytest.raises(SingularConfigurationError, match="angle of attack undefined"):
        attack_denominator(np.zeros(2), np.array([1.0, 0.0]), contact)


def test_near_singular_tangent_gives_the_large_finite_closed_form():
    contact = np.zeros(2)
    p, ddp = np.array([0.0, 1.0]), np.zeros(2)
    tilt = 1e-6
    # r = (0, -1), p' = (tilt, 1): r x p' = -tilt, numerator = r_x g = 0, so u = m/(M (-tilt))
    u = path_acceleration(p, np.array([tilt, 1.0]), ddp, 0.0, contact, MASS, G, moment=7.0)
    assert u == pytest.approx(-7.0 / (MASS * tilt), rel=1e-9)


def test_vectorised_input_matches_samples_and_names_the_singular_sample():
    rng = np.random.default_rng(4)
    n = 7
    p = rng.uniform(-1, 1, (n, 2)) + np.array([0.0, 2.0])
    dp = rng.uniform(-1, 1, (n, 2))
    ddp = rng.uniform(-1, 1, (n, 2))
    b = rng.uniform(0, 3, n)
    moment = rng.uniform(-5, 5, n)
    contact = foot()
    u = path_acceleration(p, dp, ddp, b, contact, MASS, G, moment)
    assert u.shape == (n,)
    for k in range(n):
        assert u[k] == pytest.approx(
            path_acceleration(p[k], dp[k], ddp[k], b[k], contact, MASS, G, moment[k])
        )
    acc = com_acceleration(dp, ddp, u, b)
    np.testing.assert_allclose(acc, dp * u[:, None] + ddp * b[:, None])
    dp[4] = p[4]  # tangent along the leg at sample 4
    s = np.linspace(0.0, 0.6, n)
    with pytest.raises(SingularConfigurationError, match=r"at s = 0\.4 \(sample 4\)"):
        path_acceleration(p, dp, ddp, b, contact, MASS, G, moment, s=s)


def test_non_finite_and_bad_input_raise():
    p, dp, ddp = np.array([0.0, 1.0]), np.array([1.0, 0.0]), np.zeros(2)
    with pytest.raises(McsynthError, match="non-finite sdot_sq at s = 0.3"):
        path_acceleration(p, dp, ddp, math.nan, foot(), MASS, G, s=0.3)
    with pytest.raises(McsynthError, match="non-finite dp"):
        path_acceleration(p, np.array([math.inf, 0.0]), ddp, 1.0, foot(), MASS, G)
    with pytest.raises(ProblemError, match="body.mass must be > 0, got 0"):
        path_acceleration(p, dp, ddp, 1.0, foot(), 0.0, G)


def test_casadi_matches_numpy():
    p, dp, ddp = ca.SX.sym("p", 2), ca.SX.sym("dp", 2), ca.SX.sym("ddp", 2)
    b, m = ca.SX.sym("b"), ca.SX.sym("m")
    c = ca.SX.sym("c", 2)
    u = path_acceleration(p, dp, ddp, b, c, MASS, G, m)
    acc = com_acceleration(dp, ddp, u, b)
    force = reaction_force(MASS, G, acc)
    fn = ca.Function(
        "single", [p, dp, ddp, b, m, c], [u, attack_denominator(p, dp, c), angle_of_attack(p, dp, c), force]
    )
    # the contact given as a Contact (numeric) with a symbolic CoM
    fixed = ca.Function(
        "fixed", [p, dp, ddp, b], [path_acceleration(p, dp, ddp, b, foot((0.1, -0.2)), MASS, G)]
    )
    rng = np.random.default_rng(11)
    for _ in range(5):
        pv, dpv, ddpv = rng.normal(size=(3, 2))
        bv, mv = rng.uniform(0, 4), rng.uniform(-20, 20)
        cv = rng.normal(size=2)
        out = fn(pv, dpv, ddpv, bv, mv, cv)
        u_np = path_acceleration(pv, dpv, ddpv, bv, cv, MASS, G, mv)
        assert float(out[0]) == pytest.approx(u_np, rel=1e-12)
        assert float(out[1]) == pytest.approx(attack_denominator(pv, dpv, cv), rel=1e-12)
        assert float(out[2]) == pytest.approx(angle_of_attack(pv, dpv, cv), rel=1e-12)
        f_np = reaction_force(MASS, G, com_acceleration(dpv, ddpv, u_np, bv))
        np.testing.assert_allclose(np.asarray(out[3]).ravel(), f_np, rtol=1e-12)
        assert float(fixed(pv, dpv, ddpv, bv)) == pytest.approx(
            path_acceleration(pv, dpv, ddpv, bv, (0.1, -0.2), MASS, G), rel=1e-12
        )
    # MX works too
    x = ca.MX.sym("x")
    mx = straight_segment_acceleration(x, (0.0, 0.0), 0.2, 1.0, MASS, G, 3.0)
    val = float(ca.Function("seg", [x], [mx])(0.4))
    assert val == pytest.approx(straight_segment_acceleration(0.4, (0.0, 0.0), 0.2, 1.0, MASS, G, 3.0))


# ---------------------------------------------------------------------------
# Feasibility of a single-contact phase
# ---------------------------------------------------------------------------


def test_single_contact_violation_reports_first_sample_row_and_margin():
    contact = foot(mu=0.5)
    forces = np.array([[0.0, 700.0], [100.0, 700.0], [400.0, 700.0], [0.0, -10.0]])
    v = single_contact_violation(contact, forces)
    # t = (-n_z, n_x) = (-1, 0): a forward push is f . t < 0, the "friction-" row
    assert (v.contact, v.sample, v.row) == ("foot", 2, "friction-")
    assert v.margin == pytest.approx(0.5 * 700.0 - 400.0)
    assert "friction- of foot, sample 2, short by 50 N" == str(v)
    assert single_contact_violation(contact, forces[:2]) is None
    assert single_contact_violation(contact, np.array([360.0, 700.0]), tol=20.0) is None


def test_unilateral_row_is_the_thesis_zddot_bound():
    # level foot, CoM above it: f . n >= 0 iff zddot >= -g (thesis Fig. 2.3)
    contact = foot()
    zddot = np.array([-G + 0.5, -G + 1e-9, -G - 0.1])
    forces = reaction_force(MASS, G, np.stack([np.zeros(3), zddot], axis=-1))
    v = single_contact_violation(contact, forces)
    assert (v.sample, v.row) == (2, "unilateral")
    assert v.margin == pytest.approx(-MASS * 0.1)


def test_single_contact_violation_rejects_nan():
    with pytest.raises(McsynthError, match="non-finite forces"):
        single_contact_violation(foot(), np.array([[0.0, 1.0], [math.nan, 1.0]]))


# ---------------------------------------------------------------------------
# Board interval (docs/physics.md §7, T5.13)
# ---------------------------------------------------------------------------


def normal_force_margin(normal, slope, xddot, f_min):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    f = MASS * np.stack([xddot, slope * xddot + G], axis=-1)
    return f @ n - f_min


@FAST
@given(
    angle=st.floats(-180.0, 180.0),
    slope=st.floats(-4.0, 4.0),
    f_min=st.floats(0.0, 800.0),
    samples=st.lists(st.floats(-40.0, 40.0), min_size=5, max_size=20),
)
def test_board_interval_matches_the_direct_force_check(angle, slope, f_min, samples):
    normal = (math.cos(math.radians(angle)), math.sin(math.radians(angle)))
    interval = board_acceleration_interval(normal, slope, MASS, G, f_min)
    xddot = np.array(samples)
    margin = normal_force_margin(normal, slope, xddot, f_min)
    clear = np.abs(margin) > 1e-7 * (1.0 + MASS * np.abs(xddot))
    np.testing.assert_array_equal(interval.contains(xddot)[clear], (margin >= 0)[clear])
    for bound in (interval.lo, interval.hi):
        if math.isfinite(bound):  # the finite end is where f . n = f_min
            assert normal_force_margin(normal, slope, bound, f_min) == pytest.approx(0.0, abs=1e-7 * MASS * G)


@pytest.mark.parametrize("slope, side", [(0.2, "lower"), (-3.0, "upper")])
def test_board_interval_both_signs_of_the_divisor(slope, side):
    normal = (math.cos(math.radians(30.0)), math.sin(math.radians(30.0)))
    divisor = normal[0] + slope * normal[1]
    interval = board_acceleration_interval(normal, slope, MASS, G)
    bound = -G * normal[1] / divisor
    if side == "lower":
        assert divisor > 0 and interval.lo == pytest.approx(bound, rel=1e-14) and interval.hi == math.inf
    else:
        assert divisor < 0 and interval.hi == pytest.approx(bound, rel=1e-14) and interval.lo == -math.inf
    assert interval.contains(bound) and not interval.empty


@pytest.mark.parametrize("gamma_deg, slope", [(20.0, 0.5), (35.0, 0.3), (20.0, 4.0), (40.0, 2.0)])
def test_thesis_normal_puts_the_set_on_the_wrong_side(gamma_deg, slope):
    gamma = math.radians(gamma_deg)
    cot = 1.0 / math.tan(gamma)
    thesis_bound = G / (cot - slope)  # T5.12-T5.13: claimed g/(cot - a) < xddot < 0
    interval = board_acceleration_interval((math.cos(gamma), -math.sin(gamma)), slope, MASS, G)
    if cot > slope:
        # a positive lower bound: nothing with xddot < 0 is feasible
        assert interval.lo == pytest.approx(thesis_bound) and interval.lo > 0 and interval.hi == math.inf
        assert not np.any(interval.contains(np.linspace(-20.0, 0.0, 50)))
    else:
        # an upper bound, not the lower bound the thesis divides out
        assert interval.hi == pytest.approx(thesis_bound) and interval.hi < 0 and interval.lo == -math.inf
        assert not interval.contains(thesis_bound / 2)  # inside the thesis's interval, infeasible


@pytest.mark.parametrize("gamma_deg, slope", [(30.0, 0.3), (60.0, -0.2), (25.0, 1.5)])
def test_board_leaning_the_other_way_gives_the_corrected_T5_13(gamma_deg, slope):
    gamma = math.radians(gamma_deg)
    cot = 1.0 / math.tan(gamma)
    assert cot + slope > 0
    interval = board_acceleration_interval((math.cos(gamma), math.sin(gamma)), slope, MASS, G)
    assert interval.lo == pytest.approx(-G / (cot + slope), rel=1e-12)
    assert interval.hi == math.inf


def test_board_interval_degenerate_divisor_is_everything_or_nothing():
    slope = 0.5
    normal = np.array([-slope, 1.0])  # n_x + a n_z = 0
    assert board_acceleration_interval(normal, slope, MASS, G) == AccelerationInterval(-math.inf, math.inf)
    n_z = 1.0 / math.hypot(1.0, slope)
    # f . n = M g n_z whatever xddot: below f_min nothing works
    nothing = board_acceleration_interval(normal, slope, MASS, G, f_min=MASS * G * n_z + 1.0)
    assert nothing.empty and nothing.lo > nothing.hi
    assert not nothing.contains(0.0) and not nothing.bounded_below and not nothing.bounded_above
    everything = board_acceleration_interval(normal, slope, MASS, G, f_min=MASS * G * n_z - 1.0)
    assert not everything.empty and everything.contains(1e6) and everything.contains(-1e6)


def test_board_interval_bad_input_raises():
    with pytest.raises(ProblemError, match="zero vector"):
        board_acceleration_interval((0.0, 0.0), 0.1, MASS, G)
    with pytest.raises(McsynthError, match="non-finite slope"):
        board_acceleration_interval((1.0, 0.0), math.nan, MASS, G)


def test_with_models_paths_arc_numeric_and_symbolic():
    paths = pytest.importorskip("models.paths")
    contact = np.array([0.2, 0.1])
    arc = paths.CircularArc(contact, 0.9, (70.0, 150.0))

    def rhs(_t, y):
        p, dp, ddp = arc.evaluate(y[0])
        return [y[1], path_acceleration(p, dp, ddp, y[1] ** 2, contact, MASS, G, s=y[0])]

    sol = solve_ivp(rhs, (0.0, 0.4), [0.0, 1.2], method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    s = np.linspace(0.0, 0.4, 21)
    state = sol.sol(s)
    p, dp, _ = arc.evaluate(state[0])
    energy = 0.5 * (np.linalg.norm(dp, axis=1) * state[1]) ** 2 + G * p[:, 1]
    assert np.ptp(energy) < 1e-10 * abs(energy[0])

    sym_s, sym_b = ca.SX.sym("s"), ca.SX.sym("b")
    sp, sdp, sddp = arc.symbolic(sym_s)
    fn = ca.Function("u", [sym_s, sym_b], [path_acceleration(sp, sdp, sddp, sym_b, contact, MASS, G, 4.0)])
    for si in (0.1, 0.5, 1.1):
        p, dp, ddp = arc.evaluate(si)
        expected = path_acceleration(p, dp, ddp, 2.0, contact, MASS, G, 4.0)
        assert float(fn(si, 2.0)) == pytest.approx(expected, rel=1e-12)
