"""Seeded variants of the walks and the swings, as a user would write them: every solver on each.

Run: python benchmarks/bench_families.py [--family walk,arc_line,swing,brachiation,two_hand]
                                         [--count 8] [--seed 5] [--spread 1] [--variants 3,7]
                                         [--solvers recursion,qp,nlp] [--timeout 90]
                                         [--json rows.json] [--toml DIR]

The leap has its own family (bench_leap_variants.py). Here each shipped walk and swing is
redrawn around its own numbers (numpy's default_rng from the seed), without the tuning a
shipped file carries (no ``[baseline]``, the walk's fit to a recorded reference replaced by
least effort):

* ``walk`` (stairs): mass 50-90 kg, each foothold moved by up to 4 cm along and 3 cm up or
  down (its search box moved with it), every path vertex by up to 2 cm, friction 0.55-0.9,
  the apex speeds 0.30-0.60 m/s (the search frees them in [0.2, 1.0] m/s);
* ``arc_line``: mass 50-90 kg, the second foot 0.34-0.46 m ahead, friction 0.55-0.9, apex
  speeds 0.45-0.75 and 0.35-0.60 m/s, the spline's points moved by up to 1 cm;
* ``swing``: a prescribed swing: mass 50-90 kg, the board tilted 20-40 deg, friction
  0.5-0.8 on the board, the rung moved by up to 3 cm, amplitude 0.06-0.12 m, period
  1.3-2.0 s, tension at most 800-1500 N;
* ``brachiation``: mass 50-90 kg, each hold moved by up to 5 cm, the path's vertices by up
  to 1 cm (its 0.8 m corner radius leaves no room for more), apex speeds 1.3-1.9 m/s (searched in [1.0, 2.5] m/s);
* ``two_hand`` (brachiation_two_hand, a prescribed swing with moments): mass 50-90 kg, each
  hold moved by up to 3 cm, the captured swing 0.8-1.25 times as fast, its moments 0.5-1.5
  times as large, the pull between the hands at most 400-800 N.

``--spread W`` widens every range about its middle and every move by the factor W (masses
kept above 20 kg, friction above 0.05, speeds, periods and limits above a tenth of their
range's low end), to draw outside what the families were tuned on; ``--variants`` runs only
the variants of those indices (the same numbers as in a full run); ``--toml DIR`` writes each
variant as a problem file there (``<family>_<seed>_<k>.toml``), a reproducer for any row.

Each (variant, solver) runs in a forked child killed at ``--timeout`` s (the runner of
bench_leap_variants.py). A row is flagged when a solver answers "infeasible" (or fails) while
another solver's answer passes its check (a wrong verdict, unless the methods differ in what
they may choose: the recursion and qp keep fixed apex speeds where the NLP may free them, so
the flag is a lead to read, not a verdict), when an answer fails its own check, when a run
times out or exceeds 10 s of CPU, when a motion lasts less than 0.1 s or more than 10 s a
phase, when qp's and the NLP's checked answers differ by more than 10 % in their objective or 25 %
in duration where both are free in the same things (qp searched, or no contact is placed
freely: a walk of seven steps keeps its footholds and the recursion's switch points in qp),
when a bad input's message does not start with the field it names, and when an infeasible
answer's message names no sample, node or place.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_leap_variants import run_one  # noqa: E402  (the same runner as the leap's family)

from problems import load_problem  # noqa: E402

FAMILIES = ("walk", "arc_line", "swing", "brachiation", "two_hand")
SHIPPED = {"walk": "stairs", "arc_line": "arc_line", "swing": "swing", "brachiation": "brachiation",
           "two_hand": "brachiation_two_hand"}
SOLVERS = ("recursion", "qp", "nlp")


#: the factor every range and move is widened by (``--spread``)
SPREAD = 1.0


def _u(rng: np.random.Generator, lo: float, hi: float, floor: float | None = None) -> float:
    """A number drawn from [lo, hi] widened about its middle by SPREAD (kept above ``floor``,
    default a tenth of lo for a positive range)."""
    if SPREAD != 1.0:
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * SPREAD
        lo, hi = mid - half, mid + half
    value = float(rng.uniform(lo, hi))
    if floor is None and lo > 0:
        floor = 0.1 * lo
    return value if floor is None else max(value, floor)


def _by(rng: np.random.Generator, by: float, size=None):
    """Moves drawn from [-by, by] widened by SPREAD."""
    return rng.uniform(-by * SPREAD, by * SPREAD, size)


def _moved(points, rng, by: float) -> list[list[float]]:
    return [[float(x + dx), float(z + dz)] for (x, z), (dx, dz) in zip(points, _by(rng, by, (len(points), 2)),
                                                                       strict=True)]


def walk(raw: dict, rng: np.random.Generator) -> dict:
    raw["body"]["mass"] = _u(rng, 50, 90, 20.0)
    boxes = raw["search"]["contacts"]
    for name, contact in raw["contacts"].items():
        dx, dz = _by(rng, 0.04), _by(rng, 0.03)
        contact["position"] = [contact["position"][0] + dx, contact["position"][1] + dz]
        contact["mu"] = _u(rng, 0.55, 0.9, 0.05)
        box = boxes[name]["position_box"]
        boxes[name]["position_box"] = [[box[0][0] + dx, box[0][1] + dz], [box[1][0] + dx, box[1][1] + dz]]
    raw["path"]["points"] = _moved(raw["path"]["points"], rng, 0.02)
    for phase in raw["phases"]:
        phase["apex"]["speed"] = _u(rng, 0.30, 0.60)
    raw["objective"] = {"kind": "effort"}
    return {"mass": raw["body"]["mass"]}


def arc_line(raw: dict, rng: np.random.Generator) -> dict:
    raw["body"]["mass"] = _u(rng, 50, 90, 20.0)
    ahead = _u(rng, 0.34, 0.46)
    raw["contacts"]["foot2"]["position"] = [ahead, 0.0]
    raw["phases"][1]["apex"]["x"] = ahead
    for contact in raw["contacts"].values():
        contact["mu"] = _u(rng, 0.55, 0.9, 0.05)
    raw["phases"][0]["apex"]["speed"] = _u(rng, 0.45, 0.75)
    raw["phases"][1]["apex"]["speed"] = _u(rng, 0.35, 0.60)
    raw["path"]["points"] = _moved(raw["path"]["points"], rng, 0.01)
    return {"mass": raw["body"]["mass"], "ahead": ahead}


def swing(raw: dict, rng: np.random.Generator) -> dict:
    raw["body"]["mass"] = _u(rng, 50, 90, 20.0)
    board, rung = raw["contacts"]["board"], raw["contacts"]["rung2"]
    board["normal_angle_deg"] = _u(rng, 20, 40)
    board["mu"] = _u(rng, 0.5, 0.8, 0.05)
    rung["position"] = [float(v + d) for v, d in zip(rung["position"], _by(rng, 0.03, 2), strict=True)]
    raw["motion"]["amplitude"] = _u(rng, 0.06, 0.12)
    raw["motion"]["period"] = _u(rng, 1.3, 2.0)
    raw["limits"]["tension"] = [0.0, _u(rng, 800, 1500)]
    return {"mass": raw["body"]["mass"], "tilt": board["normal_angle_deg"], "mu_board": board["mu"]}


def brachiation(raw: dict, rng: np.random.Generator) -> dict:
    raw["body"]["mass"] = _u(rng, 50, 90, 20.0)
    for contact in raw["contacts"].values():
        contact["position"] = [float(v + d) for v, d in zip(contact["position"], _by(rng, 0.05, 2),
                                                            strict=True)]
    raw["path"]["points"] = _moved(raw["path"]["points"], rng, 0.01)  # 2 cm may not fit its 0.8 m corners
    for phase in raw["phases"]:
        phase["apex"]["speed"] = _u(rng, 1.3, 1.9)
    return {"mass": raw["body"]["mass"]}


def two_hand(raw: dict, rng: np.random.Generator) -> dict:
    raw["body"]["mass"] = _u(rng, 50, 90, 20.0)
    for contact in raw["contacts"].values():
        contact["position"] = [float(v + d) for v, d in zip(contact["position"], _by(rng, 0.03, 2), strict=True)]
    pace = _u(rng, 0.8, 1.25)  # the swing's speed: its times divided by this
    raw["motion"]["t"] = [float(t) / pace for t in raw["motion"]["t"]]
    raw["moment"]["at"] = [float(t) / pace for t in raw["moment"]["at"]]
    scale = _u(rng, 0.5, 1.5)
    raw["moment"]["value"] = [float(v) * scale for v in raw["moment"]["value"]]
    raw["limits"]["tension"] = [-_u(rng, 400, 800), 0.0]
    return {"mass": raw["body"]["mass"], "pace": pace, "moment": scale}


DRAW = {"walk": walk, "arc_line": arc_line, "swing": swing, "brachiation": brachiation, "two_hand": two_hand}


def variant(family: str, base_raw: dict, rng: np.random.Generator) -> tuple[dict, dict]:
    """A raw problem dict drawn around the family's shipped problem, and what was drawn."""
    raw = copy.deepcopy(base_raw)
    raw.pop("baseline", None)
    drawn = DRAW[family](raw, rng)
    return raw, drawn


def flags(row: dict, solvers: list[str], phases: int) -> list[str]:
    """What in one variant's row needs reading (see the module docstring)."""
    out = []
    answered = [s for s in solvers if row[s].get("status") in ("optimal", "feasible") and row[s].get("check")]
    for s in solvers:
        res = row[s]
        status = res.get("status")
        if status in ("optimal", "feasible") and res.get("check") is False:
            out.append(f"{s}: check failed")
        if status in ("infeasible", "failed", "error") and answered:
            out.append(f"{s}: {status} while {'/'.join(answered)} answered")
        if status == "timeout" or status.startswith("died"):
            out.append(f"{s}: {status}")
        if res.get("cpu", 0.0) > 10.0:
            out.append(f"{s}: {res['cpu']:.1f} s CPU")
        duration = res.get("duration")
        if duration is not None and not 0.1 * phases <= duration <= 10.0 * phases:
            out.append(f"{s}: lasts {duration:.3g} s")
        message = res.get("message") or ""
        if status == "error" and not FIELD.match(message):
            out.append(f"{s}: a bad input's message names no field")
        if status == "infeasible" and not PLACE.search(message):
            out.append(f"{s}: an infeasible names no sample or place")
    qp, nlp = row.get("qp", {}), row.get("nlp", {})
    # the same freedoms: qp searched (switch places, apex speeds, placements) or nothing is placed freely
    same = qp.get("search") is not None or not row.get("free_contacts")
    if "qp" in answered and "nlp" in answered and same:
        if qp.get("objective") and nlp.get("objective") and max(qp["objective"], nlp["objective"]) > 1.1 * min(
                qp["objective"], nlp["objective"]):
            out.append(f"qp/nlp objective {qp['objective']:.4g} / {nlp['objective']:.4g}")
        if qp.get("duration") and nlp.get("duration") and max(qp["duration"], nlp["duration"]) > 1.25 * min(
                qp["duration"], nlp["duration"]):
            out.append(f"qp/nlp duration {qp['duration']:.3g} / {nlp['duration']:.3g} s")
    return out


#: how a bad input's message starts: the field it names (``path.corner_radius``, ``contacts.hold1.position``)
FIELD = re.compile(r"^[A-Za-z_][\w]*(\.[\w]+|\[\d+\])+\b")
#: what an infeasible's message names: a sample, a node, a place along the path or a time
PLACE = re.compile(r"sample|node|\bs = |\bt = |cell")


def write_toml(raw: dict, path: Path) -> None:
    """A raw problem dict as a TOML problem file (the tables of PROBLEM_FORMAT.md; no comments)."""
    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines: list[str] = []

    def table(name: str, d: dict, array: bool = False) -> None:
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)
                 and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        if name and (plain or array):
            lines.append(f"[[{name}]]" if array else f"[{name}]")
        lines.extend(f"{k} = {value(v)}" for k, v in plain.items())
        if plain or array:
            lines.append("")
        for k, v in d.items():
            if k in plain:
                continue
            inner = f"{name}.{k}" if name else k
            if isinstance(v, dict):
                table(inner, v)
            else:
                for item in v:
                    table(inner, item, array=True)

    table("", raw)
    path.write_text("\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default=",".join(FAMILIES))
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--solvers", default=",".join(SOLVERS))
    ap.add_argument("--timeout", type=float, default=90.0)
    ap.add_argument("--spread", type=float, default=1.0, help="widen every range and move by this factor")
    ap.add_argument("--variants", default=None, help="run only the variants of these indices, e.g. 3,7")
    ap.add_argument("--json", default=None, help="write every row here")
    ap.add_argument("--toml", default=None, help="write each variant as a problem file in this folder")
    args = ap.parse_args()
    global SPREAD
    SPREAD = args.spread
    solvers = [s for s in args.solvers.split(",") if s]
    families = [f for f in args.family.split(",") if f]
    only = None if args.variants is None else {int(k) for k in args.variants.split(",") if k}
    if args.toml:
        Path(args.toml).mkdir(parents=True, exist_ok=True)
    rows = []
    for family in families:
        base = load_problem(SHIPPED[family]).raw
        phases = len(base["phases"]) if "motion" not in base else 1
        rng = np.random.default_rng([args.seed, FAMILIES.index(family)])
        spread = f", spread {args.spread:g}" if args.spread != 1.0 else ""
        print(f"\n# {args.count} {family} variants, seed {args.seed}{spread}, load {os.getloadavg()[0]:.1f}",
              flush=True)
        print("| # | drawn | " + " | ".join(solvers) + " | flags |")
        print("|---|---|" + "---|" * (len(solvers) + 1))
        for k in range(args.count):
            raw, drawn = variant(family, base, rng)
            if only is not None and k not in only:
                continue
            if args.toml:
                raw["name"] = f"{SHIPPED[family]}_{args.seed}_{k}"
                write_toml(raw, Path(args.toml) / f"{family}_{args.seed}_{k}.toml")
            row = {"family": family, "variant": k, "drawn": drawn,
                   "free_contacts": bool(raw.get("search", {}).get("contacts"))}
            cells = []
            for solver in solvers:
                res = run_one(raw, solver, args.timeout)
                row[solver] = res
                text = res["status"]
                if res.get("objective") is not None:
                    text += f" {res['objective']:.4g}"
                if res.get("duration") is not None:
                    text += f", {res['duration']:.2f} s"
                text += f" [{res.get('cpu', res['wall']):.1f} s CPU]" if "cpu" in res else f" [{res['wall']:.1f} s]"
                cells.append(text)
            row["flags"] = flags(row, solvers, phases)
            rows.append(row)
            shown = ", ".join(f"{k} {v:.3g}" for k, v in drawn.items())
            print(f"| {k} | {shown} | " + " | ".join(cells) + f" | {'; '.join(row['flags'])} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    print()
    for family in families:
        mine = [r for r in rows if r["family"] == family]
        summary = []
        for s in solvers:
            ok = sum(1 for r in mine if r[s].get("status") in ("optimal", "feasible") and r[s].get("check"))
            summary.append(f"{s} {ok}/{len(mine)}")
        flagged = sum(1 for r in mine if r["flags"])
        print(f"{family}: answered and checked: {', '.join(summary)}; rows flagged {flagged}")


if __name__ == "__main__":
    main()
