"""Tests of models/paths/ (docs/physics.md §3): the five CoM path kinds."""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy import integrate

from models.errors import McsynthError, PathError, ProblemError
from models.paths import (
    S_TOL,
    CircularArc,
    CubicSpline,
    Path,
    Polyline,
    RoundedPolyline,
    Sinusoid,
    path_from_dict,
)

LEAP_POINTS = [[0.45, 1.00], [0.40, 1.15], [0.46, 1.34], [0.62, 1.30]]  # PROBLEM_FORMAT.md
STAIRS_POINTS = [[-0.3, 0.95], [0.3, 1.00], [0.9, 1.15], [1.5, 1.10], [2.1, 1.30]]

FRACTION = st.floats(0.0, 1.0, allow_nan=False)
FAST = settings(max_examples=40, deadline=None)


def build_paths() -> dict[str, Path]:
    return {
        "polyline": Polyline(STAIRS_POINTS, corner_rule="keep_xdot"),
        "rounded": RoundedPolyline(LEAP_POINTS, 0.06),
        "arc": CircularArc([0.1, 0.2], 0.9, [120.0, 45.0]),
        "sinusoid": Sinusoid([-0.2, 1.8], 1.0, 0.05, 0.8, 30.0),
        "spline": CubicSpline([[0.0, 1.0], [0.3, 1.1], [0.6, 1.05], [1.0, 1.2], [1.3, 1.0]]),
    }


PATHS = build_paths()
SMOOTH = [k for k, p in PATHS.items() if p.is_smooth]


def away_from_breaks(path: Path, s: np.ndarray, margin: float) -> np.ndarray:
    """Samples at least ``margin`` from every piece end, where p' or p'' may jump."""
    breaks = path.breakpoints()
    keep = np.min(np.abs(s[:, None] - breaks[None, :]), axis=1) > margin
    return s[keep]


def unit_normal(dp: np.ndarray) -> np.ndarray:
    n = np.stack([-dp[..., 1], dp[..., 0]], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


# ---------------------------------------------------------------------------
# Derivatives: finite differences, symbolic form, shapes
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(PATHS))
def test_derivatives_match_central_differences(kind: str) -> None:
    path = PATHS[kind]
    h = 1e-6
    s = away_from_breaks(path, np.linspace(0.0, path.s_max, 401)[1:-1], 3 * h)
    assert len(s) > 300
    p, dp, ddp = path.evaluate(s)
    p_plus, dp_plus, _ = path.evaluate(s + h)
    p_minus, dp_minus, _ = path.evaluate(s - h)
    # Central differences: truncation O(h^2), round-off O(eps / h) ~ 1e-10.
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h), dp, atol=1e-8)
    np.testing.assert_allclose((dp_plus - dp_minus) / (2 * h), ddp, atol=1e-7)
    # And the second derivative straight from positions, a coarser but independent check.
    h2 = 1e-4
    fd2 = (path.position(s + h2) - 2 * p + path.position(s - h2)) / h2**2
    s_ok = away_from_breaks(path, s, 3 * h2)
    keep = np.isin(s, s_ok)
    np.testing.assert_allclose(fd2[keep], ddp[keep], atol=2e-5)


@pytest.mark.parametrize("kind", SMOOTH)
@pytest.mark.parametrize("symbol", [ca.SX, ca.MX])
def test_symbolic_equals_evaluate(kind: str, symbol: type) -> None:
    path = PATHS[kind]
    s_sym = symbol.sym("s")
    fun = ca.Function("path", [s_sym], list(path.symbolic(s_sym)))
    # Random points plus every break, where the piecewise expression switches.
    s = np.concatenate([np.random.default_rng(3).uniform(0, path.s_max, 60), path.breakpoints()])
    for si in s:
        out = fun(float(si))
        for got, want in zip(out, path.evaluate(si), strict=True):
            np.testing.assert_allclose(np.array(got).ravel(), want, atol=1e-13, rtol=0)
            assert got.shape == (2, 1)


def test_symbolic_derivative_is_the_tangent() -> None:
    # The NLP differentiates symbolic() itself: its jacobian must agree with p'.
    for kind in SMOOTH:
        path = PATHS[kind]
        s = ca.SX.sym("s")
        p, dp, ddp = path.symbolic(s)
        fun = ca.Function("d", [s], [ca.jacobian(p, s) - dp, ca.jacobian(dp, s) - ddp])
        for si in np.linspace(0.01, 0.99, 23) * path.s_max:
            e1, e2 = fun(si)
            assert float(ca.mmax(ca.fabs(e1))) < 1e-12
            assert float(ca.mmax(ca.fabs(e2))) < 1e-12


def test_polyline_symbolic_refused() -> None:
    with pytest.raises(PathError, match='kind = "rounded"'):
        PATHS["polyline"].symbolic(ca.SX.sym("s"))
    with pytest.raises(PathError, match="corner_rule"):
        PATHS["polyline"].symbolic(ca.SX.sym("s"))


def test_symbolic_rejects_non_scalar() -> None:
    with pytest.raises(PathError, match="scalar"):
        PATHS["arc"].symbolic(ca.SX.sym("s", 2))


@pytest.mark.parametrize("kind", list(PATHS))
def test_shapes_scalar_and_array(kind: str) -> None:
    path = PATHS[kind]
    for out in path.evaluate(0.3 * path.s_max):
        assert out.shape == (2,)
    for out in path.evaluate(np.linspace(0, path.s_max, 5)):
        assert out.shape == (5, 2)
    assert path.position(0.1).shape == (2,)
    assert path.tangent(np.array([0.1, 0.2])).shape == (2, 2)
    assert path.second_derivative(np.array([0.1])).shape == (1, 2)
    assert path.sample(17).shape == (17, 2)
    np.testing.assert_allclose(path.sample(17)[[0, -1]], path.position(np.array([0.0, path.s_max])))


@pytest.mark.parametrize("kind", list(PATHS))
def test_regular(kind: str) -> None:
    path = PATHS[kind]
    speed = np.linalg.norm(path.tangent(np.linspace(0, path.s_max, 999)), axis=1)
    assert speed.min() > 0.1
    if path.s_is_arc_length:
        np.testing.assert_allclose(speed, 1.0, atol=1e-14)


# ---------------------------------------------------------------------------
# Range checks
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(PATHS))
def test_s_outside_range_raises_and_is_clipped_within_tolerance(kind: str) -> None:
    path = PATHS[kind]
    with pytest.raises(PathError, match=r"s = -0\.001 is outside .* range \[0, "):
        path.evaluate(-1e-3)
    with pytest.raises(PathError, match=r"index 2\) is outside"):
        path.evaluate(np.array([0.0, 0.1, path.s_max + 1e-6]))
    with pytest.raises(PathError, match="not finite"):
        path.position(float("nan"))
    np.testing.assert_array_equal(path.position(-0.5 * S_TOL), path.position(0.0))
    np.testing.assert_array_equal(path.position(path.s_max + 0.5 * S_TOL), path.position(path.s_max))


# ---------------------------------------------------------------------------
# Polyline
# ---------------------------------------------------------------------------


def test_polyline_length_and_vertices() -> None:
    path = Polyline([[0, 0], [3, 4], [3, 10], [0, 6]])
    np.testing.assert_allclose(path.vertices_s, [0, 5, 11, 16])
    assert path.length == pytest.approx(16.0, abs=1e-14)
    assert path.arc_length(2.0, 12.0) == pytest.approx(10.0, abs=1e-14)
    assert path.arc_length(12.0, 2.0) == pytest.approx(-10.0, abs=1e-14)
    np.testing.assert_allclose(path.position(8.0), [3, 7])
    np.testing.assert_allclose(path.position(np.array([0.0, 5.0, 11.0, 16.0])), path.points)


def test_polyline_right_continuous_at_vertices() -> None:
    path = Polyline([[0, 0], [1, 0], [1, 1]])
    assert path.segment_index(1.0) == 1  # the outgoing segment
    assert path.segment_index(2.0) == 1  # the last segment at s_max
    np.testing.assert_array_equal(path.segment_index(np.array([0.0, 0.5, 1.0, 1.5, 2.0])), [0, 0, 1, 1, 1])
    np.testing.assert_allclose(path.tangent(1.0), [0, 1])
    np.testing.assert_allclose(path.tangent(1.0 - 1e-12), [1, 0])
    np.testing.assert_allclose(path.tangent(2.0), [0, 1])
    np.testing.assert_array_equal(path.second_derivative(np.linspace(0, 2, 9)), 0.0)


def test_polyline_corners() -> None:
    path = Polyline([[0, 0], [1, 0], [2, 0], [2, 1], [1, 2]])
    corners = path.corners()
    assert [c.index for c in corners] == [2, 3]  # the straight vertex 1 is no corner
    first, second = corners
    assert first.s == pytest.approx(2.0)
    np.testing.assert_allclose(first.vertex, [2, 0])
    np.testing.assert_allclose(first.t_in, [1, 0])
    np.testing.assert_allclose(first.t_out, [0, 1])
    assert first.turn_deg == pytest.approx(90.0)
    assert second.turn_deg == pytest.approx(45.0)
    clockwise = Polyline([[0, 0], [1, 1], [2, 0]]).corners()[0]
    assert clockwise.turn_deg == pytest.approx(-90.0)


def test_polyline_sample_keeps_vertices() -> None:
    path = PATHS["polyline"]
    pts = path.sample(40)
    assert pts.shape == (40, 2)
    for v in path.points:
        assert np.min(np.linalg.norm(pts - v, axis=1)) == 0.0
    assert np.all(np.diff(path.closest_s(pts)[0]) > 0)


# ---------------------------------------------------------------------------
# Rounded polyline
# ---------------------------------------------------------------------------


def test_rounded_blends_are_tangent_continuous_with_the_radius_asked() -> None:
    radius = 0.06
    path = RoundedPolyline(LEAP_POINTS, radius)
    blends = path.blends()
    assert [b.index for b in blends] == [1, 2]
    for b in blends:
        for s_joint in (b.s_start, b.s_end):
            p_left, dp_left, _ = path.evaluate(s_joint - 1e-12)
            p_right, dp_right, _ = path.evaluate(s_joint)
            np.testing.assert_allclose(p_left, p_right, atol=1e-11)
            np.testing.assert_allclose(dp_left, dp_right, atol=1e-10)
        inside = np.linspace(b.s_start, b.s_end, 21)[1:-1]
        p, dp, ddp = path.evaluate(inside)
        np.testing.assert_allclose(np.linalg.norm(ddp, axis=1), 1.0 / radius, rtol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(p - b.center, axis=1), radius, rtol=1e-12)
        # s is arc length: the blend spans r * |turn|.
        assert b.s_end - b.s_start == pytest.approx(radius * math.radians(abs(b.turn_deg)), rel=1e-12)
    # Straight parts carry p'' = 0 and lie on the segments of the polyline.
    straight = np.linspace(0.0, blends[0].s_start, 7)[:-1]  # s_start itself is on the blend
    np.testing.assert_array_equal(path.second_derivative(straight), 0.0)
    poly = Polyline(LEAP_POINTS)
    assert np.max(poly.closest_s(path.position(straight))[1]) < 1e-15


def test_rounded_length_closed_form() -> None:
    # Each blend replaces two tangent lengths r tan(theta/2) by the arc r theta.
    radius = 0.06
    poly = Polyline(LEAP_POINTS)
    path = RoundedPolyline(LEAP_POINTS, radius)
    saved = sum(
        2 * radius * math.tan(math.radians(abs(c.turn_deg)) / 2) - radius * math.radians(abs(c.turn_deg))
        for c in poly.corners()
    )
    assert path.length == pytest.approx(poly.length - saved, abs=1e-14)
    # Independent: the length of a fine chord polygon of the curve.
    pts = path.position(np.linspace(0, path.s_max, 20001))
    assert np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)) == pytest.approx(path.length, abs=1e-9)


def test_rounded_straight_vertex_needs_no_blend() -> None:
    path = RoundedPolyline([[0, 0], [1, 0], [2, 0], [2, 1]], 0.5)
    assert [b.index for b in path.blends()] == [2]
    assert path.length == pytest.approx(3.0 - 2 * 0.5 + 0.5 * math.pi / 2, abs=1e-14)
    # The radius fills the whole last segment (tangent length = 1 - 0.5 is left): exact fit is allowed.
    RoundedPolyline([[0, 0], [1, 0], [1, 1]], 1.0)


def test_rounded_symbolic_is_piecewise() -> None:
    s = ca.SX.sym("s")
    p, _, _ = PATHS["rounded"].symbolic(s)
    assert "?" in str(p)  # if_else appears as a ternary in SX


# ---------------------------------------------------------------------------
# Arc, sinusoid, spline specifics
# ---------------------------------------------------------------------------


@given(
    radius=st.floats(0.1, 3.0),
    start=st.floats(-360.0, 360.0),
    sweep=st.floats(-300.0, 300.0).filter(lambda v: abs(v) > 1.0),
    f0=FRACTION,
    f1=FRACTION,
)
@FAST
def test_arc_length_is_radius_times_angle(
    radius: float, start: float, sweep: float, f0: float, f1: float
) -> None:
    path = CircularArc([0.3, -0.2], radius, [start, start + sweep])
    assert path.length == pytest.approx(radius * math.radians(abs(sweep)), rel=1e-12)
    s0, s1 = f0 * path.s_max, f1 * path.s_max
    assert path.arc_length(s0, s1) == pytest.approx(s1 - s0, abs=1e-12)
    # Going towards `to`: the angle of the point moves from `from` by sigma s / r.
    theta = math.radians(start) + math.copysign(1.0, sweep) * s0 / radius
    np.testing.assert_allclose(
        path.position(s0), [0.3 + radius * math.cos(theta), -0.2 + radius * math.sin(theta)]
    )
    end = math.radians(start + sweep)
    np.testing.assert_allclose(
        path.position(path.s_max), [0.3 + radius * math.cos(end), -0.2 + radius * math.sin(end)], atol=1e-12
    )


def test_sinusoid_geometry_and_length() -> None:
    a, b, z0, amp, lam, phase = -0.2, 1.8, 1.0, 0.05, 0.8, 30.0
    path = Sinusoid([a, b], z0, amp, lam, phase)
    x = np.linspace(a, b, 50)
    p = path.position(x - a)
    np.testing.assert_allclose(p[:, 0], x)
    np.testing.assert_allclose(p[:, 1], z0 + amp * np.sin(2 * np.pi * x / lam + math.radians(phase)))
    assert path.s_max == pytest.approx(b - a)

    def speed(xx: float) -> float:
        return math.hypot(
            1.0, amp * 2 * math.pi / lam * math.cos(2 * math.pi * xx / lam + math.radians(phase))
        )

    expected, _ = integrate.quad(speed, a, b, epsabs=1e-14, limit=200)
    assert path.length == pytest.approx(expected, abs=1e-11)
    part, _ = integrate.quad(speed, a + 0.3, a + 1.7, epsabs=1e-14, limit=200)
    assert path.arc_length(0.3, 1.7) == pytest.approx(part, abs=1e-11)
    flat = Sinusoid([0, 2], 1.0, 0.0, 1.0, 0.0)
    assert flat.length == pytest.approx(2.0, abs=1e-14)


def test_spline_interpolates_is_c2_and_natural() -> None:
    pts = np.array([[0.0, 1.0], [0.3, 1.1], [0.6, 1.05], [1.0, 1.2], [1.3, 1.0]])
    path = CubicSpline(pts)
    chord = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    np.testing.assert_allclose(path.knots, chord, atol=1e-15)
    assert path.s_max == pytest.approx(chord[-1])
    np.testing.assert_allclose(path.position(chord), pts, atol=1e-14)
    for t in chord[1:-1]:  # C2 at interior knots
        left = path.evaluate(t - 1e-12)
        right = path.evaluate(t)
        np.testing.assert_allclose(left[1], right[1], atol=1e-10)
        np.testing.assert_allclose(left[2], right[2], atol=1e-9)
    np.testing.assert_allclose(path.second_derivative(np.array([0.0, path.s_max])), 0.0, atol=1e-12)
    fine = path.position(np.linspace(0, path.s_max, 40001))
    assert np.sum(np.linalg.norm(np.diff(fine, axis=0), axis=1)) == pytest.approx(path.length, abs=1e-9)
    assert path.length > path.s_max  # the chord is shorter than the curve


def test_two_point_spline_is_the_segment() -> None:
    path = CubicSpline([[0.0, 0.0], [3.0, 4.0]])
    np.testing.assert_allclose(path.position(2.5), [1.5, 2.0], atol=1e-14)
    np.testing.assert_allclose(path.tangent(1.0), [0.6, 0.8], atol=1e-14)
    assert path.length == pytest.approx(5.0, abs=1e-12)


# ---------------------------------------------------------------------------
# s from x
# ---------------------------------------------------------------------------

MONOTONE = {
    "polyline": PATHS["polyline"],
    "rounded": RoundedPolyline(STAIRS_POINTS, 0.1),
    "arc": CircularArc([0.0, 0.0], 1.0, [170.0, 10.0]),
    "clockwise_arc": CircularArc([0.0, 0.0], 1.0, [-10.0, -170.0]),
    "sinusoid": PATHS["sinusoid"],
    "spline": PATHS["spline"],
    "leftward_polyline": Polyline([[1.0, 0.0], [0.5, 0.2], [0.0, 0.1]]),
}


@pytest.mark.parametrize("name", list(MONOTONE))
@given(fraction=FRACTION)
@FAST
def test_s_from_x_round_trip(name: str, fraction: float) -> None:
    path = MONOTONE[name]
    assert path.x_is_monotone
    s = fraction * path.s_max
    x = path.position(s)[0]
    s_back = path.s_from_x(x)
    assert isinstance(s_back, float)
    # Where x' = 0 (an arc's end at 180 deg) the inverse is ill-conditioned: compare x instead.
    assert path.position(s_back)[0] == pytest.approx(x, abs=1e-12)
    if abs(path.tangent(s)[0]) > 1e-3:
        assert s_back == pytest.approx(s, abs=1e-10)


def test_s_from_x_array_and_range() -> None:
    path = MONOTONE["rounded"]
    s = np.linspace(0, path.s_max, 33)
    np.testing.assert_allclose(path.s_from_x(path.position(s)[:, 0]), s, atol=1e-12)
    with pytest.raises(PathError, match=r"x = 2\.5 is outside the path's x range \[-0\.3, 2\.1"):
        path.s_from_x(2.5)
    assert path.s_from_x(2.1 + 0.5e-9) == pytest.approx(path.s_max)


@pytest.mark.parametrize(
    "path",
    [
        Polyline(LEAP_POINTS),  # the leap reverses in x
        Polyline([[0, 0], [0, 1], [1, 1]]),  # a vertical segment
        RoundedPolyline(LEAP_POINTS, 0.06),
        CircularArc([0, 0], 1.0, [-30.0, 200.0]),  # passes 0 and 180 deg
        CubicSpline([[0, 0], [1, 0.5], [0.5, 1.0], [1.5, 1.2]]),
    ],
)
def test_s_from_x_refused_where_x_not_monotone(path: Path) -> None:
    assert not path.x_is_monotone
    with pytest.raises(PathError, match="x is not monotone on this path; give s"):
        path.s_from_x(0.5)


def test_monotone_spline_with_monotone_knots_can_still_reverse() -> None:
    # Knot abscissae increase, but the cubic overshoots backwards between them.
    path = CubicSpline([[0, 0], [1, 0], [1.01, 1], [2, 1]])
    x_prime = path.tangent(np.linspace(0, path.s_max, 4001))[:, 0]
    assert x_prime.min() < 0  # independent evidence of the reversal
    assert not path.x_is_monotone


# ---------------------------------------------------------------------------
# highest_s
# ---------------------------------------------------------------------------


def test_highest_s_on_arc() -> None:
    path = CircularArc([1.0, 2.0], 0.5, [150.0, 20.0])  # clockwise through the top
    assert path.highest_s() == pytest.approx(0.5 * math.radians(60.0), abs=1e-14)
    np.testing.assert_allclose(path.position(path.highest_s()), [1.0, 2.5], atol=1e-14)
    assert path.tangent(path.highest_s())[1] == pytest.approx(0.0, abs=1e-14)
    wrapped = CircularArc([0, 0], 1.0, [400.0, 460.0])  # 450 deg = the top
    assert wrapped.highest_s() == pytest.approx(math.radians(50.0), abs=1e-14)
    ends_on_top = CircularArc([0, 0], 1.0, [0.0, 90.0])
    assert ends_on_top.highest_s() == pytest.approx(ends_on_top.s_max, abs=1e-14)
    with pytest.raises(PathError, match="does not pass the top of its circle"):
        CircularArc([0, 0], 1.0, [0.0, 60.0]).highest_s()


@pytest.mark.parametrize("amplitude", [0.05, -0.05])
def test_highest_s_on_sinusoid(amplitude: float) -> None:
    lam, phase, a = 0.8, 30.0, -0.2
    path = Sinusoid([a, 1.8], 1.0, amplitude, lam, phase)
    crest = (math.pi / 2 if amplitude > 0 else -math.pi / 2) - math.radians(phase)
    x_top = crest * lam / (2 * math.pi)
    while x_top < a:
        x_top += lam
    s = path.highest_s()
    assert s == pytest.approx(x_top - a, abs=1e-13)
    assert path.position(s)[1] == pytest.approx(1.05, abs=1e-14)
    grid = path.position(np.linspace(0, path.s_max, 20001))
    assert grid[:, 1].max() <= path.position(s)[1] + 1e-15
    with pytest.raises(PathError, match="no top"):
        Sinusoid([0.0, 0.1], 1.0, 0.05, 0.8, 0.0).highest_s()  # rising over the whole range


def test_highest_s_on_peaked_polyline() -> None:
    path = Polyline(LEAP_POINTS)  # rises to vertex 2, then falls: the leap's vertical apex
    assert path.highest_s() == pytest.approx(path.vertices_s[2])
    two_peaks = Polyline([[0, 0], [1, 1.0], [2, 0.5], [3, 1.2], [4, 0.0]])
    assert two_peaks.highest_s() == pytest.approx(two_peaks.vertices_s[3])
    plateau = Polyline([[0, 0], [1, 1.0], [2, 1.0], [3, 0.0]])
    assert plateau.highest_s() == pytest.approx(plateau.vertices_s[1])
    assert Polyline([[0, 1.0], [1, 1.0], [2, 0.0]]).highest_s() == 0.0  # a flat start
    with pytest.raises(PathError, match="give the apex by s"):
        Polyline([[0, 0], [1, 1.0], [2, 1.5]]).highest_s()


def test_highest_s_on_rounded_and_spline() -> None:
    rounded = RoundedPolyline(LEAP_POINTS, 0.06)
    s = rounded.highest_s()
    blend = rounded.blends()[1]
    assert blend.s_start < s < blend.s_end
    assert rounded.tangent(s)[1] == pytest.approx(0.0, abs=1e-14)
    np.testing.assert_allclose(rounded.position(s), blend.center + [0.0, 0.06], atol=1e-14)
    z = rounded.position(np.linspace(0, rounded.s_max, 20001))[:, 1]
    assert z.max() <= rounded.position(s)[1] + 1e-15
    # A flat top starts where the rising blend ends, whatever the later vertices.
    plateau = RoundedPolyline([[0, 0], [1, 1.0], [2, 1.0], [3, 1.0], [4, 0.0]], 0.1)
    assert plateau.highest_s() == pytest.approx(plateau.blends()[0].s_end, abs=1e-15)
    assert plateau.position(plateau.highest_s())[1] == pytest.approx(1.0, abs=1e-15)
    # A symmetric spline tops at its middle knot.
    spline = CubicSpline([[0, 0], [1, 1], [2, 0]])
    assert spline.highest_s() == pytest.approx(spline.knots[1], abs=1e-13)
    wavy = CubicSpline([[0, 0], [1, 1.0], [2, 0.2], [3, 1.3], [4, 0.0]])
    s_top = wavy.highest_s()
    assert wavy.tangent(s_top)[1] == pytest.approx(0.0, abs=1e-12)
    zz = wavy.position(np.linspace(0, wavy.s_max, 40001))[:, 1]
    assert wavy.position(s_top)[1] == pytest.approx(zz.max(), abs=1e-9)
    with pytest.raises(PathError, match="no top"):
        CubicSpline([[0, 0], [1, 0.5], [2, 1.5]]).highest_s()


# ---------------------------------------------------------------------------
# closest_s
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(PATHS))
def test_closest_s_of_points_on_the_path(kind: str) -> None:
    path = PATHS[kind]
    s = np.sort(np.random.default_rng(7).uniform(0, path.s_max, 300))
    s = np.concatenate([[0.0], s, path.breakpoints(), [path.s_max]])
    s_found, distance = path.closest_s(path.position(s))
    assert distance.max() < 1e-12
    np.testing.assert_allclose(s_found, s, atol=1e-9)


@pytest.mark.parametrize("kind", list(PATHS))
@given(fraction=st.floats(0.05, 0.95), offset=st.floats(-0.01, 0.01))
# near-corner fractions are assumed away, which can reject most draws on the short polyline
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@pytest.mark.slow
def test_closest_s_of_a_point_moved_along_the_normal(kind: str, fraction: float, offset: float) -> None:
    path = PATHS[kind]
    s = fraction * path.s_max
    # Near a corner the inner offset may see the neighbouring segment first.
    assume(path.kind not in ("polyline", "rounded") or np.min(np.abs(path.breakpoints() - s)) > 0.05)
    p, dp, _ = path.evaluate(s)
    q = p + offset * unit_normal(dp)
    s_found, distance = path.closest_s(q)
    assert distance == pytest.approx(abs(offset), abs=1e-12)
    assert s_found == pytest.approx(s, abs=1e-8)


def test_closest_s_of_points_off_the_ends_and_far() -> None:
    arc = CircularArc([0.0, 0.0], 1.0, [0.0, 90.0])
    s, d = arc.closest_s(np.array([[2.0, -1.0], [0.0, 0.0], [-1.0, -3.0]]))
    np.testing.assert_allclose(s, [0.0, 0.0, 0.0])  # the centre is equidistant: any s, distance r
    np.testing.assert_allclose(d, [math.sqrt(2.0), 1.0, math.hypot(2.0, 3.0)])
    poly = Polyline([[0, 0], [1, 0], [1, 1]])
    s, d = poly.closest_s([3.0, 3.0])
    assert (s, d) == pytest.approx((2.0, math.hypot(2.0, 2.0)))
    wave = PATHS["sinusoid"]
    s, d = wave.closest_s(np.array([[5.0, 1.0]]))  # beyond the end
    assert s[0] == pytest.approx(wave.s_max)
    assert d[0] == pytest.approx(np.linalg.norm(wave.position(wave.s_max) - [5.0, 1.0]))
    with pytest.raises(PathError, match=r"shape \(N, 2\)"):
        poly.closest_s(np.zeros((3, 3)))
    with pytest.raises(PathError, match="point 1 is not finite"):
        poly.closest_s([[0, 0], [np.inf, 0]])


def test_closest_s_brute_force_cross_check() -> None:
    # Random points in a box around each smooth curve against a very fine sampling.
    rng = np.random.default_rng(11)
    for kind in ("sinusoid", "spline", "rounded", "arc"):
        path = PATHS[kind]
        s_fine = np.linspace(0, path.s_max, 50001)
        fine = path.position(s_fine)
        lo, hi = fine.min(axis=0) - 0.1, fine.max(axis=0) + 0.1
        q = rng.uniform(lo, hi, size=(40, 2))
        _, d = path.closest_s(q)
        brute = np.min(np.linalg.norm(fine[None, :, :] - q[:, None, :], axis=2), axis=1)
        assert np.all(d <= brute + 1e-12)
        assert np.all(d >= brute - 1e-7)  # the fine grid's own error, |ds|^2 kappa / 8


# ---------------------------------------------------------------------------
# Dictionaries
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(PATHS))
def test_to_dict_round_trip(kind: str) -> None:
    path = PATHS[kind]
    d = path.to_dict()
    assert d["kind"] == kind
    again = path_from_dict(json.loads(json.dumps(d)))
    assert type(again) is type(path)
    assert again.to_dict() == d
    s = np.linspace(0, path.s_max, 31)
    for a, b in zip(again.evaluate(s), path.evaluate(s), strict=True):
        np.testing.assert_array_equal(a, b)


def test_to_dict_is_the_path_table() -> None:
    assert PATHS["rounded"].to_dict() == {"kind": "rounded", "points": LEAP_POINTS, "corner_radius": 0.06}
    assert PATHS["polyline"].to_dict()["corner_rule"] == "keep_xdot"
    assert "corner_rule" not in Polyline(LEAP_POINTS).to_dict()
    assert PATHS["arc"].to_dict() == {
        "kind": "arc",
        "center": [0.1, 0.2],
        "radius": 0.9,
        "angles_deg": [120.0, 45.0],
    }
    assert set(PATHS["sinusoid"].to_dict()) == {
        "kind",
        "x_range",
        "z0",
        "amplitude",
        "wavelength",
        "phase_deg",
    }
    assert (
        path_from_dict(
            {"kind": "sinusoid", "x_range": [0, 1], "z0": 1, "amplitude": 0.1, "wavelength": 1}
        ).phase_deg
        == 0
    )


# ---------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"kind": "polyline", "points": [[0, 0]]}, r"^path\.points needs at least 2 points, got 1$"),
        (
            {"kind": "spline", "points": [[0, 0], [1, float("nan")]]},
            r"^path\.points\[1\] must be finite, got nan",
        ),
        (
            {"kind": "polyline", "points": [[0, 0], [1, 1], [1, 1], [2, 0]]},
            r"segment 1-2 has zero length: vertices 1 and 2 are both at \(1, 1\)",
        ),
        ({"kind": "polyline", "points": [[0, 0], [1, "a"]]}, r"path\.points\[1\] must be a number, got 'a'"),
        ({"kind": "polyline", "points": [[0, 0], [1, 2, 3]]}, r"point 1 must be a pair \[x, z\]"),
        (
            {"kind": "polyline", "points": [[0, 0], [1, 1]], "corner_rule": "smooth"},
            r"path\.corner_rule must be one of keep_xdot, keep_zdot, leg_impulse, got 'smooth'",
        ),
        (
            {"kind": "rounded", "points": LEAP_POINTS, "corner_radius": 0.0},
            r"path\.corner_radius must be > 0, got 0",
        ),
        (
            {"kind": "rounded", "points": LEAP_POINTS, "corner_radius": -0.1},
            r"path\.corner_radius must be > 0",
        ),
        (
            {"kind": "rounded", "points": LEAP_POINTS, "corner_radius": True},
            r"path\.corner_radius must be a number",
        ),
        (
            {"kind": "rounded", "points": [[0, 0], [1, 0], [0, 0.0]], "corner_radius": 0.1},
            r"path\.points turn back on themselves at vertex 1",
        ),
        (
            {"kind": "arc", "center": [0, 0], "radius": 0.0, "angles_deg": [0, 90]},
            r"path\.radius must be > 0, got 0",
        ),
        (
            {"kind": "arc", "center": [0, 0], "radius": 1.0, "angles_deg": [30, 30]},
            r"path\.angles_deg must be two different angles, got \[30, 30\]",
        ),
        (
            {"kind": "arc", "center": [0, 0, 1], "radius": 1.0, "angles_deg": [0, 30]},
            r"path\.center must be a pair",
        ),
        (
            {"kind": "arc", "center": [0, 0], "radius": float("inf"), "angles_deg": [0, 30]},
            r"path\.radius must be finite, got inf",
        ),
        (
            {"kind": "sinusoid", "x_range": [0, 1], "z0": 1, "amplitude": 0.1, "wavelength": 0},
            r"path\.wavelength must be > 0, got 0",
        ),
        (
            {"kind": "sinusoid", "x_range": [1, 1], "z0": 1, "amplitude": 0.1, "wavelength": 1},
            r"path\.x_range needs b > a, got \[1, 1\]",
        ),
        (
            {"kind": "sinusoid", "x_range": [2, 1], "z0": 1, "amplitude": 0.1, "wavelength": 1},
            r"path\.x_range needs b > a",
        ),
        (
            {"kind": "sinusoid", "x_range": [0, 1], "amplitude": 0.1, "wavelength": 1},
            r"path\.z0 is missing \(required for kind = 'sinusoid'\)",
        ),
        (
            {"kind": "circle", "points": []},
            r"path\.kind must be one of polyline, rounded, arc, sinusoid, spline, got 'circle'",
        ),
        ({"points": [[0, 0], [1, 1]]}, r"path\.kind is missing"),
        (
            {"kind": "spline", "points": [[0, 0], [1, 1]], "corner_radius": 0.1},
            r"path\.corner_radius is not a key of a spline path",
        ),
        (
            {"kind": "rounded", "points": LEAP_POINTS, "corner_radius": 0.06, "corner_rule": "keep_xdot"},
            r"path\.corner_rule is not a key of a rounded path \(corner_rule applies to kind = 'polyline'",
        ),
    ],
)
def test_bad_tables_raise_problem_error(table: dict, match: str) -> None:
    with pytest.raises(ProblemError, match=match):
        path_from_dict(table)


def test_corner_radius_that_does_not_fit_names_the_vertex() -> None:
    # Vertex 1 is straight (no blend); vertex 2 needs r tan(turn/2) = 0.41 m of a 0.2 m segment.
    half_turn = math.atan(0.41 / 0.3)
    turn = 2 * half_turn
    pts = [[0, 0], [0.1, 0], [0.3, 0], [0.3 + 2 * math.cos(turn), 2 * math.sin(turn)]]
    with pytest.raises(ProblemError) as info:
        RoundedPolyline(pts, 0.3)
    assert str(info.value).startswith(
        "path.corner_radius 0.3 does not fit at vertex 2: needs 0.41 m of segment, has 0.2 m"
    )
    assert info.value.field == "path.corner_radius"
    # The two blends of one segment share it: 0.15 + 0.15 > 0.25.
    with pytest.raises(ProblemError, match=r"does not fit at vertex \d: needs 0.3 m of segment, has 0.25 m"):
        RoundedPolyline([[0, 0], [1, 0], [1, 0.25], [2, 0.25]], 0.15)
    RoundedPolyline([[0, 0], [1, 0], [1, 0.25], [2, 0.25]], 0.125)  # exactly fits


def test_field_prefix_is_passed_through() -> None:
    with pytest.raises(ProblemError, match=r"^phases\.takeoff\.path\.corner_radius must be > 0") as info:
        path_from_dict(
            {"kind": "rounded", "points": LEAP_POINTS, "corner_radius": 0}, field="phases.takeoff.path"
        )
    assert info.value.field == "phases.takeoff.path.corner_radius"
    with pytest.raises(ProblemError, match=r"^path must be a table, got list"):
        path_from_dict([1, 2])


def test_direct_construction_validates_too() -> None:
    with pytest.raises(ProblemError, match=r"path\.points needs at least 2 points"):
        Polyline(np.zeros((1, 2)))
    with pytest.raises(ProblemError, match=r"segment 0-1 has zero length"):
        CubicSpline([[0.2, 0.3], [0.2, 0.3], [1, 1]])
    with pytest.raises(ProblemError, match=r"path\.wavelength must be > 0"):
        Sinusoid([0, 1], 1.0, 0.1, -1.0)
    with pytest.raises(ProblemError, match=r"path\.angles_deg must be two different"):
        CircularArc([0, 0], 1.0, (10.0, 10.0))
    with pytest.raises(PathError, match="integer n >= 2"):
        PATHS["arc"].sample(1)
    assert issubclass(ProblemError, McsynthError) and issubclass(PathError, McsynthError)


# --------------------------------------------------------------------------- speed to s-dot (docs/physics.md §3)


def test_sdot_from_speed_on_a_straight_line_is_the_speed():
    # s is arc length on a polyline: |p'| = 1, so s-dot = |v|
    line = Polyline(np.array([[0.0, 1.0], [0.3, 1.4]]))
    assert line.sdot_from_speed(0.2, 1.7) == pytest.approx(1.7, rel=1e-15)
    assert isinstance(line.sdot_from_speed(0.2, 1.7), float)


def test_sdot_from_speed_divides_by_the_parameter_speed_of_a_sinusoid():
    # s = x - a: p' = (1, A k cos(k x + phi)), so s-dot = |v| / sqrt(1 + (A k cos(k x + phi))^2)
    wave = Sinusoid((0.0, 2.0), 1.0, 0.05, 0.8, 30.0)
    s = np.array([0.0, 0.37, 1.1, 2.0])
    k, phi = 2.0 * math.pi / 0.8, math.radians(30.0)
    want = 1.2 / np.sqrt(1.0 + (0.05 * k * np.cos(k * s + phi)) ** 2)
    np.testing.assert_allclose(wave.sdot_from_speed(s, 1.2), want, rtol=1e-14)
    # |v| = |p'| s-dot back again
    dp = wave.tangent(s)
    np.testing.assert_allclose(np.hypot(dp[:, 0], dp[:, 1]) * wave.sdot_from_speed(s, 1.2), 1.2, rtol=1e-14)

