"""The feasible phase-plane band (docs/physics.md §8) against the LP, the baseline and closed forms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from builders import wedge_dict
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import SolverError
from optimizer.fixed_geometry.band import band_on_grid, feasible_band, phase_band
from optimizer.fixed_geometry.programs import build_grid, lp_feasible, solve_on_grid
from optimizer.solution import Status
from problems import load_problem, problem_from_dict

SWITCH = [0.34, 0.42]


@pytest.fixture(scope="module")
def leap():
    return load_problem("leap")


@pytest.fixture(scope="module")
def leap_grid(leap):
    return build_grid(leap, 3000, switch_s=SWITCH)


@pytest.fixture(scope="module")
def leap_band(leap_grid):
    return band_on_grid(leap_grid)


def b_of(sol):
    """b = s_dot^2 of a solution's samples (|p'| = 1 on the leap's rounded path)."""
    return np.hypot(sol.samples.xd, sol.samples.zd) ** 2


@pytest.mark.slow
def test_band_contains_every_lp_solution(leap, leap_grid, leap_band):
    free_end = build_grid(leap.with_overrides({"end": {}}), 3000, switch_s=SWITCH)
    band_free = band_on_grid(free_end)
    cases = [(leap_grid, leap_band, "feasibility"), (leap_grid, leap_band, "path_effort"),
             (free_end, band_free, "max_speed")]
    for grid, band, objective in cases:
        sol = solve_on_grid(grid, objective, with_band=False)
        assert sol.status in (Status.FEASIBLE, Status.OPTIMAL), sol.message
        b = b_of(sol)
        inside = [band.contains(j, b[j], rel_tol=1e-6) for j in range(grid.n)]
        assert all(inside), (objective, np.flatnonzero(~np.array(inside))[:5])


@pytest.mark.slow
def test_band_top_at_the_end_is_the_largest_final_speed(leap):
    free = leap.with_overrides({"end": {}})
    for n in (1500, 3000):
        grid = build_grid(free, n, switch_s=SWITCH)
        band = band_on_grid(grid)
        sol = solve_on_grid(grid, "max_speed", with_band=False)
        assert sol.status == Status.OPTIMAL
        assert band.speed_hi[-1] == pytest.approx(sol.objective.value, rel=1e-6)
        # the end speed is free: the band's bottom at the end is (nearly) rest
        assert band.speed_lo[-1] < 0.05


@pytest.mark.slow
def test_states_just_outside_the_band_are_infeasible(leap):
    """Fix b at one point just above the band: the LP has no solution; just inside: it has."""
    grid = build_grid(leap, 1500, switch_s=SWITCH)
    band = band_on_grid(grid)
    rng = np.random.default_rng(3)
    picks = []
    for phase in range(3):
        idx = np.flatnonzero((grid.phase == phase) & (band.b_hi < 0.9 * grid.b_hi))
        idx = idx[(idx > 5) & (idx < grid.n - 5)]
        picks += list(rng.choice(idx, 2, replace=False))
    # the flight (one contact) needs a least speed to stay on its path: the band has a floor there
    lows = np.flatnonzero(band.b_lo > 0.05)
    assert lows.size > 100
    picks_low = list(rng.choice(lows, 2, replace=False))
    for j in picks + picks_low:
        edge = band.b_hi[j] if j in picks else band.b_lo[j]
        outward = 1.0 if j in picks else -1.0
        for factor, ok in ((1.0 + outward * 2e-3, False), (1.0 - outward * 2e-3, True)):
            b_lo, b_hi = grid.b_lo.copy(), grid.b_hi.copy()
            b_lo[j] = b_hi[j] = edge * factor
            assert lp_feasible(dataclasses.replace(grid, b_lo=b_lo, b_hi=b_hi)) == ok, (j, factor)


@pytest.mark.slow
def test_band_contains_the_recursion_baseline(leap):
    """The baseline's own switch points fix the geometry; its states lie in the band up to its O(eps)."""
    from optimizer.recursion.plan import plan

    rec = plan(leap).solution
    assert rec.status == Status.FEASIBLE
    switch = [tr.s for tr in rec.transitions]
    grid = build_grid(leap, 3000, switch_s=switch)
    band = band_on_grid(grid)
    b = b_of(rec)
    worst = 0.0
    for phase in range(3):
        g = grid.phase == phase
        k = rec.samples.phase == phase
        lo = np.interp(rec.samples.s[k], grid.s[g], band.b_lo[g])
        hi = np.interp(rec.samples.s[k], grid.s[g], band.b_hi[g])
        excess = np.maximum(b[k] - hi, lo - b[k]) / np.maximum(hi, 0.05)
        worst = max(worst, float(excess.max()))
    # first order in the baseline's epsilon (1 ms) and in the grid: 2 % of b
    assert worst < 0.02


def test_one_contact_band_is_the_orbital_energy_curve():
    """Inverted pendulum on a level path (docs/physics.md §4): v^2 - (g/h)(x - c)^2 is constant.

    With the start speed fixed, a one-contact phase has no freedom: the band is one curve.
    Its steps are the grid's Runge-Kutta steps (those of the LP), exact here, where
    db/ds = 2 (g/h)(x - c) is linear in s; forward Euler was first order in the spacing.
    """
    h, c, v0 = 1.0, 0.0, 1.2
    d = {
        "name": "pendulum", "description": "one foot, level CoM path", "body": {"mass": 70.0},
        "path": {"kind": "polyline", "points": [[-0.3, h], [0.3, h]], "corner_rule": "keep_xdot"},
        "contacts": {"foot": {"position": [c, 0.0], "normal": [0.0, 1.0], "mu": 1.0}},
        "phases": [{"name": "stance", "contacts": ["foot"]}],
        "start": {"s": 0.0, "speed": v0},
    }
    problem = problem_from_dict(d)
    for n in (20, 200):
        band = band_on_grid(build_grid(problem, n))
        x = -0.3 + band.s
        exact = np.sqrt(v0**2 + 9.81 / h * ((x - c) ** 2 - 0.09))
        np.testing.assert_allclose(band.speed_lo, band.speed_hi, rtol=1e-9)
        np.testing.assert_allclose(band.speed_hi, exact, rtol=1e-10)


def test_infeasible_geometry_gives_an_empty_band(leap):
    slippery = leap.with_overrides({"contacts.board.mu": 0.05})
    band = feasible_band(slippery, 300, SWITCH)
    assert set(band) == {"s", "speed_lo", "speed_hi", "phase"}
    assert all(v is None for v in band["speed_hi"])


def test_feasible_band_dict_and_free_switch_points(leap):
    band = feasible_band(leap, 300, SWITCH)
    n = len(band["s"])
    assert all(len(band[k]) == n for k in ("speed_lo", "speed_hi", "phase"))
    # switch points are taken twice, once per phase
    pairs = list(zip(band["s"], band["s"][1:], band["phase"], band["phase"][1:], strict=False))
    assert sum(1 for a, b, pa, pb in pairs if a == b and pa != pb) == 2
    assert band["phase"][0] == 0 and band["phase"][-1] == 2
    assert band["speed_lo"][0] == band["speed_hi"][0] == 0.0  # starts at rest
    with pytest.raises(SolverError, match="needs fixed switch points"):
        feasible_band(leap, 300)


def test_phase_band_is_the_grid_band_of_one_phase(leap):
    one = leap.with_overrides({"phases": [{"name": "takeoff", "contacts": ["rung2", "board"]}],
                               "search.switch_points": False, "end": {}})
    grid = build_grid(one, 400)
    ref = band_on_grid(grid)
    weight = one.body.mass * one.body.gravity
    got = phase_band(grid.rows[0], grid.s, grid.speed_scale, weight, 0.0, one.limits.tension, b_start=0.0,
                     b_cap=grid.b_hi)
    # the grid's interior speed floor (1 mm/s) is the only difference
    np.testing.assert_allclose(got.speed_hi, ref.speed_hi, rtol=1e-9)
    np.testing.assert_allclose(got.speed_lo[1:], np.maximum(ref.speed_lo[1:] - 1e-3, 0.0), atol=1e-3)


WEDGE = wedge_dict(start={"s": 0.0, "speed": 0.0})


def test_band_against_toppra():
    """TOPP-RA's controllable sets on the same eliminated constraints (an independent LP code)."""
    toppra = pytest.importorskip("toppra")
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    from optimizer.fixed_geometry.band import reachability, stages_from_rows

    problem = problem_from_dict(WEDGE)
    grid = build_grid(problem, 300)
    weight = problem.body.mass * problem.body.gravity
    cap = np.full(grid.n, 4.0)
    st = stages_from_rows(grid.rows, [0.0], np.zeros(grid.n), cap, weight, problem.limits.tension)
    _, _, K = reachability(st, grid.delta)

    q = st.a0.shape[1]

    class Eliminated(constraint.LinearConstraint):
        def __init__(self):
            super().__init__()
            self.identical = True

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            # toppra: F (a u + b x + c) <= g; ours: au u + ab x + a0 >= 0
            return (-st.au, -st.ab, -st.a0, np.eye(q), np.zeros(q), None,
                    np.column_stack([np.zeros(grid.n), cap]))

    path = toppra.SplineInterpolator(grid.s, np.column_stack([grid.s, grid.s]))
    inst = algo.TOPPRA([Eliminated()], path, gridpoints=grid.s, solver_wrapper="seidel")
    K_ref = inst.compute_controllable_sets(0.0, 2.0)
    ok = np.isfinite(K_ref[:, 1]) & np.isfinite(K[:, 1])
    assert ok.sum() > 250
    np.testing.assert_allclose(K[ok, 1], K_ref[ok, 1], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(K[ok, 0], K_ref[ok, 0], rtol=1e-6, atol=1e-7)


def test_both_tiers_of_the_band_passes_agree_to_the_bit(leap_grid):
    from optimizer.fixed_geometry.band import _KERNELS

    with _KERNELS.forced(False):
        slow = band_on_grid(leap_grid)
    with _KERNELS.forced(True):
        fast = band_on_grid(leap_grid)
    for name in ("feasible", "reachable", "controllable", "b_lo", "b_hi"):
        np.testing.assert_array_equal(getattr(slow, name), getattr(fast, name))
    assert np.isfinite(slow.b_hi).sum() > 0.9 * len(slow.s)


def test_vectorised_polygons_are_the_feasible_sets_of_their_half_planes():
    """Every polygon vertex satisfies every half-plane; the polygon's b range is what an LP
    over the same half-planes and box finds (random stages, both signs of every coefficient)."""
    from scipy.optimize import linprog

    from optimizer.fixed_geometry.band import FORCE_TOL, _polygons

    rng = np.random.default_rng(3)
    n, q, u_box = 60, 6, 50.0
    au, ab = rng.normal(size=(n, q)), rng.normal(size=(n, q))
    a0 = rng.normal(size=(n, q)) + 1.5
    b_lo, b_hi = np.zeros(n), np.full(n, 4.0)
    mode = np.zeros(n, dtype=np.int8)
    vx, vy, nv = _polygons(mode, au, ab, a0, np.zeros(n), np.zeros(n), b_lo, b_hi, u_box, FORCE_TOL, 1e-12,
                           2 * (q + 4) + 4)
    for i in range(n):
        A = np.vstack([-np.column_stack([au[i], ab[i]]), [[1, 0], [-1, 0], [0, 1], [0, -1]]])
        h = np.concatenate([a0[i], [u_box, u_box, b_hi[i], -b_lo[i]]])
        lp = [linprog(c, A_ub=A, b_ub=h + 1e-9, bounds=[(None, None)] * 2, method="highs") for c in ([0, 1], [0, -1])]
        if not lp[0].success:
            assert nv[i] == 0
            continue
        assert nv[i] >= 3
        x, y = vx[i, : nv[i]], vy[i, : nv[i]]
        assert np.all(A @ np.vstack([x, y]) <= h[:, None] + 1e-6)
        assert y.min() == pytest.approx(lp[0].fun, abs=1e-6)
        assert y.max() == pytest.approx(-lp[1].fun, abs=1e-6)


def _random_stages(seed: int, n: int, q: int, feasible: bool):
    """Stages with every kind of point: polygons, segments, empty points; coefficients of
    both signs and exact zeros; when ``feasible``, the origin mostly inside (long passes)."""
    from optimizer.fixed_geometry.band import Stages

    rng = np.random.default_rng(seed)
    au, ab = rng.normal(size=(n, q)), rng.normal(size=(n, q))
    a0 = rng.normal(size=(n, q)) + rng.uniform(0.0, 3.0)
    if feasible:
        a0 = np.abs(a0) + 0.05
        a0[rng.random((n, q)) < 0.003] = -0.1
    au[rng.random((n, q)) < 0.05] = 0.0
    ab[rng.random((n, q)) < 0.05] = 0.0
    mode = rng.choice([0, 1, 2], size=n, p=[0.7, 0.27, 0.03]).astype(np.int8)
    au[mode == 1] = 0.0
    ua = np.where(mode == 1, rng.normal(size=n), 0.0)
    ub = np.where(mode == 1, rng.normal(size=n), 0.0)
    b_lo = np.where(rng.random(n) < 0.1, rng.uniform(0.0, 1.0, n), 0.0) * (not feasible)
    b_hi = rng.uniform(0.5, 4.0, n)
    delta = rng.uniform(0.0, 0.05, n - 1)
    delta[rng.random(n - 1) < 0.03] = 0.0
    ratio = np.where(rng.random(n - 1) < 0.1, rng.uniform(0.5, 1.0, n - 1), 1.0)
    offset = np.where(rng.random(n - 1) < 0.1, np.abs(rng.normal(0.0, 0.05, n - 1)), 0.0)
    return Stages(mode, au, ab, a0, ua, ub, b_lo, b_hi), delta, ratio, offset


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 300), q=st.integers(1, 14), feasible=st.booleans())
def test_compiled_and_python_reachability_agree_to_the_bit(seed, n, q, feasible):
    """The compiled polygons (compact store, skipped half-planes) and passes against the
    vectorised polygons and the passes run as Python, on random stages."""
    from optimizer.fixed_geometry.band import _KERNELS, reachability

    stages, delta, ratio, offset = _random_stages(seed, n, q, feasible)
    with _KERNELS.forced(False):
        slow = reachability(stages, delta, ratio, offset)
    with _KERNELS.forced(True):
        fast = reachability(stages, delta, ratio, offset)
    for a, b in zip(slow, fast, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def wedge_rows():
    problem = problem_from_dict(WEDGE)
    return build_grid(problem, 60).rows[0], problem.body.mass * problem.body.gravity


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), limits=st.sampled_from([None, (-800.0, 900.0), (0.0, 0.0)]),
       flips=st.integers(0, 3), scalar_moment=st.booleans())
def test_compiled_elimination_is_eliminate_tension(wedge_rows, seed, limits, flips, scalar_moment):
    """The compiled elimination straight from the rows (_stage_rows) against
    ``optimizer.fixed_geometry.tension.eliminate_tension``: random rows of a two-contact phase, each row
    bounding the tension on one side throughout, on none, or (``flips``) changing side part
    way, which sends the phase back to ``eliminate_tension``; the stage arrays to the bit."""
    from optimizer.fixed_geometry.band import _KERNELS, stages_from_rows

    rows, weight = wedge_rows
    rng = np.random.default_rng(seed)
    n, r = rows.c0.shape
    side = rng.choice([-1.0, 0.0, 1.0], size=r)
    ct = side * rng.uniform(0.1, 2.0, size=(n, r))
    for k in rng.choice(r, size=min(flips, r), replace=False):
        ct[n // 2 :, k] *= -1.0 if side[k] else 0.0
        if not side[k]:
            ct[n // 2 :, k] = rng.uniform(0.1, 1.0, n - n // 2)
    rand = dataclasses.replace(rows, c0=rng.normal(size=(n, r)) * 300, cu=rng.normal(size=(n, r)) * 70,
                               cb=rng.normal(size=(n, r)) * 70, ct=ct, cm=rng.normal(size=(n, r)))
    moment = float(rng.normal()) if scalar_moment else rng.normal(size=n) * 20
    b = np.full(n, 4.0)
    with _KERNELS.forced(False):
        slow = stages_from_rows([rand, rows], [moment, 0.0], np.zeros(2 * n), np.r_[b, b], weight, limits)
    with _KERNELS.forced(True):
        fast = stages_from_rows([rand, rows], [moment, 0.0], np.zeros(2 * n), np.r_[b, b], weight, limits)
    for name in ("mode", "au", "ab", "a0", "ua", "ub"):
        np.testing.assert_array_equal(getattr(slow, name), getattr(fast, name), err_msg=name)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), limits=st.sampled_from([None, (-800.0, 900.0), (-1500.0, 1500.0)]),
       flip=st.booleans(), scalar_moment=st.booleans(), steps=st.booleans())
def test_sets_from_rows_are_the_sets_of_the_stages(wedge_rows, seed, limits, flip, scalar_moment, steps):
    """The one compiled call from a phase's rows to its sets (no stage arrays) against
    ``stages_from_rows`` then ``reachability``, in both tiers: the wedge's rows with some
    blocked points, random speed bounds, corner ratios and offsets, and (``flip``) one row
    changing the side it bounds the tension on, which takes the two calls; every bit equal."""
    from optimizer.fixed_geometry.band import _KERNELS, reachability, sets_from_rows, stages_from_rows

    rows, weight = wedge_rows
    n = rows.c0.shape[0]
    with _KERNELS.forced(False):  # from the first point that has a feasible (u, b) set on
        X, _, _ = reachability(stages_from_rows([rows], [0.0], np.zeros(n), np.full(n, 4.0), weight), np.ones(n - 1))
    k = int(np.argmax(np.isfinite(X[:, 0])))
    rows = dataclasses.replace(rows, c0=rows.c0[k:], cu=rows.cu[k:], cb=rows.cb[k:], ct=rows.ct[k:], cm=rows.cm[k:],
                               reach_margin=rows.reach_margin[k:])
    rng = np.random.default_rng(seed)
    n = rows.c0.shape[0]
    if flip:
        ct = rows.ct.copy()
        ct[n // 2 :, int(rng.integers(ct.shape[1]))] *= -1.0
        rows = dataclasses.replace(rows, ct=ct)
    moment = float(rng.normal(0.0, 5.0)) if scalar_moment else rng.normal(size=n) * 5.0
    b_lo = np.where(rng.random(n) < 0.05, rng.uniform(0.0, 0.3, n), 0.0)
    b_hi = rng.uniform(1.0, 4.0, n)
    b_lo[0] = 0.0
    blocked = (rng.random(n) < 0.02) if rng.random() < 0.3 else None  # the forward pass stops at the first
    delta = np.diff(np.linspace(0.0, 0.3, n))
    ratio = np.where(rng.random(n - 1) < 0.2, rng.uniform(0.8, 1.0, n - 1), 1.0) if steps else None
    offset = np.where(rng.random(n - 1) < 0.2, rng.uniform(0.0, 0.05, n - 1), 0.0) if steps else None
    args = ([rows], [moment], b_lo, b_hi, weight)
    got = {}
    for compiled in (False, True):
        with _KERNELS.forced(compiled):
            stages = stages_from_rows(*args, limits, blocked)
            got["stages", compiled] = reachability(stages, delta, ratio, offset)
            got["rows", compiled] = sets_from_rows(*args, delta, limits, blocked, ratio, offset)
    ref = got["stages", False]
    assert np.isfinite(ref[1][:, 0]).sum() > 3 or blocked is not None or flip
    for key, sets in got.items():
        assert all(_same_bits(a, b) for a, b in zip(ref, sets, strict=True)), key


def test_sets_from_rows_name_a_coefficient_that_is_not_finite(wedge_rows):
    """A row coefficient that is not finite part way: the one compiled call stops and the
    stages say which (the same message as stages_from_rows)."""
    from optimizer.fixed_geometry.band import _KERNELS, sets_from_rows, stages_from_rows

    rows, weight = wedge_rows
    n = rows.c0.shape[0]
    c0 = rows.c0.copy()
    c0[n - 3, 1] = np.inf
    bad = dataclasses.replace(rows, c0=c0)
    b = np.full(n, 4.0)
    with _KERNELS.forced(True):
        with pytest.raises(SolverError) as two_calls:
            stages_from_rows([bad], [0.0], np.zeros(n), b, weight, (-900.0, 900.0))
        with pytest.raises(SolverError) as one_call:
            sets_from_rows([bad], [0.0], np.zeros(n), b, weight, np.full(n - 1, 0.01), (-900.0, 900.0))
    assert str(one_call.value) == str(two_calls.value)
    assert f"band stage {n - 3}" in str(one_call.value)
