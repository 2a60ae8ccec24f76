"""``mcsynth compare``: the same problem through several solvers, side by side.

Writes ``comparison.json``, ``comparison.md`` (a markdown table), an overlaid
phase portrait and ``report.html`` (the report page with every solver overlaid,
:mod:`optimizer.figures.page`) into one folder (whole or not at all), and each solver's own
result folder beside it. What is compared: the feasibility verdicts, objectives
(each solver's own and, recomputed from the samples, the effort integral of
docs/physics.md §9 so that the numbers mean the same thing), durations, transition
points, the worst cone margins and the solve times.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from models.contacts import Contact
from optimizer.api import figure_arguments, solve_output
from optimizer.figures.page import write_comparison_page
from optimizer.figures.plots import phase_portrait, standard_figures
from optimizer.io.output import fill_result, mark, staged
from optimizer.solution import Solution
from problems import Problem


def effort_integral(sol: Solution) -> float | None:
    """Integral over time of the summed squared reaction forces [N^2 s], trapezoidal on the samples."""
    smp = sol.samples
    if len(smp.t) < 2:
        return None
    total = sum(np.sum(np.asarray(f) ** 2, axis=1) for f in smp.forces.values())
    dt = np.diff(smp.t)
    return float(np.sum(0.5 * (total[1:] + total[:-1]) * dt))


def worst_cone_margin(sol: Solution) -> dict | None:
    """The smallest force-set margin [N] over the samples, with its contact, row and sample."""
    smp = sol.samples
    worst = None
    for k, ph in enumerate(sol.phases):
        idx = np.nonzero(smp.phase == k)[0]
        for name in ph.contacts:
            c = Contact.from_dict(name, sol.contacts[name])
            m = c.margins(np.asarray(smp.forces[name])[idx])
            if m.size == 0:
                continue
            i, r = np.unravel_index(int(np.argmin(m)), m.shape)
            if worst is None or m[i, r] < worst["margin_N"]:
                worst = {"margin_N": float(m[i, r]), "contact": name, "row": c.row_names[r],
                         "sample": int(idx[i]), "phase": ph.name}
    return worst


def summary_row(name: str, sol: Solution, passed: bool, wall: float) -> dict:
    return {
        "solver": name,
        "status": sol.status.value,
        "check_passed": passed,
        "message": sol.message,
        "objective": None if sol.objective is None else sol.objective.to_dict(),
        "effort_N2s": effort_integral(sol),
        "duration_s": float(sol.samples.t[-1] - sol.samples.t[0]) if len(sol.samples.t) else None,
        "transitions": [{"from": t.from_phase, "to": t.to_phase, "s": t.s, "speed": t.speed}
                        for t in sol.transitions],
        "worst_cone_margin": worst_cone_margin(sol) if len(sol.samples.t) else None,
        "solve_time_s": sol.solve.wall_time_s,
        "wall_time_s": wall,
    }


def markdown(problem: Problem, rows: list[dict]) -> str:
    head = ("| solver | status | check | effort [N^2 s] | duration [s] | transitions (s [m], speed [m/s]) "
            "| worst cone margin [N] | solve [s] |")
    lines = [f"# {problem.name}: solvers compared", "", head, "|" + "---|" * 8]
    for r in rows:
        tr = "; ".join(f"{t['from']}->{t['to']} {t['s']:.4f}, {t['speed']:.3f}" for t in r["transitions"]) or "-"
        w = r["worst_cone_margin"]
        margin = f"{w['margin_N']:.3g} ({w['contact']}:{w['row']})" if w else "-"
        eff = f"{r['effort_N2s']:.4g}" if r["effort_N2s"] is not None else "-"
        dur = f"{r['duration_s']:.3f}" if r["duration_s"] is not None else "-"
        solve = f"{r['solve_time_s']:.3f}" if r["solve_time_s"] is not None else "-"
        # a solver that gave no motion has nothing to check: its report passes vacuously
        check = "no motion" if r["duration_s"] is None else ("passed" if r["check_passed"] else "FAILED")
        lines.append(f"| {r['solver']} | {r['status']} | {check} | {eff} "
                     f"| {dur} | {tr} | {margin} | {solve} |")
    return "\n".join(lines) + "\n"


def compare(problem: Problem, solvers: list[str], out: Path, figures: bool = True, speed: float = 1.0) -> list[dict]:
    """Solve with each solver (the problem file's settings), then write ``out`` whole: a
    result folder per solver, as ``mcsynth solve`` writes it, and ``comparison/`` (nothing
    is written if any solver or figure fails). ``figures`` False: the JSON and the table
    only; ``speed``: the animations' playback speed (a multiple of real time)."""
    rows, outputs = [], []
    for name in solvers:
        started = time.perf_counter()
        output = solve_output(problem, name)
        rows.append(summary_row(name, output.solution, output.solution.report.passed, time.perf_counter() - started))
        outputs.append(output)
    solutions = [o.solution for o in outputs]
    with_samples = [(s, n) for s, n in zip(solutions, solvers, strict=True) if len(s.samples.t)]
    with staged(out, "compare") as staging:
        for name, output in zip(solvers, outputs, strict=True):
            folder = staging / name
            folder.mkdir()
            mark(folder, "solve")
            fill_result(folder, output.solution, standard_figures(
                output.solution, **figure_arguments(problem, output, speed),
            ) if len(output.solution.samples.t) and figures else {}, extra_files=output.files)
        table = staging / "comparison"
        table.mkdir()
        mark(table, "compare")
        (table / "comparison.json").write_text(json.dumps({"problem": problem.name, "solvers": rows}, indent=2))
        (table / "comparison.md").write_text(markdown(problem, rows))
        if with_samples and figures:
            band = next((s.band for s, _ in with_samples if s.band), None)
            phase_portrait(table / "phase_portrait.png", [s for s, _ in with_samples],
                           [n for _, n in with_samples], band=band)
            write_comparison_page(table / "report.html", problem.name, [s for s, _ in with_samples],
                                  [n for _, n in with_samples], markdown(problem, rows),
                                  tension_limits=problem.limits.tension, speed=speed)
    return rows


