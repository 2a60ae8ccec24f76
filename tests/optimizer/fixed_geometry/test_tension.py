"""Closed-form tension and acceleration intervals (docs/physics.md §8) against LPs and each other."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
from builders import wedge_dict
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from models.contacts import Contact
from models.errors import SolverError
from models.force_rows import phase_rows
from models.multicontact import planar_reaction_forces
from optimizer.fixed_geometry.motion import lower_envelope, motion_lines, motion_tension_interval, sample_motion
from optimizer.fixed_geometry.tension import TENSION_LOWER, eliminate_tension, tension_interval, u_interval
from problems import problem_from_dict

MASS, G = 70.0, 9.81
WEIGHT = MASS * G

SWING = wedge_dict(
    name="swing_test",
    description="wedged between a board and a rung, swinging (test geometry)",
    phases=[{"name": "swing", "contacts": ["board", "rung"]}],
    motion={"kind": "oscillation", "center_s": 0.29, "amplitude": 0.1, "period": 1.6, "cycles": 2},
)


def swing(**overrides):
    p = problem_from_dict(SWING, pathlib.Path("swing_test.toml"))
    return p.with_overrides(overrides) if overrides else p


def random_contact(rng: np.random.Generator, name: str, grasp: bool, com: np.ndarray) -> Contact:
    pos = rng.uniform([-1.0, -0.5], [1.0, 0.5])
    # Mostly surfaces that face the body (else nearly every stance is infeasible), some that do not.
    to_com = math.atan2(com[1] - pos[1], com[0] - pos[0])
    angle = to_com + rng.uniform(-1.2, 1.2) if rng.random() < 0.85 else rng.uniform(0, 2 * math.pi)
    normal = np.array([math.cos(angle), math.sin(angle)])
    if grasp:
        lo_n = rng.uniform(-800, 0)
        lo_t = rng.uniform(-500, 0)
        return Contact(name, pos, normal, kind="grasp", normal_force=(lo_n, lo_n + rng.uniform(100, 1500)),
                       tangential_force=(lo_t, lo_t + rng.uniform(100, 1000)))
    f_max = float(rng.uniform(800, 3000)) if rng.random() < 0.5 else None
    return Contact(name, pos, normal, mu=float(rng.uniform(0.2, 1.2)), f_min=float(rng.uniform(0, 50)), f_max=f_max)


def random_stance(seed: int):
    """Two contacts, a CoM above them, the path derivatives, a motion state and a moment."""
    rng = np.random.default_rng(seed)
    p = rng.uniform([-0.8, 0.6], [0.8, 1.4]).reshape(1, 2)
    c1 = random_contact(rng, "a", rng.random() < 0.3, p[0])
    c2 = random_contact(rng, "b", rng.random() < 0.3, p[0])
    dp = rng.normal(size=(1, 2))
    ddp = rng.normal(size=(1, 2))
    u = float(rng.normal() * 1.5)
    b = float(rng.uniform(0.0, 2.0))
    m = float(rng.normal() * 10.0)
    limits = tuple(sorted(rng.uniform(-2000, 2000, 2))) if rng.random() < 0.7 else None
    return c1, c2, p, dp, ddp, u, b, m, limits


def lp_tension(c1, c2, p, dp, ddp, u, b, m, limits):
    """min and max f_t by an LP written from the contacts' own rows and the 4x4 forces."""
    acc = dp * u + ddp * b
    f0 = planar_reaction_forces(c1, c2, p, MASS, G, acc, m, 0.0)
    f1 = planar_reaction_forces(c1, c2, p, MASS, G, acc, m, 1.0)
    A, rhs = [], []
    for k, c in enumerate((c1, c2)):
        Gc, hc = c.rows()
        slope = (f1[k] - f0[k]).reshape(2)
        base = f0[k].reshape(2)
        A.append(Gc @ slope)
        rhs.append(hc - Gc @ base)
    A = np.concatenate(A).reshape(-1, 1)
    rhs = np.concatenate(rhs)
    bounds = [(None, None) if limits is None else limits]
    out = []
    for sign in (1.0, -1.0):
        res = linprog([sign], A_ub=A, b_ub=rhs, bounds=bounds, method="highs")
        if res.status == 2:
            return None
        out.append(res.x[0] if res.status == 0 else sign * -math.inf)
    return out


@pytest.mark.parametrize("seed", range(60))
def test_tension_interval_matches_lp(seed):
    c1, c2, p, dp, ddp, u, b, m, limits = random_stance(seed)
    rows = phase_rows(p, dp, ddp, (c1, c2), MASS, G)
    u_lo, u_hi, _, _ = u_interval(rows, b, m, limits)
    if seed % 4 and u_lo <= u_hi and math.isfinite(u_lo) and math.isfinite(u_hi):
        u = u_lo + (u_hi - u_lo) * (seed % 7) / 6.0  # a motion the contacts can carry, ends included
    lo, hi, blo, bhi = tension_interval(rows, u, b, m, limits)
    ref = lp_tension(c1, c2, p, dp, ddp, u, b, m, limits)
    if ref is None:
        assert lo[0] > hi[0] + 1e-9
        return
    assert lo[0] <= hi[0] + 1e-6
    assert lo[0] == pytest.approx(ref[0], rel=1e-7, abs=1e-6)
    assert hi[0] == pytest.approx(ref[1], rel=1e-7, abs=1e-6)
    # The named rows really bind: their margin vanishes at the interval's ends.
    for end, name in ((lo[0], blo[0]), (hi[0], bhi[0])):
        if not math.isfinite(end) or name.startswith("tension:"):
            continue
        margins = rows.margins(u, b, end, m)[0]
        assert margins[rows.names.index(name)] == pytest.approx(0.0, abs=1e-6 * WEIGHT)


def test_empty_interval_when_a_tension_free_row_fails():
    # A grasp whose normal is perpendicular to the line of the contacts: its normal
    # rows do not involve the tension at all.
    c1 = Contact("left", [0.0, 2.0], [0.0, -1.0], kind="grasp", normal_force=(-400.0, 0.0),
                 tangential_force=(-300.0, 300.0))
    c2 = Contact("right", [0.6, 2.0], [0.0, -1.0], kind="grasp", normal_force=(-400.0, 0.0),
                 tangential_force=(-300.0, 300.0))
    p = np.array([[0.3, 1.2]])
    rows = phase_rows(p, np.array([[1.0, 0.0]]), np.zeros((1, 2)), (c1, c2), MASS, G)
    assert np.abs(rows.ct[0, [rows.names.index("left:normal_lo"), rows.names.index("right:normal_lo")]]).max() < 1e-12
    # Hanging still: each hand pulls 343 N < 400 N, fine for any tension in the box.
    lo, hi, _, _ = tension_interval(rows, 0.0, 0.0)
    assert lo[0] == pytest.approx(-600.0) and hi[0] == pytest.approx(600.0)
    # Accelerating upwards at 2 g: each hand would have to pull 1030 N, no tension helps.
    rows_up = phase_rows(p, np.array([[0.0, 1.0]]), np.zeros((1, 2)), (c1, c2), MASS, G)
    lo, hi, blo, bhi = tension_interval(rows_up, 2 * G, 0.0)
    assert lo[0] == math.inf and hi[0] == -math.inf
    assert blo[0] == bhi[0] and blo[0].endswith(":normal_lo")


@pytest.mark.parametrize("seed", range(40))
def test_u_interval_matches_lp_and_force_rows(seed):
    c1, c2, p, dp, ddp, _, b, m, limits = random_stance(seed + 1000)
    rows = phase_rows(p, dp, ddp, (c1, c2), MASS, G)
    lo, hi, blo, bhi = u_interval(rows, b, m, limits)
    # LP over (u, f_t): the rows are affine in both.
    A = -np.column_stack([rows.cu[0], rows.ct[0]])
    rhs = rows.c0[0] + rows.cb[0] * b + rows.cm[0] * m
    bounds = [(None, None), (None, None) if limits is None else limits]
    ref = []
    for sign in (1.0, -1.0):
        res = linprog([sign, 0.0], A_ub=A, b_ub=rhs, bounds=bounds, method="highs")
        ref.append(None if res.status == 2 else (res.x[0] if res.status == 0 else -sign * math.inf))
    if ref[0] is None:
        assert lo > hi
        return
    scale = 1.0 + abs(ref[0]) + abs(ref[1]) if all(map(math.isfinite, ref)) else 1.0
    assert lo == pytest.approx(ref[0], abs=1e-7 * scale)
    assert hi == pytest.approx(ref[1], abs=1e-7 * scale)
    assert blo or not math.isfinite(lo)


def test_u_interval_single_contact_is_the_closed_form():
    c = Contact("foot", [0.0, 0.0], [0.0, 1.0], mu=0.8)
    p, dp, ddp = np.array([[0.1, 1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 2))
    rows = phase_rows(p, dp, ddp, (c,), MASS, G)
    lo, hi, _, _ = u_interval(rows, 0.3)
    # inverted pendulum on a level path: x_ddot = g (x - c_x) / h (docs/physics.md §4)
    assert lo == hi == pytest.approx(G * 0.1 / 1.0)
    # far out the foot slips: the interval is empty and names the friction row
    rows_far = phase_rows(np.array([[1.5, 1.0]]), dp, ddp, (c,), MASS, G)
    lo, hi, blo, _ = u_interval(rows_far, 0.3)
    assert lo > hi and blo.startswith("foot:friction")


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(-5, 5), st.floats(0, 4))
def test_elimination_is_exact(seed, u, b):
    """(u, b) passes every eliminated constraint iff some tension keeps every row."""
    c1, c2, p, dp, ddp, _, _, m, limits = random_stance(seed)
    rows = phase_rows(p, dp, ddp, (c1, c2), MASS, G)
    el = eliminate_tension(rows, m, limits)
    worst = el.values(u, b).min() if el.names else math.inf
    lo, hi, _, _ = tension_interval(rows, u, b, m, limits)
    gap = hi[0] - lo[0]
    if abs(worst) < 1e-6 * WEIGHT or (math.isfinite(gap) and abs(gap) < 1e-6):
        return  # on the boundary either answer is right within round-off
    assert (worst >= 0) == (lo[0] <= hi[0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-10, 10)), min_size=1, max_size=40),
       st.lists(st.floats(-500, 500), min_size=1, max_size=30))
def test_lower_envelope_against_brute_force(lines, xs):
    c = np.array([v[0] for v in lines])
    m = np.array([v[1] for v in lines])
    x = np.array(xs)
    got, idx = lower_envelope(c, m, x)
    brute = (c[None, :] + m[None, :] * x[:, None]).min(axis=1)
    np.testing.assert_allclose(got, brute, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(c[idx] + m[idx] * x, brute, rtol=1e-12, atol=1e-9)


def test_motion_interval_against_forces_at_its_ends():
    """At each sample, the forces at lo, mid, hi keep the cones; 1 N beyond lo breaks the named row."""
    problem = swing()
    ti = motion_tension_interval(problem, 81)
    ms = sample_motion(problem, 81)
    board, rung = problem.phase_contacts(0)
    checked = 0
    for k, (lo, hi) in enumerate(zip(ti["lo"], ti["hi"], strict=True)):
        if lo is None or hi is None or lo > hi:
            continue
        acc = ms.dp[k] * ms.sddot[k] + ms.ddp[k] * ms.sdot[k] ** 2
        for t in (lo, 0.5 * (lo + hi), hi):
            f1, f2 = planar_reaction_forces(board, rung, ms.p[k], MASS, G, acc, 0.0, t)
            assert min(board.margins(f1).min(), rung.margins(f2).min()) >= -1e-6 * WEIGHT
        name = ti["binding_lo"][k]
        if name.startswith("tension:"):
            continue
        f1, f2 = planar_reaction_forces(board, rung, ms.p[k], MASS, G, acc, 0.0, lo - 1.0)
        contact, row = name.split(":")
        c, f = (board, f1) if contact == "board" else (rung, f2)
        assert c.margins(f)[c.row_names.index(row)] < 0
        checked += 1
    assert checked > 40
    assert all(ti["feasible"])


def test_constant_tension_range_from_lines_matches_the_intervals():
    problem = swing()
    ti = motion_tension_interval(problem, 201)
    lines = motion_lines(problem, 201)
    tensions = np.linspace(0.0, 800.0, 8001)
    margin, _ = lower_envelope(lines.intercept, lines.slope, tensions)
    ok = tensions[margin >= 0]
    assert ok.size > 0
    assert ok.min() == pytest.approx(max(ti["lo"]), abs=0.1 + 1e-9)
    assert ok.max() == pytest.approx(min(ti["hi"]), abs=0.1 + 1e-9)
    # the thesis's trial found 400-500 N on its own geometry; this test swing needs about 300-380 N
    assert 250 < ok.min() < ok.max() < 450


def test_scaled_profile_lines():
    """A profile w(t) scaled by lam: the lines are the constant ones with slopes times w."""
    problem = swing()
    w = lambda t: 1.0 + 0.1 * np.sin(t)  # noqa: E731
    flat = motion_lines(problem, 51)
    scaled = motion_lines(problem, 51, profile=w)
    weights = w(flat.t)[flat.sample]
    np.testing.assert_allclose(scaled.slope, flat.slope * weights)
    np.testing.assert_allclose(scaled.intercept, flat.intercept)


def test_one_contact_motion_reports_moment_balance():
    """A prescribed motion on one contact generally breaks the moment balance: said so."""
    d = {**SWING, "phases": [{"name": "one", "contacts": ["board"]}]}
    problem = problem_from_dict(d)
    ti = motion_tension_interval(problem, 21)
    assert not any(ti["feasible"])
    assert all(v is None for v in ti["lo"])
    assert ti["binding_lo"][0] == "board:moment_balance"


def test_bad_input():
    c = Contact("foot", [0.0, 0.0], [0.0, 1.0], mu=0.8)
    rows = phase_rows(np.array([[0.0, 1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 2)), (c,), MASS, G)
    with pytest.raises(SolverError, match="two-contact phase"):
        tension_interval(rows, 0.0, 0.0)
    c2 = Contact("hand", [0.5, 0.2], [0.0, 1.0], mu=0.8)
    rows2 = phase_rows(np.array([[0.0, 1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 2)), (c, c2), MASS, G)
    with pytest.raises(SolverError, match="lower bound is above the upper"):
        tension_interval(rows2, 0.0, 0.0, limits=(10.0, -10.0))
    with pytest.raises(SolverError, match="u is not finite at point 0"):
        tension_interval(rows2, math.nan, 0.0)
    with pytest.raises(SolverError, match="must be finite"):
        u_interval(rows2, math.inf)
    with pytest.raises(SolverError, match="no \\[motion\\]"):
        motion_tension_interval(problem_from_dict({k: v for k, v in SWING.items() if k != "motion"}))
    with pytest.raises(SolverError, match="at least one line"):
        lower_envelope(np.zeros(0), np.zeros(0), [0.0])


def test_limits_bind_by_name():
    problem = swing(**{"limits.tension": [0.0, 320.0]})
    ti = motion_tension_interval(problem, 41)
    assert TENSION_LOWER not in ti["binding_lo"]  # the cones bind above 0 N
    assert "tension:upper" in ti["binding_hi"]
    assert min(v for v in ti["hi"] if v is not None) == pytest.approx(320.0)
