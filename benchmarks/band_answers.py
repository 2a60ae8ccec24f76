"""The feasible band's arrays on every shipped problem and on random geometries: record, then compare.

    python benchmarks/band_answers.py --record /tmp/band_before.npz   # on the code before
    python benchmarks/band_answers.py /tmp/band_before.npz            # on the code after

Cases: every shipped problem without a ``[motion]`` on the switch points of its recursion
plan (300 and 3000 grid points); 40 random wedge stances (contact places, normals,
friction, tension limits, start speed; 200 and 2000 points); 60 sets of random stages
straight through :func:`optimizer.fixed_geometry.band.reachability` (polygons, segments and empty points
mixed, random corner ratios and offsets). Each in both tiers of the band's kernels. The
feasible, reachable and controllable sets are compared to 1e-12 (relative to 1 + |b|,
NaN where NaN); exit status 1 on any difference. The comparison also counts the cases
whose arrays differ in any bit (the sign of a zero included).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def shipped_cases():
    from optimizer.fixed_geometry.programs import build_grid
    from optimizer.recursion.plan import plan
    from problems import list_problems, load_problem

    for name, _, _ in list_problems():
        problem = load_problem(name)
        if problem.motion is not None:
            continue
        switch = None
        if problem.search.switch_points:
            switch = [t.s for t in plan(problem).solution.transitions]
        for n in (300, 3000):
            grid = build_grid(problem, max(n, 20 * len(problem.phases)), switch)
            yield f"{name}/{n}", ("grid", grid)


def wedge_cases(count: int = 40):
    from builders import wedge_dict

    from optimizer.fixed_geometry.programs import build_grid
    from problems import problem_from_dict

    rng = np.random.default_rng(14)
    made = 0
    while made < count:
        d = wedge_dict(start={"s": 0.0, "speed": float(rng.choice([0.0, rng.uniform(0.0, 1.0)]))})
        d["contacts"]["board"]["position"] = [float(rng.uniform(-0.2, 0.2)), float(rng.uniform(0.3, 0.6))]
        d["contacts"]["board"]["normal_angle_deg"] = float(rng.uniform(10.0, 60.0))
        d["contacts"]["board"]["mu"] = float(rng.uniform(0.3, 1.0))
        d["contacts"]["rung"]["position"] = [float(rng.uniform(0.7, 1.0)), float(rng.uniform(0.1, 0.5))]
        d["contacts"]["rung"]["mu"] = float(rng.uniform(0.3, 1.0))
        t = float(rng.uniform(50.0, 2000.0))
        d["limits"]["tension"] = [-t, t] if rng.random() < 0.5 else [float(rng.uniform(-t, 0.0)), t]
        if rng.random() < 0.3:
            d["end"] = {"s": float(rng.uniform(0.2, 0.5)), "speed": float(rng.uniform(0.0, 1.0))}
        try:
            problem = problem_from_dict(d)
        except Exception:  # a random stance the schema refuses
            continue
        made += 1
        for n in (200, 2000):
            yield f"wedge{made}/{n}", ("grid", build_grid(problem, n))


def stage_cases(count: int = 60):
    from optimizer.fixed_geometry.band import Stages

    rng = np.random.default_rng(7)
    for c in range(count):
        n = int(rng.choice([5, 50, 400]))
        q = int(rng.integers(1, 12))
        au, ab = rng.normal(size=(n, q)), rng.normal(size=(n, q))
        a0 = rng.normal(size=(n, q)) + rng.uniform(0.0, 3.0)
        if c % 4:  # the origin (u, b) = (0, 0) mostly feasible: the passes run long
            a0 = np.abs(a0) + 0.05
            a0[rng.random((n, q)) < 0.002] = -0.1
        au[rng.random((n, q)) < 0.05] = 0.0
        ab[rng.random((n, q)) < 0.05] = 0.0
        mode = rng.choice([0, 1, 2], size=n, p=[0.7, 0.27, 0.03]).astype(np.int8)
        if c % 3 == 0:
            mode[:] = 0
        au[mode == 1] = 0.0
        ua, ub = np.where(mode == 1, rng.normal(size=n), 0.0), np.where(mode == 1, rng.normal(size=n), 0.0)
        b_lo = np.where(rng.random(n) < 0.1, rng.uniform(0.0, 1.0, n), 0.0)
        b_hi = rng.uniform(0.5, 4.0, n)
        b_hi[0] = b_lo[0] = 0.0 if c % 2 else b_lo[0]
        delta = rng.uniform(0.0, 0.05, n - 1)
        delta[rng.random(n - 1) < 0.03] = 0.0
        ratio = np.where(rng.random(n - 1) < 0.1, rng.uniform(0.5, 1.0, n - 1), 1.0)
        offset = np.where(rng.random(n - 1) < 0.1, rng.normal(0.0, 0.05, n - 1), 0.0)
        if c % 4:
            b_lo[:] = 0.0
            offset = np.abs(offset)
        yield f"stages{c}", ("stages", (Stages(mode, au, ab, a0, ua, ub, b_lo, b_hi), delta, ratio, offset))


def compute(kind, data):
    from optimizer.fixed_geometry.band import band_on_grid, reachability

    if kind == "grid":
        band = band_on_grid(data)
        return band.feasible, band.reachable, band.controllable
    return reachability(*data)


def run() -> dict[str, np.ndarray]:
    from optimizer.fixed_geometry.band import _KERNELS

    out = {}
    for cases in (shipped_cases(), wedge_cases(), stage_cases()):
        for name, (kind, data) in cases:
            for compiled in (False, True):
                with _KERNELS.forced(compiled):
                    X, L, K = compute(kind, data)
                tier = "compiled" if compiled else "python"
                out[f"{name}/{tier}"] = np.stack([X, L, K])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--record", action="store_true", help="write the arrays instead of comparing")
    args = ap.parse_args()
    got = run()
    if args.record:
        np.savez_compressed(args.file, **got)
        finite = sum(int(np.isfinite(v).sum()) for v in got.values())
        print(f"recorded {len(got)} cases ({finite} finite numbers) in {args.file}")
        return 0
    ref = dict(np.load(args.file))
    bad = 0
    if set(ref) != set(got):
        print(f"cases differ: missing {sorted(set(ref) - set(got))[:5]}, new {sorted(set(got) - set(ref))[:5]}")
        bad += 1
    worst, bits = 0.0, 0
    for key in sorted(set(ref) & set(got)):
        a, b = ref[key], got[key]
        bits += a.shape != b.shape or a.tobytes() != b.tobytes()
        if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
            print(f"{key}: shape or NaN pattern differs")
            bad += 1
            continue
        ok = ~np.isnan(a)
        err = float(np.max(np.abs(a[ok] - b[ok]) / (1.0 + np.abs(a[ok])), initial=0.0))
        worst = max(worst, err)
        if err > 1e-12:
            print(f"{key}: differs by {err:.3g}")
            bad += 1
    print(f"{len(got)} cases, worst relative difference {worst:.3g}, {bad} differing, {bits} not equal bit for bit")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
