"""Feasibility maps over tension and problem parameters (SPEC section 8; issue 5).

``mcsynth sweep PROBLEM --tension LO:HI:STEP [--param NAME=LO:HI:STEP ...]``
evaluates a grid of cells, one per combination of a tension value and of the
swept problem fields (``contacts.board.mu``, ``body.mass``,
``contacts.board.position[0]``, ``phases[1].apex.speed`` ...). A cell records
whether the maneuver is feasible, its margin (the smallest cone or bound
margin over the motion, negative where infeasible) and the constraint that
sets it, "contact:row@t".

How a cell is evaluated:

* a prescribed motion (``[motion]``: the swing, brachiation): every margin of
  the motion is affine in the tension (constant, or a profile scaled by the
  swept value), so one lower envelope of lines answers every tension value of
  a parameter combination at once (:func:`optimizer.tension.motion_lines`,
  :func:`optimizer.tension.lower_envelope`): about 10^4 cells in well under
  0.1 s;
* a free motion with fixed switch points: the fixed-geometry LP with the
  tension held at the cell's value, maximising the worst margin
  (:func:`optimizer.fixed_geometry.max_margin`).

Storage and scale: every cell is keyed by a hash of the problem, its
parameters and the code version, and is written once into one SQLite file
(``cells.sqlite`` in the output folder), each batch of results in one
transaction: a killed worker or driver loses nothing, and a rerun with the same
arguments computes only the missing cells. ``cells.csv`` and ``cells.json``
are exported from the store, with heat maps. Cells run on a local process pool
(``--workers``), or on an existing Dask cluster with ``--scheduler ADDRESS``
(Dask is imported only then: it is the optional "dist" extra).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import csv
import hashlib
import io
import itertools
import json
import logging
import math
import multiprocessing
import os
import pathlib
import re
import sqlite3
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.errors import McsynthError, ProblemError, SolverError
from optimizer.files import make_plain
from optimizer.output import check_out, mark

logger = logging.getLogger(__name__)

DB_FILE = "cells.sqlite"
#: Cells of one parameter combination evaluated by one task (one envelope, one commit).
CHUNK = 4096
#: Cells per task for problems solved by an LP per cell.
LP_CHUNK = 8
#: Times a broken process pool is rebuilt before the sweep gives up.
MAX_POOL_RESTARTS = 5
#: Source files whose text defines the "code version" of a cell.
_CODE_FILES = (
    "models/contacts.py", "models/force_rows.py", "models/multicontact.py", "models/paths.py",
    "models/single_contact.py", "optimizer/tension.py", "optimizer/fixed_geometry.py", "optimizer/sweep.py",
    "problems/schema.py",
)
_UNITS = {"mu": "-", "mass": "kg", "gravity": "m/s^2", "normal_angle_deg": "deg", "speed": "m/s",
          "position": "m", "f_min": "N", "f_max": "N", "max_reach": "m", "tension": "N", "s": "m",
          "value": "N m", "amplitude": "m", "period": "s", "center_s": "m", "corner_radius": "m"}


# ---------------------------------------------------------------------------
# specs


@dataclass(frozen=True)
class Axis:
    """One swept quantity: values lo, lo + step, ... up to hi (inclusive).

    Parameters
    ----------
    name: "tension" or a dotted problem field.
    lo, hi, step: in the field's unit; step > 0, lo <= hi.
    """

    name: str
    lo: float
    hi: float
    step: float

    @property
    def values(self) -> np.ndarray:
        n = int(math.floor((self.hi - self.lo) / self.step * (1 + 1e-12) + 1e-9)) + 1
        return np.array([float(f"{self.lo + i * self.step:.12g}") for i in range(n)])


def parse_range(text: str, where: str) -> tuple[float, float, float]:
    """``"LO:HI:STEP"`` -> (lo, hi, step); one-line :class:`ProblemError` otherwise."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ProblemError(where, f"must be LO:HI:STEP, got {text!r}")
    try:
        lo, hi, step = (float(p) for p in parts)
    except ValueError:
        raise ProblemError(where, f"must be three numbers LO:HI:STEP, got {text!r}") from None
    if not all(math.isfinite(v) for v in (lo, hi, step)):
        raise ProblemError(where, f"must be finite numbers, got {text!r}")
    if lo > hi:
        raise ProblemError(where, f"LO {lo:g} is above HI {hi:g}")
    if step <= 0:
        raise ProblemError(where, f"STEP must be > 0, got {step:g}")
    if (hi - lo) / step > 1e8:
        raise ProblemError(where, f"has {(hi - lo) / step:.3g} values; keep a sweep below 10^8 cells")
    return lo, hi, step


def parse_param(text: str) -> Axis:
    """``"NAME=LO:HI:STEP"`` -> :class:`Axis`."""
    if "=" not in text:
        raise ProblemError("--param", f"must be NAME=LO:HI:STEP, got {text!r}")
    name, rng = text.split("=", 1)
    name = name.strip()
    if not name:
        raise ProblemError("--param", f"needs a field name before '=', got {text!r}")
    return Axis(name, *parse_range(rng, f"--param {name}"))


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Parameters
    ----------
    tension: the tension axis [N] (or the scale of ``profile`` [-]).
    params: further axes over problem fields.
    profile: (t [s], tension [N]) arrays of a profile to scale, or None for a constant tension.
    samples: samples over a prescribed motion.
    grid_points: grid of the LP for free-motion problems (None: its default).
    switch_s: [m] switch points for free-motion problems that free them.
    """

    tension: Axis
    params: tuple[Axis, ...] = ()
    profile: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    samples: int = 401
    grid_points: int | None = None
    switch_s: tuple[float, ...] | None = None

    def describe(self) -> dict[str, Any]:
        return {
            "tension": [self.tension.lo, self.tension.hi, self.tension.step],
            "params": {a.name: [a.lo, a.hi, a.step] for a in self.params},
            "profile": self.profile, "samples": self.samples, "grid_points": self.grid_points,
            "switch_s": self.switch_s,
        }


def read_profile(path: str | os.PathLike) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A tension profile CSV with columns t [s] and tension [N]."""
    p = pathlib.Path(path)
    try:
        rows = list(csv.DictReader(p.open(newline="")))
    except OSError as exc:
        raise ProblemError("--profile", f"{p} cannot be read: {exc.strerror or exc}") from None
    if not rows or not {"t", "tension"} <= set(rows[0]):
        raise ProblemError("--profile", f"{p} needs columns t and tension")
    try:
        t = tuple(float(r["t"]) for r in rows)
        v = tuple(float(r["tension"]) for r in rows)
    except ValueError as exc:
        raise ProblemError("--profile", f"{p}: {exc}") from None
    if len(t) < 2 or any(b <= a for a, b in zip(t, t[1:], strict=False)):
        raise ProblemError("--profile", f"{p}: t must have at least 2 strictly increasing values")
    if not all(math.isfinite(x) for x in t + v):
        raise ProblemError("--profile", f"{p}: values must be finite")
    return t, v


# ---------------------------------------------------------------------------
# overrides by field name


_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


def _lookup(raw: Any, name: str) -> Any:
    node = raw
    for part in name.split("."):
        m = re.match(r"^([^\[\]]+)((?:\[\d+\])*)$", part)
        if m is None or not isinstance(node, dict) or m.group(1) not in node:
            return None
        node = node[m.group(1)]
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            if not isinstance(node, list) or int(idx) >= len(node):
                return None
            node = node[int(idx)]
    return node


def override_for(raw: dict, name: str, value: float) -> dict[str, Any]:
    """The ``Problem.with_overrides`` mapping that sets field ``name`` to ``value``.

    A trailing index into a list of numbers (``contacts.board.position[0]``,
    a contact coordinate) replaces that entry of the list.
    """
    m = _INDEXED.match(name)
    if m is not None:
        base = _lookup(raw, m.group(1))
        if isinstance(base, list) and base and all(isinstance(v, (int, float)) for v in base):
            k = int(m.group(2))
            if k >= len(base):
                raise ProblemError(name, f"has no entry {k} ({m.group(1)} has {len(base)})")
            new = list(base)
            new[k] = float(value)
            return {m.group(1): new}
    return {name: float(value)}


def apply_params(problem: Any, params: dict[str, float]) -> Any:
    """The problem with swept fields set (validated again from scratch)."""
    if not params:
        return problem
    overrides: dict[str, Any] = {}
    for name, value in params.items():
        overrides.update(override_for(problem.raw, name, value))
    return problem.with_overrides(overrides)


# ---------------------------------------------------------------------------
# keys


def code_version() -> str:
    """A hash of the package version and of the source of every module a cell depends on."""
    root = pathlib.Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    try:
        from importlib.metadata import version

        h.update(version("mcsynth").encode())
    except Exception:  # an uninstalled tree still has its sources
        h.update(b"unversioned")
    for rel in _CODE_FILES:
        f = root / rel
        h.update(rel.encode())
        h.update(f.read_bytes() if f.is_file() else b"absent")
    return h.hexdigest()[:16]


def problem_hash(problem: Any) -> str:
    """A hash of the problem's content (its parsed file), not of where it lies."""
    text = json.dumps(problem.raw, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cell_key(base: dict[str, Any], params: dict[str, float], tension: float) -> str:
    """The key of one cell: problem, parameters, tension, evaluation settings, code."""
    return cell_keys(base, params, [tension])[0]


def cell_keys(base: dict[str, Any], params: dict[str, float], tensions: Sequence[float]) -> list[str]:
    """Keys of the cells of one parameter combination (the shared part is serialised once)."""
    prefix = json.dumps({**base, "params": {k: repr(float(v)) for k, v in sorted(params.items())}},
                        sort_keys=True, default=str).encode()
    out = []
    for t in tensions:
        h = hashlib.sha256(prefix)
        h.update(b"|tension=" + repr(float(t)).encode())
        out.append(h.hexdigest()[:24])
    return out


# ---------------------------------------------------------------------------
# tasks


@dataclass(frozen=True)
class Task:
    """A batch of cells sharing their problem fields, sent to a worker (picklable)."""

    raw: dict
    source: str | None
    params: dict[str, float]
    tensions: tuple[float, ...]
    keys: tuple[str, ...]
    profile: tuple[tuple[float, ...], tuple[float, ...]] | None
    samples: int
    grid_points: int | None
    switch_s: tuple[float, ...] | None


def _problem_of(task: Task) -> Any:
    from problems.schema import problem_from_dict

    base = problem_from_dict(task.raw, None if task.source is None else pathlib.Path(task.source))
    return apply_params(base, task.params)


def evaluate_task(task: Task) -> list[dict[str, Any]]:
    """Evaluate every cell of a task; an error in the problem makes its cells "error", not a crash."""
    out = []
    try:
        problem = _problem_of(task)
        tol = 1e-6 * problem.body.mass * problem.body.gravity
        if problem.motion is not None:
            from optimizer.tension import lower_envelope, motion_lines

            profile = None
            if task.profile is not None:
                pt, pv = (np.asarray(v, float) for v in task.profile)
                profile = lambda t: np.interp(t, pt, pv)  # noqa: E731
            lines = motion_lines(problem, task.samples, profile)
            margin, line = lower_envelope(lines.intercept, lines.slope, np.asarray(task.tensions))
            reach_ok = lines.reach_margin >= -1e-6
            for key, t, mg, ln in zip(task.keys, task.tensions, margin, line, strict=True):
                feasible = bool(mg >= -tol and reach_ok)
                binding = lines.label(int(ln)) if reach_ok or mg < -tol else lines.reach_where
                out.append(_cell(key, t, feasible, float(mg), binding, "feasible" if feasible else "infeasible",
                                 lines.reach_margin))
        else:
            from optimizer.fixed_geometry import max_margin

            # Where the problem frees the switch points, the given ones are estimates: a switch
            # between two fixed phase curves (fixed apex speeds) goes to where they cross.
            window = math.inf if problem.search.switch_points else 0.0
            for key, t in zip(task.keys, task.tensions, strict=True):
                mg, binding, status = max_margin(problem, t, task.grid_points, task.switch_s, switch_window=window)
                feasible = bool(math.isfinite(mg) and mg >= -tol and status.value == "optimal")
                out.append(_cell(key, t, feasible, mg, binding, "feasible" if feasible else status.value, math.inf))
    except McsynthError as exc:
        message = str(exc).splitlines()[0]
        return [_cell(k, t, False, math.nan, message, "error", math.nan) for k, t in
                zip(task.keys, task.tensions, strict=True)]
    return out


def _cell(key, tension, feasible, margin, binding, status, reach) -> dict[str, Any]:
    return {"key": key, "tension": float(tension), "feasible": bool(feasible), "margin_N": float(margin),
            "binding": str(binding), "status": status, "reach_margin_m": float(reach)}


# ---------------------------------------------------------------------------
# the store


class CellStore:
    """One SQLite file holding every cell ever computed in a sweep folder.

    Each batch is committed in one transaction, so a cell is there whole or not
    at all; a key is written once (a rerun never recomputes it).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        mark(self.path.parent, "sweep")
        self.conn = sqlite3.connect(self.path)
        with self.conn:
            # WAL with synchronous=NORMAL: a commit is atomic and survives a killed process
            # (only a power cut may lose the last commits); one fsync per commit would
            # otherwise dominate a sweep of closed-form cells.
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            self.conn.execute(
                "CREATE TABLE IF NOT EXISTS cells (key TEXT PRIMARY KEY, params TEXT, tension REAL, "
                "feasible INTEGER, margin_N REAL, binding TEXT, status TEXT, reach_margin_m REAL, "
                "computed_at REAL)"
            )

    def close(self) -> None:
        self.conn.close()

    def _keys_table(self, keys: Sequence[str]) -> None:
        self.conn.execute("CREATE TEMP TABLE IF NOT EXISTS wanted (key TEXT PRIMARY KEY)")
        self.conn.execute("DELETE FROM wanted")
        self.conn.executemany("INSERT OR IGNORE INTO wanted VALUES (?)", ((k,) for k in keys))

    def existing(self, keys: Iterable[str]) -> set[str]:
        self._keys_table(list(keys))
        return {r[0] for r in self.conn.execute("SELECT cells.key FROM cells JOIN wanted USING (key)")}

    def put(self, params: dict[str, float], cells: Sequence[dict[str, Any]]) -> None:
        now = time.time()
        p = json.dumps(params, sort_keys=True)
        with self.conn:
            self.conn.executemany(
                "INSERT OR IGNORE INTO cells VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [(c["key"], p, c["tension"], int(c["feasible"]), _nan_to_none(c["margin_N"]), c["binding"],
                  c["status"], _nan_to_none(c["reach_margin_m"]), now) for c in cells],
            )

    def get(self, keys: Sequence[str]) -> dict[str, dict[str, Any]]:
        self._keys_table(keys)
        out: dict[str, dict[str, Any]] = {}
        q = ("SELECT key, tension, feasible, margin_N, binding, status, reach_margin_m "
             "FROM cells JOIN wanted USING (key)")
        for r in self.conn.execute(q):
            out[r[0]] = {"key": r[0], "tension": r[1], "feasible": bool(r[2]),
                         "margin_N": math.nan if r[3] is None else r[3], "binding": r[4], "status": r[5],
                         "reach_margin_m": math.inf if r[6] is None else r[6]}
        return out


def _nan_to_none(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


# ---------------------------------------------------------------------------
# running


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    out: the sweep folder.
    total, computed, reused: cells in the sweep, computed now, found in the store.
    cells: every cell in sweep order (dicts as in cells.json).
    wall_time: [s].
    files: files written.
    """

    out: pathlib.Path
    total: int
    computed: int
    reused: int
    cells: list[dict[str, Any]]
    wall_time: float
    files: list[pathlib.Path] = field(default_factory=list)


def _plan(problem: Any, spec: SweepSpec) -> tuple[list[tuple[dict[str, float], list[float], list[str]]], dict]:
    base = {"problem": problem_hash(problem), "code": code_version(), "profile": spec.profile,
            "samples": spec.samples if problem.motion is not None else None,
            "grid_points": spec.grid_points if problem.motion is None else None,
            "switch_s": spec.switch_s if problem.motion is None else None}
    tensions = spec.tension.values.tolist()
    combos = []
    for values in itertools.product(*(a.values.tolist() for a in spec.params)):
        params = {a.name: v for a, v in zip(spec.params, values, strict=True)}
        keys = cell_keys(base, params, tensions)
        combos.append((params, tensions, keys))
    return combos, base


def _validate(problem: Any, spec: SweepSpec) -> None:
    """Fail fast, in one line, on a bad field name or a value the schema refuses."""
    for axis in spec.params:
        for v in (axis.lo, axis.hi):
            apply_params(problem, {axis.name: v})
    if problem.motion is None:
        from optimizer.fixed_geometry import _switch_points

        try:
            _switch_points(problem, spec.switch_s)
        except SolverError as exc:
            raise ProblemError("--switch-s", str(exc)) from None


def run_sweep(
    problem: Any,
    spec: SweepSpec,
    out: str | os.PathLike,
    workers: int = 1,
    scheduler: Any = None,
    progress: bool = True,
    evaluate: Callable[[Task], list[dict[str, Any]]] | None = None,
    chunk: int | None = None,
    plots: bool = True,
) -> SweepResult:
    """Run (or resume) a sweep and export its cells.

    Parameters
    ----------
    problem: the problem (a :class:`problems.schema.Problem`).
    spec: the axes and settings.
    out: the sweep folder (created); its ``cells.sqlite`` is the store.
    workers: processes of the local pool; 1 runs in this process.
    scheduler: a Dask scheduler address (or a ``distributed.Client``); then
        Dask runs the cells and ``workers`` is ignored.
    progress: show a progress bar (rate and ETA) on stderr.
    evaluate: the task function (default :func:`evaluate_task`); must be
        picklable for a pool or a cluster.
    chunk: cells per task (default 4096 for a motion, 8 for LP cells).
    plots: write the heat maps.
    """
    start = time.perf_counter()
    _validate(problem, spec)
    evaluate = evaluate_task if evaluate is None else evaluate
    out = pathlib.Path(out)
    store = CellStore(out / DB_FILE)
    try:
        combos, _ = _plan(problem, spec)
        size = chunk or (CHUNK if problem.motion is not None else LP_CHUNK)
        tasks: list[Task] = []
        total = 0
        reused = 0
        for params, tensions, keys in combos:
            total += len(keys)
            have = store.existing(keys)
            reused += len(have)
            todo = [(t, k) for t, k in zip(tensions, keys, strict=True) if k not in have]
            for i in range(0, len(todo), size):
                part = todo[i : i + size]
                tasks.append(Task(problem.raw, None if problem.source is None else str(problem.source), params,
                                  tuple(t for t, _ in part), tuple(k for _, k in part), spec.profile,
                                  spec.samples, spec.grid_points, spec.switch_s))
        todo_cells = sum(len(t.keys) for t in tasks)
        logger.info("sweep of %s: %d cells, %d in the store, %d to compute in %d tasks",
                    problem.name, total, reused, todo_cells, len(tasks))
        bar = _progress(todo_cells, progress)
        try:
            if scheduler is not None:
                _run_dask(tasks, evaluate, store, bar, scheduler)
            elif workers > 1 and len(tasks) > 1:
                _run_pool(tasks, evaluate, store, bar, workers)
            else:
                for task in tasks:
                    store.put(task.params, evaluate(task))
                    bar.update(len(task.keys))
        finally:
            bar.close()
        cells = []
        got = store.get([k for _, _, keys in combos for k in keys])
        for params, _, keys in combos:
            missing = [k for k in keys if k not in got]
            if missing:
                raise SolverError(f"{len(missing)} cells are missing from the store after the sweep; rerun to resume")
            for k in keys:
                cells.append({**params, **got[k]})
        files = _export(out, problem, spec, cells, plots)
    finally:
        store.close()
    return SweepResult(out, total, todo_cells, reused, cells, time.perf_counter() - start, files)


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, show: bool):
    if not show or total == 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="cell", unit_scale=True, dynamic_ncols=True, file=sys.stderr,
                desc="sweep", smoothing=0.1)


def _pool(workers: int) -> cf.ProcessPoolExecutor:
    methods = multiprocessing.get_all_start_methods()
    # fork starts a worker in milliseconds with every module already imported.
    ctx = multiprocessing.get_context("fork" if "fork" in methods else None)
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx)


def _run_pool(tasks: list[Task], evaluate, store: CellStore, bar, workers: int) -> None:
    pending = deque(tasks)
    restarts = 0
    while pending:
        pool = _pool(workers)
        inflight: dict[cf.Future, Task] = {}
        broken = False
        try:
            while (pending or inflight) and not broken:
                while pending and len(inflight) < 2 * workers:
                    task = pending.popleft()
                    try:
                        inflight[pool.submit(evaluate, task)] = task
                    except cf.process.BrokenProcessPool:  # a worker died since the last wait
                        pending.appendleft(task)
                        broken = True
                        break
                if broken:
                    break
                done, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    task = inflight.pop(fut)
                    try:
                        cells = fut.result()
                    except cf.process.BrokenProcessPool:
                        pending.appendleft(task)
                        broken = True
                        continue
                    store.put(task.params, cells)
                    bar.update(len(task.keys))
        finally:
            if broken:
                pending.extendleft(inflight.values())
                inflight.clear()
            pool.shutdown(wait=not broken, cancel_futures=True)
        if broken:
            restarts += 1
            logger.warning("a sweep worker died; %d tasks go to a new pool (restart %d)", len(pending), restarts)
            if restarts > MAX_POOL_RESTARTS:
                raise SolverError(
                    f"sweep workers died {restarts} times; {sum(len(t.keys) for t in pending)} cells remain "
                    "(every finished cell is stored: rerun to resume)"
                )


def _run_dask(tasks: list[Task], evaluate, store: CellStore, bar, scheduler: Any) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:  # the optional "dist" extra
        raise SolverError("--scheduler needs Dask: pip install 'mcsynth[dist]'") from None
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout=30) if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise SolverError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        by_key = {}
        futures = []
        for task in tasks:
            key = "mcsynth-sweep-" + hashlib.sha256("".join(task.keys).encode()).hexdigest()[:20]
            fut = client.submit(evaluate, task, key=key, retries=3)
            by_key[fut.key] = task
            futures.append(fut)
        for fut in as_completed(futures):
            task = by_key[fut.key]
            cells = fut.result()
            store.put(task.params, cells)
            bar.update(len(task.keys))
            fut.release()
    finally:
        if own:
            client.close()


# ---------------------------------------------------------------------------
# export


def _atomic_write(path: pathlib.Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        make_plain(tmp)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def unit_of(name: str) -> str:
    """The unit of a swept field, from its last key ("contacts.board.mu" -> "-")."""
    last = re.sub(r"\[\d+\]$", "", name.split(".")[-1])
    return _UNITS.get(last, "?")


def _export(out: pathlib.Path, problem: Any, spec: SweepSpec, cells: list[dict[str, Any]], plots: bool):
    names = [a.name for a in spec.params]
    columns = [*names, "tension", "feasible", "margin_N", "binding", "status", "key", "reach_margin_m"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for c in cells:
        w.writerow([c[k] if not isinstance(c[k], bool) else str(c[k]).lower() for k in columns])
    files = [out / "cells.csv", out / "cells.json"]
    _atomic_write(files[0], buf.getvalue())
    head = {"problem": problem.name, "spec": spec.describe(), "tension_unit": "-" if spec.profile else "N",
            "columns": columns}
    # One cell per line: readable, and each line goes through json's C encoder.
    lines = [json.dumps({k: (None if isinstance(c[k], float) and not math.isfinite(c[k]) else c[k])
                         for k in columns}, allow_nan=False) for c in cells]
    text = json.dumps(head, allow_nan=False)[:-1] + ', "cells": [\n' + ",\n".join(lines) + "\n]}\n"
    _atomic_write(files[1], text)
    if plots:
        files += _heatmaps(out, problem, spec, cells)
        if problem.motion is not None and not spec.params:
            files += _tension_band(out, problem, spec)
    return files


def _heatmaps(out: pathlib.Path, problem: Any, spec: SweepSpec, cells: list[dict[str, Any]]) -> list[pathlib.Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_label = "tension scale [-]" if spec.profile else "tension f_t [N]"
    tv = spec.tension.values
    margin = np.array([c["margin_N"] for c in cells], float)
    files = []
    if not spec.params:
        fig, ax = plt.subplots(figsize=(7, 3.8))
        ok = np.array([c["feasible"] for c in cells])
        ax.plot(tv, margin, color="k", lw=1.2, label="worst margin")
        ax.fill_between(tv, np.nanmin(margin), np.nanmax(margin), where=ok, color="tab:green", alpha=0.15,
                        label="feasible", step="mid")
        ax.axhline(0.0, color="tab:red", lw=0.7, ls="--")
        ax.set_xlabel(t_label)
        ax.set_ylabel("worst margin over the motion [N]")
        ax.set_title(f"{problem.name}: feasibility against tension")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        path = out / "heatmap.png"
        _save(fig, path)
        return [path]
    shape = [a.values.size for a in spec.params] + [tv.size]
    grid = margin.reshape(shape)
    for i, axis in enumerate(spec.params):
        others = tuple(k for k in range(len(spec.params)) if k != i)
        with np.errstate(all="ignore"):
            best = np.nanmax(grid, axis=others) if others else grid
        fig, ax = plt.subplots(figsize=(7, 4.5))
        pv = axis.values
        lim = np.nanmax(np.abs(best)) if np.isfinite(best).any() else 1.0
        im = ax.pcolormesh(tv, pv, best, shading="nearest", cmap="RdYlGn", vmin=-lim, vmax=lim)
        if best.shape[0] > 1 and best.shape[1] > 1 and np.nanmin(best) < 0 < np.nanmax(best):
            ax.contour(tv, pv, best, levels=[0.0], colors="k", linewidths=1.0)
        fig.colorbar(im, ax=ax, label="worst margin [N] (> 0 feasible)")
        ax.set_xlabel(t_label)
        ax.set_ylabel(f"{axis.name} [{unit_of(axis.name)}]")
        extra = " (best over the other parameters)" if others else ""
        ax.set_title(f"{problem.name}: feasibility map{extra}", fontsize=10)
        path = out / ("heatmap.png" if i == 0 else f"heatmap_{re.sub(r'[^A-Za-z0-9_.-]', '_', axis.name)}.png")
        _save(fig, path)
        files.append(path)
    return files


def _tension_band(out: pathlib.Path, problem: Any, spec: SweepSpec) -> list[pathlib.Path]:
    """The feasible tension over time of the (unswept) motion: tension_interval.json and its plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from optimizer.tension import motion_tension_interval

    ti = motion_tension_interval(problem, spec.samples)
    path_json = out / "tension_interval.json"
    _atomic_write(path_json, json.dumps(ti, indent=1, allow_nan=False) + "\n")
    t = np.array(ti["t"], float)
    lo = np.array([np.nan if v is None else v for v in ti["lo"]], float)
    hi = np.array([np.nan if v is None else v for v in ti["hi"]], float)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ok = lo <= hi
    ax.fill_between(t, np.where(ok, lo, np.nan), np.where(ok, hi, np.nan), color="tab:green", alpha=0.3,
                    label="feasible tension", lw=0)
    ax.plot(t, lo, color="tab:blue", lw=0.8, label="lower bound")
    ax.plot(t, hi, color="tab:red", lw=0.8, label="upper bound")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("tension f_t [N]")
    ax.set_title(f"{problem.name}: feasible tension over the motion (closed form)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path_png = out / "tension_band.png"
    _save(fig, path_png)
    return [path_json, path_png]


def _save(fig, path: pathlib.Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    make_plain(tmp)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


# ---------------------------------------------------------------------------
# command line


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mcsynth sweep``."""
    parser.add_argument("problem", help="a shipped problem name or a TOML path")
    parser.add_argument("--tension", required=True, metavar="LO:HI:STEP",
                        help="tension values [N] (with --profile: scale factors of the profile); a range "
                             "starting below zero needs '=': --tension=-400:-100:150")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=LO:HI:STEP",
                        help="a numeric problem field to sweep, e.g. contacts.board.mu=0.4:0.8:0.1, "
                             "contacts.board.position[0]=-0.05:0.05:0.01 (repeatable)")
    parser.add_argument("--profile", metavar="CSV", help="a tension profile (columns t, tension) to scale")
    parser.add_argument("--out", metavar="DIR", help="sweep folder (default results/<problem>/sweep)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: the number of CPUs)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster")
    parser.add_argument("--samples", type=int, default=401, help="samples over a prescribed motion")
    parser.add_argument("--grid-points", type=int, default=None, help="LP grid points (free-motion problems)")
    parser.add_argument("--switch-s", metavar="S1,S2,...", help="switch points [m] where the problem frees them")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """A :class:`SweepSpec` from parsed arguments; one-line errors on bad specs."""
    tension = Axis("tension", *parse_range(args.tension, "--tension"))
    params = tuple(parse_param(p) for p in args.param)
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise ProblemError("--param", f"names a field twice: {', '.join(names)}")
    if args.samples < 2:
        raise ProblemError("--samples", f"must be >= 2, got {args.samples}")
    switch = None
    if args.switch_s:
        try:
            switch = tuple(float(v) for v in args.switch_s.split(","))
        except ValueError:
            raise ProblemError("--switch-s", f"must be numbers separated by commas, got {args.switch_s!r}") from None
    profile = read_profile(args.profile) if args.profile else None
    return SweepSpec(tension, params, profile, args.samples, args.grid_points, switch)


def run(args: argparse.Namespace) -> int:
    """``mcsynth sweep``: run the sweep, print a summary; 0 on success."""
    from problems.loader import load_problem

    problem = load_problem(args.problem)
    spec = spec_from_args(args)
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise ProblemError("--workers", f"must be >= 1, got {workers}")
    out = pathlib.Path(args.out) if args.out else pathlib.Path("results") / problem.name / "sweep"
    check_out(out)  # before any cell: a folder that is not ours is never written into
    res = run_sweep(problem, spec, out, workers=workers, scheduler=args.scheduler, progress=not args.no_progress)
    n_ok = sum(c["feasible"] for c in res.cells)
    print(f"{problem.name}: {res.total} cells ({res.computed} computed, {res.reused} from the store) "
          f"in {res.wall_time:.2f} s; {n_ok} feasible")
    if not spec.params:
        ok = [c["tension"] for c in res.cells if c["feasible"]]
        unit = "" if spec.profile else " N"
        if ok:
            print(f"  feasible {'scale' if spec.profile else 'tension'}: {min(ok):g} to {max(ok):g}{unit}"
                  + (" (not contiguous)" if len(ok) != round((max(ok) - min(ok)) / spec.tension.step) + 1 else ""))
        else:
            worst = max(res.cells, key=lambda c: c["margin_N"] if math.isfinite(c["margin_N"]) else -math.inf)
            print(f"  no feasible value; best margin {worst['margin_N']:.4g} N at {worst['tension']:g}, "
                  f"binding {worst['binding']}")
    print(f"  wrote {', '.join(str(f) for f in res.files)}")
    return 0
