"""Pose rules (models/poses.py): two-link limbs, the soft reach, the placement on the planned CoM,
the attitude follower (thesis App. A-C)."""


import numpy as np
import pytest

from models.body import Segment, SegmentChain, angle_of, direction, human_hanger, human_walker
from models.errors import McsynthError, ProblemError
from models.paths import Polyline
from models.poses import (
    REACH_HARD,
    REACH_SOFT,
    HangingRule,
    PhaseLayout,
    StanceRule,
    follow_attitude,
    limb_span,
    two_link,
)

M, H = 70.0, 1.75


# --------------------------------------------------------------------------- limbs and rules


def test_two_link_reaches_a_target_within_reach_with_the_knee_forward():
    hip, foot = np.array([[0.1, 0.9]]), np.array([[0.25, 0.25]])
    th_u, th_l, gap = two_link(hip, foot, 0.45, 0.45, bend=-1.0)
    knee = hip + 0.45 * direction(th_u)
    end = knee + 0.45 * direction(th_l)
    assert gap == pytest.approx([0.0])
    assert end == pytest.approx(foot, abs=1e-12)
    assert np.hypot(*(knee - hip)[0]) == pytest.approx(0.45)
    # a leg straight down bends its knee towards +x with bend = -1, towards -x with +1
    for bend, side in ((-1.0, 1.0), (1.0, -1.0)):
        th_u, _, _ = two_link([[0.0, 0.9]], [[0.0, 0.2]], 0.45, 0.45, bend)
        assert side * direction(th_u)[0, 0] > 0.1


def test_limb_span_is_identity_then_saturates_smoothly():
    L = 1.0
    r = np.linspace(0.5, 2.0, 3001)
    span = limb_span(r, L)
    inside = r <= REACH_SOFT * L
    assert span[inside] == pytest.approx(r[inside])
    assert span.max() < REACH_HARD * L
    slope = np.gradient(span, r)
    assert np.max(np.abs(np.diff(slope))) < 5e-3  # no kink at REACH_SOFT


def test_follow_attitude_step_response_closed_form():
    # critically damped follower of a unit step: theta = 1 - (1 + w t) exp(-w t)
    w = 4.0
    t = np.concatenate([[0.0], np.linspace(0.0, 2.0, 201)])  # a jump at t = 0 (two samples)
    target = np.concatenate([[0.0], np.ones(201)])
    theta, rate, accel = follow_attitude(t, target, w, theta0=0.0, rate0=0.0)
    tt = t[1:]
    assert theta[1:] == pytest.approx(1 - (1 + w * tt) * np.exp(-w * tt), abs=1e-12)
    assert rate[1:] == pytest.approx(w * w * tt * np.exp(-w * tt), abs=1e-12)
    assert accel[0] == pytest.approx(0.0) and accel[1] == pytest.approx(w * w)


def test_follow_attitude_lags_a_ramp_by_two_over_omega():
    w, r = 5.0, 0.3
    t = np.linspace(0.0, 6.0, 301)
    theta, rate, _ = follow_attitude(t, r * t, w)
    assert theta[-1] == pytest.approx(r * t[-1] - 2 * r / w, abs=1e-9)
    assert rate[-1] == pytest.approx(r, abs=1e-9)


def _walk_layouts():
    return [PhaseLayout(0.0, 0.6, np.array([[0.15, 0.0]]), np.array([-0.45, 0.0]), np.array([0.75, 0.0]), 0)]


def test_stance_rule_places_the_chain_on_the_planned_com_and_the_foot_on_its_hold():
    path = Polyline([[-0.2, 0.80], [0.5, 0.80]])  # a crouched walk: the legs need not stretch
    chain = human_walker(M, H)
    rule = StanceRule(chain, path, _walk_layouts())
    s = np.linspace(0.2, 0.5, 7)
    pose = rule.pose(s, 0)
    assert pose.com_error.max() < 1e-8
    assert pose.shortfall["leg_a"] == pytest.approx(np.zeros(7), abs=1e-12)
    ends = chain.joint_points(pose.theta, pose.root)[1][:, chain.index("shank_a")]
    assert ends == pytest.approx(np.tile([0.15, 0.0], (7, 1)), abs=1e-9)
    # the swing foot starts on the previous foothold and ends on the next one, at rest
    assert rule.swing_target([0.0, 0.6], 0) == pytest.approx(np.array([[-0.45, 0.0], [0.75, 0.0]]))


def test_stance_rule_plants_both_feet_of_a_wedged_stance():
    """A two-support phase (the leap's rung and board): leg a on the first support, leg b on
    the second, the chain's CoM on the planned CoM."""
    path = Polyline([[0.40, 0.95], [0.50, 1.05]])
    chain = human_walker(M, H)
    supports = np.array([[0.85, 0.30], [0.0, 0.45]])
    rule = StanceRule(chain, path, [PhaseLayout(0.0, 0.14, supports)])
    pose = rule.pose(np.linspace(0.0, 0.14, 5), 0)
    assert pose.com_error.max() < 1e-8
    ends = chain.joint_points(pose.theta, pose.root)[1]
    for side, support in zip("ab", supports, strict=True):
        assert pose.shortfall[f"leg_{side}"] == pytest.approx(np.zeros(5), abs=1e-12)
        assert ends[:, chain.index(f"shank_{side}")] == pytest.approx(np.tile(support, (5, 1)), abs=1e-9)


def test_hanging_rule_hangs_on_the_hold_line():
    path = Polyline([[-0.3, 1.2], [0.3, 1.2]])
    chain = human_hanger(M, H)
    hold = np.array([0.0, 2.1])
    rule = HangingRule(chain, path, [PhaseLayout(0.0, 0.6, hold[None, :], None, None, 0)])
    s = np.linspace(0.1, 0.5, 5)
    pose = rule.pose(s, 0)
    assert pose.com_error.max() < 1e-9
    line = rule.hang_line(s, 0)
    assert line == pytest.approx(angle_of(path.position(s) - hold))
    assert pose.theta[:, chain.index("trunk")] == pytest.approx(line)
    grip = chain.joint_points(pose.theta, pose.root)[1][:, chain.index("forearm_a")]
    assert grip == pytest.approx(np.tile(hold, (5, 1)), abs=1e-9)  # within reach: the hand is on the hold
    # the body's own pendulum about the shoulder: sqrt(g m l / I) of trunk, thighs and shanks
    assert 3.0 < rule.attitude_frequency < 6.0


# --------------------------------------------------------------------------- bad input


def test_bad_rules_and_inputs_are_refused():
    with pytest.raises(ProblemError, match="has no segment 'trunk'"):
        StanceRule(SegmentChain([Segment("x", 1.0, 1.0, 0.5, 0.1)]), Polyline([[0, 1], [1, 1]]), _walk_layouts())
    with pytest.raises(McsynthError, match="non-decreasing"):
        follow_attitude([0.0, 1.0, 0.5], [0.0, 0.0, 0.0], 2.0)
