"""Seeded variants of the two prescribed two-contact swings, drawn wide: every solver on each.

Run: python benchmarks/bench_swing_variants.py [--family swing,two_hand] [--count 15] [--seed 3]
                                              [--solvers recursion,qp,nlp] [--timeout 60]
                                              [--json rows.json]

bench_families.py redraws the wedged swing (``swing``) close to its shipped numbers; here both
prescribed swings are drawn further out, where a user who did not tune them would go:

* ``swing`` (swing.toml, wedged between a rung and a board): mass 40-120 kg, the board tilted
  15-45 deg, friction 0.35-0.8 on the board and 0.4-0.9 on the rung, the rung moved by up to
  5 cm, amplitude 0.04-0.16 m, period 1.0-2.4 s, the tension limits [lo, hi] with lo 0-300 N
  and hi 500-1500 N (tight: the shipped band is 430-540 N where the body is back), the rate
  weight 0-1 s^2;
* ``two_hand`` (brachiation_two_hand.toml, hanging from two holds): mass 50-90 kg, each hold
  moved by up to 4 cm, the pull per hand at most 600-1200 N, the push a hook grip allows
  5-40 N, the moments scaled by 0.5-1.5, the swing's amplitude about its middle scaled by
  0.6-1.1 and its time by 0.8-1.3, the tension limits [lo, hi] with lo -800 to -400 N and hi
  -150 to 0 N; one variant in three a constant tension (lo = hi, the thesis's study) drawn in
  -450 to -150 N.

Each (variant, solver) runs in a forked child killed at ``--timeout`` s (bench_leap_variants'
runner). A row is flagged as in bench_families.py (a solver's "infeasible" while another's
answer checks out, a failed check, a timeout, over 10 s of CPU, a motion under 0.1 s or over
10 s), and also where qp and the NLP both answer and their objectives differ by more than 2 %
(both minimise the same integral of the same prescribed motion, the qp on its sample grid, the
NLP on its nodes; their shipped answers agree to 0.2 %).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_families import flags as family_flags  # noqa: E402
from bench_leap_variants import run_one  # noqa: E402

from problems import load_problem  # noqa: E402

FAMILIES = ("swing", "two_hand")
SHIPPED = {"swing": "swing", "two_hand": "brachiation_two_hand"}
SOLVERS = ("recursion", "qp", "nlp")
AGREE = 0.02  # qp against the NLP, relative


def swing(raw: dict, rng: np.random.Generator, k: int) -> dict:
    raw["body"]["mass"] = float(rng.uniform(40, 120))
    board, rung = raw["contacts"]["board"], raw["contacts"]["rung2"]
    board["normal_angle_deg"] = float(rng.uniform(15, 45))
    board["mu"] = float(rng.uniform(0.35, 0.8))
    rung["mu"] = float(rng.uniform(0.4, 0.9))
    rung["position"] = [float(v + d) for v, d in zip(rung["position"], rng.uniform(-0.05, 0.05, 2), strict=True)]
    raw["motion"]["amplitude"] = float(rng.uniform(0.04, 0.16))
    raw["motion"]["period"] = float(rng.uniform(1.0, 2.4))
    raw["limits"]["tension"] = [float(rng.uniform(0, 300)), float(rng.uniform(500, 1500))]
    raw["objective"]["tension_rate_weight"] = float(rng.uniform(0, 1))
    return {"mass": raw["body"]["mass"], "tilt": board["normal_angle_deg"], "mu": board["mu"],
            "amp": raw["motion"]["amplitude"], "T": raw["motion"]["period"],
            "lo": raw["limits"]["tension"][0], "hi": raw["limits"]["tension"][1]}


def two_hand(raw: dict, rng: np.random.Generator, k: int) -> dict:
    raw["body"]["mass"] = float(rng.uniform(50, 90))
    pull, push = float(rng.uniform(600, 1200)), float(rng.uniform(5, 40))
    for name, contact in raw["contacts"].items():
        contact["position"] = [float(v + d) for v, d in zip(contact["position"], rng.uniform(-0.04, 0.04, 2),
                                                            strict=True)]
        contact["normal_force"] = [-pull, 0.0]
        lo, hi = contact["tangential_force"]
        contact["tangential_force"] = [lo, push] if name == "left" else [-push, hi]
    scale = float(rng.uniform(0.5, 1.5))
    raw["moment"]["value"] = [scale * v for v in raw["moment"]["value"]]
    amp, stretch = float(rng.uniform(0.6, 1.1)), float(rng.uniform(0.8, 1.3))
    s = np.array(raw["motion"]["s"])
    middle = 0.5 * (s[0] + s[-1])
    raw["motion"]["s"] = [float(middle + amp * (v - middle)) for v in s]
    raw["motion"]["t"] = [float(stretch * t) for t in raw["motion"]["t"]]
    raw["moment"]["at"] = list(raw["motion"]["t"])
    if k % 3 == 2:
        value = float(rng.uniform(-450, -150))
        raw["limits"]["tension"] = [value, value]
    else:
        raw["limits"]["tension"] = [float(rng.uniform(-800, -400)), float(rng.uniform(-150, 0))]
    return {"mass": raw["body"]["mass"], "push": push, "moment x": scale, "amp x": amp, "time x": stretch,
            "lo": raw["limits"]["tension"][0], "hi": raw["limits"]["tension"][1]}


DRAW = {"swing": swing, "two_hand": two_hand}


def flags(row: dict, solvers: list[str]) -> list[str]:
    out = family_flags(row, solvers, 1)
    qp, nlp = row.get("qp", {}), row.get("nlp", {})
    answered = all(r.get("status") in ("optimal", "feasible") and r.get("check") for r in (qp, nlp))
    if answered and qp.get("objective") and nlp.get("objective"):
        gap = qp["objective"] / nlp["objective"] - 1.0
        if abs(gap) > AGREE:
            out.append(f"qp/nlp objective {gap:+.1%}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default=",".join(FAMILIES))
    ap.add_argument("--count", type=int, default=15)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--solvers", default=",".join(SOLVERS))
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--json", default=None, help="write every row here")
    args = ap.parse_args()
    solvers = [s for s in args.solvers.split(",") if s]
    families = [f for f in args.family.split(",") if f]
    rows = []
    for family in families:
        base = load_problem(SHIPPED[family]).raw
        rng = np.random.default_rng([args.seed, FAMILIES.index(family)])
        print(f"\n# {args.count} {family} variants, seed {args.seed}, load {os.getloadavg()[0]:.1f}", flush=True)
        print("| # | drawn | " + " | ".join(solvers) + " | flags |")
        print("|---|---|" + "---|" * (len(solvers) + 1))
        for k in range(args.count):
            raw = copy.deepcopy(base)
            drawn = DRAW[family](raw, rng, k)
            row = {"family": family, "variant": k, "drawn": drawn, "raw": raw}
            cells = []
            for solver in solvers:
                res = run_one(raw, solver, args.timeout)
                row[solver] = res
                text = res["status"]
                if res.get("objective") is not None:
                    text += f" {res['objective']:.4g}"
                text += f" [{res['cpu']:.1f} s CPU]" if "cpu" in res else f" [{res['wall']:.1f} s]"
                if res.get("status") not in ("optimal", "feasible") and res.get("message"):
                    text += f" ({res['message'][:70]})"
                cells.append(text)
            row["flags"] = flags(row, solvers)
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
            inf = sum(1 for r in mine if r[s].get("status") == "infeasible")
            cpu = [r[s]["cpu"] for r in mine if "cpu" in r[s]]
            summary.append(f"{s} {ok}/{len(mine)} (infeasible {inf}, CPU max {max(cpu, default=0):.1f} s)")
        flagged = sum(1 for r in mine if r["flags"])
        print(f"{family}: answered and checked: {', '.join(summary)}; rows flagged {flagged}")


if __name__ == "__main__":
    main()
