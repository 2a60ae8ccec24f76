"""The report page (optimizer/figures/page.py): self-contained, its data the solution's, its size kept."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from models.contacts import Contact
from optimizer.figures.page import MAX_SAMPLES, MAX_SWEEP_CELLS, check_table, run_data, sweep_data, write_page
from optimizer.recursion.plan import plan
from problems import load_problem


@pytest.fixture(scope="module")
def stairs():
    return plan(load_problem("stairs")).solution  # thousands of samples at 1 ms


def _payload(text: str) -> dict:
    found = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', text, re.S)
    return json.loads(found.group(1).replace("<\\/", "</"))


def test_the_page_needs_nothing_from_outside(tmp_path, stairs):
    text = write_page(tmp_path / "report.html", stairs, files=["animation.gif"]).read_text()
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", text)  # everything inline
    assert not re.search(r"url\((?!#)", text)  # no stylesheet fetch
    assert '<a href="animation.gif">' in text  # files of the folder linked relatively
    assert len(text.encode()) < 5e6


def test_a_long_plan_is_thinned_but_keeps_each_phase_whole(stairs):
    data = run_data(stairs, "recursion")
    n = len(stairs.samples.t)
    assert n > MAX_SAMPLES
    assert MAX_SAMPLES <= len(data["t"]) <= MAX_SAMPLES + 2 * len(stairs.phases)
    # each phase's first and last sample is on the page
    t, phase = np.asarray(stairs.samples.t), stairs.samples.phase
    shown = set(data["t"])
    for k in range(len(stairs.phases)):
        idx = np.nonzero(phase == k)[0]
        assert float(f"{t[idx[0]]:.6g}") in shown and float(f"{t[idx[-1]]:.6g}") in shown


def test_the_page_shows_the_solutions_own_numbers(tmp_path):
    problem = load_problem("leap")
    solution = plan(problem).solution
    report = solution.check()
    data = _payload(write_page(tmp_path / "report.html", solution, check_table(report),
                               tension_limits=problem.limits.tension).read_text())
    run = data["runs"][0]
    smp = solution.samples
    assert len(run["t"]) == len(smp.t)
    assert np.allclose(run["x"], smp.x, rtol=1e-5, atol=1e-9)
    for name, c in run["contacts"].items():
        contact = Contact.from_dict(name, solution.contacts[name])
        f = np.asarray(smp.forces[name])
        active = np.linalg.norm(f, axis=1) > 0
        margins = contact.margins(f).min(axis=1)
        shown = np.array([np.nan if v is None else v for v in c["margin"]], float)
        assert np.array_equal(np.isfinite(shown), active)
        assert shown[active] == pytest.approx(margins[active], rel=1e-5, abs=1e-6)
        fn = np.array([np.nan if v is None else v for v in c["fn"]], float)
        assert fn[active] == pytest.approx(f[active] @ contact.normal, rel=1e-5, abs=1e-6)
    assert run["tension_limits"] == list(problem.limits.tension)
    text = (tmp_path / "report.html").read_text()
    assert "physics check: <span class=\"ok\">passed</span>" in text
    for name in report.residuals:
        assert f"<td>{name}</td>" in text


def test_the_sweep_page_maps_the_exported_cells_best_over_further_fields():
    rng = np.random.default_rng(3)
    tension = np.repeat(np.arange(5) * 10.0, 6)  # 5 tensions x 3 mu x 2 masses
    mu = np.tile(np.repeat([0.4, 0.6, 0.8], 2), 5)
    mass = np.tile([60.0, 80.0], 15)
    margin = rng.normal(0, 20, 30)
    cells = {"tension": tension, "contacts.board.mu": mu, "body.mass": mass, "margin_N": margin,
             "feasible": margin > 0, "binding": np.array([f"board:friction+@{k}" for k in range(30)], object),
             "status": np.array(["optimal"] * 30, object)}
    data = sweep_data(cells, ["contacts.board.mu", "body.mass"], {"tension": "N", "contacts.board.mu": "-"})
    assert data["tension"] == [0, 10, 20, 30, 40] and data["values"] == [0.4, 0.6, 0.8]
    assert data["others"] == ["body.mass"]
    for r, m in enumerate([0.4, 0.6, 0.8]):
        for c, t in enumerate(data["tension"]):
            here = (mu == m) & (tension == t)
            best = int(np.flatnonzero(here)[np.argmax(margin[here])])
            assert data["margin"][r][c] == pytest.approx(margin[best], rel=1e-5)
            assert data["labels"][data["binding"][r][c]] == f"board:friction+@{best}"
            assert data["feasible"][r][c] == int(margin[best] > 0)


def test_a_large_sweep_is_drawn_on_a_thinned_grid():
    tension, mu = np.meshgrid(np.arange(400.0), np.arange(300.0) / 100, indexing="ij")
    n = tension.size
    cells = {"tension": tension.ravel(), "contacts.board.mu": mu.ravel(), "margin_N": np.ones(n),
             "feasible": np.ones(n, bool), "binding": np.full(n, "b", object), "status": np.full(n, "ok", object)}
    data = sweep_data(cells, ["contacts.board.mu"], {})
    assert data["stride"] == 2 and len(data["tension"]) * len(data["values"]) <= MAX_SWEEP_CELLS
    assert data["tension"][:3] == [0, 2, 4] and data["cells"] == n
