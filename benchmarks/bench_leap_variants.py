"""Seeded leap variants, as a new user would write them: every solver on each (issue 11).

Run: python benchmarks/bench_leap_variants.py [--count 30] [--outside 4] [--wide 0] [--seed 11]
                                             [--solvers nlp,nlp-alone,recursion,qp] [--timeout 90]

Each variant is the shipped leap with its numbers drawn afresh (numpy's default_rng from
the seed): mass 50-90 kg, the board moved by up to 3 cm and tilted 22-38 deg (its
search box moved with it), each rung moved by up to 7 cm, friction 0.55-0.9, tension
limits +/- 1000-2000 N, every path vertex moved by up to 2 cm, corner radius 0.04-0.07 m,
no ``[baseline]`` table and no ``min_duration``. ``--outside`` more are drawn past those
ranges (friction 0.35-0.5, tilt 40-48 deg, mass 100-120 kg, rungs moved 8-12 cm). ``--wide``
more change the leap's geometry (:func:`wide_variant`): rung 3 from 0.25 m below rung 2 (a
leap down) to 0.45 m above it (rungs far apart), the path's last vertex raised or lowered
with it, the board moved by up to 5 cm along x and 15 cm up or down and tilted 15-45 deg,
mass 40-130 kg, friction 0.35-0.9, tension limits +/- 600-2000 N.

Solvers: ``nlp`` (``mcsynth solve``: the search, then the NLP from its best cells),
``nlp-alone`` (``--no-search``: the NLP from the recursion baseline or its own guess, as
before issue 11), ``recursion`` and ``qp``. Each run is a forked child process killed at
``--timeout`` s; the row records status, objective, duration, wall and CPU time (the child's
and its children's: on a shared machine the wall time says little) and whether the
answer passes ``check()``, and for ``nlp`` the search's cells and best cell.
"""

from __future__ import annotations

import argparse
import copy
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's code, not an installed one

from problems import load_problem, problem_from_dict  # noqa: E402

SOLVERS = ("nlp", "nlp-alone", "recursion", "qp")


def variant(base_raw: dict, rng: np.random.Generator, outside: bool) -> tuple[dict, dict]:
    """A raw problem dict drawn around the leap, and what was drawn."""
    raw = copy.deepcopy(base_raw)
    drawn = {}
    mass = rng.uniform(100, 120) if outside else rng.uniform(50, 90)
    raw["body"]["mass"] = float(mass)
    board = raw["contacts"]["board"]
    shift = rng.uniform(-0.03, 0.03, 2)
    board["position"] = [float(board["position"][0] + shift[0]), float(board["position"][1] + shift[1])]
    box = raw["search"]["contacts"]["board"]["position_box"]
    raw["search"]["contacts"]["board"]["position_box"] = [[box[0][0] + shift[0], box[0][1] + shift[1]],
                                                          [box[1][0] + shift[0], box[1][1] + shift[1]]]
    tilt = rng.uniform(40, 48) if outside else rng.uniform(22, 38)
    board["normal_angle_deg"] = float(tilt)
    reach = (0.08, 0.12) if outside else (0.0, 0.07)
    for rung in ("rung2", "rung3"):
        c = raw["contacts"][rung]
        r, a = rng.uniform(*reach), rng.uniform(0, 2 * np.pi)
        c["position"] = [float(c["position"][0] + r * np.cos(a)), float(c["position"][1] + r * np.sin(a))]
    for name in ("board", "rung2", "rung3"):
        raw["contacts"][name]["mu"] = float(rng.uniform(0.35, 0.5) if outside else rng.uniform(0.55, 0.9))
    limit = float(rng.uniform(1000, 2000))
    raw["limits"]["tension"] = [-limit, limit]
    raw["path"]["points"] = [[float(x + dx), float(z + dz)] for (x, z), (dx, dz) in
                             zip(raw["path"]["points"], rng.uniform(-0.02, 0.02, (len(raw["path"]["points"]), 2)),
                                 strict=True)]
    raw["path"]["corner_radius"] = float(rng.uniform(0.04, 0.07))
    raw.pop("baseline", None)
    for ph in raw["phases"]:
        ph.pop("min_duration", None)
    drawn = {"mass": mass, "tilt": tilt, "mu_board": raw["contacts"]["board"]["mu"], "tension": limit,
             "radius": raw["path"]["corner_radius"]}
    return raw, drawn


def wide_variant(base_raw: dict, rng: np.random.Generator) -> tuple[dict, dict]:
    """A leap of another geometry than the shipped one (the module docstring), and what was drawn."""
    raw = copy.deepcopy(base_raw)
    mass = float(rng.uniform(40, 130))
    raw["body"]["mass"] = mass
    board = raw["contacts"]["board"]
    shift = [float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.15, 0.15))]
    board["position"] = [board["position"][0] + shift[0], board["position"][1] + shift[1]]
    box = raw["search"]["contacts"]["board"]["position_box"]
    raw["search"]["contacts"]["board"]["position_box"] = [[box[0][0] + shift[0], box[0][1] + shift[1]],
                                                          [box[1][0] + shift[0], box[1][1] + shift[1]]]
    tilt = float(rng.uniform(15, 45))
    board["normal_angle_deg"] = tilt
    rung2, rung3 = raw["contacts"]["rung2"], raw["contacts"]["rung3"]
    rung2["position"] = [float(v + d) for v, d in zip(rung2["position"], rng.uniform(-0.03, 0.03, 2), strict=True)]
    gap = float(rng.uniform(-0.25, 0.45))  # rung 3 above rung 2 [m]; the shipped leap's is 0.30
    rung3["position"] = [float(rung3["position"][0] + rng.uniform(-0.05, 0.05)), rung2["position"][1] + gap]
    for name in ("board", "rung2", "rung3"):
        raw["contacts"][name]["mu"] = float(rng.uniform(0.35, 0.9))
    limit = float(rng.uniform(600, 2000))
    raw["limits"]["tension"] = [-limit, limit]
    points = [[float(x + dx), float(z + dz)] for (x, z), (dx, dz) in
              zip(raw["path"]["points"], rng.uniform(-0.02, 0.02, (len(raw["path"]["points"]), 2)), strict=True)]
    points[-1][1] += gap - 0.30  # the CoM ends as high over rung 3 as the shipped leap's
    raw["path"]["points"] = points
    raw["path"]["corner_radius"] = float(rng.uniform(0.04, 0.07))
    raw.pop("baseline", None)
    for ph in raw["phases"]:
        ph.pop("min_duration", None)
    drawn = {"mass": mass, "tilt": tilt, "mu_board": board["mu"], "tension": limit,
             "radius": raw["path"]["corner_radius"], "gap": gap, "board_dz": shift[1]}
    return raw, drawn


def _child(raw: dict, solver: str, queue) -> None:
    import optimizer
    from models.errors import McsynthError

    started = time.perf_counter()
    before = os.times()
    try:
        problem = problem_from_dict(raw)
        name = "nlp" if solver == "nlp-alone" else solver
        options = optimizer.SOLVERS[name].Options.from_problem(problem, **(
            {"search": False} if solver == "nlp-alone" else {}))
        sol = optimizer.solve(problem, name, options)
        report = sol.report
        row = {"status": sol.status.value, "objective": None if sol.objective is None else sol.objective.value,
               "duration": sol.metrics.duration_s, "check": bool(report.passed),
               "message": sol.message[:160]}
        found = sol.solve.search
        if found is not None:
            row["search"] = {k: getattr(found, k) for k in ("cells_tried", "cells_feasible", "best_value",
                                                            "wall_time_s", "nlp_improvement")}
    except McsynthError as exc:
        row = {"status": "error", "message": str(exc).splitlines()[0][:160]}
    row["wall"] = time.perf_counter() - started
    after = os.times()  # this process and the children it waited for (the search's halves, the baseline)
    row["cpu"] = sum(getattr(after, k) - getattr(before, k)
                     for k in ("user", "system", "children_user", "children_system"))
    queue.put(row)


def run_one(raw: dict, solver: str, timeout: float) -> dict:
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(raw, solver, queue))
    started = time.perf_counter()
    proc.start()
    proc.join(timeout)
    if proc.is_alive():
        proc.kill()
        proc.join()
        return {"status": "timeout", "wall": time.perf_counter() - started}
    try:
        return queue.get(timeout=5)
    except Exception:  # the child died without an answer
        return {"status": f"died ({proc.exitcode})", "wall": time.perf_counter() - started}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--outside", type=int, default=4)
    ap.add_argument("--wide", type=int, default=0, help="variants of other geometries (wide_variant)")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--solvers", default=",".join(SOLVERS))
    ap.add_argument("--timeout", type=float, default=90.0)
    ap.add_argument("--json", default=None, help="write every row here")
    args = ap.parse_args()
    solvers = [s for s in args.solvers.split(",") if s]
    base = load_problem("leap").raw
    rng = np.random.default_rng(args.seed)
    rows = []
    print(f"# {args.count} + {args.outside} + {args.wide} wide leap variants, seed {args.seed}, "
          f"load {os.getloadavg()[0]:.1f}", flush=True)
    print("| # | drawn | " + " | ".join(solvers) + " |")
    print("|---|---|" + "---|" * len(solvers))
    wide_rng = np.random.default_rng([args.seed, 1])  # its own stream: --wide leaves the others as they were
    for k in range(args.count + args.outside + args.wide):
        if k < args.count + args.outside:
            raw, drawn = variant(base, rng, outside=k >= args.count)
        else:
            raw, drawn = wide_variant(base, wide_rng)
        row = {"variant": k, "outside": k >= args.count, "wide": k >= args.count + args.outside, "drawn": drawn}
        cells = []
        for solver in solvers:
            res = run_one(raw, solver, args.timeout)
            row[solver] = res
            obj = res.get("objective")
            text = f"{res['status']}"
            if obj is not None:
                text += f" {obj:.4g}"
            if res.get("duration") is not None:
                text += f", {res['duration']:.2f} s"
            text += f" [{res['wall']:.1f} s" + (f", {res['cpu']:.1f} s CPU]" if "cpu" in res else "]")
            if res.get("check") is False:
                text += " CHECK FAILED"
            if res.get("search"):
                f = res["search"]
                text += f" ({f['cells_feasible']}/{f['cells_tried']} cells)"
            cells.append(text)
        rows.append(row)
        d = drawn
        mark = "w" if row["wide"] else "*" if row["outside"] else ""
        extra = (f", rung 3 {d['gap']:+.2f} m, board {d['board_dz']:+.2f} m, +/-{d['tension']:.0f} N"
                 if row["wide"] else "")
        print(f"| {k}{mark} | {d['mass']:.0f} kg, {d['tilt']:.0f} deg, mu {d['mu_board']:.2f}{extra}"
              f" | " + " | ".join(cells) + " |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    summarise(rows, solvers)


def summarise(rows: list[dict], solvers: list[str]) -> None:
    inside = [r for r in rows if not r["outside"]]
    print(f"\n{len(inside)} variants in the ranges, {len(rows) - len(inside)} outside")
    has_cell = [r for r in rows if r.get("nlp", {}).get("search", {}).get("cells_feasible")]
    print(f"variants with a feasible cell: {len(has_cell)}")
    for solver in solvers:
        ok = [r for r in rows if r.get(solver, {}).get("status") in ("optimal", "feasible")
              and r[solver].get("check")]
        walls = [r[solver]["wall"] for r in rows if solver in r]
        over = sum(w > 10 for w in walls)
        cpus = [r[solver]["cpu"] for r in rows if "cpu" in r.get(solver, {})]
        false_inf = sum(1 for r in has_cell if r.get(solver, {}).get("status") == "infeasible")
        print(f"{solver:10s}: answered {len(ok)}/{len(rows)}; among those with a feasible cell "
              f"{sum(1 for r in has_cell if r in ok)}/{len(has_cell)}; false infeasible {false_inf}; "
              f"runs over 10 s {over}; wall median {np.median(walls):.2f} s, max {max(walls):.1f} s"
              + (f"; CPU median {np.median(cpus):.2f} s, max {max(cpus):.1f} s, over 10 s {sum(c > 10 for c in cpus)}"
                 if cpus else ""))
    if "nlp" in solvers:
        ratios = [r["nlp"]["objective"] / r["nlp"]["search"]["best_value"] for r in has_cell
                  if r["nlp"].get("objective") and r["nlp"]["search"].get("best_value")]
        if ratios:
            print(f"nlp effort / best cell: max {max(ratios):.4f}, median {np.median(ratios):.4f}")


if __name__ == "__main__":
    main()
