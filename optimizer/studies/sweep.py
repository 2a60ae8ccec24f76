"""Feasibility maps over tension and problem parameters (docs/physics.md §8; issues 5, 15).

``mcsynth sweep PROBLEM --tension LO:HI:STEP [--param NAME=LO:HI:STEP ...]``
evaluates a grid of cells, one per combination of a tension value and of the
swept problem fields (``contacts.board.mu``, ``body.mass``,
``contacts.board.position[0]``, ``phases[1].apex.speed`` ...). A cell records
whether the maneuver is feasible, its margin (the smallest cone or bound
margin over the motion, negative where infeasible) and the constraint that
sets it, "contact:row@t" (columns: :mod:`optimizer.studies.sweep_store`).

How a cell is evaluated:

* a prescribed motion (``[motion]``: the swing, brachiation): every margin of
  the motion is affine in the tension (constant, or a profile scaled by the
  swept value), so one lower envelope of lines answers every tension value of
  a parameter combination at once (:func:`optimizer.fixed_geometry.motion.motion_lines`,
  :func:`optimizer.fixed_geometry.motion.lower_envelope`): about a microsecond a cell;
* a free motion with fixed switch points: the fixed-geometry LP with the
  tension held at the cell's value, maximising the worst margin
  (:func:`optimizer.fixed_geometry.programs.max_margin`): milliseconds a cell.

Scale: the cells of one parameter combination (a *group*, keyed by a hash of
the problem, its parameters, the evaluation settings and the code version)
travel as numpy columns, never as one object a cell. Tasks are made lazily
from the store's answer to "which tension values of this group are there?",
run in this process, on a local process pool (``--workers``) or on a Dask
cluster (``--scheduler ADDRESS``; :mod:`optimizer.runtime.executor`), and each result
is committed to ``cells.sqlite`` in one transaction as it arrives: a killed
worker or driver loses nothing committed, and a rerun computes only what is
missing. The exports stream from the store in sweep order: ``cells.parquet``
for large sweeps, ``cells.csv`` for small ones, ``cells.json`` for the
smallest or on request (``--format``), the heat maps from a reduced grid
(:mod:`optimizer.figures.sweep`), and ``sweep.json``, the manifest naming
every file of the folder. A rerun writes the folder whole: files of an
earlier sweep there that this one does not write are removed.

Reading a sweep back: :func:`optimizer.studies.sweep_store.read_cells` /
:func:`optimizer.studies.sweep_store.iter_cells` (numpy arrays by column, a batch at a
time), or the Parquet/CSV file with any table library.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import math
import os
import pathlib
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.errors import McsynthError, ProblemError
from optimizer.figures import sweep as figs
from optimizer.figures.sweep import _pyplot, write_text
from optimizer.io.output import mark
from optimizer.runtime.executor import connect, run_tasks
from optimizer.studies.sweep_cells import Part, Task, code_version, evaluate_task, group_key, lp_geometry, problem_hash
from optimizer.studies.sweep_spec import Axis, SweepSpec, apply_params
from optimizer.studies.sweep_store import (
    CELL_COLUMNS,
    DB_FILE,
    FORMAT_FILES,
    MANIFEST,
    CellBatch,
    CellStore,
    commit_sinks,
    discard_sinks,
    iter_cells,
    open_sinks,
    read_cells,
    record_batch,
)

logger = logging.getLogger(__name__)

__all__ = ["DB_FILE", "CELL_COLUMNS", "Axis", "SweepSpec", "SweepResult", "run_sweep", "read_cells", "evaluate_task"]

#: Cells a task of a prescribed motion evaluates (one envelope per parameter combination).
CHUNK = 65536
#: Cells per task for problems solved by an LP per cell (tens of ms each: Ctrl-C waits for
#: the tasks the workers have begun).
LP_CHUNK = 2
#: [s] results arriving within this time are committed in one transaction.
COMMIT_EVERY = 0.5
#: Parameter combinations one task may carry.
MAX_PARTS = 64
#: Cells the export reads from the store at a time.
EXPORT_ROWS = 1 << 17
#: ``--format auto``: Parquet above this many cells, else CSV ...
PARQUET_ABOVE = 100_000
#: ... and JSON too up to this many.
JSON_UP_TO = 10_000
_UNITS = {"mu": "-", "mass": "kg", "gravity": "m/s^2", "normal_angle_deg": "deg", "speed": "m/s",
          "position": "m", "f_min": "N", "f_max": "N", "max_reach": "m", "tension": "N", "s": "m",
          "value": "N m", "amplitude": "m", "period": "s", "center_s": "m", "corner_radius": "m"}
#: Files a sweep writes besides the store (a rerun removes the ones it does not write again).
_OUTPUT_NAMES = re.compile(r"^(cells\.(csv|json|parquet)|heatmap(_.*)?\.png|tension_band\.png|tension_interval\.json"
                           r"|sweep\.json|report\.html)$")


# ---------------------------------------------------------------------------
# planning


def _base(problem: Any, spec: SweepSpec) -> dict[str, Any]:
    return {"problem": problem_hash(problem), "code": code_version(), "profile": spec.profile,
            "samples": spec.samples if problem.motion is not None else None,
            "grid_points": spec.grid_points if problem.motion is None else None,
            "switch_s": spec.switch_s if problem.motion is None else None}


def _groups(spec: SweepSpec, base: dict[str, Any]) -> Iterator[tuple[int, dict[str, float], str]]:
    """(index, field values, key) of every parameter combination, in sweep order (the last field fastest)."""
    for i, values in enumerate(itertools.product(*(a.values.tolist() for a in spec.params))):
        params = {a.name: v for a, v in zip(spec.params, values, strict=True)}
        yield i, params, group_key(base, params)


def _todo(
    store: CellStore, spec: SweepSpec, base: dict[str, Any]
) -> Iterator[tuple[str, dict[str, float], np.ndarray]]:
    """(key, field values, tension values not in the store) by window of :data:`EXPORT_ROWS` values."""
    for _, params, key in _groups(spec, base):
        fresh = not store.has_group(key)
        for _, want in spec.tension.windows(EXPORT_ROWS):
            if fresh:
                yield key, params, want
                continue
            have = store.stored_tensions(key, float(want[0]), float(want[-1]))
            todo = want[~np.isin(want, have)] if have.size else want
            if todo.size:
                yield key, params, todo


def _tasks(problem: Any, spec: SweepSpec, todo: Iterator[tuple[str, dict[str, float], np.ndarray]],
           chunk: int) -> Iterator[Task]:
    """Tasks of at most ``chunk`` cells (a group's cells split, small groups packed together)."""
    source = None if problem.source is None else str(problem.source)
    parts: list[Part] = []
    n = 0

    def task() -> Task:
        return Task(problem.raw, source, tuple(parts), spec.profile, spec.samples, spec.grid_points, spec.switch_s)

    for key, params, tensions in todo:
        for i in range(0, tensions.size, chunk):
            piece = tensions[i : i + chunk]
            if parts and (n + piece.size > chunk or len(parts) >= MAX_PARTS):
                yield task()
                parts, n = [], 0
            parts.append(Part(key, params, piece))
            n += piece.size
    if parts:
        yield task()


_APEX_SPEED = re.compile(r"^phases\[\d+\]\.apex\.speed$")


def has_tension(problem: Any) -> bool:
    """Whether a phase has two contacts, the tension between them being what a sweep varies."""
    return any(len(ph.contacts) == 2 for ph in problem.phases)


def _validate(problem: Any, spec: SweepSpec) -> None:
    """Fail fast, in one line, on a bad field name, a value the schema refuses, or an option
    that would change nothing."""
    for axis in spec.params:
        if _APEX_SPEED.match(axis.name) and problem.search.apex_speed is not None and problem.motion is None:
            raise ProblemError(f"--param {axis.name}", "has no effect: [search] apex_speed frees every apex speed "
                                                       "(each LP cell chooses them); remove it from the problem's "
                                                       "[search] to sweep a fixed apex speed")
        for v in (axis.lo, axis.hi):
            apply_params(problem, {axis.name: v})
    if problem.motion is not None:
        for option, value in (("--grid-points", spec.grid_points), ("--switch-s", spec.switch_s)):
            if value is not None:
                raise ProblemError(option, f"has no effect: problem {problem.name} prescribes its motion ([motion]); "
                                           "its cells are evaluated at --samples samples")
        return
    if spec.switch_s is not None and not problem.search.switch_points:
        raise ProblemError("--switch-s", f"has no effect: problem {problem.name} fixes its switch points (the "
                                         "phases' s_end); sweep them with --param phases[i].s_end=LO:HI:STEP")
    if spec.grid_points is not None and spec.grid_points < 1:
        raise ProblemError("--grid-points", f"must be >= 1, got {spec.grid_points}")
    first = apply_params(problem, {a.name: a.lo for a in spec.params})
    try:
        lp_geometry(first, spec.grid_points, spec.switch_s)
    except McsynthError as exc:
        text = str(exc).splitlines()[0].replace("pass switch_s", "give --switch-s").replace("switch_s needs", "needs")
        if text.startswith("grid_points "):
            raise ProblemError("--grid-points", text[len("grid_points "):]) from None
        if "switch" in text:
            raise ProblemError("--switch-s", text) from None
        raise


def formats_for(total: int, requested: Sequence[str] | str = "auto") -> list[str]:
    """The tables to export: ``auto`` is Parquet above :data:`PARQUET_ABOVE` cells, else CSV,
    with JSON too up to :data:`JSON_UP_TO` cells."""
    wanted = [requested] if isinstance(requested, str) else list(requested)
    out: list[str] = []
    for fmt in wanted:
        if fmt == "auto":
            auto = ["parquet"] if total > PARQUET_ABOVE else ["csv"]
            out += auto + (["json"] if total <= JSON_UP_TO else [])
        elif fmt in FORMAT_FILES:
            out.append(fmt)
        else:
            raise ProblemError("--format", f"must be auto or any of {', '.join(FORMAT_FILES)}, got {fmt!r}")
    return list(dict.fromkeys(out))


# ---------------------------------------------------------------------------
# running


@dataclass
class SweepResult:
    """What a sweep did (its cells are in the exported table: :meth:`cells`).

    Attributes
    ----------
    out: the sweep folder.
    total, computed, reused: cells in the sweep, computed now, found in the store.
    feasible: feasible cells.
    wall_time: [s].
    files: files written.
    feasible_range: (least, largest) feasible tension, None if none is (over every combination).
    best: the cell of largest margin: its fields, tension, margin_N, binding (None if no margin is finite).
    contiguous: whether a sweep over tension alone is feasible on one unbroken run of values.
    """

    out: pathlib.Path
    total: int
    computed: int
    reused: int
    feasible: int
    wall_time: float
    files: list[pathlib.Path] = field(default_factory=list)
    feasible_range: tuple[float, float] | None = None
    best: dict[str, Any] | None = None
    contiguous: bool = True

    def cells(self, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Every cell of the sweep, a numpy array per column (read from the exported table)."""
        return read_cells(self.out, columns)


class _Summary:
    def __init__(self) -> None:
        self.feasible = 0
        self.lo = math.inf
        self.hi = -math.inf
        self.runs = 0
        self.last = False
        self.best: dict[str, Any] | None = None

    def add(self, params: dict[str, float], cells: CellBatch, continues: bool) -> None:
        f = cells.feasible
        self.feasible += int(np.count_nonzero(f))
        if f.any():
            self.lo = min(self.lo, float(cells.tension[f].min()))
            self.hi = max(self.hi, float(cells.tension[f].max()))
        starts = np.count_nonzero(f[1:] & ~f[:-1]) + int(bool(f.size and f[0] and not (continues and self.last)))
        self.runs += int(starts)
        self.last = bool(f[-1]) if f.size else self.last
        finite = np.isfinite(cells.margin)
        if finite.any():
            j = int(np.flatnonzero(finite)[np.argmax(cells.margin[finite])])
            if self.best is None or cells.margin[j] > self.best["margin_N"]:
                self.best = {**params, "tension": float(cells.tension[j]), "margin_N": float(cells.margin[j]),
                             "binding": cells.binding_labels[int(cells.binding[j])]}


def run_sweep(
    problem: Any,
    spec: SweepSpec,
    out: str | os.PathLike,
    workers: int = 1,
    scheduler: Any = None,
    progress: bool = True,
    evaluate: Callable[[Task], list[CellBatch]] | None = None,
    chunk: int | None = None,
    plots: bool = True,
    formats: Sequence[str] | str = "auto",
    timeout: float = 60.0,
) -> SweepResult:
    """Run (or resume) a sweep and export its cells.

    Parameters
    ----------
    problem: the problem (a :class:`problems.Problem`).
    spec: the axes and settings.
    out: the sweep folder (created); its ``cells.sqlite`` is the store.
    workers: processes of the local pool; 1 runs in this process.
    scheduler: a Dask scheduler address (or a ``distributed.Client``); then
        Dask runs the cells and ``workers`` is ignored.
    progress: show a progress bar (cells, rate and ETA) on stderr.
    evaluate: the task function (default :func:`evaluate_task`); must be
        picklable for a pool or a cluster.
    chunk: cells per task (default :data:`CHUNK` for a motion, :data:`LP_CHUNK` for LP cells).
    plots: write the heat maps.
    formats: tables to export ("auto", or some of "parquet", "csv", "json"; :func:`formats_for`).
    timeout: [s] connecting to a Dask scheduler, and how long its cluster may have no worker.
    """
    start = time.perf_counter()
    _validate(problem, spec)
    total = spec.tension.size * math.prod(a.size for a in spec.params)
    formats = formats_for(total, formats)
    evaluate = evaluate_task if evaluate is None else evaluate
    out = pathlib.Path(out)
    client, own_client = connect(scheduler, timeout) if scheduler is not None else (None, False)
    try:
        store = CellStore(out / DB_FILE)
        mark(out, "sweep")
        try:
            base = _base(problem, spec)
            size = chunk or (CHUNK if problem.motion is not None else LP_CHUNK)
            todo_cells = n_tasks = 0
            for task in _tasks(problem, spec, _todo(store, spec, base), size):
                todo_cells += task.size
                n_tasks += 1
            logger.info("sweep of %s: %d cells, %d in the store, %d to compute in %d tasks",
                        problem.name, total, total - todo_cells, todo_cells, n_tasks)
            bar = _progress(todo_cells, progress)
            committer = _Committer(store, bar, plots)
            try:
                run_tasks(_tasks(problem, spec, _todo(store, spec, base), size), evaluate, committer.add,
                          workers=workers if n_tasks > 1 else 1, client=client, timeout=timeout,
                          key=Task.token)
            except BaseException:
                with contextlib.suppress(Exception):  # what has arrived is kept, whatever stopped the rest
                    committer.flush()
                raise
            else:
                committer.flush()
            finally:
                bar.close()
            summary, files = _export(out, problem, spec, store, base, formats, plots)
            if plots:
                files.append(_page(out, problem, spec, files, summary.feasible))
        finally:
            store.close()
    finally:
        if own_client:
            client.close()
    wall = time.perf_counter() - start
    result = SweepResult(out, total, todo_cells, total - todo_cells, summary.feasible, wall, files,
                         (summary.lo, summary.hi) if summary.feasible else None, summary.best, summary.runs <= 1)
    _write_manifest(out, problem, spec, result, formats)
    return result


class _Committer:
    """Results into the store, one transaction for what arrives within :data:`COMMIT_EVERY`
    seconds (or :data:`CHUNK` cells): LP tasks of a few cells do not cost a commit each, and
    a crash loses at most that much work, never anything committed."""

    def __init__(self, store: CellStore, bar: Any, preload: bool) -> None:
        self.store, self.bar, self.preload = store, bar, preload
        self.items: list[tuple[str, dict[str, float], CellBatch]] = []
        self.cells = 0
        self.since = 0.0

    def add(self, task: Task, batches: list[CellBatch]) -> None:
        if self.preload:
            # the figures' import (half a second) overlaps the cells instead of following them;
            # started once a first result is in, so after a local pool has forked its workers
            self.preload = False
            threading.Thread(target=_import_pyplot, daemon=True).start()
        if not self.items:
            self.since = time.monotonic()
        self.items += [(p.key, p.params, b) for p, b in zip(task.parts, batches, strict=True)]
        self.cells += sum(len(b) for b in batches)
        if self.cells >= CHUNK or time.monotonic() - self.since >= COMMIT_EVERY:
            self.flush()

    def flush(self) -> None:
        if self.items:
            self.store.put(self.items)
            self.bar.update(self.cells)
        self.items, self.cells = [], 0


def _import_pyplot() -> None:
    with contextlib.suppress(Exception):
        _pyplot()


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, show: bool):
    if not show or total == 0:
        return _NoBar()
    from tqdm import tqdm  # only a sweep that shows its progress bar needs it

    return tqdm(total=total, unit="cell", dynamic_ncols=True, file=sys.stderr, desc="sweep", smoothing=0.1)


# ---------------------------------------------------------------------------
# export


def unit_of(name: str) -> str:
    """The unit of a swept field, from its last key ("contacts.board.mu" -> "-")."""
    last = re.sub(r"\[\d+\]$", "", name.split(".")[-1])
    return _UNITS.get(last, "?")


def _head(problem: Any, spec: SweepSpec) -> dict[str, Any]:
    names = [a.name for a in spec.params]
    return {"problem": problem.name, "spec": spec.describe(), "tension_unit": "-" if spec.profile else "N",
            "columns": [*names, *CELL_COLUMNS]}


def _map_value(cells: CellBatch, tol: float) -> np.ndarray:
    """The margin, NaN where a cell is infeasible for another reason (reach, status, error)."""
    v = cells.margin.copy()
    v[~cells.feasible & ~(v < -tol)] = np.nan
    return v


def _export(out: pathlib.Path, problem: Any, spec: SweepSpec, store: CellStore, base: dict[str, Any],
            formats: Sequence[str], plots: bool) -> tuple[_Summary, list[pathlib.Path]]:
    """Stream every cell of the sweep from the store into the tables and the figures."""
    names = [a.name for a in spec.params]
    ta = spec.tension
    tol = 1e-6 * problem.body.mass * problem.body.gravity
    summary = _Summary()
    t_label = "tension scale [-]" if spec.profile else "tension f_t [N]"
    line = figs.MarginLine(ta.window(0, 1)[0], ta.window(ta.size - 1, ta.size)[0], ta.size, ta.step, tol) \
        if plots and not names else None
    shape = tuple(a.size for a in spec.params)
    # a map holds rows of the tension axis: with a swept field, at most half the cells
    maps = [figs.MarginMap(a.values, ta.values, (a.step, ta.step), tol) for a in spec.params] if plots else []
    acc = [None] + [np.full((a.size, ta.size), np.nan) for a in spec.params[1:]] if maps else []
    row = np.empty(ta.size) if maps else None
    current: list[Any] = [None, None]  # (index along the first field, its best row so far)
    sinks = open_sinks(out, formats, names, _head(problem, spec))
    try:
        for gi, params, key in _groups(spec, base):
            values = list(params.values())
            for i, want in ta.windows(EXPORT_ROWS):
                cells = store.cells(key, want)
                batch = record_batch(names, values, key, cells)
                for s in sinks:
                    s.add(batch)
                summary.add(params, cells, continues=i > 0)
                if line is not None or maps:
                    v = _map_value(cells, tol)
                    if line is not None:
                        line.add(want, v)
                    if maps:
                        row[i : i + want.size] = v
            if maps:
                idx = np.unravel_index(gi, shape)
                if len(maps) == 1:
                    maps[0].add_row(int(idx[0]), row)
                else:
                    if current[0] != idx[0]:
                        if current[0] is not None:
                            maps[0].add_row(current[0], current[1])
                        current[:] = [int(idx[0]), row.copy()]
                    else:
                        np.fmax(current[1], row, out=current[1])
                    for k in range(1, len(maps)):
                        np.fmax(acc[k][idx[k]], row, out=acc[k][idx[k]])
        files = commit_sinks(sinks)
    except BaseException:
        discard_sinks(sinks)
        raise
    if maps and len(maps) > 1:
        maps[0].add_row(current[0], current[1])
        for k in range(1, len(maps)):
            for r in range(spec.params[k].size):
                maps[k].add_row(r, acc[k][r])
    if line is not None:
        path = out / "heatmap.png"
        line.draw(path, f"{problem.name}: feasibility against tension", t_label)
        files.append(path)
    for k, (axis, fmap) in enumerate(zip(spec.params, maps, strict=False)):
        extra = " (best over the other parameters)" if len(maps) > 1 else ""
        path = out / ("heatmap.png" if k == 0 else f"heatmap_{re.sub(r'[^A-Za-z0-9_.-]', '_', axis.name)}.png")
        fmap.draw(path, f"{problem.name}: feasibility map{extra}", t_label, f"{axis.name} [{unit_of(axis.name)}]")
        files.append(path)
    if plots and problem.motion is not None and not names:
        files += figs.tension_band(out, problem, spec.samples)
    return summary, files


def _page(out: pathlib.Path, problem: Any, spec: SweepSpec, files: Sequence[pathlib.Path],
          feasible: int) -> pathlib.Path:
    """``report.html``: the feasibility map from the exported table, each cell's margin and
    binding constraint on hover (:func:`optimizer.figures.page.write_sweep_page`)."""
    from optimizer.figures.page import sweep_page, sweep_stride  # the solution's modules (casadi): the page's need

    names = [a.name for a in spec.params]
    units = {**{n: unit_of(n) for n in names}, "tension": "-" if spec.profile else "N"}
    # only the cells the page draws are read into memory (a batch at a time): every stride-th
    # value of the tension and of the first field
    ta = spec.tension
    first = spec.params[0] if spec.params else None
    stride = sweep_stride(first.size if first else 1, ta.size)
    keep_t = ta.take(np.arange(0, ta.size, stride))
    keep_p = first.take(np.arange(0, first.size, stride)) if first else None
    where = {"tension": keep_t, **({first.name: keep_p} if first is not None else {})}
    parts = list(iter_cells(out, 1 << 18, [*names, "tension", "feasible", "margin_N", "binding", "status"], where))
    cells = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if parts else {}
    path = out / "report.html"
    write_text(path, sweep_page(problem.name, names, units, cells, [p.name for p in files] + [MANIFEST],
                                thinned=(stride, spec.tension.size * math.prod(a.size for a in spec.params), feasible)))
    return path


def _write_manifest(out: pathlib.Path, problem: Any, spec: SweepSpec, result: SweepResult,
                    formats: Sequence[str]) -> None:
    """``sweep.json``, then remove what an earlier sweep wrote here and this one did not."""
    names = [a.name for a in spec.params]
    units = {**{n: unit_of(n) for n in names}, "tension": "-" if spec.profile else "N", "margin_N": "N",
             "reach_margin_m": "m"}
    doc = {**_head(problem, spec), "units": units, "store": DB_FILE,
           "tables": [FORMAT_FILES[f] for f in formats], "files": sorted(p.name for p in result.files),
           "cells": result.total, "feasible": result.feasible, "computed": result.computed,
           "reused": result.reused, "best": result.best,
           "feasible_range": list(result.feasible_range) if result.feasible_range else None}
    write_text(out / MANIFEST, json.dumps(doc, indent=1, allow_nan=False, default=float) + "\n")
    keep = {p.name for p in result.files} | {MANIFEST}
    for p in out.iterdir():
        if p.is_file() and _OUTPUT_NAMES.match(p.name) and p.name not in keep:
            p.unlink()
    result.files.append(out / MANIFEST)


# ---------------------------------------------------------------------------
# command line


