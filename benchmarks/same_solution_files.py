"""Every shipped problem through every solver: solution.json byte for byte as a recorded run.

    python benchmarks/same_solution_files.py --record /tmp/before   # on the code before
    python benchmarks/same_solution_files.py /tmp/before            # on the code after

Writes each (problem, solver)'s solution.json with ``mcsynth solve NAME --solver S
--no-figures`` (run as ``python -m optimizer.cli`` from this checkout, so this checkout's
code answers) into FOLDER/NAME/S/ (``--record``), or into a temporary folder and compares
each file with the recorded one byte for byte. Masked before comparing, and only these:
the wall-clock fields (``wall_time_s``, ``ipopt_wall_time_s``, ``build_time_s``,
``backend_time_s``: their numbers differ from run to run) and the checkout's own folder
in ``problem_file``. A flat object is laid out on one line where it fits in 100 characters,
so a wall-clock time of a different length can move a line break: where only that differs
(the data with the times set to 0, laid out again, is the same), the file is reported as the
same but for that. Exit status 1 on any other difference, naming the file and its first
differing lines.

The NLP's IPOPT runs have wall-time budgets (its "fast" settings first, then the
default ones): on a heavily loaded machine a run may hit one and take the other path,
which ``solve.attempts`` then shows; rerun such a file on a quieter machine.
"""

from __future__ import annotations

import argparse
import difflib
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: fields whose numbers are wall-clock times, different on every run
TIMING_FIELDS = ("wall_time_s", "ipopt_wall_time_s", "build_time_s", "backend_time_s")


def write_all(folder: Path, names: list[str], solvers: list[str]) -> None:
    for name in names:
        for solver in solvers:
            out = folder / name / solver
            done = subprocess.run([sys.executable, "-m", "optimizer.cli", "solve", name, "--solver", solver,
                                   "--out", str(out), "--no-figures"], cwd=ROOT, capture_output=True, text=True)
            print(f"{name}/{solver}: exit {done.returncode}", flush=True)
            if done.returncode != 0:
                print(done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "(no message)")


def masked(text: str) -> str:
    """``text`` with the wall-clock numbers and the checkout folder in problem_file replaced."""
    text = re.sub(r'("problem_file": ")[^"]*/(problems/[^"/]+")', r"\1<checkout>/\2", text)
    for key in TIMING_FIELDS:
        text = re.sub(rf'"{key}": -?[0-9.eE+-]+', f'"{key}": <time>', text)
    return text


def relaid(path: Path) -> str:
    """The file's data with every wall-clock time set to 0, laid out again as solution.json is."""
    from optimizer.solution.jsonform import dumps

    def zero(value):
        if isinstance(value, dict):
            return {k: 0.0 if k in TIMING_FIELDS and isinstance(v, float) else zero(v) for k, v in value.items()}
        if isinstance(value, list):
            return [zero(v) for v in value]
        return value

    data = zero(json.loads(path.read_text()))
    data["problem_file"] = masked(json.dumps({"problem_file": data.get("problem_file")}))
    return dumps(data)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--record", action="store_true", help="write the files instead of comparing")
    ap.add_argument("--solvers", default="recursion,qp,nlp")
    ap.add_argument("--problems", default=None, help="comma-separated (default: every shipped problem)")
    args = ap.parse_args()
    from problems import list_problems

    names = args.problems.split(",") if args.problems else [n for n, _, _ in list_problems()]
    solvers = args.solvers.split(",")
    if args.record:
        write_all(args.folder, names, solvers)
        return 0
    bad = 0
    with tempfile.TemporaryDirectory(prefix="mcsynth-files-") as tmp:
        write_all(Path(tmp), names, solvers)
        for name in names:
            for solver in solvers:
                key = f"{name}/{solver}"
                want, got = args.folder / key / "solution.json", Path(tmp) / key / "solution.json"
                if not want.exists() or not got.exists():
                    print(f"{key}: {'not recorded' if not want.exists() else 'not written'}")
                    bad += 1
                    continue
                a, b = masked(want.read_text()), masked(got.read_text())
                if a == b:
                    print(f"{key}: the same bytes ({len(b)} characters; wall-clock times masked)")
                    continue
                if relaid(want) == relaid(got):
                    print(f"{key}: the same bytes but for the line breaks of an object holding a wall-clock "
                          "time (its number's length decides whether the object fits on one line)")
                    continue
                bad += 1
                diff = [line for line in difflib.unified_diff(a.splitlines(), b.splitlines(), lineterm="", n=0)
                        if line[:1] in "+-" and not line.startswith(("+++", "---"))]
                print(f"{key}: DIFFERS in {len(diff)} lines, first: {[d[:120] for d in diff[:4]]}")
    total = len(names) * len(solvers)
    print(f"{total - bad} of {total} the same")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
