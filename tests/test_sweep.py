"""Tension and parameter sweeps: cells, the store, resuming, pools, Dask, bad specs."""

from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import sqlite3

import numpy as np
import pytest
from builders import wedge_dict

from models.errors import ProblemError
from optimizer.sweep import (
    DB_FILE,
    Axis,
    SweepSpec,
    cell_key,
    code_version,
    configure_parser,
    evaluate_task,
    parse_param,
    parse_range,
    problem_hash,
    run,
    run_sweep,
    unit_of,
)
from optimizer.tension import motion_tension_interval
from problems.loader import load_problem
from problems.schema import problem_from_dict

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
        return conn.execute("SELECT COUNT(*) FROM cells").fetchone()[0]


def strip(cells):
    return [{k: v for k, v in c.items()} for c in cells]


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
    for c in res.cells:
        expected = lo - 1e-6 <= c["tension"] <= hi + 1e-6
        assert c["feasible"] == expected, c
        assert (c["margin_N"] >= -1e-3) == c["feasible"]
        contact_row, at = c["binding"].split("@")
        assert contact_row.split(":")[0] in ("board", "rung", "tension") and float(at) >= 0
    feasible = [c["tension"] for c in res.cells if c["feasible"]]
    assert 280 < min(feasible) < max(feasible) < 450
    with (tmp_path / "cells.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["tension", "feasible", "margin_N", "binding", "status", "key", "reach_margin_m"]
    assert len(rows) == 161 and {r["feasible"] for r in rows} == {"true", "false"}
    doc = json.loads((tmp_path / "cells.json").read_text())
    assert doc["cells"][0]["key"] == rows[0]["key"]
    for name in ("heatmap.png", "tension_band.png", "tension_interval.json"):
        assert (tmp_path / name).stat().st_size > 1000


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
    assert strip(fresh.cells) == strip(again.cells)
    assert (tmp_path / "heatmap.png").is_file()


def test_a_killed_pool_worker_loses_no_cell(swing, tmp_path, monkeypatch):
    spec = SweepSpec(Axis("tension", 0.0, 790.0, 10.0), (Axis("contacts.board.mu", 0.5, 1.0, 0.1),), samples=101)
    serial = run_sweep(swing, spec, tmp_path / "serial", progress=False, plots=False)
    monkeypatch.setenv(KILL_MARKER, str(tmp_path / "killed"))
    pooled = run_sweep(swing, spec, tmp_path / "pool", workers=2, progress=False, evaluate=die_once, chunk=20,
                       plots=False)
    assert (tmp_path / "killed").exists()
    assert pooled.total == pooled.computed == 480
    assert strip(pooled.cells) == strip(serial.cells)


def test_dask_cluster_gives_the_local_cells_and_survives_a_killed_worker(swing, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    spec = SweepSpec(Axis("tension", 0.0, 790.0, 10.0), (Axis("contacts.board.mu", 0.5, 1.0, 0.1),), samples=101)
    local = run_sweep(swing, spec, tmp_path / "local", workers=2, progress=False, plots=False, chunk=20)
    monkeypatch.setenv(KILL_MARKER, str(tmp_path / "killed"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        plain = run_sweep(swing, spec, tmp_path / "dask", scheduler=client, progress=False, plots=False, chunk=20)
        killed = run_sweep(swing, spec, tmp_path / "dask_killed", scheduler=cluster.scheduler_address,
                           progress=False, plots=False, chunk=20, evaluate=die_once)
    assert (tmp_path / "killed").exists()
    assert strip(plain.cells) == strip(local.cells)
    assert strip(killed.cells) == strip(local.cells) and killed.computed == 480


def test_keys_follow_problem_parameters_and_code(swing):
    base = {"problem": problem_hash(swing), "code": code_version()}
    k = cell_key(base, {"contacts.board.mu": 0.5}, 400.0)
    assert k == cell_key(dict(base), {"contacts.board.mu": 0.5}, 400.0)
    assert k != cell_key(base, {"contacts.board.mu": 0.6}, 400.0)
    assert k != cell_key(base, {"contacts.board.mu": 0.5}, 410.0)
    assert k != cell_key({**base, "code": "other"}, {"contacts.board.mu": 0.5}, 400.0)
    other = swing.with_overrides({"body.mass": 71.0})
    assert problem_hash(other) != problem_hash(swing)
    assert problem_hash(problem_from_dict(SWING)) == problem_hash(swing)  # content, not location


def test_a_contact_coordinate_and_units_on_the_map(swing, tmp_path):
    spec = SweepSpec(Axis("tension", 200.0, 500.0, 20.0), (Axis("contacts.rung.position[0]", 0.80, 0.90, 0.05),
                                                           Axis("body.mass", 60.0, 80.0, 10.0)), samples=101)
    res = run_sweep(swing, spec, tmp_path, progress=False)
    assert res.total == 16 * 3 * 3
    assert {round(c["contacts.rung.position[0]"], 6) for c in res.cells} == {0.8, 0.85, 0.9}
    moved = swing.with_overrides({"contacts.rung.position": [0.9, 0.30]})
    ref = run_sweep(moved.with_overrides({"body.mass": 70.0}), SweepSpec(Axis("tension", 200.0, 500.0, 20.0),
                    samples=101), tmp_path / "ref", progress=False, plots=False)
    mine = [c for c in res.cells if c["contacts.rung.position[0]"] == 0.9 and c["body.mass"] == 70.0]
    assert [c["margin_N"] for c in mine] == pytest.approx([c["margin_N"] for c in ref.cells])
    assert (tmp_path / "heatmap.png").is_file() and (tmp_path / "heatmap_body.mass.png").is_file()
    assert unit_of("contacts.board.mu") == "-" and unit_of("contacts.rung.position[0]") == "m"
    assert unit_of("body.mass") == "kg" and unit_of("phases[1].apex.speed") == "m/s"


def test_a_scaled_profile_is_the_constant_sweep_rescaled(swing, tmp_path):
    flat = run_sweep(swing, SweepSpec(Axis("tension", 300.0, 400.0, 25.0), samples=101), tmp_path / "a",
                     progress=False, plots=False)
    profile = ((0.0, 3.2), (200.0, 200.0))  # a constant 200 N profile, scaled by 1.5 ... 2.0
    scaled = run_sweep(swing, SweepSpec(Axis("tension", 1.5, 2.0, 0.125), profile=profile, samples=101),
                       tmp_path / "b", progress=False, plots=False)
    assert [c["margin_N"] for c in scaled.cells] == pytest.approx([c["margin_N"] for c in flat.cells])


def test_free_motion_cells_use_the_lp():
    leap = load_problem("leap")
    spec = SweepSpec(Axis("tension", 0.0, 1000.0, 500.0), grid_points=600, switch_s=(0.34, 0.42))
    from optimizer.sweep import Task, _plan

    combos, _ = _plan(leap, spec)
    params, tensions, keys = combos[0]
    cells = evaluate_task(Task(leap.raw, str(leap.source), params, tuple(tensions), tuple(keys), None, 101, 600,
                               (0.34, 0.42)))
    assert [c["feasible"] for c in cells] == [False, True, False]
    assert cells[1]["margin_N"] > 0 > cells[0]["margin_N"]
    assert "@s=" in cells[0]["binding"]
    with pytest.raises(ProblemError, match="needs fixed switch points"):
        run_sweep(leap, SweepSpec(Axis("tension", 0.0, 10.0, 10.0)), "unused", progress=False)


def test_shipped_swing_and_two_hand_brachiation():
    """The thesis's trial values: 400-500 N in the swing; -100, -250, -400 N with two hands (App. C)."""
    swing = load_problem("swing")
    two = load_problem("brachiation_two_hand")
    from optimizer.tension import lower_envelope, motion_lines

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

    import optimizer.sweep as sweep_module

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
    assert strip(pooled.cells) == strip(serial.cells)
