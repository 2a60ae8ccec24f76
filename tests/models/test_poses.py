"""Pose rules (models/poses.py): two-link limbs, the soft reach, the placement on the planned CoM,
the attitude follower (thesis App. A-C)."""


import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.body import Segment, SegmentChain, angle_of, direction, human_hanger, human_walker
from models.errors import McsynthError, ProblemError
from models.paths import Polyline
from models.poses import (
    REACH_HARD,
    REACH_SOFT,
    HangingRule,
    Limb,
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


def _reference_follow_attitude(t, target, omega, theta0, rate0):
    """The follower's loop as it was written before its steps were prepared as arrays (99e601c)."""
    theta, rate = np.empty(len(t)), np.empty(len(t))
    theta[0], rate[0] = theta0, rate0
    for i in range(len(t) - 1):
        h = t[i + 1] - t[i]
        if h <= 0:
            theta[i + 1], rate[i + 1] = theta[i], rate[i]
            continue
        r = (target[i + 1] - target[i]) / h
        a = theta[i] - target[i] + 2.0 * r / omega
        b = rate[i] - r + omega * a
        decay = math.exp(-omega * h)
        theta[i + 1] = target[i] + r * h - 2.0 * r / omega + (a + b * h) * decay
        rate[i + 1] = r + (b - omega * (a + b * h)) * decay
    return theta, rate, omega * omega * (target - theta) - 2.0 * omega * rate


@settings(max_examples=40, deadline=None)
@given(steps=st.lists(st.tuples(st.sampled_from([0.0, 1e-3, 0.01, 0.2]), st.floats(-3.0, 3.0)), min_size=1,
                      max_size=40),
       omega=st.floats(0.5, 20.0), theta0=st.floats(-2.0, 2.0), rate0=st.floats(-5.0, 5.0))
def test_follow_attitude_gives_the_numbers_of_its_plain_loop(steps, omega, theta0, rate0):
    # steps of zero length (a hand switch: the target jumps) among ordinary ones
    t = np.cumsum([0.0] + [h for h, _ in steps])
    target = np.array([0.0] + [v for _, v in steps])
    got = follow_attitude(t, target, omega, theta0, rate0)
    for x, y in zip(got, _reference_follow_attitude(t, target, omega, theta0, rate0), strict=True):
        assert np.array_equal(x, y)
    for x, y in zip(follow_attitude(t, target, omega, theta0, rate0, _compiled_loops()), got, strict=True):
        assert np.array_equal(x, y)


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


# --------------------------------------------------------------------------- the placement's arithmetic


def _reference_two_link(b, t, upper, lower, bend):
    """The two-link limb as the placement computed it before its rounds were made cheaper
    (commit 99e601c): every angle, its cosine and sine afresh, the tanh of every target."""
    v = t - b
    dist = np.hypot(v[:, 0], v[:, 1])
    r1, r2 = REACH_SOFT * (upper + lower), REACH_HARD * (upper + lower)
    span = np.where(dist > r1, r1 + (r2 - r1) * np.tanh(np.maximum(dist - r1, 0.0) / (r2 - r1)), dist)
    span = np.maximum(np.maximum(span, 0.02 * (upper + lower)), abs(upper - lower) + 1e-6 * (upper + lower))
    psi = np.arctan2(-v[:, 1], v[:, 0])
    th_u = psi + bend * np.arccos(np.clip((upper * upper + span * span - lower * lower) / (2.0 * upper * span),
                                          -1.0, 1.0))
    reach = span[:, None] * direction(psi)
    reach -= upper * direction(th_u)
    return th_u, angle_of(reach), dist - span


def _reference_place(rule, com, root0, fixed, limbs):
    chain = rule.chain

    def evaluate(root):
        theta = np.empty((len(com), len(chain)))
        short = {}
        for j, value in fixed.items():
            theta[:, j] = value
        for limb in limbs:
            th_u, th_l, gap = _reference_two_link(root, limb.target, chain.lengths[limb.upper],
                                                  chain.lengths[limb.lower], limb.bend)
            theta[:, limb.upper], theta[:, limb.lower], short[limb.name] = th_u, th_l, gap
        return theta, short

    root = root0.copy()
    for _ in range(rule.placement_iterations):
        theta, _ = evaluate(root)
        root = root + (com - (root + chain.com_offset(theta)))
    theta, short = evaluate(root)
    return theta, root, short, np.hypot(*(root + chain.com_offset(theta) - com).T)


def _assert_same_placement(rule, s, attitude=None):
    seen = []
    place = rule._place
    rule._place = lambda *args: seen.append(args[:4]) or place(*args)
    pose = rule.pose(s, 0, attitude)
    theta, root, short, err = _reference_place(rule, *seen[0])
    # the same fixed point, its rounds by algebra instead of angles: the same numbers up to
    # rounding (the placement's own rounding moves an angle by a few 1e-16 rad)
    assert np.max(np.abs(pose.theta - theta)) <= 1e-13
    assert np.max(np.abs(pose.root - root)) <= 1e-13
    assert np.max(np.abs(pose.com_error - err)) <= 1e-13
    assert pose.shortfall.keys() == short.keys()
    assert all(np.max(np.abs(pose.shortfall[k] - short[k])) <= 1e-13 for k in short)


def _compiled_loops():
    from optimizer.studies.segment_moments import _LOOPS

    with _LOOPS.forced(True):
        loops = _LOOPS.select()
    assert loops.compiled
    return loops


def _assert_compiled_placement_is_the_same(rule, s, attitude=None):
    """The compiled loops run the array code's operations in its order: the same bits."""
    plain, compiled = rule.pose(s, 0, attitude), rule.pose(s, 0, attitude, _compiled_loops())
    for name in ("theta", "root", "com_error"):
        assert np.array_equal(getattr(plain, name), getattr(compiled, name))
    assert plain.shortfall.keys() == compiled.shortfall.keys()
    assert all(np.array_equal(plain.shortfall[k], compiled.shortfall[k]) for k in plain.shortfall)


coordinate = st.floats(-0.6, 0.6)


@settings(max_examples=30, deadline=None)
@given(height=st.floats(0.55, 1.1), foot=coordinate, back=coordinate, ahead=coordinate, lift=st.floats(0.0, 0.2),
       slope=st.floats(-0.4, 0.4), limb=st.integers(0, 1), wedge=st.booleans())
def test_stance_placement_gives_the_numbers_of_the_plain_placement(height, foot, back, ahead, lift, slope, limb,
                                                                    wedge):
    # CoM heights from a deep crouch to out of reach: the saturated span (tanh) is exercised too
    path = Polyline([[-0.5, height], [0.5, height + slope]])
    if wedge:
        layout = PhaseLayout(0.0, path.s_max, np.array([[foot, 0.0], [back, 0.3]]))
    else:
        layout = PhaseLayout(0.0, path.s_max, np.array([[foot, 0.0]]), np.array([back, 0.0]),
                             np.array([ahead, 0.05]), limb)
    rule = StanceRule(human_walker(M, H), path, [layout], forward=1.0 if ahead >= back else -1.0, lift=lift)
    _assert_same_placement(rule, np.linspace(0.0, path.s_max, 23))
    _assert_compiled_placement_is_the_same(rule, np.linspace(0.0, path.s_max, 23))


@settings(max_examples=30, deadline=None)
@given(height=st.floats(0.7, 1.6), hold=coordinate, other=coordinate, tilt=st.floats(-0.8, 0.8),
       limb=st.integers(0, 1), two=st.booleans())
def test_hanging_placement_gives_the_numbers_of_the_plain_placement(height, hold, other, tilt, limb, two):
    path = Polyline([[-0.5, height], [0.5, height]])
    holds = np.array([[hold, 2.1], [other, 2.1]])
    layout = PhaseLayout(0.0, path.s_max, holds) if two else PhaseLayout(0.0, path.s_max, holds[:1], holds[1],
                                                                         None, limb)
    rule = HangingRule(human_hanger(M, H), path, [layout])
    s = np.linspace(0.0, path.s_max, 19)
    _assert_same_placement(rule, s)
    _assert_same_placement(rule, s, rule.hang_line(s, 0) + tilt)
    _assert_compiled_placement_is_the_same(rule, s)
    _assert_compiled_placement_is_the_same(rule, s, rule.hang_line(s, 0) + tilt)


# --------------------------------------------------------------------------- bad input


def test_bad_rules_and_inputs_are_refused():
    with pytest.raises(ProblemError, match="has no segment 'trunk'"):
        StanceRule(SegmentChain([Segment("x", 1.0, 1.0, 0.5, 0.1)]), Polyline([[0, 1], [1, 1]]), _walk_layouts())
    with pytest.raises(McsynthError, match="non-decreasing"):
        follow_attitude([0.0, 1.0, 0.5], [0.0, 0.0, 0.0], 2.0)


def test_compiled_placement_refuses_what_the_array_code_refuses():
    """A target on the shoulder, or a non-finite CoM: the same message from both placements."""
    path = Polyline([[-0.3, 1.2], [0.3, 1.2]])
    chain = human_hanger(M, H)
    hold = np.array([0.0, 2.1])
    rule = HangingRule(chain, path, [PhaseLayout(0.0, 0.6, hold[None, :], None, None, 0)])
    s = np.linspace(0.1, 0.5, 5)
    pose = rule.pose(s, 0)
    limb = Limb("arm_a", chain.index("upper_arm_a"), chain.index("forearm_a"), pose.root + 0.0, -1.0)
    com = path.position(s)
    for loops in (None, _compiled_loops()):
        with pytest.raises(McsynthError, match="target on the limb's base at sample 0"):
            rule._place(com, pose.root.copy(), {}, [limb], loops)
        bad = com.copy()
        bad[3] = np.nan
        with pytest.raises(McsynthError, match="not finite at sample 3"):
            rule._place(bad, pose.root.copy(), {}, [Limb("arm_a", limb.upper, limb.lower, np.tile(hold, (5, 1)),
                                                        -1.0)], loops)
