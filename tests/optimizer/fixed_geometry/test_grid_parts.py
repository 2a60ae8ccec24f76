"""The phase parts build_grid keeps (optimizer/fixed_geometry/grid.py): shared where a phase's
ends are shared, never across problems, and the grid the same either way."""

from __future__ import annotations

import numpy as np

from optimizer.fixed_geometry import grid as grid_module
from optimizer.fixed_geometry.grid import build_grid
from problems import load_problem


def _fields(g):
    return (g.s, g.phase, g.delta, g.ratio, g.p, g.dp, g.ddp, g.moment, g.b_lo, g.b_hi, g.reach_margin,
            g.stage_map, *(r.c0 for r in g.rows), *(r.cb for r in g.rows))


def test_cells_that_share_a_switch_place_share_the_phase_beside_it_and_equal_a_fresh_grid():
    leap = load_problem("leap")
    a = build_grid(leap, switch_s=[0.3138, 0.4025], phase_points=[30, 30, 30])
    b = build_grid(leap, switch_s=[0.3138, 0.4100], phase_points=[30, 30, 30])
    assert a.rows[0] is b.rows[0]  # the takeoff ends at the same place: laid out once
    assert a.rows[1] is not b.rows[1] and a.rows[2] is not b.rows[2]
    grid_module.forget_phase_parts()
    fresh = build_grid(leap, switch_s=[0.3138, 0.4100], phase_points=[30, 30, 30])
    assert fresh.rows[0] is not b.rows[0]
    for x, y in zip(_fields(fresh), _fields(b), strict=True):
        assert np.array_equal(x, y, equal_nan=True)


def test_another_problem_never_gets_the_parts_of_the_first():
    leap = load_problem("leap")
    moved = leap.with_overrides({"contacts.board.position": [0.05, 0.55]})
    a = build_grid(leap, switch_s=[0.3138, 0.4025], phase_points=[12, 12, 12])
    b = build_grid(moved, switch_s=[0.3138, 0.4025], phase_points=[12, 12, 12])
    assert not np.array_equal(a.rows[0].c0, b.rows[0].c0)  # the board elsewhere: other rows


def test_the_kept_parts_stay_within_their_budget_of_points(monkeypatch):
    leap = load_problem("leap")
    monkeypatch.setattr(grid_module, "PHASE_POINTS_KEPT", 200)
    grid_module.forget_phase_parts()
    for k in range(12):
        build_grid(leap, switch_s=[0.30 + 0.002 * k, 0.41], phase_points=[30, 30, 30])
    kept = sum(part.s.size for _, part in grid_module._PARTS.values())
    assert kept == grid_module._kept_points <= 200
    # the newest are kept: the last cell's phases are laid out once
    last = build_grid(leap, switch_s=[0.30 + 0.002 * 11, 0.41], phase_points=[30, 30, 30])
    assert any(part.rows is last.rows[1] for _, part in grid_module._PARTS.values())
    build_grid(leap, switch_s=[0.31, 0.41], phase_points=[300, 300, 300])  # larger than the budget
    assert sum(part.s.size for _, part in grid_module._PARTS.values()) <= 200


def test_sorted_unique_is_numpys_unique_on_numbers():
    from optimizer.fixed_geometry.grid import sorted_unique

    rng = np.random.default_rng(3)
    for _ in range(200):
        values = rng.choice(rng.normal(size=7), size=int(rng.integers(0, 20)))
        values[rng.random(values.size) < 0.2] = 0.0
        got = sorted_unique(values)
        assert got.dtype == np.float64 and np.array_equal(got, np.unique(values.astype(float)))


def _every_array(g):
    out = [g.s, g.phase, g.delta, g.ratio, g.p, g.dp, g.ddp, g.moment, g.b_lo, g.b_hi, g.reach_margin, g.stage_map]
    for r in g.rows:
        out += [r.c0, r.cu, r.cb, r.ct, r.cm, r.reach_margin]
        out += [v for f in r.force.values() for v in f.values()]
        out += list(r.u_single or ())
    out.append(np.array([(c.stage, c.s, c.speed_ratio) for c in g.corners], float).reshape(-1))
    return out


def test_phases_laid_out_together_are_each_the_phase_laid_out_alone():
    # the leap (a rounded path: curvature jumps inside the phases, one-contact stage maps)
    # and the stairs (a polyline: corners crossed by its rule, seven phases)
    rng = np.random.default_rng(7)
    for name in ("leap", "stairs"):
        problem = load_problem(name)
        n = len(problem.phases)
        base = [0.3138, 0.4025] if name == "leap" else np.linspace(problem.s_start, problem.s_stop, n + 1)[1:-1]
        cells = [sorted(float(v) for v in np.asarray(base) + rng.normal(0.0, 0.01, n - 1)) for _ in range(12)]
        for points in (10, 30):
            grid_module.forget_phase_parts()
            alone = []
            for sw in cells:
                grid_module.forget_phase_parts()
                alone.append(build_grid(problem, switch_s=sw, phase_points=[points] * n))
            grid_module.forget_phase_parts()
            grid_module.lay_out_phases(problem, cells, [points] * n)
            assert len(grid_module._PARTS) > n  # laid out ahead
            for sw, one in zip(cells, alone, strict=True):
                together = build_grid(problem, switch_s=sw, phase_points=[points] * n)
                assert together.corners or name == "leap"
                for x, y in zip(_every_array(one), _every_array(together), strict=True):
                    assert np.array_equal(x, y, equal_nan=True)


def test_cells_the_grid_refuses_are_left_to_build_grid_to_refuse():
    import pytest

    from models.errors import SolverError

    leap = load_problem("leap")
    grid_module.forget_phase_parts()
    grid_module.lay_out_phases(leap, [[0.3138, 0.4025], [0.5, 0.4], [0.3138, 0.41]], [10, 10, 10])
    # the flights and landings of the two good cells; the takeoff, the same in both, is left
    # to build_grid (nothing gained by laying one part out ahead), and the bad cell gives none
    assert sorted(key[1] for key in grid_module._PARTS) == [1, 1, 2, 2]
    with pytest.raises(SolverError, match="switch point 0 at s = 0.5 must lie strictly between"):
        build_grid(leap, switch_s=[0.5, 0.4], phase_points=[10, 10, 10])
