"""Write problems/stairs_reference.csv: the synthetic phase curve that the stairs fit matches.

There is no human data in this project (docs/physics.md §11), so the fit objective is tested
as parameter recovery: this script solves the stairs problem with *known* footholds and
apex speeds (the file's values moved by the offsets below, all within the +/- 5 cm boxes
and the apex-speed bounds), and writes the CoM speed along the path (columns s [m],
speed [m/s]) from the dense samples of that solution. Solving ``stairs`` with
``[objective] kind = "fit"`` from the file's values must then recover TRUE_X and
TRUE_SPEED (tests/optimizer/nlp/test_nlp.py checks it, and that this file is up to date).

Run by hand:  python benchmarks/make_stairs_reference.py
"""

from __future__ import annotations

import copy
import pathlib
import sys

import numpy as np

from optimizer.nlp.problem import NlpOptions, solve_problem
from problems import load_problem, problem_from_dict

#: [m] foothold x offsets of the truth from the file's positions, s1..s7.
OFFSETS_X = (0.020, -0.030, 0.025, -0.020, 0.030, -0.015, 0.020)
#: [m/s] apex speed offsets of the truth from the file's speeds, step1..step7.
OFFSETS_SPEED = (0.04, -0.03, 0.05, -0.02, 0.03, -0.04, 0.02)
#: Collocation nodes per phase of the reference solve (finer than the fit's).
REFERENCE_NODES = 200
#: Dense sub-samples per collocation interval of the reference solve.
DENSE_PER_INTERVAL = 8
#: Keep every STRIDE-th dense sample (and the last): about 2800 rows.
STRIDE = 4


def truth_problem(base=None):
    """The stairs problem with the true footholds and apex speeds fixed."""
    base = base or load_problem("stairs")
    raw = copy.deepcopy(base.raw)
    search = raw.setdefault("search", {})
    search.pop("contacts", None)
    search.pop("apex_speed", None)
    overrides = {}
    for k, (dx, dv) in enumerate(zip(OFFSETS_X, OFFSETS_SPEED, strict=True)):
        name = base.phases[k].contacts[0]
        x, z = base.contacts[name].position
        overrides[f"contacts.{name}.position"] = [float(x + dx), float(z)]
        overrides[f"phases[{k}].apex.speed"] = float(base.phases[k].apex.speed + dv)
    return problem_from_dict(raw, base.source).with_overrides(overrides)


def reference_rows(problem=None) -> np.ndarray:
    """(N, 2) rows (s [m], speed [m/s]) of the truth's phase curve."""
    truth = truth_problem(problem)
    options = NlpOptions.from_problem(truth, nodes_per_phase=REFERENCE_NODES, dense_per_interval=DENSE_PER_INTERVAL)
    solution = solve_problem(truth, options)
    if not solution.is_feasible_status:
        raise SystemExit(f"the truth solve failed: {solution.message}")
    dense = solution.dense
    rows = np.column_stack([dense.s, np.hypot(dense.xd, dense.zd)])
    keep = np.r_[np.arange(0, len(rows) - 1, STRIDE), len(rows) - 1]
    return rows[keep]


def main(argv: list[str]) -> int:
    default = pathlib.Path(__file__).resolve().parents[1] / "problems" / "stairs_reference.csv"
    out = pathlib.Path(argv[1]) if len(argv) > 1 else default
    rows = reference_rows()
    np.savetxt(out, rows, delimiter=",", header="s,speed", comments="", fmt="%.9f")
    print(f"wrote {out}: {len(rows)} rows")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
