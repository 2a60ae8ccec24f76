"""The planar segment model (models/body.py): CoM, angular momentum and its rate (docs/physics.md §2, §10.7)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.body import (
    DEMPSTER_WINTER,
    Segment,
    SegmentChain,
    angle_of,
    human_hanger,
    human_walker,
)
from models.errors import McsynthError, ProblemError

M, H = 70.0, 1.75


def _cross(a, b):
    return a[..., 1] * b[..., 0] - a[..., 0] * b[..., 1]


# --------------------------------------------------------------------------- anthropometry


@pytest.mark.parametrize("name", sorted(DEMPSTER_WINTER))
def test_table_rows_obey_the_parallel_axis_theorem(name):
    # k_prox^2 = k_com^2 + com^2: a transcription error in any of the three shows up here
    row = DEMPSTER_WINTER[name]
    assert math.hypot(row.gyration_com, row.com_proximal) == pytest.approx(row.gyration_proximal, abs=3e-3)


@pytest.mark.parametrize("build", [human_walker, human_hanger])
def test_human_chains_carry_the_whole_body_mass(build):
    chain = build(M, H)
    assert chain.total_mass == pytest.approx(M, rel=1e-12)
    assert len(chain) == 7


def test_standing_walker_com_height_against_a_hand_sum():
    # legs straight down from the hip, trunk up, arms down: CoM above the hip by
    # sum(m_i * signed height of its CoM) / M, summed here by hand from the table
    chain = human_walker(M, H)
    theta = np.array([-np.pi / 2] + [np.pi / 2] * 6)
    trunk = 0.578 * M * 0.66 * 0.288 * H
    thighs = -2 * 0.100 * M * 0.433 * 0.245 * H
    shanks = -2 * 0.061 * M * (0.245 * H + 0.606 * 0.246 * H)
    arms = 2 * 0.050 * M * (0.288 * H - 0.530 * 0.332 * H)
    expected = (trunk + thighs + shanks + arms) / M
    assert chain.com(theta, (0.3, 0.9)) == pytest.approx([0.3, 0.9 + expected], abs=1e-12)


# --------------------------------------------------------------------------- rigid bodies


def test_single_rigid_body_moment_is_J_theta_ddot():
    chain = SegmentChain([Segment("bar", mass=5.0, length=0.8, com=0.3, inertia=0.4)])
    t = np.linspace(0.0, 1.0, 11)
    theta = (0.2 + 0.5 * t + 0.7 * t**2)[:, None]
    rate = (0.5 + 1.4 * t)[:, None]
    accel = np.full_like(theta, 1.4)
    assert chain.moment(theta, rate, accel) == pytest.approx(0.4 * 1.4 * np.ones(11), rel=1e-12)
    assert chain.angular_momentum(theta, rate) == pytest.approx(0.4 * rate[:, 0], rel=1e-12)


def test_two_point_masses_on_a_rod():
    # masses m1 at the root and m2 at the end of a massless rod of length L: about their CoM,
    # H = mu L^2 theta' and m_y = mu L^2 theta'' with mu = m1 m2 / (m1 + m2); no spin terms
    m1, m2, L = 3.0, 5.0, 0.9
    chain = SegmentChain([
        Segment("near", mass=m1, length=0.0, com=0.0, inertia=0.0),
        Segment("far", mass=m2, length=L, com=1.0, inertia=0.0),
    ])
    mu = m1 * m2 / (m1 + m2)
    theta = np.array([[0.0, 0.3], [1.0, -2.0]])
    rate = np.array([[7.0, 1.5], [0.0, -0.4]])
    accel = np.array([[9.0, 2.5], [0.0, 3.0]])
    assert chain.angular_momentum(theta, rate) == pytest.approx(mu * L**2 * rate[:, 1], rel=1e-12)
    spin, orbital = chain.moment_parts(theta, rate, accel)
    assert spin == pytest.approx([0.0, 0.0])
    assert orbital == pytest.approx(mu * L**2 * accel[:, 1], rel=1e-12)


def test_rotation_sense_clockwise_as_drawn_is_positive():
    # docs/physics.md §2: y points into the page, a positive m_y (and H) turns the body clockwise
    chain = SegmentChain([
        Segment("hub", mass=1.0, length=0.0, com=0.0, inertia=0.0),
        Segment("arm", mass=1.0, length=1.0, com=1.0, inertia=0.0),
    ])
    theta = np.array([0.0, 0.0])
    end0 = chain.joint_points(theta)[1][1]
    end1 = chain.joint_points(theta + [0.0, 1e-3])[1][1]
    assert end0 == pytest.approx([1.0, 0.0])
    assert end1[1] < 0.0  # from +x towards -z: clockwise with x right and z up
    assert chain.angular_momentum(theta, [0.0, 1.0]) > 0.0
    # the same from the positions alone: (r x v)_y = r_z v_x - r_x v_z with v along -z
    assert _cross(np.array([0.5, 0.0]), np.array([0.0, -0.5])) > 0.0


def test_full_form_exceeds_eq_A1_on_a_swinging_leg():
    # docs/physics.md §10.7: on a two-segment leg Eq. A.1's spin terms are the smaller part
    chain = human_walker(M, H)
    legs = [chain.index("thigh_a"), chain.index("shank_a")]
    sub = SegmentChain([chain.segments[legs[0]], Segment(**{**chain.segments[legs[1]].__dict__, "parent": 0})])
    theta = np.array([np.pi / 2 - 0.3, np.pi / 2 - 0.1])
    rate = np.array([2.0, 3.0])
    accel = np.array([-8.0, -12.0])
    spin, orbital = sub.moment_parts(theta, rate, accel)
    assert abs(orbital) > abs(spin)


# --------------------------------------------------------------------------- independent cross-checks


angles = st.lists(st.floats(-math.pi, math.pi), min_size=7, max_size=7)
rates = st.lists(st.floats(-6.0, 6.0), min_size=7, max_size=7)


@settings(max_examples=40, deadline=None)
@given(theta=angles, rate=rates, accel=rates, root=st.tuples(st.floats(-2, 2), st.floats(-2, 2)))
def test_moment_is_the_time_derivative_of_the_angular_momentum(theta, rate, accel, root):
    # along theta(t) = theta + rate t + accel t^2 / 2, dH/dt at t = 0 by central differences
    # of H computed from the segment positions alone (no lever matrix, no closed-form velocities)
    chain = human_hanger(M, H)
    th, w, a = (np.asarray(v, float) for v in (theta, rate, accel))
    dt = 1e-4

    def H_direct(t):
        def coms(tau):
            return chain.segment_coms(th + w * tau + 0.5 * a * tau * tau, root)
        r = coms(t)
        v = (coms(t + 1e-6) - coms(t - 1e-6)) / 2e-6
        p = chain.masses @ r / chain.total_mass
        pv = chain.masses @ v / chain.total_mass
        return float(chain.inertias @ (w + a * t) + chain.masses @ _cross(r - p, v - pv))

    h0 = chain.angular_momentum(th, w)
    assert h0 == pytest.approx(H_direct(0.0), rel=1e-6, abs=1e-6)
    rate_of_h = (H_direct(dt) - H_direct(-dt)) / (2 * dt)
    assert chain.moment(th, w, a) == pytest.approx(rate_of_h, rel=1e-5, abs=1e-4)


@settings(max_examples=25, deadline=None)
@given(theta=st.lists(angles, min_size=1, max_size=6), rate=rates, accel=rates)
def test_moment_terms_are_the_moment_parts_and_the_angular_momentum(theta, rate, accel):
    # one pass for the three, the numbers of the separate methods to the bit
    chain = human_walker(M, H)
    th = np.asarray(theta, float)
    w = np.tile(np.asarray(rate, float), (len(th), 1)) * np.linspace(0.5, 1.5, len(th))[:, None]
    a = np.tile(np.asarray(accel, float), (len(th), 1))
    spin, orbital, momentum = chain.moment_terms(th, w, a)
    spin_ref, orbital_ref = chain.moment_parts(th, w, a)
    assert np.array_equal(spin, spin_ref) and np.array_equal(orbital, orbital_ref)
    assert np.array_equal(momentum, chain.angular_momentum(th, w))


@settings(max_examples=25, deadline=None)
@given(theta=angles, shift=st.tuples(st.floats(-5, 5), st.floats(-5, 5)))
def test_com_is_the_mass_weighted_mean_and_moves_with_the_root(theta, shift):
    chain = human_walker(M, H)
    th = np.asarray(theta)
    coms = chain.segment_coms(th, shift)
    assert chain.com(th, shift) == pytest.approx(chain.masses @ coms / M, abs=1e-12)
    assert chain.com(th, shift) - chain.com(th) == pytest.approx(shift, abs=1e-12)
    # the segment ends really are where the lever matrix says: each segment has its length
    starts, ends = chain.joint_points(th, shift)
    assert np.hypot(*(ends - starts).T) == pytest.approx(chain.lengths, abs=1e-12)


# --------------------------------------------------------------------------- bad input


def test_bad_chains_and_inputs_are_refused():
    with pytest.raises(ProblemError, match="parent must be -1 or an earlier"):
        SegmentChain([Segment("a", 1.0, 1.0, 0.5, 0.1, parent=0)])
    with pytest.raises(ProblemError, match="mass must be finite and >= 0"):
        SegmentChain([Segment("a", -1.0, 1.0, 0.5, 0.1)])
    with pytest.raises(ProblemError, match="name used twice"):
        SegmentChain([Segment("a", 1.0, 1.0, 0.5, 0.1), Segment("a", 1.0, 1.0, 0.5, 0.1)])
    chain = human_walker(M, H)
    with pytest.raises(McsynthError, match=r"theta must have shape \(S,\) or \(N, S\) with S = 7"):
        chain.com(np.zeros(6))
    bad = np.zeros((3, 7))
    bad[2, 4] = np.nan
    with pytest.raises(McsynthError, match="non-finite theta at sample 2, segment shank_b"):
        chain.moment(bad, np.zeros((3, 7)), np.zeros((3, 7)))
    with pytest.raises(McsynthError, match="zero or non-finite vector at index 1"):
        angle_of(np.array([[1.0, 0.0], [0.0, 0.0]]))
    with pytest.raises(ProblemError, match="body.height must be > 0"):
        human_hanger(M, 0.0)
