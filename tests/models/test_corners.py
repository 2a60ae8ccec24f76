"""The corner rules of a polyline (models/corners.py, docs/physics.md §10.3) against closed forms."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from models.contacts import Contact
from models.corners import check_leg_impulse, corner_impulse, corner_ratio, corner_terms
from models.errors import CornerRuleError, SolverError
from models.paths import Polyline

FOOT = Contact("foot", np.array([0.0, 0.0]), np.array([0.0, 1.0]), mu=0.8)


def corner_of(points) -> object:
    (corner,) = Polyline(np.asarray(points, float), "keep_xdot").corners()
    return corner


def test_keep_xdot_on_a_symmetric_valley_keeps_the_speed():
    # down at 45 degrees, up at 45 degrees: x-dot kept means s-dot kept
    corner = corner_of([[-1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    assert corner_ratio("keep_xdot", corner) == pytest.approx(1.0, abs=1e-15)


def test_keep_xdot_onto_a_steeper_segment_speeds_up_by_one_over_its_cosine():
    # level, then 60 degrees up: t_in,x / t_out,x = 1 / cos 60 = 2
    corner = corner_of([[-1.0, 0.0], [0.0, 0.0], [math.cos(math.pi / 3), math.sin(math.pi / 3)]])
    assert corner_ratio("keep_xdot", corner) == pytest.approx(2.0, rel=1e-14)


def test_keep_zdot_on_a_symmetric_valley_would_reverse_the_motion():
    corner = corner_of([[-1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(CornerRuleError, match=r"^path.corner_rule keep_zdot at vertex 1 \(s = 1.41421 m\) would reverse"):
        corner_ratio("keep_zdot", corner)


@pytest.mark.parametrize(("rule", "points", "what"), [
    ("keep_xdot", [[-1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], "the outgoing segment is vertical"),
    ("keep_zdot", [[-1.0, -1.0], [0.0, 0.0], [1.0, 0.0]], "the outgoing segment is horizontal"),
])
def test_a_rule_that_divides_by_zero_is_refused(rule, points, what):
    with pytest.raises(CornerRuleError, match=f"^path.corner_rule {rule} at vertex 1 .* divides by zero: {what}$"):
        corner_ratio(rule, corner_of(points))


def test_keep_zdot_from_a_level_segment_would_stop_the_motion():
    # z-dot (nearly) zero before the corner: kept, it stops the CoM on the rising segment
    with pytest.raises(CornerRuleError, match=r"would reverse the motion \(sdot after / before = 0\)"):
        corner_ratio("keep_zdot", corner_of([[-1.0, 0.0], [0.0, 0.0], [1.0, 1.0]]))
    with pytest.raises(CornerRuleError, match=r"would stop the motion \(sdot after / before = 1.41e-12\)"):
        corner_ratio("keep_zdot", corner_of([[-1.0, -1e-12], [0.0, 0.0], [1.0, 1.0]]))


def test_leg_impulse_below_a_symmetric_valley_keeps_the_speed():
    # r = vertex - c = (0, h): r x t = -h t_x, so the ratio is t_in,x / t_out,x = 1
    corner = corner_of([[-0.4, 1.0], [0.0, 0.9], [0.4, 1.0]])
    assert corner_ratio("leg_impulse", corner, [FOOT]) == pytest.approx(1.0, rel=1e-14)


def test_leg_impulse_needs_one_contact_and_refuses_a_pull_at_a_crest():
    valley = corner_of([[-0.4, 1.0], [0.0, 0.95], [0.4, 1.0]])
    crest = corner_of([[-0.4, 0.95], [0.0, 1.0], [0.4, 0.95]])
    with pytest.raises(CornerRuleError, match=r"leg_impulse at vertex 1 .* needs one active contact, got 2"):
        corner_ratio("leg_impulse", valley, [FOOT, FOOT])
    with pytest.raises(CornerRuleError, match=r"needs an impulse outside the cone of foot \(unilateral\)$"):
        corner_ratio("leg_impulse", crest, [FOOT])
    # the NLP holds the impulse in the cone itself: the ratio alone is the rule's
    ratio = corner_ratio("leg_impulse", crest, [FOOT], check_cone=False)
    assert ratio == pytest.approx(1.0, rel=1e-14)
    with pytest.raises(CornerRuleError, match="outside the cone"):
        check_leg_impulse(crest, ratio, FOOT)
    check_leg_impulse(valley, corner_ratio("leg_impulse", valley, [FOOT]), FOOT)


def test_a_corner_without_a_rule_is_refused_as_a_solver_error():
    corner = corner_of([[-1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(SolverError, match=r"needs a corner rule \(path.corner_rule: one of keep_xdot"):
        corner_ratio(None, corner)


@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(0.2, 2.0), st.floats(-1.0, 1.0), st.floats(0.3, 1.5))
def test_leg_impulse_keeps_the_angular_momentum_about_the_contact(ax, az, bx, cx, cz):
    # docs/physics.md §10.3: an impulse along the leg has no moment about the contact
    points = np.array([[ax - 1.0, az], [0.0, 0.0], [bx, 0.5 * az]])
    assume(np.linalg.norm(points[0] - points[1]) > 0.1)
    corners = Polyline(points, "leg_impulse").corners()
    assume(len(corners) == 1)
    contact = Contact("c", np.array([cx, -cz]), np.array([0.0, 1.0]), mu=0.8)
    try:
        ratio = corner_ratio("leg_impulse", corners[0], [contact], check_cone=False)
    except CornerRuleError:
        return
    r = corners[0].vertex - contact.position
    before = r[0] * corners[0].t_in[1] - r[1] * corners[0].t_in[0]  # r x v for s-dot- = 1
    after = ratio * (r[0] * corners[0].t_out[1] - r[1] * corners[0].t_out[0])
    assert after == pytest.approx(before, rel=1e-12, abs=1e-12)
    assert ratio > 0


def test_corner_terms_of_a_placed_contact_are_the_numbers_of_the_fixed_one():
    corner = corner_of([[-0.4, 1.0], [0.0, 0.9], [0.4, 1.05]])
    c = ca.SX.sym("c", 2)
    num, den = corner_terms("leg_impulse", corner, c)
    f = ca.Function("terms", [c], [num, den])
    at = np.array([0.1, -0.05])
    got = [float(v) for v in f(at)]
    want = corner_terms("leg_impulse", corner, at)
    assert got == pytest.approx(list(want), rel=1e-15)
    assert corner_terms("keep_xdot", corner) == (corner.t_in[0], corner.t_out[0])


def test_corner_impulse_is_the_mass_times_the_velocity_jump():
    corner = corner_of([[-1.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    out = corner_impulse(corner, "keep_xdot", 70.0, [1.0, 0.0], [1.0, 1.0], t=0.25)
    assert out == {"s": 1.0, "t": 0.25, "vertex": 1, "rule": "keep_xdot", "speed_before": 1.0,
                   "speed_after": pytest.approx(math.sqrt(2.0), rel=1e-15), "impulse": [0.0, 70.0]}
    assert "t" not in corner_impulse(corner, "keep_xdot", 70.0, [1.0, 0.0], [1.0, 1.0])
