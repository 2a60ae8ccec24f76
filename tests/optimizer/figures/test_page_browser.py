"""The report page in a real browser: headless Chromium (Debian's) driven by Playwright.

The page must load from file:// with no console error, move the motion and every cursor to
the time the slider is set to, show a sample's own numbers on hover, play, and draw a
picture that is not blank. Where no Chromium is found the tests skip with the reason;
under CI (env CI set) they fail instead, since .ci/run installs it.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest

from models.contacts import Contact
from optimizer.figures.animation import signed_speed
from optimizer.figures.page import check_table, write_comparison_page, write_page
from optimizer.recursion.plan import plan
from optimizer.studies.compare import markdown, summary_row
from problems import load_problem

LAUNCH_FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _chromium() -> str | None:
    for candidate in (os.environ.get("MCSYNTH_CHROMIUM"), shutil.which("chromium"), "/usr/bin/chromium",
                      shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


def _unavailable(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"the browser test must run in CI: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("Playwright for Python is not installed (pip install -e '.[test]')")
    executable = _chromium()
    if executable is None:
        _unavailable("no Chromium found (apt-get install chromium, or set MCSYNTH_CHROMIUM)")
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=executable, headless=True, args=LAUNCH_FLAGS,
            viewport={"width": 1100, "height": 900})
        yield context
        context.close()


@pytest.fixture(scope="module")
def leap(tmp_path_factory):
    problem = load_problem("leap")
    solution = plan(problem).solution
    folder = tmp_path_factory.mktemp("leap")
    write_page(folder / "report.html", solution, check_table(solution.check()), tension_limits=problem.limits.tension)
    return solution, folder / "report.html"


def _open(browser, path: Path):
    page = browser.new_page()
    problems: list[str] = []
    page.on("console", lambda m: problems.append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("request", lambda r: problems.append(f"request: {r.url}") if not r.url.startswith(("file:", "data:"))
            else None)
    page.goto(path.as_uri())
    page.wait_for_function("window.mcsynthReport !== undefined")
    return page, problems


def _open_plain(browser, path: Path):
    """A page without the report's clock (the sweep's map)."""
    page = browser.new_page()
    problems: list[str] = []
    page.on("console", lambda m: problems.append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.goto(path.as_uri())
    page.wait_for_selector("#map image")
    return page, problems


class Mapping:
    """Data to pixels of one of the page's charts, read from the chart's own attributes."""

    def __init__(self, page, selector: str) -> None:
        d = page.eval_on_selector(selector, "e => Object.assign({}, e.dataset)")
        self.x0, self.x1, self.y0, self.y1 = (float(d[k]) for k in ("x0", "x1", "y0", "y1"))
        self.left, self.right, self.top, self.bottom = (float(d[k]) for k in ("left", "right", "top", "bottom"))
        page.locator(selector).scroll_into_view_if_needed()
        box = page.locator(selector).bounding_box()  # in the viewport, where the pointer moves
        self.page_x, self.page_y = box["x"], box["y"]

    def px(self, x: float, y: float) -> tuple[float, float]:
        """Pixel in the chart's own coordinates."""
        return (self.left + (x - self.x0) / (self.x1 - self.x0) * (self.right - self.left),
                self.bottom - (y - self.y0) / (self.y1 - self.y0) * (self.bottom - self.top))

    def on_page(self, x: float, y: float) -> tuple[float, float]:
        u, v = self.px(x, y)
        return self.page_x + u, self.page_y + v


def _state(solution, t: float) -> dict[str, float]:
    """The plan at time t, linear between the samples around it inside a phase."""
    smp = solution.samples
    i = max(int(np.searchsorted(smp.t, t, side="right")) - 1, 0)
    j = min(i + 1, len(smp.t) - 1)
    w = (t - smp.t[i]) / (smp.t[j] - smp.t[i]) if smp.t[j] > smp.t[i] and smp.phase[i] == smp.phase[j] else 0.0
    speed = signed_speed(solution)
    mix = {name: (1 - w) * getattr(smp, name)[i] + w * getattr(smp, name)[j] for name in ("x", "z", "s")}
    mix["speed"] = (1 - w) * speed[i] + w * speed[j]
    mix["phase"] = solution.phases[smp.phase[j if w > 0.5 else i]].name
    return mix


def test_the_page_loads_from_disk_with_no_console_error_and_draws_a_picture(browser, leap, tmp_path):
    from PIL import Image

    _, path = leap
    page, problems = _open(browser, path)
    shot = page.screenshot(full_page=True)
    (tmp_path / "page.png").write_bytes(shot)
    scene = page.locator("#scene").bounding_box()
    page.close()
    assert problems == []
    pixels = np.asarray(Image.open(BytesIO(shot)).convert("L"), float)
    assert pixels.shape[0] > 1500  # summary, motion, three force figures and the tension
    assert (pixels < 128).mean() > 0.01  # lines and text, not a white page
    assert pixels.std() > 20
    # the motion's figure holds the body: dark strokes inside the scene, beyond its axes' text
    x0, y0 = int(scene["x"] + 70), int(scene["y"] + 40)
    inner = pixels[y0:int(scene["y"] + scene["height"] - 50), x0:int(scene["x"] + scene["width"] - 20)]
    assert (inner < 80).mean() > 0.003


def test_the_slider_moves_the_motion_and_every_cursor_to_its_time(browser, leap):
    solution, path = leap
    page, problems = _open(browser, path)
    slider = page.locator("#slider").bounding_box()
    body_before = page.get_attribute("#scene path[stroke='#262626']", "d")
    page.mouse.click(slider["x"] + 0.6 * slider["width"], slider["y"] + slider["height"] / 2)
    t = float(page.input_value("#slider"))
    t0, t1 = solution.samples.t[0], solution.samples.t[-1]
    assert t0 + 0.5 * (t1 - t0) < t < t0 + 0.7 * (t1 - t0)
    expected = _state(solution, t)
    scene = Mapping(page, "#scene")
    cx, cy = (float(page.get_attribute("#com-0", k)) for k in ("cx", "cy"))
    assert (cx, cy) == pytest.approx(scene.px(expected["x"], expected["z"]), abs=0.5)
    portrait = Mapping(page, "#portrait")
    cx, cy = (float(page.get_attribute("#cursor-0", k)) for k in ("cx", "cy"))
    assert (cx, cy) == pytest.approx(portrait.px(expected["s"], expected["speed"]), abs=0.5)
    for selector in ("#forces-board", "#forces-rung2", "#tension"):
        chart = Mapping(page, selector)
        x = float(page.get_attribute(f"{selector} line.time-cursor", "x1"))
        assert x == pytest.approx(chart.px(t, 0.0)[0], abs=0.5), selector
    assert page.text_content("#scene-label") == f"t = {t:.3f} s   {expected['phase']}"
    assert page.get_attribute("#scene path[stroke='#262626']", "d") != body_before  # the body moved
    # the arrows: one per active contact, each the sample's force to the scene's scale
    scale = float(page.eval_on_selector("#scene", "e => e.dataset.arrowScale"))
    k = int(np.searchsorted(solution.samples.t, t, side="right")) - 1
    k = k + 1 if t - solution.samples.t[k] > solution.samples.t[k + 1] - t else k  # the nearer sample
    for name in solution.contacts:
        arrow = page.locator(f"#scene line.arrow[data-contact='{name}']").first
        force = np.asarray(solution.samples.forces[name][k])
        visible = arrow.get_attribute("visibility") == "visible"
        assert visible == bool(np.linalg.norm(force) > 0), name
        if visible:
            p = np.asarray(solution.contacts[name]["position"])
            tip = (float(arrow.get_attribute("x2")), float(arrow.get_attribute("y2")))
            assert tip == pytest.approx(scene.px(*(p + scale * force)), abs=0.5), name
    page.close()
    assert problems == []


def _numbers(text: str, pattern: str) -> list[float]:
    found = re.search(pattern, text)
    assert found, f"{pattern!r} not in {text!r}"
    return [float(v) for v in found.groups()]


def test_hovering_shows_the_numbers_of_that_sample(browser, leap):
    solution, path = leap
    smp = solution.samples
    page, problems = _open(browser, path)
    k = int(np.argmin(np.abs(smp.t - 0.25 * smp.t[-1])))
    chart = Mapping(page, "#forces-board")
    page.mouse.move(*chart.on_page(float(smp.t[k]), 0.0))
    tip = page.locator("#tooltip")
    assert tip.is_visible()
    text = tip.inner_text()
    (shown,) = _numbers(text, r"sample (\d+)")
    assert abs(int(shown) - k) <= 1  # the sample under the pointer (one pixel is about a sample)
    k = int(shown)
    speed = signed_speed(solution)
    t, s, v = _numbers(text, r"t = (-?[\d.]+) s, s = (-?[\d.]+) m, speed = (-?[\d.]+) m/s")
    assert (t, s, v) == pytest.approx((smp.t[k], smp.s[k], speed[k]), abs=6e-4)
    assert f"phase {solution.phases[smp.phase[k]].name}" in text
    for name in solution.phases[smp.phase[k]].contacts:
        contact = Contact.from_dict(name, solution.contacts[name])
        force = np.asarray(smp.forces[name][k])
        margins = contact.margins(force)
        fn, ft, margin = _numbers(text, rf"{name}: f\.n = (-?[\d.]+) N, f\.t = (-?[\d.]+) N, margin (-?[\d.]+) N")
        assert (fn, ft, margin) == pytest.approx((force @ contact.normal, force @ contact.tangent, margins.min()),
                                                 abs=0.06)
        assert f"({contact.row_names[int(np.argmin(margins))]})" in text
    (tension,) = _numbers(text, r"tension = (-?[\d.]+) N")
    assert tension == pytest.approx(smp.tension[k], abs=0.06)
    # on the phase portrait, the sample nearest the pointer on the plane
    portrait = Mapping(page, "#portrait")
    j = int(np.argmin(np.abs(smp.t - 0.8 * smp.t[-1])))
    page.mouse.move(*portrait.on_page(float(smp.s[j]), float(speed[j])))
    text = tip.inner_text()
    s, v = _numbers(text, r"s = (-?[\d.]+) m, speed = (-?[\d.]+) m/s")
    assert (s, v) == pytest.approx((smp.s[j], speed[j]), abs=0.01)
    page.mouse.move(1, 1)
    assert not tip.is_visible()
    page.close()
    assert problems == []


def test_play_runs_the_clock_and_pause_stops_it(browser, leap):
    solution, path = leap
    page, problems = _open(browser, path)
    page.click("#play")
    assert page.text_content("#play") == "pause"
    page.wait_for_timeout(300)
    page.click("#play")
    stopped = page.evaluate("window.mcsynthReport.time()")
    page.wait_for_timeout(200)
    assert page.evaluate("window.mcsynthReport.time()") == stopped
    assert 0.05 < stopped - solution.samples.t[0] < solution.samples.t[-1]
    page.close()
    assert problems == []


def test_the_comparison_page_overlays_its_solvers(browser, tmp_path):
    problem = load_problem("arc_line")
    first = plan(problem).solution
    second = plan(problem.with_overrides({"baseline": {"epsilon": 4e-3}})).solution
    rows = [summary_row(n, s, True, 0.0) for n, s in (("recursion", first), ("coarse", second))]
    path = write_comparison_page(tmp_path / "report.html", problem.name, [first, second], ["recursion", "coarse"],
                                 markdown(problem, rows))
    page, problems = _open(browser, path)
    assert page.locator("#com-1").count() == 1 and page.locator("#cursor-1").count() == 1
    assert "coarse" in page.text_content("#summary")
    page.close()
    assert problems == []


@pytest.mark.slow
def test_the_sweep_map_shows_each_cells_margin_and_binding_on_hover(browser, tmp_path):
    from optimizer.studies.sweep import run_sweep
    from optimizer.studies.sweep_spec import Axis, SweepSpec
    from optimizer.studies.sweep_store import read_cells

    swing = load_problem("swing")
    spec = SweepSpec(Axis("tension", 300.0, 600.0, 25.0), (Axis("contacts.board.mu", 0.4, 1.0, 0.1),), samples=101)
    run_sweep(swing, spec, tmp_path / "sweep", progress=False)
    cells = read_cells(tmp_path / "sweep")
    page, problems = _open_plain(browser, tmp_path / "sweep" / "report.html")
    chart = Mapping(page, "#map")
    for k in (0, 17, len(cells["tension"]) - 1):
        t, mu = float(cells["tension"][k]), float(cells["contacts.board.mu"][k])
        page.mouse.move(*chart.on_page(t, mu))
        text = page.locator("#tooltip").inner_text()
        assert f"tension = {t:g} N" in text and f"contacts.board.mu = {mu:g}" in text
        (margin,) = _numbers(text, r"margin (-?[\d.]+) N")
        assert margin == pytest.approx(cells["margin_N"][k], abs=0.006)
        assert f"binding {cells['binding'][k]}" in text
        assert ("infeasible" not in text) == bool(cells["feasible"][k])
    page.close()
    assert problems == []
