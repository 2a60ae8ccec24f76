"""``mcsynth sweep`` from the command line: options that would change nothing, Dask that
cannot run, values a sweep must refuse (issue 10). Each bad invocation: exit status 2,
one line on stderr, no traceback, nothing written."""

from __future__ import annotations

import contextlib
import math
import pathlib
import re

import numpy as np
import pytest
from builders import REPO

from optimizer.cli.main import main
from optimizer.studies.sweep_store import read_cells
from problems import load_problem

ARC_LINE = REPO / "problems" / "arc_line.toml"


def refused(capsys, argv: list[str], out: pathlib.Path, pattern: str, status: int = 2) -> str:
    """Run the CLI; it must fail with ``status``, one line matching ``pattern``, and write nothing."""
    rc = main(["sweep", *argv, "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert rc == status, captured
    assert len(lines) == 1 and lines[0].startswith("mcsynth: error: "), lines
    assert "Traceback" not in captured.err
    assert re.search(pattern, lines[0]), lines[0]
    assert not out.exists(), sorted(out.iterdir())
    return lines[0]


def arc_line_variant(tmp_path: pathlib.Path, old: str, new: str) -> pathlib.Path:
    text = ARC_LINE.read_text()
    assert old in text
    path = tmp_path / "variant.toml"
    path.write_text(text.replace(old, new))
    return path


def test_grid_points_zero_and_options_of_the_other_kind_are_refused(capsys, tmp_path):
    out = tmp_path / "out"
    refused(capsys, ["leap", "--tension", "0:1000:500", "--grid-points", "0"], out, r"--grid-points must be >= 1")
    refused(capsys, ["leap", "--tension", "0:1000:500", "--grid-points", "4"], out, r"--grid-points must be at least")
    refused(capsys, ["swing", "--tension", "400:500:50", "--grid-points", "100"], out,
            r"--grid-points has no effect: problem swing prescribes its motion")
    refused(capsys, ["swing", "--tension", "400:500:50", "--switch-s", "0.3"], out, r"--switch-s has no effect")
    refused(capsys, ["leap", "--tension", "0:10:10", "--samples", "50"], out, r"--samples has no effect")


def test_tension_only_where_a_phase_has_two_contacts(capsys, tmp_path):
    out = tmp_path / "out"
    refused(capsys, ["arc_line", "--tension", "0:10:10"], out,
            r"--tension has no effect: no phase of arc_line has two contacts")
    refused(capsys, ["brachiation", "--tension", "0:10:10"], out, r"--tension has no effect")
    refused(capsys, ["swing"], out, r"--tension is required: a phase of swing has two contacts")


@pytest.mark.slow
def test_a_one_contact_walk_sweeps_without_tension_or_switch_points(capsys, tmp_path):
    """As ``solve --solver qp`` does: switch points from the recursion baseline, no tension."""
    from optimizer.fixed_geometry.programs import BASELINE_SWITCH_WINDOW, max_margin
    from optimizer.solvers import baseline_switch_points

    rc = main(["sweep", "arc_line", "--param", "contacts.foot2.mu=0.5:0.7:0.1", "--workers", "1",
               "--out", str(tmp_path / "s"), "--no-progress"])
    assert rc == 0, capsys.readouterr()
    cells = read_cells(tmp_path / "s")
    assert cells["tension"].tolist() == [0.0, 0.0, 0.0]
    problem = load_problem("arc_line").with_overrides({"contacts.foot2.mu": 0.7})
    switch = baseline_switch_points(problem)
    margin, _, _ = max_margin(problem, 0.0, None, switch, switch_window=BASELINE_SWITCH_WINDOW)
    assert cells["margin_N"][-1] == pytest.approx(margin, abs=1e-9)
    assert cells["feasible"][-1] and margin > 0  # solve arc_line --solver qp: feasible too
    assert capsys.readouterr().out.splitlines()[0].startswith("arc_line: 3 cells")


def test_lp_cells_carry_the_reach_margin(tmp_path):
    """Every contact of arc_line has max_reach 1.10 m: the cells' reach margin is the grid's
    least 1.10 - |CoM - foot|, independent of the cell's tension."""
    rc = main(["sweep", "arc_line", "--workers", "1", "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    (reach,) = read_cells(tmp_path)["reach_margin_m"]
    problem = load_problem("arc_line")
    s = np.linspace(problem.s_start, problem.s_stop, 20001)
    p = problem.path.position(s) if hasattr(problem.path, "position") else problem.path.point(s)
    foot1, foot2 = (np.asarray(problem.contacts[n].position[:2], float) for n in ("foot1", "foot2"))
    switch = 0.5 * (problem.s_start + problem.s_stop)  # either side: both feet are within 0.99 m
    d = np.where(s < switch, np.linalg.norm(p - foot1, axis=1), np.linalg.norm(p - foot2, axis=1))
    assert math.isfinite(reach) and 0.09 < reach < 0.13
    assert reach >= 1.10 - np.max(np.maximum(np.linalg.norm(p - foot1, axis=1), np.linalg.norm(p - foot2, axis=1)))
    assert reach == pytest.approx(1.10 - d.max(), abs=0.03)


def test_an_apex_speed_freed_by_search_is_refused(capsys, tmp_path):
    toml = arc_line_variant(tmp_path, "switch_points = true ", "switch_points = true\napex_speed = [0.2, 1.5]\n#")
    refused(capsys, [str(toml), "--param", "phases[1].apex.speed=0.3:0.5:0.1"], tmp_path / "out",
            r"--param phases\[1\]\.apex\.speed has no effect: \[search\] apex_speed frees every apex speed")


def test_switch_points_fixed_by_the_file_refuse_switch_s(capsys, tmp_path):
    apex = "apex = { x = 0.0, speed = 0.6 }"
    toml = arc_line_variant(tmp_path, apex + "     #", apex + "\ns_end = 0.52\n#")
    toml.write_text(toml.read_text().replace("switch_points = true ", "switch_points = false "))
    refused(capsys, [str(toml), "--switch-s", "0.4"], tmp_path / "out",
            r"--switch-s has no effect: problem arc_line fixes its switch points")
    refused(capsys, ["arc_line", "--switch-s", "0.4,0.5"], tmp_path / "out",
            r"^mcsynth: error: --switch-s needs 1 values \(one per phase switch\), got 2$")


def test_a_malformed_or_unreachable_scheduler_writes_nothing(capsys, tmp_path):
    pytest.importorskip("distributed")
    refused(capsys, ["swing", "--tension", "400:500:50", "--scheduler", "notanaddress"], tmp_path / "a",
            r"--scheduler is not a scheduler address")
    refused(capsys, ["swing", "--tension", "400:500:50", "--scheduler", "tcp://127.0.0.1:9", "--dask-timeout", "1"],
            tmp_path / "b", r"cannot reach the Dask scheduler at tcp://127.0.0.1:9")
    refused(capsys, ["swing", "--tension", "400:500:50", "--scheduler", "tcp://127.0.0.1:9", "--workers", "4"],
            tmp_path / "c", r"--workers has no effect with --scheduler")
    refused(capsys, ["swing", "--tension", "400:500:50", "--dask-timeout", "5"], tmp_path / "d",
            r"--dask-timeout has no effect without --scheduler")


def test_a_dask_cluster_without_workers_times_out_and_keeps_the_store(capsys, tmp_path):
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address=":0") as cluster:
        rc = main(["sweep", "swing", "--tension", "400:500:50", "--scheduler", cluster.scheduler_address,
                   "--dask-timeout", "1.5", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "has had no worker for 2 s" in err[0] or "has had no worker for 1 s" in err[0], err
    assert "rerun to resume" in err[0]
    assert (out / "cells.sqlite").is_file()  # the store stays, for the rerun
    assert not (out / "cells.csv").exists()


@pytest.mark.slow
def test_ctrl_c_stops_the_pool_in_one_line_and_the_rerun_resumes(tmp_path):
    """SIGINT to the whole process group (a terminal's Ctrl-C): the driver ends its workers
    instead of waiting for them, none prints a traceback, what was committed stays."""
    import os
    import signal
    import sqlite3
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    root = REPO
    argv = [sys.executable, "-m", "optimizer.cli", "sweep", "swing", "--tension", "0:1000:0.0001", "--workers", "2",
            "--out", str(out), "--no-progress"]
    # a shell's background job ignores SIGINT, and so would the sweep, inheriting it: restore it
    proc = subprocess.Popen(argv, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    stored = 0
    while time.monotonic() < deadline and not stored and proc.poll() is None:
        time.sleep(0.2)
        if (out / "cells.sqlite").is_file():
            with contextlib.suppress(sqlite3.Error), sqlite3.connect(out / "cells.sqlite") as conn:
                stored = conn.execute("SELECT COALESCE(SUM(n), 0) FROM batches").fetchone()[0]
    assert stored > 0 and proc.poll() is None, "the sweep ended before it could be interrupted"
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    waited = time.monotonic() - sent
    assert proc.returncode == 130 and err.strip().splitlines() == ["mcsynth: interrupted"], err[-3000:]
    assert waited < 10.0, waited  # a hang check, not a timing: it stops in well under a second here
    assert not (out / "cells.parquet").exists()
    with sqlite3.connect(out / "cells.sqlite") as conn:
        assert conn.execute("SELECT COALESCE(SUM(n), 0) FROM batches").fetchone()[0] >= stored
