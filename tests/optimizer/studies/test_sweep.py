"""Tension and parameter sweeps: cells, the store, resuming, pools, Dask, bad specs."""

from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import shutil
import sqlite3

import numpy as np
import pytest
from builders import wedge_dict

from models.errors import ProblemError
from optimizer.cli.sweep import configure_parser, run
from optimizer.fixed_geometry.motion import motion_tension_interval
from optimizer.studies.sweep import DB_FILE, run_sweep, unit_of
from optimizer.studies.sweep_cells import Part, Task, code_version, evaluate_task, group_key, problem_hash
from optimizer.studies.sweep_spec import Axis, SweepSpec, parse_param, parse_range
from problems import load_problem, problem_from_dict

SWING = wedge_dict(
    name="swing_test",
    description="wedged between a board and a rung, swinging (test geometry)",
    phases=[{"name": "swing", "contacts": ["board", "rung"]}],
    motion={"kind": "oscillation", "center_s": 0.29, "amplitude": 0.1, "period": 1.6, "cycles": 2},
)
KILL_MARKER = "MCSYNTH_TEST_KILL_MARKER"
SWING_TOML = """
name = "swing_test"
description = "wedged between a board and a rung, swinging (test geometry)"
[body]
mass = 70.0
[path]
kind = "arc"
center = [0.45, 1.60]
radius = 0.55
angles_deg = [-120.0, -60.0]
[contacts.board]
position = [0.0, 0.45]
normal_angle_deg = 30.0
mu = 0.7
[contacts.rung]
position = [0.85, 0.30]
normal = [0.0, 1.0]
mu = 0.8
[[phases]]
name = "swing"
contacts = ["board", "rung"]
[limits]
tension = [-1500.0, 1500.0]
[motion]
kind = "oscillation"
center_s = 0.29
amplitude = 0.1
period = 1.6
cycles = 2
"""


@pytest.fixture(scope="module")
def swing():
    return problem_from_dict(SWING, pathlib.Path("swing_test.toml"))


def die_once(task):
    """Kill the worker process the first time any worker gets here (a marker file says so)."""
    marker = pathlib.Path(os.environ[KILL_MARKER])
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return evaluate_task(task)
    os.close(fd)
    os._exit(1)


class InterruptAfter:
    """A task function that stops the driver (as Ctrl-C would) after n tasks."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.calls = 0

    def __call__(self, task):
        self.calls += 1
        if self.calls > self.n:
            raise KeyboardInterrupt
        return evaluate_task(task)


def stored(out: pathlib.Path) -> int:
    with sqlite3.connect(out / DB_FILE) as conn:
        return conn.execute("SELECT COALESCE(SUM(n), 0) FROM batches").fetchone()[0]


def assert_same_cells(a, b):
    """Two sweeps' tables are equal, column by column (NaN equal to NaN)."""
    ta, tb = a.cells(), b.cells()
    assert list(ta) == list(tb)
    for name in ta:
        if ta[name].dtype.kind == "f":
            np.testing.assert_array_equal(ta[name], tb[name], err_msg=name)
        else:
            assert ta[name].tolist() == tb[name].tolist(), name


def test_bad_specs_give_one_clear_line(swing, tmp_path):
    with pytest.raises(ProblemError, match=r"^--tension LO 500 is above HI 100$"):
        parse_range("500:100:10", "--tension")
    with pytest.raises(ProblemError, match=r"^--tension STEP must be > 0, got 0$"):
        parse_range("0:100:0", "--tension")
    with pytest.raises(ProblemError, match=r"STEP must be > 0, got -5"):
        parse_param("contacts.board.mu=0.1:0.9:-5")
    with pytest.raises(ProblemError, match="must be LO:HI:STEP"):
        parse_range("0:100", "--tension")
    with pytest.raises(ProblemError, match=r"unknown key contacts\.board\.muu \(did you mean mu\?\)"):
        run_sweep(swing, SweepSpec(Axis("tension", 0, 10, 10), (parse_param("contacts.board.muu=0.1:0.2:0.1"),)),
                  tmp_path / "a", progress=False)
    with pytest.raises(ProblemError, match=r"contacts\.board\.mu must be > 0, got 0"):
        run_sweep(swing, SweepSpec(Axis("tension", 0, 10, 10), (parse_param("contacts.board.mu=0:0.2:0.1"),)),
                  tmp_path / "b", progress=False)
    parser = argparse.ArgumentParser()
    configure_parser(parser)
    toml = tmp_path / "swing.toml"
    toml.write_text(SWING_TOML)
    for argv, pattern in (
        ([str(toml), "--tension", "9:1:1"], "LO 9 is above HI 1"),
        ([str(toml), "--tension", "1:9:0"], "STEP must be > 0"),
        ([str(toml), "--tension", "1:9:1", "--param", "body.weight=1:2:1"], "unknown key body.weight"),
    ):
        with pytest.raises(ProblemError, match=pattern) as err:
            run(parser.parse_args([*argv, "--out", str(tmp_path / "c"), "--workers", "1", "--no-progress"]))
        assert "\n" not in str(err.value)


def test_cells_match_the_closed_form_intervals(swing, tmp_path):
    res = run_sweep(swing, SweepSpec(Axis("tension", 0.0, 800.0, 5.0), samples=201), tmp_path, progress=False)
    assert res.total == res.computed == 161 and res.reused == 0
    ti = motion_tension_interval(swing, 201)
    lo, hi = max(ti["lo"]), min(ti["hi"])
    cells = res.cells()
    np.testing.assert_array_equal(cells["tension"], np.arange(161) * 5.0)
    np.testing.assert_array_equal(cells["feasible"], (lo - 1e-6 <= cells["tension"]) & (cells["tension"] <= hi + 1e-6))
    np.testing.assert_array_equal(cells["margin_N"] >= -1e-3, cells["feasible"])
    for binding in cells["binding"]:
        contact_row, at = binding.split("@")
        assert contact_row.split(":")[0] in ("board", "rung", "tension") and float(at) >= 0
    feasible = cells["tension"][cells["feasible"]]
    assert 280 < feasible.min() < feasible.max() < 450
    assert res.feasible_range == (feasible.min(), feasible.max()) and res.contiguous
    with (tmp_path / "cells.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["tension", "feasible", "margin_N", "binding", "status", "key", "reach_margin_m"]
    assert len(rows) == 161 and {r["feasible"] for r in rows} == {"true", "false"}
    doc = json.loads((tmp_path / "cells.json").read_text())
    assert doc["cells"][0]["key"] == rows[0]["key"]
    for name in ("heatmap.png", "tension_band.png", "tension_interval.json"):
        assert (tmp_path / name).stat().st_size > 1000


@pytest.mark.slow
def test_rerun_after_an_interrupted_driver_computes_only_missing_cells(swing, tmp_path):
    spec = SweepSpec(Axis("tension", 0.0, 790.0, 10.0), (Axis("contacts.rung.mu", 0.6, 1.0, 0.1),), samples=101)
    stop = InterruptAfter(2)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(swing, spec, tmp_path, progress=False, evaluate=stop, chunk=40)
    assert stored(tmp_path) == 80
    again = run_sweep(swing, spec, tmp_path, progress=False)
    assert again.total == 400 and again.reused == 80 and again.computed == 320
    third = run_sweep(swing, spec, tmp_path, progress=False)
    assert third.computed == 0 and third.reused == 400
    fresh = run_sweep(swing, spec, tmp_path / "fresh", progress=False)
    assert_same_cells(fresh, again)
    assert (tmp_path / "heatmap.png").is_file()


def test_a_killed_pool_worker_loses_no_cell(swing, tmp_path, monkeypatch):
    spec = SweepSpec(Axis("tension", 0.0, 790.0, 10.0), (Axis("contacts.board.mu", 0.5, 1.0, 0.1),), samples=101)
    serial = run_sweep(swing, spec, tmp_path / "serial", progress=False, plots=False)
    monkeypatch.setenv(KILL_MARKER, str(tmp_path / "killed"))
    pooled = run_sweep(swing, spec, tmp_path / "pool", workers=2, progress=False, evaluate=die_once, chunk=20,
                       plots=False)
    assert (tmp_path / "killed").exists()
    assert pooled.total == pooled.computed == 480
    assert_same_cells(pooled, serial)


@pytest.mark.slow
def test_dask_cluster_gives_the_local_cells_and_survives_a_killed_worker(swing, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    spec = SweepSpec(Axis("tension", 0.0, 790.0, 10.0), (Axis("contacts.board.mu", 0.5, 1.0, 0.1),), samples=101)
    local = run_sweep(swing, spec, tmp_path / "local", workers=2, progress=False, plots=False, chunk=20)
    monkeypatch.setenv(KILL_MARKER, str(tmp_path / "killed"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        plain = run_sweep(swing, spec, tmp_path / "dask", scheduler=client, progress=False, plots=False, chunk=20)
        killed = run_sweep(swing, spec, tmp_path / "dask_killed", scheduler=cluster.scheduler_address,
                           progress=False, plots=False, chunk=20, evaluate=die_once)
    assert (tmp_path / "killed").exists()
    assert_same_cells(plain, local)
    assert_same_cells(killed, local)
    assert killed.computed == 480


def test_code_version_follows_every_module_and_not_where_it_lies(tmp_path):
    # a cell's switch points come from the recursion baseline: an edit there must change the key
    here = pathlib.Path(__file__).resolve().parents[3]
    for package in ("models", "problems", "optimizer"):
        shutil.copytree(here / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    assert code_version(tmp_path) == code_version(here)
    rules = tmp_path / "optimizer" / "recursion" / "rules.py"
    rules.write_text(rules.read_text() + "\n# an edit\n")
    edited = code_version(tmp_path)
    assert edited != code_version(here)
    (tmp_path / "optimizer" / "recursion" / "rules.py").rename(tmp_path / "optimizer" / "recursion" / "moved.py")
    assert code_version(tmp_path) == edited


def test_keys_follow_problem_parameters_and_code(swing):
    base = {"problem": problem_hash(swing), "code": code_version()}
    k = group_key(base, {"contacts.board.mu": 0.5})
    assert k == group_key(dict(base), {"contacts.board.mu": 0.5})
    assert k != group_key(base, {"contacts.board.mu": 0.6})
    assert k != group_key({**base, "samples": 101}, {"contacts.board.mu": 0.5})
    assert k != group_key({**base, "code": "other"}, {"contacts.board.mu": 0.5})
    other = swing.with_overrides({"body.mass": 71.0})
    assert problem_hash(other) != problem_hash(swing)
    assert problem_hash(problem_from_dict(SWING)) == problem_hash(swing)  # content, not location


def test_a_contact_coordinate_and_units_on_the_map(swing, tmp_path):
    spec = SweepSpec(Axis("tension", 200.0, 500.0, 20.0), (Axis("contacts.rung.position[0]", 0.80, 0.90, 0.05),
                                                           Axis("body.mass", 60.0, 80.0, 10.0)), samples=101)
    res = run_sweep(swing, spec, tmp_path, progress=False)
    assert res.total == 16 * 3 * 3
    cells = res.cells()
    assert set(cells["contacts.rung.position[0]"].tolist()) == {0.8, 0.85, 0.9}
    moved = swing.with_overrides({"contacts.rung.position": [0.9, 0.30]})
    ref = run_sweep(moved.with_overrides({"body.mass": 70.0}), SweepSpec(Axis("tension", 200.0, 500.0, 20.0),
                    samples=101), tmp_path / "ref", progress=False, plots=False)
    mine = (cells["contacts.rung.position[0]"] == 0.9) & (cells["body.mass"] == 70.0)
    assert cells["margin_N"][mine] == pytest.approx(ref.cells()["margin_N"])
    assert (tmp_path / "heatmap.png").is_file() and (tmp_path / "heatmap_body.mass.png").is_file()
    assert unit_of("contacts.board.mu") == "-" and unit_of("contacts.rung.position[0]") == "m"
    assert unit_of("body.mass") == "kg" and unit_of("phases[1].apex.speed") == "m/s"


def test_a_scaled_profile_is_the_constant_sweep_rescaled(swing, tmp_path):
    flat = run_sweep(swing, SweepSpec(Axis("tension", 300.0, 400.0, 25.0), samples=101), tmp_path / "a",
                     progress=False, plots=False)
    profile = ((0.0, 3.2), (200.0, 200.0))  # a constant 200 N profile, scaled by 1.5 ... 2.0
    scaled = run_sweep(swing, SweepSpec(Axis("tension", 1.5, 2.0, 0.125), profile=profile, samples=101),
                       tmp_path / "b", progress=False, plots=False)
    assert scaled.cells()["margin_N"] == pytest.approx(flat.cells()["margin_N"])


def test_free_motion_cells_use_the_lp():
    leap = load_problem("leap")
    spec = SweepSpec(Axis("tension", 0.0, 1000.0, 500.0), grid_points=600, switch_s=(0.34, 0.42))
    (cells,) = evaluate_task(Task(leap.raw, str(leap.source), (Part("k", {}, spec.tension.values),), None, 101, 600,
                                  (0.34, 0.42)))
    assert cells.feasible.tolist() == [False, True, False]
    assert cells.margin[1] > 0 > cells.margin[0]
    assert "@s=" in cells.binding_text()[0]
    with pytest.raises(ProblemError, match=r"^--switch-s needs 2 values \(one per phase switch\), got 1$"):
        run_sweep(leap, SweepSpec(Axis("tension", 0.0, 10.0, 10.0), switch_s=(0.3,)), "unused", progress=False)
    assert not pathlib.Path("unused").exists()


def test_shipped_swing_and_two_hand_brachiation():
    """The thesis's trial values: 400-500 N in the swing; -100, -250, -400 N with two hands (App. C)."""
    swing = load_problem("swing")
    two = load_problem("brachiation_two_hand")
    from optimizer.fixed_geometry.motion import lower_envelope, motion_lines

    lines = motion_lines(swing)
    margin, _ = lower_envelope(lines.intercept, lines.slope, np.arange(0.0, 1001.0, 1.0))
    ok = np.flatnonzero(margin >= 0)
    assert ok.size and 380 <= ok.min() <= ok.max() <= 600
    lines = motion_lines(two)
    margin, line = lower_envelope(lines.intercept, lines.slope, [-100.0, -250.0, -400.0])
    assert margin[0] < 0 < margin[1] and margin[2] > 0
    assert lines.names[line[0]].endswith("tangential_lo")


def test_a_pool_that_breaks_while_tasks_are_handed_out_loses_no_cell(swing, tmp_path, monkeypatch):
    """A worker can die between two hand-outs: the next submit raises at once. The tasks go
    to a new pool like those of a worker that died holding them."""
    import concurrent.futures as cf

    import optimizer.runtime.executor as sweep_module

    real_pool = sweep_module._pool
    calls = []

    class BreaksOnSecondSubmit:
        def __init__(self, pool):
            self.pool, self.submits = pool, 0

        def submit(self, *args):
            self.submits += 1
            if self.submits == 2:
                raise cf.process.BrokenProcessPool("a worker died between two hand-outs")
            return self.pool.submit(*args)

        def shutdown(self, *args, **kwargs):
            self.pool.shutdown(*args, **kwargs)

    def pool(workers):
        calls.append(workers)
        made = real_pool(workers)
        return BreaksOnSecondSubmit(made) if len(calls) == 1 else made

    monkeypatch.setattr(sweep_module, "_pool", pool)
    spec = SweepSpec(Axis("tension", 0.0, 790.0, 10.0), (Axis("contacts.board.mu", 0.5, 1.0, 0.1),), samples=101)
    serial = run_sweep(swing, spec, tmp_path / "serial", progress=False, plots=False)
    pooled = run_sweep(swing, spec, tmp_path / "pool", workers=2, progress=False, chunk=20, plots=False)
    assert len(calls) == 2  # one restart
    assert pooled.total == pooled.computed == 480
    assert_same_cells(pooled, serial)


# ---------------------------------------------------------------------------
# scale: streaming store, tables, figures (issue 15) and the figure details of issue 12


def test_axis_values_are_the_typed_decimals_in_windows():
    axis = Axis("tension", 0.0, 1.0, 0.1)
    assert axis.values.tolist() == [float(f"{0.1 * i:.1f}") for i in range(11)]
    big = Axis("tension", -1500.0, 1500.0, 0.003)
    assert big.size == 1_000_001
    pieces = np.concatenate([w for _, w in big.windows(65536)])
    np.testing.assert_array_equal(pieces, big.values)
    assert big.window(500_000, 500_001)[0] == 0.0 and big.values[-1] == 1500.0
    odd = Axis("tension", 0.0, 1.0, 1 / 3)  # not a short decimal: 12 digits of the largest value
    assert odd.values.tolist() == [0.0, 0.33333333333, 0.66666666667, 1.0]


def test_tables_in_every_format_read_back_the_same(swing, tmp_path):
    from optimizer.studies.sweep import formats_for
    from optimizer.studies.sweep_store import read_cells, read_manifest

    assert formats_for(100) == ["csv", "json"] and formats_for(50_000) == ["csv"]
    assert formats_for(10**6) == ["parquet"] and formats_for(10**6, ["json", "csv"]) == ["json", "csv"]
    with pytest.raises(ProblemError, match=r"^--format must be auto or any of parquet, csv, json, got 'xls'$"):
        formats_for(10, ["xls"])
    spec = SweepSpec(Axis("tension", 0.0, 790.0, 10.0), (Axis("contacts.board.mu", 0.5, 1.0, 0.1),), samples=101)
    res = run_sweep(swing, spec, tmp_path, progress=False, plots=False, formats=["parquet", "csv", "json"])
    tables = {}
    for name in ("cells.parquet", "cells.csv", "cells.json"):
        folder = tmp_path / name.split(".")[1]
        folder.mkdir()
        os.link(tmp_path / name, folder / name)
        tables[name] = read_cells(folder)
    ref = tables["cells.parquet"]
    assert list(ref) == ["contacts.board.mu", "tension", "feasible", "margin_N", "binding", "status", "key",
                         "reach_margin_m"]
    assert ref["tension"].size == 480 and ref["feasible"].dtype == bool
    for other in ("cells.csv", "cells.json"):
        for name, col in ref.items():
            if col.dtype.kind == "f":
                if other == "cells.json":  # JSON has no inf: null, read back as NaN
                    col = np.where(np.isfinite(col), col, np.nan)
                np.testing.assert_array_equal(col, tables[other][name], err_msg=f"{other} {name}")
            else:
                assert col.tolist() == tables[other][name].tolist(), (other, name)
    # (key, tension) is a cell: one key per parameter value
    assert len(set(ref["key"].tolist())) == 6
    manifest = read_manifest(tmp_path)
    assert manifest["cells"] == 480 == res.total and manifest["feasible"] == int(ref["feasible"].sum())
    assert manifest["tables"] == ["cells.parquet", "cells.csv", "cells.json"]
    assert manifest["units"]["contacts.board.mu"] == "-" and manifest["units"]["margin_N"] == "N"


def test_boundary_points_lie_on_the_exact_boundary():
    """Margins linear in (t, p): the interpolated crossings are exact, along both axes."""
    from optimizer.figures.sweep import MarginLine, MarginMap

    tv = np.linspace(0.0, 10.0, 101)
    pv = np.linspace(0.0, 1.0, 11)
    fmap = MarginMap(pv, tv, (0.1, 0.1), 1e-9)
    for r, p in enumerate(pv):
        fmap.add_row(r, 3.7 + 4.0 * p - tv)  # feasible where t <= 3.7 + 4 p
    xs, ys = fmap.points.arrays()
    assert xs.size >= 11
    np.testing.assert_allclose(xs, 3.7 + 4.0 * ys, atol=1e-12)
    line = MarginLine(0.0, 10.0, 100_001, 1e-4, 1e-9)
    t_all = np.linspace(0.0, 10.0, 100_001)
    for i in range(0, t_all.size, 30_000):  # windows: a crossing may fall between two of them
        t = t_all[i : i + 30_000]
        line.add(t, np.minimum(t - 2.00005, 7.123456 - t))
    xs, _ = line.crossings.arrays()
    np.testing.assert_allclose(xs, [2.00005, 7.123456], atol=1e-9)
    assert line.first is False and not line.full


def _data_pixels(path: pathlib.Path) -> int:
    """Pixels of a saturated colour (the map's cells, the curve's markers), not white or grey."""
    import matplotlib.image as mpimg

    rgb = mpimg.imread(path)[..., :3]
    return int(np.count_nonzero(rgb.max(axis=2) - rgb.min(axis=2) > 0.25))


def test_a_single_tension_value_draws_a_map_and_a_point(swing, tmp_path):
    one = run_sweep(swing, SweepSpec(Axis("tension", 350.0, 350.0, 1.0), (Axis("contacts.board.mu", 0.2, 1.0, 0.2),),
                                     samples=101), tmp_path / "map", progress=False)
    assert one.total == 5 and 0 < one.feasible < 5, one.cells()["margin_N"]
    assert _data_pixels(tmp_path / "map" / "heatmap.png") > 20_000  # the map's one column, coloured
    point = run_sweep(swing, SweepSpec(Axis("tension", 450.0, 450.0, 1.0), samples=101), tmp_path / "point",
                      progress=False)
    assert point.total == 1


def test_a_rerun_writes_the_folder_whole(swing, tmp_path):
    one_d = run_sweep(swing, SweepSpec(Axis("tension", 300.0, 500.0, 50.0), samples=101), tmp_path, progress=False)
    assert {p.name for p in one_d.files} >= {"tension_band.png", "tension_interval.json", "cells.csv", "cells.json"}
    (tmp_path / "notes.txt").write_text("mine")
    spec = SweepSpec(Axis("tension", 300.0, 500.0, 50.0), (Axis("contacts.board.mu", 0.6, 0.7, 0.1),), samples=101)
    two_d = run_sweep(swing, spec, tmp_path, progress=False, formats=["parquet"])
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"cells.sqlite", "cells.parquet", "heatmap.png", "report.html", "sweep.json", "notes.txt",
                     ".mcsynth-result"} | {n for n in names if n.startswith("cells.sqlite-")}
    assert {p.name for p in two_d.files} == {"cells.parquet", "heatmap.png", "report.html", "sweep.json"}


def test_the_progress_bar_counts_whole_cells(swing, tmp_path, capsys):
    run_sweep(swing, SweepSpec(Axis("tension", 0.0, 300.0, 10.0), samples=101), tmp_path, plots=False)
    err = capsys.readouterr().err
    assert "31/31" in err and "31.0" not in err


@pytest.mark.slow
def test_a_million_cells_resume_after_an_interrupted_driver(swing, tmp_path):
    """10^6 cells: stop after 3 tasks, resume, and get what a fresh sweep gets (issue 15)."""
    spec = SweepSpec(Axis("tension", 0.0, 999.999, 0.001), samples=101)
    assert spec.tension.size == 1_000_000
    with pytest.raises(KeyboardInterrupt):
        run_sweep(swing, spec, tmp_path / "a", progress=False, evaluate=InterruptAfter(3), chunk=65536,
                  plots=False, formats=["parquet"])
    assert stored(tmp_path / "a") == 3 * 65536
    again = run_sweep(swing, spec, tmp_path / "a", progress=False, plots=False, formats=["parquet"])
    assert again.reused == 3 * 65536 and again.computed == 10**6 - 3 * 65536
    fresh = run_sweep(swing, spec, tmp_path / "b", workers=2, progress=False, plots=False, formats=["parquet"])
    assert_same_cells(again, fresh)
    assert again.feasible == fresh.feasible > 0


@pytest.mark.slow
def test_a_million_cells_survive_a_killed_pool_worker(swing, tmp_path, monkeypatch):
    spec = SweepSpec(Axis("tension", 0.0, 999.75, 0.25), (Axis("contacts.board.mu", 0.5, 0.749, 0.001),), samples=101)
    assert spec.tension.size * spec.params[0].size == 4000 * 250
    monkeypatch.setenv(KILL_MARKER, str(tmp_path / "killed"))
    pooled = run_sweep(swing, spec, tmp_path / "pool", workers=2, progress=False, evaluate=die_once, plots=False,
                       formats=["parquet"])
    assert (tmp_path / "killed").exists()
    assert pooled.total == pooled.computed == 1_000_000 == stored(tmp_path / "pool")
    serial = run_sweep(swing, spec, tmp_path / "serial", progress=False, plots=False, formats=["parquet"])
    assert_same_cells(pooled, serial)


def test_the_sweep_page_reads_only_the_cells_it_draws(swing, tmp_path):
    """Above the page's cell limit the sweep hands it every stride-th value of each axis,
    filtered while the table is read: the page's data are those of the whole table, thinned."""
    import re as regex

    from optimizer.figures.page import MAX_SWEEP_CELLS, sweep_data, sweep_stride
    from optimizer.studies.sweep_store import read_cells

    spec = SweepSpec(Axis("tension", 0.0, 1000.0, 0.5), (Axis("contacts.board.mu", 0.5, 0.9, 0.02),), samples=101)
    res = run_sweep(swing, spec, tmp_path, progress=False, formats=["parquet"])
    assert res.total == 2001 * 21 > MAX_SWEEP_CELLS
    stride = sweep_stride(21, 2001)
    assert stride == 2
    page = (tmp_path / "report.html").read_text()
    data = json.loads(regex.search(r'<script type="application/json" id="sweep-data">(.*?)</script>', page,
                                   regex.S).group(1).replace("<\\/", "</"))
    names = ["contacts.board.mu", "tension", "feasible", "margin_N", "binding", "status"]
    whole = sweep_data(read_cells(tmp_path, columns=names), ["contacts.board.mu"],
                       {"tension": "N", "contacts.board.mu": "-"})
    assert data == whole
    assert data["cells"] == res.total and data["stride"] == 2 and len(data["tension"]) == 1001
    assert f"{res.total} cells, {res.feasible} feasible" in page
