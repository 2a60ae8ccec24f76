"""Phase-curve integration (T2.23) against closed forms; transitions."""

import math

import numpy as np
import pytest

from models.errors import McsynthError, SingularConfigurationError
from optimizer.recursion.phase_curve import AccelerationUnavailable, Stop, integrate
from optimizer.recursion.transitions import NoTransitionError, exact_crossings, find_transition, polyfit_crossings

G = 9.81
HEIGHT = 0.95  # [m] straight path's height above the contact at x = c_x
BETA = G / HEIGHT


def lipm(s: float, sdot: float) -> float:
    """x'' = beta x: a point mass on a level line above a contact at x = 0 (docs/physics.md §4)."""
    return BETA * s


def orbital_energy_error(curve) -> float:
    e0 = curve.sdot[0] ** 2 - BETA * curve.s[0] ** 2
    return float(np.max(np.abs(curve.sdot**2 - BETA * curve.s**2 - e0)))


def test_orbital_energy_error_is_first_order():
    errors = []
    for eps in (4e-3, 2e-3, 1e-3, 5e-4):
        curve = integrate(lipm, -0.3, 1.2, eps, (-0.3, 0.3))
        assert curve.stop == Stop.HORIZON
        assert curve.s[-1] == pytest.approx(0.3, abs=1e-12)
        assert curve.message == "ran to the end of its range of the path, s = 0.3 m"
        errors.append(orbital_energy_error(curve))
    ratios = [errors[k] / errors[k + 1] for k in range(len(errors) - 1)]
    # first order: the error halves as epsilon halves
    assert all(1.8 < r < 2.2 for r in ratios), ratios


def test_apex_is_crossed_where_u_is_zero():
    # the thesis's T2.24 divides by u = 0 at the apex x = 0; T2.23 passes it
    curve = integrate(lipm, -0.2, 0.8, 1e-4, (-0.2, 0.2))
    assert curve.stop == Stop.HORIZON
    k = int(np.argmin(np.abs(curve.s)))
    assert abs(curve.s[k]) < 1e-3
    apex_speed = math.sqrt(0.8**2 - BETA * 0.2**2)
    assert curve.sdot[k] == pytest.approx(apex_speed, rel=2e-3)


def test_forward_then_backward_returns_within_order_epsilon():
    gaps = []
    for eps in (2e-3, 1e-3):
        fwd = integrate(lipm, -0.25, 1.0, eps, (-0.25, 0.25))
        back = integrate(lipm, fwd.s[-1], fwd.sdot[-1], -eps, (-0.25, 0.25))
        assert back.stop == Stop.HORIZON
        gaps.append(abs(back.sdot[-1] - 1.0))
    assert gaps[0] < 0.05
    assert 1.6 < gaps[0] / gaps[1] < 2.4


def test_zero_speed_stop_is_exact():
    # falling back: start at the apex side with too little speed to cross it
    curve = integrate(lipm, -0.3, 0.5, 1e-4, (-0.5, 0.5))
    assert curve.stop == Stop.ZERO_SPEED
    assert curve.sdot[-1] == 0.0
    # turning point of x'' = beta x with energy e = v^2 - beta x^2 < 0: x = -sqrt(-e/beta)
    e = 0.5**2 - BETA * 0.3**2
    assert curve.s[-1] == pytest.approx(-math.sqrt(-e / BETA), abs=2e-4)


def test_step_budget_singular_and_infeasible_stops():
    assert integrate(lipm, 0.0, 0.1, 1e-3, (-1, 1), max_steps=10).stop == Stop.STEP_BUDGET

    def singular(s, sd):
        if s > 0.1:
            raise SingularConfigurationError(f"angle of attack zero at s = {s:.3f}")
        return 1.0

    curve = integrate(singular, 0.0, 1.0, 1e-3, (-1, 1))
    assert curve.stop == Stop.SINGULAR and "angle of attack" in curve.message
    assert curve.s[-1] > 0.1 - 2e-3

    def none_feasible(s, sd):
        raise AccelerationUnavailable("no tension keeps board inside its cone at s = 0")

    assert integrate(none_feasible, 0.0, 1.0, 1e-3, (-1, 1)).stop == Stop.INFEASIBLE


@pytest.mark.parametrize(
    "s0, sdot0, eps, match",
    [(0.0, 1.0, 0.0, "epsilon"), (math.nan, 1.0, 1e-3, "not finite"), (0.0, math.inf, 1e-3, "not finite"),
     (2.0, 1.0, 1e-3, "off the path")],
)
def test_bad_starts_are_clear_errors(s0, sdot0, eps, match):
    with pytest.raises(McsynthError, match=match):
        integrate(lipm, s0, sdot0, eps, (-1.0, 1.0))


def test_backward_curve_time_ordered():
    back = integrate(lipm, 0.2, 1.0, -1e-3, (-0.2, 0.2))
    ordered = back.time_ordered()
    assert np.all(np.diff(ordered.t) > 0)
    assert ordered.s[0] == pytest.approx(-0.2, abs=1e-12)


# --- transitions -------------------------------------------------------------


def two_pendulum_curves(eps=1e-3):
    """Two steps over contacts at x = 0 and x = 0.6 with apex speeds 0.6 and 0.5."""
    step1 = integrate(lipm, 0.0, 0.6, eps, (0.0, 0.6))
    step2 = integrate(lambda s, sd: BETA * (s - 0.6), 0.6, 0.5, -eps, (0.0, 0.6))
    return step1, step2


def test_exact_transition_against_closed_form():
    step1, step2 = two_pendulum_curves(1e-4)
    tr = find_transition(step1.s, step1.sdot, step2.s, step2.sdot)
    # closed form: 0.36 + beta x^2 = 0.25 + beta (x - 0.6)^2  ->  x = (0.36*beta - 0.11) / (1.2 beta)
    x = (BETA * 0.36 - 0.11) / (1.2 * BETA)
    assert tr.s == pytest.approx(x, abs=2e-4)
    assert tr.sdot == pytest.approx(math.sqrt(0.36 + BETA * x * x), abs=1e-3)
    # polyfit agrees on this smooth case
    assert not tr.polyfit_poor
    assert tr.disagreement[0] < 1e-3 and tr.disagreement[1] < 1e-3


def test_polyfit_poor_case_is_detected():
    # a curve with a kink (a polyline corner with keep-xdot): a degree-5 fit cannot follow it
    s = np.linspace(0.0, 1.0, 2001)
    v_a = np.where(s < 0.5, 1.0 + 0.8 * s, 1.4 - 3.0 * (s - 0.5)) + 0.3 * np.sign(s - 0.52) * (s > 0.52)
    v_b = 1.25 + 0.0 * s
    tr = find_transition(s, v_a, s, v_b)
    exact, _, _ = exact_crossings(s, v_a, s, v_b)
    assert tr.s == pytest.approx(exact[0][0])
    fits = polyfit_crossings(s, v_a, s, v_b)
    assert tr.polyfit_poor
    assert not fits or min(abs(f[0] - tr.s) for f in fits) > 5e-3


def test_no_intersection_reports_gap():
    s = np.linspace(0, 1, 101)
    with pytest.raises(NoTransitionError, match="do not cross") as info:
        find_transition(s, 1.0 + 0.1 * s, s, 0.8 + 0.0 * s, names=("swing1", "swing2"))
    assert info.value.gap == pytest.approx(0.2)
    assert info.value.at_s == pytest.approx(0.0)
    with pytest.raises(NoTransitionError, match="do not overlap"):
        find_transition(s, s, s + 2.0, s)


@pytest.mark.parametrize("compiled", [False, True], ids=["python tier", "compiled tier"])
@pytest.mark.slow
def test_table_stepper_matches_python_loop(compiled):
    from optimizer.recursion.phase_curve import _KERNELS, integrate_table

    # x'' = beta x as a table: n0 = beta s, n1 = 0, d = 1 (exactly linear, so the table is exact)
    knots = np.linspace(-0.5, 0.5, 11)
    table = (knots, BETA * knots, np.zeros(11), np.ones(11), np.full(11, 1e-12))
    for s0, v0, eps, rng in [(-0.3, 1.2, 1e-3, (-0.3, 0.3)), (-0.3, 0.5, 1e-4, (-0.5, 0.5)),
                             (0.2, 1.0, -1e-3, (-0.2, 0.2))]:
        with _KERNELS.forced(compiled):
            fast = integrate_table(*table, s0, v0, eps, rng)
        slow = integrate(lipm, s0, v0, eps, rng)
        assert fast.stop == slow.stop
        assert len(fast) == len(slow)
        np.testing.assert_allclose(fast.s, slow.s, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.sdot, slow.sdot, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.t, slow.t, rtol=0, atol=1e-12)


@pytest.mark.parametrize("compiled", [False, True], ids=["python tier", "compiled tier"])
def test_table_stepper_stops_at_singular_point(compiled):
    from optimizer.recursion.phase_curve import _KERNELS, integrate_table

    knots = np.array([0.0, 1.0])
    # d goes through zero at s = 0.5
    with _KERNELS.forced(compiled):
        curve = integrate_table(knots, np.array([1.0, 1.0]), np.zeros(2), np.array([1.0, -1.0]),
                                np.full(2, 1e-3), 0.0, 1.0, 1e-3, (0.0, 1.0))
    assert curve.stop == Stop.SINGULAR
    assert curve.s[-1] == pytest.approx(0.5, abs=5e-3)


def test_both_tiers_of_the_table_stepper_give_the_same_curve_to_the_bit():
    from optimizer.recursion.phase_curve import _KERNELS, integrate_table

    rng = np.random.default_rng(7)
    knots = np.linspace(0.0, 1.0, 41)
    n0, n1 = rng.normal(size=41), 0.3 * rng.normal(size=41)
    d = 1.0 + 0.2 * rng.random(41)
    with _KERNELS.forced(False):
        slow = integrate_table(knots, n0, n1, d, np.full(41, 1e-6), 0.1, 0.8, 1e-3, (0.0, 1.0))
    with _KERNELS.forced(True):
        fast = integrate_table(knots, n0, n1, d, np.full(41, 1e-6), 0.1, 0.8, 1e-3, (0.0, 1.0))
    assert slow.stop == fast.stop and len(slow) > 100
    for name in ("t", "s", "sdot", "u"):
        np.testing.assert_array_equal(getattr(slow, name), getattr(fast, name))


def _double(x):
    return 2.0 * x


def test_tiered_kernels_compile_once_the_budget_is_spent():
    from optimizer.runtime.tiered import TieredKernels

    double = _double
    kernels = TieredKernels(globals(), ("_double",), budget=10)
    assert kernels.select(4)["_double"] is double and not kernels.compiled
    kernels.record(5)
    assert kernels.select(0)["_double"] is double  # 9 units: still under the budget
    compiled = kernels.select(2)["_double"]  # 11 units: past it
    assert kernels.compiled and compiled is not double
    assert compiled(1.5) == 3.0
    assert kernels.select(0)["_double"] is compiled
    with kernels.forced(False):
        assert kernels.select(0)["_double"] is double


def test_exact_crossing_of_two_sampled_lines_is_exact():
    s_a = np.linspace(0.0, 1.0, 7)
    s_b = np.linspace(0.05, 0.95, 5)
    crossings, gap, _ = exact_crossings(s_a, 0.2 + s_a, s_b, 1.0 - 0.6 * s_b)
    assert len(crossings) == 1 and gap >= 0.0
    assert crossings[0][0] == pytest.approx(0.5, abs=1e-15)
    assert crossings[0][1] == pytest.approx(0.7, abs=1e-15)


def test_singular_points_of_the_leap_lie_where_the_leg_is_along_the_path():
    from scipy.optimize import brentq

    from models.single_contact import attack_denominator
    from optimizer.recursion.plan import singular_points
    from problems import load_problem

    problem = load_problem("leap")
    board = problem.contacts["board"]
    roots = singular_points(problem, board, 0.0, problem.path.s_max)

    def sine(x):
        p, dp, _ = problem.path.evaluate(x)
        return float(attack_denominator(p, dp, board))

    assert len(roots) == 1
    assert roots[0] == pytest.approx(brentq(sine, 0.28, 0.34, xtol=1e-14), abs=1e-12)
    assert abs(sine(roots[0])) < 1e-12
