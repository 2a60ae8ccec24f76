"""Problem features nobody drew at random, each on every problem kind it fits: every solver on each.

Run: python benchmarks/bench_features.py [--features time,hermite,...] [--bases leap,walk,...]
                                         [--count 2] [--seed 7] [--solvers default,recursion,qp,nlp]
                                         [--timeout 90] [--out DIR] [--json rows.json]

bench_leap_variants.py and bench_families.py redraw the shipped problems' numbers; here a
*feature* of the file is drawn instead (numpy's default_rng from the seed, the feature's and
the base's names), on a base problem without its ``[baseline]`` tuning:

* objectives: ``time``, ``tension``, ``acceleration``, ``weighted`` (effort + time, or effort +
  tension, weights drawn), ``rate`` (a tension_rate_weight on a two-contact problem);
* the NLP's settings: ``hermite`` (``transcription = "hermite_simpson"``), ``nodes20`` and
  ``nodes300`` (``nodes_per_phase``);
* limits: ``bind`` (tension limits drawn just above what the shipped answer needs, so that they
  bind), ``mindur`` (a ``min_duration`` on every phase, 0.05-0.4 s);
* places: ``along`` (a contact slides on a surface segment: a foothold along its tread, the leap's
  rung 3 along its rung line), ``box`` (a box on a contact the file keeps fixed), ``apex`` (the
  search's apex-speed bounds drawn narrow or wide), ``speeds`` (start and end speeds given or
  freed);
* geometry: ``steps`` (a walk of 4-6 of the stairs' steps), ``polyline`` (a rounded path as
  a polyline with a corner rule drawn), ``grasp`` (a surface contact as a grasp with a drawn force
  box).

Each (variant, solver) runs ``mcsynth solve FILE --no-figures --out DIR/<variant>/<solver>`` in a
child killed at ``--timeout`` s (its CPU is the child's user + sys); ``default`` is no
``--solver``. Where a solution.json is written, ``mcsynth check-solution`` runs on it. A row is
flagged as in bench_families.py: "infeasible" or "failed" from one solver while another's answer
passes its check, a written answer that fails check-solution (or whose exit status disagrees with
its status), a crash (a traceback, or an exit status other than 0, 1, 2), a timeout, more than
10 s of CPU, a bad input message without a field, an infeasible that names no place.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_families import FIELD, PLACE, write_toml  # noqa: E402

from problems import load_problem  # noqa: E402

SOLVERS = ("default", "recursion", "qp", "nlp")
BASES = {"leap": "leap", "walk": "stairs", "arc_line": "arc_line", "brachiation": "brachiation", "swing": "swing"}
MCSYNTH = [sys.executable, "-m", "optimizer.cli"]


def _two_contact(raw: dict) -> bool:
    return any(len(p["contacts"]) == 2 for p in raw["phases"])


def obj_time(raw, rng):
    raw["objective"] = {"kind": "time"}
    return {}


def obj_tension(raw, rng):
    raw["objective"] = {"kind": "tension"}
    return {}


def obj_acceleration(raw, rng):
    raw["objective"] = {"kind": "acceleration"}
    return {}


def obj_weighted(raw, rng):
    other = "time" if rng.uniform() < 0.5 else "tension"
    weight = float(10 ** rng.uniform(1, 4)) if other == "time" else float(rng.uniform(0.1, 2.0))
    raw["objective"] = {"kind": "weighted", "weights": {"effort": 1.0, other: weight}}
    return {other: weight}


def rate(raw, rng):
    if not _two_contact(raw):
        return None
    weight = float(10 ** rng.uniform(-3, 0))
    raw.setdefault("objective", {"kind": "effort"})["tension_rate_weight"] = weight
    return {"rate": weight}


def hermite(raw, rng):
    raw.setdefault("solver", {})["transcription"] = "hermite_simpson"
    return {}


def nodes20(raw, rng):
    raw.setdefault("solver", {})["nodes_per_phase"] = 20
    return {}


def nodes300(raw, rng):
    raw.setdefault("solver", {})["nodes_per_phase"] = 300
    return {}


def bind(raw, rng, base):
    """Tension limits about what the shipped answer holds: the leap's least-effort motion
    holds 72-607 N, the swing 427.8 N throughout; the drawn limits cut into that."""
    if base == "leap":
        limit = [float(-rng.uniform(0, 300)), float(rng.uniform(250, 650))]
    elif base == "swing":
        limit = [float(rng.uniform(380, 520)), 1500.0]
    else:
        return None
    raw["limits"]["tension"] = limit
    return {"tension": [round(v) for v in limit]}


def mindur(raw, rng):
    if "motion" in raw:
        return None
    floors = [float(rng.uniform(0.05, 0.4)) for _ in raw["phases"]]
    for phase, floor in zip(raw["phases"], floors, strict=True):
        phase["min_duration"] = floor
    return {"min_duration": [round(f, 3) for f in floors]}


def along(raw, rng, base):
    if base == "leap":
        rung = raw["contacts"]["rung3"]
        x, z = rung["position"]
        half = float(rng.uniform(0.03, 0.10))
        raw["search"].setdefault("contacts", {})["rung3"] = {"along": [[x - half, z], [x + half, z]]}
        return {"rung3_along": half}
    if base in ("walk", "arc_line"):
        boxes = raw.setdefault("search", {}).setdefault("contacts", {})
        out = {}
        for name, contact in raw["contacts"].items():
            x, z = contact["position"]
            half = float(rng.uniform(0.02, 0.08))
            boxes[name] = {"along": [[x - half, z], [x + half, z]]}
            out[name] = round(half, 3)
        if "search" in raw and "switch_points" not in raw["search"]:
            raw["search"]["switch_points"] = True
        return out
    return None


def box(raw, rng, base):
    if "motion" in raw:
        return None
    fixed = [n for n in raw["contacts"] if n not in raw.get("search", {}).get("contacts", {})]
    if not fixed:
        return None
    name = fixed[int(rng.integers(len(fixed)))]
    x, z = raw["contacts"][name]["position"]
    hx, hz = float(rng.uniform(0.01, 0.06)), float(rng.uniform(0.0, 0.04))
    search = raw.setdefault("search", {"switch_points": True})
    search.setdefault("contacts", {})[name] = {"position_box": [[x - hx, z - hz], [x + hx, z + hz]]}
    return {"box": name, "half": [round(hx, 3), round(hz, 3)]}


def apex(raw, rng, base):
    if "motion" in raw:
        return None
    lo = float(rng.uniform(0.0, 1.0))
    hi = lo + float(rng.uniform(0.05, 2.0))
    raw.setdefault("search", {"switch_points": True})["apex_speed"] = [lo, hi]
    return {"apex_speed": [round(lo, 3), round(hi, 3)]}


def speeds(raw, rng, base):
    if "motion" in raw:
        return None
    out = {}
    for end in ("start", "end"):
        table = raw.setdefault(end, {})
        pick = int(rng.integers(3))
        if pick == 0:
            table.pop("speed", None)
            out[end] = "free"
        else:
            table["speed"] = float(rng.uniform(0.0, 0.3 if base == "leap" else 0.8))
            out[end] = round(table["speed"], 3)
        if not table:
            raw.pop(end)
    return out


def steps(raw, rng, base):
    if base != "walk":
        return None
    n = int(rng.integers(4, 7))
    raw["phases"] = raw["phases"][:n]
    kept = {c for p in raw["phases"] for c in p["contacts"]}
    raw["contacts"] = {k: v for k, v in raw["contacts"].items() if k in kept}
    raw["search"]["contacts"] = {k: v for k, v in raw["search"]["contacts"].items() if k in kept}
    raw["path"]["points"] = raw["path"]["points"][:n + 1]
    raw["objective"] = {"kind": "effort"}
    return {"steps": n}


def polyline(raw, rng, base):
    if raw["path"]["kind"] != "rounded":
        return None
    raw["path"].pop("corner_radius")
    raw["path"]["kind"] = "polyline"
    rule = ("keep_xdot", "keep_zdot", "leg_impulse")[int(rng.integers(3))]
    raw["path"]["corner_rule"] = rule
    return {"corner_rule": rule}


def grasp(raw, rng, base):
    surfaces = [n for n, c in raw["contacts"].items() if c.get("kind", "surface") == "surface"]
    if not surfaces:
        return None
    name = surfaces[int(rng.integers(len(surfaces)))]
    contact = raw["contacts"][name]
    contact["kind"] = "grasp"
    for key in ("mu", "f_min", "f_max"):
        contact.pop(key, None)
    pull, push = float(rng.uniform(0, 600)), float(rng.uniform(800, 2500))
    side = float(rng.uniform(100, 800))
    contact["normal_force"] = [-pull, push]
    contact["tangential_force"] = [-side, side]
    return {"grasp": name, "normal_force": [round(-pull), round(push)], "tangential": round(side)}


FEATURES = {"time": obj_time, "tension": obj_tension, "acceleration": obj_acceleration, "weighted": obj_weighted,
            "rate": rate, "hermite": hermite, "nodes20": nodes20, "nodes300": nodes300, "bind": bind,
            "mindur": mindur, "along": along, "box": box, "apex": apex, "speeds": speeds, "steps": steps,
            "polyline": polyline, "grasp": grasp}
#: the features that take the base's family name
BY_BASE = {"bind", "along", "box", "apex", "speeds", "steps", "polyline", "grasp"}


def variant(feature: str, base: str, base_raw: dict, rng: np.random.Generator) -> tuple[dict, dict] | None:
    """The base problem with ``feature`` drawn on it, and what was drawn (None: the feature does not fit)."""
    raw = copy.deepcopy(base_raw)
    raw.pop("baseline", None)
    if base == "walk" and raw.get("objective", {}).get("kind") == "fit":
        raw["objective"] = {"kind": "effort"}
    draw = FEATURES[feature]
    drawn = draw(raw, rng, base) if feature in BY_BASE else draw(raw, rng)
    return None if drawn is None else (raw, drawn)


def _cpu_of_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_cli(args: list[str], timeout: float) -> dict:
    """One mcsynth command in its own process group: exit status, its output, wall and CPU time."""
    before, started = _cpu_of_children(), time.perf_counter()
    proc = subprocess.Popen(MCSYNTH + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=Path(__file__).resolve().parents[1])
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return {"rc": None, "out": out, "err": err, "wall": time.perf_counter() - started,
                "cpu": _cpu_of_children() - before}
    return {"rc": proc.returncode, "out": out, "err": err, "wall": time.perf_counter() - started,
            "cpu": _cpu_of_children() - before}


def solve_row(path: Path, solver: str, out: Path, timeout: float) -> dict:
    """``mcsynth solve`` with one solver, then ``check-solution`` on what it wrote."""
    args = ["solve", str(path), "--no-figures", "--out", str(out)]
    if solver != "default":
        args += ["--solver", solver]
    run = run_cli(args, timeout)
    res = {"rc": run["rc"], "wall": run["wall"], "cpu": run["cpu"]}
    if run["rc"] is None:
        res["status"] = "timeout"
        return res
    if "Traceback" in run["err"] or run["rc"] not in (0, 1, 2):
        res["status"] = "crash"
        res["message"] = run["err"].strip().splitlines()[-1][:200] if run["err"].strip() else f"exit {run['rc']}"
        return res
    written = out / "solution.json"
    if not written.exists():
        res["status"] = "error"
        res["message"] = run["err"].strip().removeprefix("mcsynth: error: ")[:200]
        return res
    sol = json.loads(written.read_text())
    res.update(status=sol["status"], message=sol["message"][:200],
               objective=sol["objective"]["value"] if sol.get("objective") else None,
               duration=sol["metrics"].get("duration_s"))
    check = run_cli(["check-solution", str(written)], 120)
    res["check_rc"] = check["rc"]
    res["check"] = check["rc"] == 0
    return res


def flags(row: dict, solvers: list[str]) -> list[str]:
    """What in one variant's row needs reading (the module docstring)."""
    out = []
    answered = [s for s in solvers if row[s].get("status") in ("optimal", "feasible") and row[s].get("check")]
    for s in solvers:
        res = row[s]
        status = res.get("status")
        if status in ("optimal", "feasible") and not res.get("check"):
            out.append(f"{s}: check-solution exit {res.get('check_rc')}")
        if status in ("infeasible", "failed") and res.get("check_rc") == 0:
            out.append(f"{s}: {status} but check-solution exit 0")
        if status in ("infeasible", "failed", "error") and answered:
            out.append(f"{s}: {status} while {'/'.join(answered)} answered")
        if status in ("timeout", "crash"):
            out.append(f"{s}: {status}")
        if status in ("optimal", "feasible") and res.get("rc") != 0:
            out.append(f"{s}: {status} with exit {res.get('rc')}")
        if res.get("cpu", 0.0) > 10.0:
            out.append(f"{s}: {res['cpu']:.1f} s CPU")
        message = res.get("message") or ""
        if status == "error" and not FIELD.match(message):
            out.append(f"{s}: a bad input's message names no field")
        if status == "infeasible" and not PLACE.search(message):
            out.append(f"{s}: an infeasible names no sample or place")
    return out


def cell(res: dict) -> str:
    text = res["status"]
    if res.get("objective") is not None:
        text += f" {res['objective']:.4g}"
    if res.get("duration") is not None:
        text += f", {res['duration']:.2f} s"
    return text + f" [{res['cpu']:.1f} s CPU]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--features", default=",".join(FEATURES))
    ap.add_argument("--bases", default=",".join(BASES))
    ap.add_argument("--count", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--solvers", default=",".join(SOLVERS))
    ap.add_argument("--timeout", type=float, default=90.0)
    ap.add_argument("--out", default="/tmp/mcsynth_features", help="where the TOMLs and the answers go")
    ap.add_argument("--json", default=None, help="write every row here")
    args = ap.parse_args()
    solvers = [s for s in args.solvers.split(",") if s]
    root = Path(args.out)
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    print(f"# features, seed {args.seed}, {args.count} each, load {os.getloadavg()[0]:.1f}", flush=True)
    print("| variant | drawn | " + " | ".join(solvers) + " | flags |")
    print("|---|---|" + "---|" * (len(solvers) + 1))
    for feature in [f for f in args.features.split(",") if f]:
        for base in [b for b in args.bases.split(",") if b]:
            base_raw = load_problem(BASES[base]).raw
            rng = np.random.default_rng([args.seed, list(FEATURES).index(feature), list(BASES).index(base)])
            for k in range(args.count):
                drawn = variant(feature, base, base_raw, rng)
                if drawn is None:
                    break
                raw, what = drawn
                name = f"{base}_{feature}_{args.seed}_{k}"
                raw["name"] = name
                path = root / f"{name}.toml"
                write_toml(raw, path)
                row = {"variant": name, "drawn": what}
                for solver in solvers:
                    out = root / name / solver
                    if out.exists():
                        for f in out.iterdir():
                            f.unlink()
                        out.rmdir()
                    row[solver] = solve_row(path, solver, out, args.timeout)
                row["flags"] = flags(row, solvers)
                rows.append(row)
                print(f"| {name} | {json.dumps(what)} | " + " | ".join(cell(row[s]) for s in solvers)
                      + f" | {'; '.join(row['flags'])} |", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    print()
    for s in solvers:
        ok = sum(1 for r in rows if r[s].get("status") in ("optimal", "feasible") and r[s].get("check"))
        print(f"{s}: answered and checked {ok}/{len(rows)}")
    print(f"rows flagged: {sum(1 for r in rows if r['flags'])} of {len(rows)}")


if __name__ == "__main__":
    main()
