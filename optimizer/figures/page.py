"""The report page of a result folder: one self-contained HTML file, read from disk.

``report.html`` holds the summary of a solve (status, objective, duration, transitions,
the physics check) and four linked figures drawn by the page itself as SVG: the motion
(the path, the contacts and their force sets, the stick figure, each active contact's
force arrow), the phase portrait, each contact's forces against their limits, and the
tension against its feasible interval. A time slider and a play/pause button move all
of them together (the motion plays at ``speed`` x real time); hovering a figure shows
the nearest sample's t, s, speed, phase, every active contact's normal and tangential
force with its margin [N] to the nearest limit (and the row that sets it), and the
tension.

Why plain SVG and a little JavaScript rather than plotly or bokeh: the page carries only
its own data and about 30 kB of script and style (plotly's library alone is 3.5 MB,
inlined into every result folder, bokeh's about 1 MB); it opens from ``file://`` with no network and
no JavaScript dependency to keep in step; writing it costs a JSON dump, not a plotting
library's import (it is written in the figure workers beside the PNGs); and the figures
share one clock, which the page's own script drives directly. What it gives up, zooming
and panning, matters little for figures of one motion.

The data are the solution's samples (at most :data:`MAX_SAMPLES` of them: a longer
recursion is thinned to evenly spaced samples, each phase's first and last kept), to
six significant digits. A comparison page (:func:`write_comparison_page`) overlays
several solutions of one problem; a sweep's page (:func:`sweep_page`) maps the margin of
its cells over tension (and the first swept field), from the exported table.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from models.paths import path_from_dict
from optimizer.figures.animation import Motion
from optimizer.solution import CheckReport, Solution

#: Most samples a page carries per solution (a recursion at 1 ms steps has thousands).
MAX_SAMPLES = 1500
#: Significant digits of the numbers on the page.
DIGITS = 6


def _round(values: Any) -> Any:
    """Numbers to :data:`DIGITS` significant digits, NaN and infinities to null (for JSON)."""
    array = np.asarray(values, dtype=float)
    out = []
    for v in array.ravel():
        if not math.isfinite(v):
            out.append(None)
        elif v == 0:
            out.append(0)
        else:
            out.append(float(f"{v:.{DIGITS}g}"))
    return np.array(out, dtype=object).reshape(array.shape).tolist()


def _picks(solution: Solution) -> np.ndarray:
    """Indices of the samples the page carries: all, or evenly spaced ones plus each phase's ends."""
    n = len(solution.samples.t)
    if n <= MAX_SAMPLES:
        return np.arange(n)
    phase = solution.samples.phase
    ends = np.nonzero(np.diff(phase) != 0)[0]
    keep = np.unique(np.concatenate([np.linspace(0, n - 1, MAX_SAMPLES).round().astype(int), ends, ends + 1]))
    return keep


def check_table(report: CheckReport) -> dict[str, Any]:
    """The check report as the page shows it: one row per invariant."""
    failed = set(report.failed)
    rows = [{"invariant": name, "worst": value, "tolerance": report.tolerances[name],
             "unit": report.units.get(name, ""), "ok": name not in failed,
             "counted": name not in report.not_counted} for name, value in report.residuals.items()]
    return {"rows": rows, "passed": report.passed, "worst": report.worst.message if report.worst else ""}


def run_data(solution: Solution, label: str, tension_limits: Sequence[float] | None = None) -> dict[str, Any]:
    """One solution's data for the page: samples, forces with their margins, body, band, tension."""
    motion = Motion.of_solution(solution)
    idx = _picks(solution)
    smp = solution.samples
    contacts = {}
    for name, c in motion.contacts.items():
        f = motion.forces[name][idx]
        active = motion.active[name][idx]
        margins = c.margins(f)
        worst = np.argmin(margins, axis=1)
        n, t = np.asarray(c.normal, float), np.asarray(c.tangent, float)
        fn, ft = f @ n, f @ t
        entry = {
            "kind": c.kind, "position": _round(c.position), "normal": _round(n), "tangent": _round(t),
            "fn": _round(np.where(active, fn, np.nan)), "ft": _round(np.where(active, ft, np.nan)),
            "fx": _round(np.where(active, f[:, 0], np.nan)), "fz": _round(np.where(active, f[:, 1], np.nan)),
            "margin": _round(np.where(active, margins[np.arange(len(idx)), worst], np.nan)),
            "row": [c.row_names[k] if a else None for k, a in zip(worst, active, strict=True)],
            "peak": float(np.max(np.linalg.norm(motion.forces[name], axis=1), initial=0.0)),
        }
        if c.kind == "surface":
            entry.update(mu=c.mu, f_min=c.f_min, f_max=c.f_max)
        else:
            entry.update(normal_force=list(c.normal_force), tangential_force=list(c.tangential_force))
        entry["cone"] = _round(motion.force_set(name, max(1.3 * entry["peak"], 1.0)))
        contacts[name] = entry
    data: dict[str, Any] = {
        "label": label, "solver": solution.solver, "status": solution.status.value,
        "t": _round(motion.t[idx]), "s": _round(motion.s[idx]), "speed": _round(motion.speed[idx]),
        "x": _round(motion.x[idx]), "z": _round(motion.z[idx]), "phase": motion.phase[idx].tolist(),
        "phases": motion.phase_names, "contacts": contacts,
        "phase_contacts": [list(ph.contacts) for ph in solution.phases],
        "tension": _round(smp.tension[idx]) if np.isfinite(smp.tension).any() else None,
        "tension_limits": list(tension_limits) if tension_limits is not None else None,
        "transitions": [{"from": tr.from_phase, "to": tr.to_phase, "s": tr.s, "speed": tr.speed}
                        for tr in solution.transitions],
        "body": None, "body_note": motion.body_note, "weight": solution.mass * solution.gravity,
    }
    if motion.segments is not None:
        data["body"] = {"segments": _round(motion.segments[idx].reshape(len(idx), -1)),
                        "head": _round(motion.head[idx]), "radius": motion.head_radius}
    if solution.band:
        data["band"] = {"s": _round(solution.band["s"]), "lo": _round(solution.band["speed_lo"]),
                        "hi": _round(solution.band["speed_hi"])}
    ti = solution.tension_interval
    if ti:
        data["tension_interval"] = {"t": _round(ti["t"]), "lo": _round(ti["lo"]), "hi": _round(ti["hi"])}
    return data


def scene_data(solution: Solution) -> dict[str, Any]:
    """The static scene: the path drawn as a polyline."""
    points = path_from_dict(solution.path).sample(300)
    return {"path": _round(points)}


def _summary_html(solution: Solution, check: dict[str, Any] | None) -> str:
    e = html.escape
    rows = [("status", f'<span class="status {e(solution.status.value)}">{e(solution.status.value)}</span>'),
            ("message", e(solution.message))]
    if solution.objective is not None:
        rows.append(("objective", f"{e(solution.objective.name)} = {solution.objective.value:.6g}"))
    if len(solution.samples.t):
        rows.append(("duration", f"{solution.samples.t[-1] - solution.samples.t[0]:.3f} s"))
    for tr in solution.transitions:
        rows.append(("transition", f"{e(tr.from_phase)} &rarr; {e(tr.to_phase)} at s = {tr.s:.4f} m, "
                                   f"{tr.speed:.3f} m/s"))
    it, wall = solution.solve.iterations, solution.solve.wall_time_s
    solve = ", ".join(x for x in (f"{it} iterations" if it is not None else "",
                                  f"{wall:.3f} s" if wall else "") if x)
    if solve:
        rows.append(("solve", e(solve)))
    table = "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in rows)
    out = f'<table class="summary">{table}</table>'
    if check is not None:
        body = "".join(
            f"<tr><td>{e(r['invariant'])}</td><td>{r['worst']:.3g} {e(r['unit'])}</td>"
            f"<td>{r['tolerance']:.3g} {e(r['unit'])}</td>"
            f"<td class=\"{'ok' if r['ok'] else 'fail'}\">{'yes' if r['ok'] else 'FAIL'}"
            f"{'' if r['counted'] else ' (not counted)'}</td></tr>" for r in check["rows"])
        verdict = "passed" if check["passed"] else "FAILED"
        worst = f"<p class=\"worst\">worst: {e(check['worst'])}</p>" if check["worst"] else ""
        out += (f'<h3>physics check: <span class="{"ok" if check["passed"] else "fail"}">{verdict}</span></h3>'
                f'<table class="check"><tr><th>invariant</th><th>worst</th><th>tolerance</th><th>ok</th></tr>'
                f"{body}</table>{worst}")
    return out


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath("page_assets", name).read_text(encoding="utf-8")


def render(title: str, summary: str, runs: list[dict], scene: dict, speed: float = 1.0,
           files: Sequence[str] = ()) -> str:
    """The page's HTML: the summary (HTML), the runs' data and the scene, the script and style inlined."""
    payload = json.dumps({"title": title, "runs": runs, "scene": scene, "speed": speed}, separators=(",", ":"),
                         allow_nan=False).replace("</", "<\\/")
    links = " ".join(f'<a href="{html.escape(f)}">{html.escape(f)}</a>' for f in files)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>{_asset("report.css")}</style>
</head>
<body>
<header><h1>{html.escape(title)}</h1></header>
<section id="summary">{summary}</section>
<section id="motion">
  <div class="controls">
    <button id="play" type="button">play</button>
    <input id="slider" type="range" min="0" max="1" step="any" value="0" aria-label="time">
    <span id="clock"></span>
  </div>
  <div class="row"><svg id="scene" class="chart"></svg><svg id="portrait" class="chart"></svg></div>
</section>
<section id="forces-section"><h2>forces against their limits</h2><div id="forces"></div></section>
<section id="tension-section"><h2>tension against its feasible interval</h2><svg id="tension" class="chart wide"></svg>
</section>
<footer>{links}</footer>
<div id="tooltip" role="tooltip"></div>
<script type="application/json" id="report-data">{payload}</script>
<script>{_asset("charts.js")}</script>
<script>{_asset("report.js")}</script>
</body>
</html>
"""


def write_page(path: str | Path, solution: Solution, check: dict[str, Any] | None = None,
               tension_limits: Sequence[float] | None = None, speed: float = 1.0,
               files: Sequence[str] = ()) -> Path:
    """Write ``report.html`` of one solve.

    check: :func:`check_table` of the solution's check (recomputed where not given).
    tension_limits: [N], (lo, hi), drawn on the tension figure.
    speed: the playback speed of the motion, a multiple of real time.
    files: names of the folder's other files, linked from the page.
    """
    path = Path(path)
    if check is None:
        check = check_table(solution.check(dense=solution.dense is not None))
    runs = [run_data(solution, solution.solver, tension_limits)] if len(solution.samples.t) else []
    scene = scene_data(solution)
    title = f"{solution.problem} / {solution.solver}"
    path.write_text(render(title, _summary_html(solution, check), runs, scene, speed, files), encoding="utf-8")
    return path


def write_comparison_page(path: str | Path, problem: str, solutions: Sequence[Solution], labels: Sequence[str],
                          summary_markdown: str, tension_limits: Sequence[float] | None = None,
                          speed: float = 1.0) -> Path:
    """Write the page of ``mcsynth compare``: the comparison table and every solution overlaid."""
    path = Path(path)
    with_samples = [(s, n) for s, n in zip(solutions, labels, strict=True) if len(s.samples.t)]
    runs = [run_data(s, n, tension_limits) for s, n in with_samples]
    scene = scene_data(with_samples[0][0] if with_samples else solutions[0])
    summary = _markdown_table_html(summary_markdown)
    path.write_text(render(f"{problem}: solvers compared", summary, runs, scene, speed), encoding="utf-8")
    return path


def _markdown_table_html(text: str) -> str:
    """The comparison's markdown table as an HTML table (the lines starting with '|')."""
    lines = [line.strip() for line in text.splitlines() if line.strip().startswith("|")]
    if not lines:
        return f"<pre>{html.escape(text)}</pre>"
    cells = [[html.escape(c.strip()) for c in line.strip("|").split("|")] for line in lines]
    head, body = cells[0], [r for r in cells[1:] if not all(set(c) <= set("-: ") for c in r)]
    return ('<table class="check"><tr>' + "".join(f"<th>{c}</th>" for c in head) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in body) + "</table>")


#: Most cells a sweep page draws (a larger sweep is shown on every k-th value of each axis).
MAX_SWEEP_CELLS = 40_000


def sweep_stride(n_values: int, n_tension: int) -> int:
    """Every how many values of each axis the page keeps, so that the grid fits :data:`MAX_SWEEP_CELLS`."""
    stride = 1
    while -(-n_values // stride) * -(-n_tension // stride) > MAX_SWEEP_CELLS:
        stride += 1
    return stride


def sweep_data(cells: dict[str, np.ndarray], params: Sequence[str], units: dict[str, str],
               thinned: tuple[int, int] | None = None) -> dict[str, Any]:
    """A sweep's cells as the page draws them: margin, binding and status over (tension) or
    (first swept field, tension), the best cell over any further fields.

    cells: the exported table, a numpy array per column (:func:`optimizer.studies.sweep_store.read_cells`).
    params: the swept fields, in order. units: column name -> unit.
    thinned: (stride, cells of the whole sweep) where ``cells`` holds only the cells on every
        stride-th value of each axis already (a large sweep, read a batch at a time).
    """
    tension = np.unique(cells["tension"])
    field = params[0] if params else None
    values = np.unique(cells[field]) if field else np.zeros(1)
    # thin each axis alike until the grid fits
    stride = sweep_stride(len(values), len(tension)) if thinned is None else 1
    tension, values = tension[::stride], values[::stride]
    ti = np.searchsorted(tension, cells["tension"])
    pi = np.searchsorted(values, cells[field]) if field else np.zeros(len(ti), int)
    keep = (ti < len(tension)) & (pi < len(values))
    keep &= tension[np.minimum(ti, len(tension) - 1)] == cells["tension"]
    if field:
        keep &= values[np.minimum(pi, len(values) - 1)] == cells[field]
    margin = np.asarray(cells["margin_N"], float)
    order = np.flatnonzero(keep)
    order = order[np.argsort(np.where(np.isfinite(margin[order]), margin[order], -np.inf), kind="stable")]
    grid = np.full((len(values), len(tension)), np.nan)
    feasible = np.zeros(grid.shape, bool)
    labels: dict[str, int] = {}
    binding = np.full(grid.shape, -1, int)
    status = np.full(grid.shape, -1, int)
    for k in order:  # ascending margin: the best cell of a place is written last
        r, c = pi[k], ti[k]
        grid[r, c] = margin[k]
        feasible[r, c] = bool(cells["feasible"][k])
        binding[r, c] = labels.setdefault(str(cells["binding"][k]), len(labels))
        status[r, c] = labels.setdefault(str(cells["status"][k]), len(labels))
    return {
        "tension": _round(tension), "field": field, "values": _round(values) if field else None,
        "units": {"tension": units.get("tension", "N"), **({field: units.get(field, "")} if field else {})},
        "margin": _round(grid), "feasible": feasible.astype(int).tolist(), "binding": binding.tolist(),
        "status": status.tolist(), "labels": list(labels), "stride": stride if thinned is None else thinned[0],
        "cells": int(len(margin)) if thinned is None else int(thinned[1]),
        "others": list(params[1:]),
    }


def sweep_page(problem: str, params: Sequence[str], units: dict[str, str], cells: dict[str, np.ndarray],
               files: Sequence[str] = (), thinned: tuple[int, int, int] | None = None) -> str:
    """The ``report.html`` of a sweep folder: the feasibility map (margin over tension, and the
    first swept field), each cell's margin, binding constraint and status on hover.

    cells: the exported table (:func:`sweep_data`); files: the folder's files, linked;
    thinned: (stride, cells, feasible cells) of the whole sweep where ``cells`` is thinned already."""
    data = sweep_data(cells, params, units, None if thinned is None else thinned[:2])
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    feasible = sum(map(sum, data["feasible"]))
    shown = len(data["tension"]) * (len(data["values"]) if data["values"] else 1)
    total_feasible = int(np.sum(cells["feasible"])) if thinned is None else thinned[2]
    notes = [f"{data['cells']} cells, {total_feasible} feasible"]
    if data["stride"] > 1:
        notes.append(f"drawn on every {data['stride']}th value of each axis ({shown} cells, {feasible} feasible)")
    if data["others"]:
        notes.append("each place shows the best cell over " + ", ".join(data["others"]))
    links = " ".join(f'<a href="{html.escape(f)}">{html.escape(f)}</a>' for f in files)
    title = f"{problem}: sweep"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<style>{_asset("report.css")}</style>
</head>
<body>
<header><h1>{html.escape(title)}</h1></header>
<section id="summary"><p>{html.escape("; ".join(notes))}</p></section>
<section id="map-section"><div class="map"><svg id="map" class="chart"></svg><canvas id="map-cells"></canvas></div>
</section>
<footer>{links}</footer>
<div id="tooltip" role="tooltip"></div>
<script type="application/json" id="sweep-data">{payload}</script>
<script>{_asset("charts.js")}</script>
<script>{_asset("sweep.js")}</script>
</body>
</html>
"""
