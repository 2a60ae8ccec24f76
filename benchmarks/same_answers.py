"""Every shipped problem through every solver: the same answers as a recorded run.

    python benchmarks/same_answers.py --record benchmarks/answers.json   # on the code before
    python benchmarks/same_answers.py benchmarks/answers.json            # on the code after

Compares each (problem, solver)'s status and check verdict exactly, its objective and duration
to 1e-9 relative (transition points [m] to 1e-9 absolute). Exit status 1 on any difference.
The NLP's search stops trying further starts after a budget of CPU time
(optimizer.solvers.SEARCH_POLISH_BUDGET), so a slower machine may legitimately
try fewer starts; such a difference names the starts tried.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def answer(problem, solver: str) -> dict:
    try:
        from optimizer import solve
    except ImportError:  # the code before optimizer.solve
        from optimizer.solvers import get_solver, verify

        sol = get_solver(solver)(problem, argparse.Namespace()).solution
        passed = verify(sol).passed
    else:
        sol = solve(problem, solver)
        passed = sol.report.passed
    # the blocks' JSON form: the same on the typed records (issue 13) and the dicts before them
    data = sol.to_dict()
    objective, search = data["objective"], data["solve"].get("search") or {}
    return {
        "status": sol.status.value,
        "check_passed": bool(passed),
        "objective": objective.get("value") if objective else None,
        "duration_s": data["metrics"].get("duration_s"),
        "transitions": [float(t["s"]) for t in data["transitions"]],
        "starts": [s.get("start") for s in search.get("starts", [])],
    }


def close(a, b, rel=1e-9, abs_=0.0) -> bool:
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=rel, abs_tol=abs_) or (math.isnan(a) and math.isnan(b))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--record", action="store_true", help="write the answers instead of comparing")
    ap.add_argument("--solvers", default="recursion,qp,nlp")
    ap.add_argument("--problems", default=None, help="comma-separated (default: every shipped problem)")
    args = ap.parse_args()
    from problems import list_problems, load_problem

    names = args.problems.split(",") if args.problems else [n for n, _, _ in list_problems()]
    got: dict[str, dict] = {}
    for name in names:
        problem = load_problem(name)
        for solver in args.solvers.split(","):
            started = time.perf_counter()
            got[f"{name}/{solver}"] = a = answer(problem, solver)
            print(f"{name}/{solver}: {a['status']} {a['objective']} ({time.perf_counter() - started:.1f} s)",
                  flush=True)
    if args.record:
        Path(args.file).write_text(json.dumps(got, indent=1) + "\n")
        return 0
    want = json.loads(Path(args.file).read_text())
    bad = 0
    for key, a in got.items():
        w = want.get(key)
        if w is None:
            print(f"{key}: not recorded")
            continue
        same = (a["status"] == w["status"] and a["check_passed"] == w["check_passed"]
                and close(a["objective"], w["objective"]) and close(a["duration_s"], w.get("duration_s"))
                and len(a["transitions"]) == len(w["transitions"])
                and all(close(x, y, 0.0, 1e-9) for x, y in zip(a["transitions"], w["transitions"], strict=True)))
        if not same:
            bad += 1
            print(f"DIFFERS {key}: now {a} was {w}")
    print(f"{len(got) - bad} of {len(got)} answers the same")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
