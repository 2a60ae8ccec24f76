"""Tests of models.multicontact: the Multi-Contact Matrix (docs/physics.md §6, thesis ch. 4)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from models.contacts import Contact
from models.errors import McsynthError, SingularConfigurationError
from models.multicontact import (
    S_VL,
    S_XZ,
    c6x6,
    c7x6,
    collinearity_measure,
    contact_separation,
    cross_matrix,
    embed_planar,
    planar_affine_map,
    planar_matrix,
    planar_reaction_forces,
    reaction_forces_3d,
    split_inverse,
    tension_of,
    virtual_linkage_rotation,
    w_com,
    w_int,
)
from models.single_contact import com_acceleration

MASS = 70.0
G = 9.81
FAST = settings(max_examples=60, deadline=None)
point2 = st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)).map(np.array)
point3 = st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)).map(np.array)
loads = st.tuples(
    st.floats(-20.0, 20.0), st.floats(-20.0, 20.0), st.floats(-100.0, 100.0), st.floats(-800.0, 800.0)
)


def cross_y(r, f):
    """(r x f)_y for planar r, f, written independently of the library."""
    return float(np.cross(embed_planar(r), embed_planar(f))[1])


def regular(c1, c2, com) -> bool:
    return np.linalg.norm(c2 - c1) > 0.05 and collinearity_measure(*map(embed_planar, (c1, c2, com))) > 0.05


# ---------------------------------------------------------------------------
# Building blocks of the 3-D form
# ---------------------------------------------------------------------------


@FAST
@given(v=point3, w=point3)
def test_cross_matrix_is_the_cross_product(v, w):
    V = cross_matrix(v)
    np.testing.assert_allclose(V @ w, np.cross(v, w), atol=1e-14)
    np.testing.assert_array_equal(V, -V.T)


@FAST
@given(p1=point3, p2=point3, pc=point3, f=st.lists(st.floats(-500, 500), min_size=6, max_size=6))
def test_w_com_gives_total_force_and_moment_about_the_com(p1, p2, pc, f):
    f1, f2 = np.array(f[:3]), np.array(f[3:])
    wrench = w_com(p1, p2, pc) @ np.r_[f1, f2]
    np.testing.assert_allclose(wrench[:3], f1 + f2, atol=1e-9)
    np.testing.assert_allclose(wrench[3:], np.cross(p1 - pc, f1) + np.cross(p2 - pc, f2), atol=1e-9)


@FAST
@given(p1=point3, p2=point3, f=st.lists(st.floats(-500, 500), min_size=6, max_size=6))
def test_w_int_sign_is_e12_dot_f1_minus_f2(p1, p2, f):
    assume(np.linalg.norm(p2 - p1) > 1e-3)
    f1, f2 = np.array(f[:3]), np.array(f[3:])
    e12 = (p2 - p1) / np.linalg.norm(p2 - p1)
    assert (w_int(p1, p2) @ np.r_[f1, f2])[0] == pytest.approx(e12 @ (f1 - f2), abs=1e-9)
    R = virtual_linkage_rotation(p1, p2)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[0], -e12, atol=1e-12)  # x axis from contact 2 to contact 1


def test_selection_matrices():
    assert S_VL.shape == (6, 7) and S_XZ.shape == (2, 3)
    v = np.arange(7.0)
    np.testing.assert_array_equal(S_VL @ v, [0, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(S_XZ @ np.array([1.0, 2.0, 3.0]), [1.0, 3.0])


# ---------------------------------------------------------------------------
# 3-D vs planar (docs/physics.md §6)
# ---------------------------------------------------------------------------


@FAST
@given(c1=point2, c2=point2, com=point2)
def test_planar_matrix_equals_the_3d_form_on_the_plane(c1, c2, com):
    assume(regular(c1, c2, com))
    C6 = c6x6(embed_planar(c1), embed_planar(c2), embed_planar(com))
    C_f, C_m, C_t = split_inverse(C6)
    inverse = np.hstack([C_f, C_m, C_t])
    planar_rows, planar_cols = [0, 2, 3, 5], [0, 1, 3, 5]  # (f1x, f1z, f2x, f2z); (Fx, Fz, m_y, f_t)
    K3 = inverse[np.ix_(planar_rows, planar_cols)]
    K = planar_affine_map(c1, c2, com, MASS, G).K
    np.testing.assert_allclose(K, K3, rtol=0, atol=1e-9 * np.abs(K3).max())
    np.testing.assert_allclose(K @ planar_matrix(c1, c2, com), np.eye(4), atol=1e-9)
    # the planar loads produce no lateral forces, the lateral moments no planar ones
    np.testing.assert_allclose(inverse[np.ix_([1, 4], planar_cols)], 0.0, atol=1e-12)
    np.testing.assert_allclose(inverse[np.ix_(planar_rows, [2, 4])], 0.0, atol=1e-12)
    # determinants: planar -2 L (no CoM dependence), 3-D 2 L |(r1 x r2)_y|
    length = np.linalg.norm(c2 - c1)
    assert np.linalg.det(planar_matrix(c1, c2, com)) == pytest.approx(-2.0 * length, rel=1e-9)
    lateral = abs(cross_y(c1 - com, c2 - com))
    assert abs(np.linalg.det(C6)) == pytest.approx(2.0 * length * lateral, rel=1e-9)


@FAST
@given(c1=point2, c2=point2, com=point2, load=loads)
def test_planar_and_3d_reaction_forces_agree_and_balance(c1, c2, com, load):
    assume(regular(c1, c2, com))
    ax, az, moment, tension = load
    acc = np.array([ax, az])
    f1, f2 = planar_reaction_forces(c1, c2, com, MASS, G, acc, moment, tension)
    g1, g2 = reaction_forces_3d(
        embed_planar(c1),
        embed_planar(c2),
        embed_planar(com),
        MASS,
        G,
        embed_planar(acc),
        np.array([0.0, moment, 0.0]),
        tension,
    )
    scale = MASS * G + abs(tension) + abs(moment) + MASS * np.abs(acc).sum()
    np.testing.assert_allclose(np.r_[g1, g2][[0, 2, 3, 5]], np.r_[f1, f2], rtol=0, atol=1e-9 * scale)
    assert abs(g1[1]) + abs(g2[1]) < 1e-9 * scale
    # balance, computed independently
    np.testing.assert_allclose(f1 + f2, MASS * (acc + np.array([0.0, G])), atol=1e-9 * scale)
    assert cross_y(c1 - com, f1) + cross_y(c2 - com, f2) == pytest.approx(moment, abs=1e-9 * scale)
    assert tension_of(f1, f2, c1, c2) == pytest.approx(tension, abs=1e-9 * scale)


@FAST
@given(p1=point3, p2=point3, pc=point3, load=loads, lateral=st.tuples(st.floats(-50, 50), st.floats(-50, 50)))
def test_3d_reaction_forces_balance_out_of_plane(p1, p2, pc, load, lateral):
    assume(np.linalg.norm(p2 - p1) > 0.05 and collinearity_measure(p1, p2, pc) > 0.05)
    ax, az, my, tension = load
    acc = np.array([ax, 0.3, az])
    moment = np.array([lateral[0], my, lateral[1]])
    f1, f2 = reaction_forces_3d(p1, p2, pc, MASS, G, acc, moment, tension)
    scale = MASS * G + abs(tension) + np.abs(moment).sum() + MASS * np.abs(acc).sum()
    total = f1 + f2
    np.testing.assert_allclose(total[[0, 2]], MASS * (acc[[0, 2]] + np.array([0.0, G])), atol=1e-8 * scale)
    np.testing.assert_allclose(np.cross(p1 - pc, f1) + np.cross(p2 - pc, f2), moment, atol=1e-8 * scale)
    e12 = (p2 - p1) / np.linalg.norm(p2 - p1)
    assert e12 @ (f1 - f2) == pytest.approx(tension, abs=1e-8 * scale)
    # and they reproduce the 7 rows of T4.8 except the dropped lateral force
    rows = c7x6(p1, p2, pc) @ np.r_[f1, f2]
    expected = np.r_[MASS * acc + MASS * np.array([0.0, 0.0, G]), moment, tension]
    np.testing.assert_allclose(S_VL @ rows, S_VL @ expected, atol=1e-8 * scale)


def test_3d_singularity_is_the_lateral_cross_product_not_only_collinearity():
    # contacts side by side along y, CoM in front: (r1 x r2)_y = 0 while not collinear
    p1, p2, pc = np.array([0.0, -0.3, 0.0]), np.array([0.0, 0.3, 0.0]), np.array([0.2, 0.0, 1.0])
    assert collinearity_measure(p1, p2, pc) == 0.0
    assert np.linalg.matrix_rank(c6x6(p1, p2, pc, check=False)) == 5
    with pytest.raises(SingularConfigurationError, match="CoM collinear with contacts"):
        c6x6(p1, p2, pc)


# ---------------------------------------------------------------------------
# Tension sign and wedged stances (docs/physics.md §2)
# ---------------------------------------------------------------------------


def wall(name, x, facing):
    return Contact(name, np.array([x, 0.0]), np.array([facing, 0.0]), mu=0.8)


def test_wedged_between_walls_has_positive_tension():
    left, right = wall("left_wall", -0.5, +1.0), wall("right_wall", 0.5, -1.0)
    com = np.array([0.0, 0.3])
    # legs push the walls apart: forces on the body along the legs, away from the feet
    lam = MASS * G / 0.6
    f1, f2 = lam * (com - left.position), lam * (com - right.position)
    np.testing.assert_allclose(f1 + f2, [0.0, MASS * G])
    assert cross_y(left.position - com, f1) + cross_y(right.position - com, f2) == pytest.approx(
        0.0, abs=1e-9
    )
    assert np.all(left.margins(f1) >= 0) and np.all(right.margins(f2) >= 0)
    tension = tension_of(f1, f2, left, right)
    assert tension == pytest.approx(lam * 1.0) and tension > 0
    g1, g2 = planar_reaction_forces(left, right, com, MASS, G, np.zeros(2), 0.0, tension)
    np.testing.assert_allclose(np.r_[g1, g2], np.r_[f1, f2], atol=1e-9)
    # less tension than that lets the feet slip: the wedge needs f_t > 0
    h1, _ = planar_reaction_forces(left, right, com, MASS, G, np.zeros(2), 0.0, -100.0)
    assert left.worst_margin(h1)[0] < 0


def test_hanging_from_two_holds_has_negative_tension():
    hold1, hold2 = np.array([-0.4, 1.0]), np.array([0.4, 1.0])
    com = np.array([0.0, 0.0])
    # arms pull the body towards each hold (the holds are pulled towards each other)
    lam = MASS * G / 2.0
    f1, f2 = lam * (hold1 - com), lam * (hold2 - com)
    tension = tension_of(f1, f2, hold1, hold2)
    assert tension == pytest.approx(-0.8 * lam) and tension < 0
    g1, g2 = planar_reaction_forces(hold1, hold2, com, MASS, G, np.zeros(2), 0.0, tension)
    np.testing.assert_allclose(np.r_[g1, g2], np.r_[f1, f2], atol=1e-9)


def test_collinear_stance_3d_raises_planar_solves():
    left, right = wall("left_wall", -0.5, +1.0), wall("right_wall", 0.5, -1.0)
    com = np.array([0.0, 0.0])  # on the line of the contacts
    p1, p2, pc = map(embed_planar, (left.position, right.position, com))
    with pytest.raises(
        SingularConfigurationError, match="CoM collinear with contacts left_wall and right_wall"
    ):
        reaction_forces_3d(
            p1, p2, pc, MASS, G, np.zeros(3), np.zeros(3), 1000.0, names=("left_wall", "right_wall")
        )
    with pytest.raises(SingularConfigurationError, match="CoM collinear"):
        c6x6(p1, p2, pc)
    squeeze = 1000.0  # each wall pushed with 500 N, friction 0.8 x 500 > M g / 2
    f1, f2 = planar_reaction_forces(left, right, com, MASS, G, np.zeros(2), 0.0, squeeze)
    np.testing.assert_allclose(f1, [500.0, MASS * G / 2], atol=1e-9)
    np.testing.assert_allclose(f2, [-500.0, MASS * G / 2], atol=1e-9)
    assert cross_y(left.position - com, f1) + cross_y(right.position - com, f2) == pytest.approx(
        0.0, abs=1e-9
    )
    assert np.all(left.margins(f1) > 0) and np.all(right.margins(f2) > 0)
    # with a moment the planar form still balances on the collinear stance
    f1, f2 = planar_reaction_forces(left, right, com, MASS, G, np.array([0.5, -1.0]), 20.0, squeeze)
    assert cross_y(left.position - com, f1) + cross_y(right.position - com, f2) == pytest.approx(20.0)


def test_coincident_contacts_raise_in_both_forms():
    c = np.array([0.3, 0.2])
    com = np.array([0.0, 1.0])
    match = "contacts rung2 and board coincide"
    with pytest.raises(SingularConfigurationError, match=match):
        planar_reaction_forces(c, c.copy(), com, MASS, G, np.zeros(2), names=("rung2", "board"))
    with pytest.raises(SingularConfigurationError, match=match):
        planar_affine_map(c, c.copy(), com, MASS, G, names=("rung2", "board"))
    with pytest.raises(SingularConfigurationError, match=match):
        planar_matrix(c, c.copy(), com, names=("rung2", "board"))
    with pytest.raises(SingularConfigurationError, match=match):
        reaction_forces_3d(
            *map(embed_planar, (c, c, com)), MASS, G, np.zeros(3), np.zeros(3), 0.0, ("rung2", "board")
        )
    with pytest.raises(SingularConfigurationError, match="coincide"):
        tension_of(np.ones(2), np.zeros(2), c, c)
    with pytest.raises(SingularConfigurationError, match="coincide"):
        w_int(embed_planar(c), embed_planar(c))
    # vectorised: the message names the sample
    c2 = np.tile([1.0, 0.2], (5, 1))
    c2[3] = c
    with pytest.raises(SingularConfigurationError, match="coincide at sample 3"):
        planar_reaction_forces(c, c2, np.tile(com, (5, 1)), MASS, G, np.zeros((5, 2)))


def test_split_inverse_rejects_singular_and_malformed_matrices():
    with pytest.raises(SingularConfigurationError, match="singular"):
        split_inverse(np.zeros((6, 6)))
    with pytest.raises(McsynthError, match="6x6"):
        split_inverse(np.eye(4))
    C_f, C_m, C_t = split_inverse(np.eye(6))
    assert C_f.shape == (6, 2) and C_m.shape == (6, 3) and C_t.shape == (6, 1)


def test_non_finite_input_raises():
    with pytest.raises(McsynthError, match="non-finite tension"):
        planar_reaction_forces(
            np.zeros(2), np.ones(2), np.array([0.0, 1.0]), MASS, G, np.zeros(2), 0.0, math.nan
        )
    with pytest.raises(McsynthError, match="non-finite com"):
        planar_matrix(np.zeros(2), np.ones(2), np.array([math.inf, 1.0]))


# ---------------------------------------------------------------------------
# Vectorisation, CasADi and the affine map
# ---------------------------------------------------------------------------


def random_stances(rng, n):
    c1 = rng.uniform(-1, 1, (n, 2))
    c2 = c1 + rng.uniform(0.2, 1.0, (n, 2))
    com = rng.uniform(-1, 1, (n, 2))
    acc = rng.uniform(-5, 5, (n, 2))
    moment = rng.uniform(-50, 50, n)
    tension = rng.uniform(-500, 500, n)
    return c1, c2, com, acc, moment, tension


def test_vectorised_forces_match_per_sample_solves():
    rng = np.random.default_rng(7)
    c1, c2, com, acc, moment, tension = random_stances(rng, 9)
    f1, f2 = planar_reaction_forces(c1, c2, com, MASS, G, acc, moment, tension)
    assert f1.shape == f2.shape == (9, 2)
    M = planar_matrix(c1, c2, com)
    assert M.shape == (9, 4, 4)
    for k in range(9):
        loads_k = np.array([MASS * acc[k, 0], MASS * (acc[k, 1] + G), moment[k], tension[k]])
        np.testing.assert_allclose(np.r_[f1[k], f2[k]], np.linalg.solve(M[k], loads_k), rtol=1e-10, atol=1e-9)
    # fixed contacts with moving CoM broadcast too
    g1, _ = planar_reaction_forces(c1[0], c2[0], com, MASS, G, acc, moment, tension)
    assert g1.shape == (9, 2)
    np.testing.assert_allclose(tension_of(f1, f2, c1, c2), tension, atol=1e-9)
    np.testing.assert_allclose(contact_separation(c1, c2), np.linalg.norm(c2 - c1, axis=1))


@pytest.mark.parametrize("kind", [ca.SX, ca.MX])
def test_casadi_planar_forces_equal_numpy(kind):
    c1, c2, com, acc = (kind.sym(n, 2) for n in ("c1", "c2", "com", "acc"))
    moment, tension = kind.sym("m"), kind.sym("t")
    f1, f2 = planar_reaction_forces(c1, c2, com, MASS, G, acc, moment, tension)
    t_back = tension_of(f1, f2, c1, c2)
    fn = ca.Function(
        "forces", [c1, c2, com, acc, moment, tension], [f1, f2, t_back, contact_separation(c1, c2)]
    )
    # numeric contacts, symbolic CoM (the fixed-contact NLP)
    rng = np.random.default_rng(3)
    n1, n2 = np.array([0.0, 0.45]), np.array([0.85, 0.3])
    h1, h2 = planar_reaction_forces(n1, n2, com, MASS, G, acc, moment, tension)
    fixed = ca.Function("fixed", [com, acc, moment, tension], [h1, h2])
    for c1v, c2v, comv, accv, mv, tv in zip(*random_stances(rng, 6), strict=True):
        out = fn(c1v, c2v, comv, accv, mv, tv)
        e1, e2 = planar_reaction_forces(c1v, c2v, comv, MASS, G, accv, mv, tv)
        np.testing.assert_allclose(np.asarray(out[0]).ravel(), e1, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(np.asarray(out[1]).ravel(), e2, rtol=1e-12, atol=1e-9)
        assert float(out[2]) == pytest.approx(tv, abs=1e-9)
        assert float(out[3]) == pytest.approx(np.linalg.norm(c2v - c1v))
        out = fixed(comv, accv, mv, tv)
        e1, e2 = planar_reaction_forces(n1, n2, comv, MASS, G, accv, mv, tv)
        np.testing.assert_allclose(np.asarray(out[0]).ravel(), e1, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(np.asarray(out[1]).ravel(), e2, rtol=1e-12, atol=1e-9)


def test_symbolic_com_with_coincident_numeric_contacts_still_raises():
    with pytest.raises(SingularConfigurationError, match="coincide"):
        planar_reaction_forces(np.zeros(2), np.zeros(2), ca.SX.sym("p", 2), MASS, G, ca.SX.sym("a", 2))


@FAST
@given(c1=point2, c2=point2, com=point2, load=loads, dp=point2, ddp=point2, b=st.floats(0.0, 5.0))
def test_affine_map_reproduces_the_closed_form(c1, c2, com, load, dp, ddp, b):
    assume(np.linalg.norm(c2 - c1) > 0.05)
    u, _, moment, tension = load
    fmap = planar_affine_map(c1, c2, com, MASS, G)
    acc = com_acceleration(dp, ddp, u, b)
    f1, f2 = planar_reaction_forces(c1, c2, com, MASS, G, acc, moment, tension)
    scale = MASS * G + abs(tension) + abs(moment) / 0.05 + MASS * np.abs(acc).sum() / 0.05
    loads_vec = np.array([MASS * acc[0], MASS * (acc[1] + G), moment, tension])
    np.testing.assert_allclose(fmap.K @ loads_vec, np.r_[f1, f2], atol=1e-9 * scale)
    np.testing.assert_allclose(
        fmap.A @ np.array([acc[0], acc[1], moment, tension]) + fmap.offset, np.r_[f1, f2], atol=1e-9 * scale
    )
    B, offset = fmap.on_path(dp, ddp)
    np.testing.assert_allclose(
        B @ np.array([u, b, moment, tension]) + offset, np.r_[f1, f2], atol=1e-9 * scale
    )


def test_static_stance_offset_supports_the_weight():
    # two feet level with each other, CoM midway above: each carries half the weight
    fmap = planar_affine_map(np.array([-0.2, 0.0]), np.array([0.2, 0.0]), np.array([0.0, 1.0]), MASS, G)
    np.testing.assert_allclose(fmap.offset, [0.0, MASS * G / 2, 0.0, MASS * G / 2], atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(mu=st.floats(0.05, 2.0), angle=st.floats(0.0, 360.0), fx=st.floats(-1e3, 1e3), fz=st.floats(-1e3, 1e3))
def test_friction_rows_imply_the_unilateral_row(mu, angle, fx, fz):
    """The NLP keeps only a contact's essential rows; on a surface with f_min = 0 the two
    friction rows alone must hold every force on the normal's side."""
    from models.contacts import unit_normal

    contact = Contact("c", np.zeros(2), unit_normal(angle), mu=mu)
    assert "unilateral" not in [contact.row_names[k] for k in contact.essential_rows]
    G, h = contact.rows()
    margins = h - G @ np.array([fx, fz])
    if np.all(margins[list(contact.essential_rows)] >= 0.0):
        assert np.all(margins >= -1e-9 * (1.0 + abs(fx) + abs(fz)))


def test_a_positive_f_min_and_a_grasp_keep_every_row():
    pressed = Contact("c", np.zeros(2), np.array([0.0, 1.0]), mu=0.5, f_min=20.0)
    assert pressed.essential_rows == tuple(range(len(pressed.row_names)))
    grasp = Contact("g", np.zeros(2), np.array([0.0, 1.0]), kind="grasp",
                    normal_force=(-500.0, 500.0), tangential_force=(-300.0, 300.0))
    assert grasp.essential_rows == tuple(range(4))


def test_tightening_the_implying_rows_gives_the_left_out_row_its_margin():
    contact = Contact("c", np.zeros(2), np.array([0.6, 0.8]), mu=0.7)
    G, h = contact.rows()
    names = contact.row_names
    gain = 3.0
    rows = dict(contact.implied_by("unilateral"))
    assert set(rows) == {"friction+", "friction-"} and contact.implied_by("friction+") == ()
    rng = np.random.default_rng(5)
    for _ in range(200):
        f = rng.normal(scale=400.0, size=2)
        margins = h - G @ f
        held = all(margins[names.index(r)] >= k * gain for r, k in rows.items())
        if held:
            assert margins[names.index("unilateral")] >= gain - 1e-9
