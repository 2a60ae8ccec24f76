"""Feasibility maps over tension and problem parameters (SPEC section 8; issues 5, 15).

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
  a parameter combination at once (:func:`optimizer.fixed_geometry.tension.motion_lines`,
  :func:`optimizer.fixed_geometry.tension.lower_envelope`): about a microsecond a cell;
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
import csv
import hashlib
import importlib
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
from importlib.metadata import version
from typing import Any

import numpy as np

from models.errors import McsynthError, ProblemError
from optimizer.figures import sweep as figs
from optimizer.figures.sweep import _pyplot, write_text
from optimizer.io.output import mark
from optimizer.runtime.executor import connect, run_tasks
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
#: Modules whose source defines the "code version" of a cell, by import name. Each is imported
#: (a module that moved or vanished fails loudly instead of hashing as absent) and hashed by its
#: text alone, so moving a module without changing it keeps every cell key.
_CODE_MODULES = (
    "models.contacts", "models.force_rows", "models.multicontact", "models.paths", "models.single_contact",
    "optimizer.fixed_geometry.tension", "optimizer.fixed_geometry.grid", "optimizer.fixed_geometry.programs",
    "optimizer.studies.sweep", "problems.document", "problems.build", "problems.model",
)
_UNITS = {"mu": "-", "mass": "kg", "gravity": "m/s^2", "normal_angle_deg": "deg", "speed": "m/s",
          "position": "m", "f_min": "N", "f_max": "N", "max_reach": "m", "tension": "N", "s": "m",
          "value": "N m", "amplitude": "m", "period": "s", "center_s": "m", "corner_radius": "m"}
#: Files a sweep writes besides the store (a rerun removes the ones it does not write again).
_OUTPUT_NAMES = re.compile(r"^(cells\.(csv|json|parquet)|heatmap(_.*)?\.png|tension_band\.png|tension_interval\.json"
                           r"|sweep\.json|report\.html)$")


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
    def size(self) -> int:
        return int(math.floor((self.hi - self.lo) / self.step * (1 + 1e-12) + 1e-9)) + 1

    @property
    def values(self) -> np.ndarray:
        """Every value (see :meth:`window`)."""
        return self.window(0, self.size)

    def window(self, start: int, stop: int) -> np.ndarray:
        """Values ``start`` to ``stop - 1`` (see :meth:`take`)."""
        return self.take(np.arange(start, min(stop, self.size), dtype=np.int64))

    def take(self, i: np.ndarray) -> np.ndarray:
        """The values of indices ``i``: lo + i step, each the double nearest its decimal
        value where lo and step have at most 12 significant digits (0.1:0.3:0.1 gives 0.1,
        0.2 and 0.3 as typed), so that two sweeps name a value by the same double."""
        i = np.asarray(i, dtype=np.int64)
        for d in range(13):
            scale = 10.0**d
            a, b = round(self.lo * scale), round(self.step * scale)
            exact = abs(a - self.lo * scale) <= 1e-13 * max(1.0, abs(a)) and abs(b - self.step * scale) <= 1e-13 * b
            if b > 0 and exact and abs(a) + b * self.size < 2**53:
                # integers and one correctly rounded division: float("0.3") for 3 / 10
                return (a + i * b) / scale
        raw = self.lo + i * self.step
        mag = max(abs(self.lo), abs(self.hi), 1e-300)
        return np.round(raw, max(0, 11 - int(math.floor(math.log10(mag)))))

    def windows(self, rows: int) -> Iterator[tuple[int, np.ndarray]]:
        """(first index, values) of consecutive windows of at most ``rows`` values."""
        for start in range(0, self.size, rows):
            yield start, self.window(start, start + rows)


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
    h = hashlib.sha256()
    try:
        h.update(version("mcsynth").encode())
    except Exception:  # an uninstalled tree still has its sources
        h.update(b"unversioned")
    for name in _CODE_MODULES:
        h.update(pathlib.Path(importlib.import_module(name).__file__).read_bytes())
    return h.hexdigest()[:16]


def problem_hash(problem: Any) -> str:
    """A hash of the problem's content (its parsed file), not of where it lies."""
    text = json.dumps(problem.raw, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def group_key(base: dict[str, Any], params: dict[str, float]) -> str:
    """The key of a parameter combination: problem, parameters, evaluation settings, code.

    A cell is (group key, tension value): the store keeps cells by both.
    """
    text = json.dumps({**base, "params": {k: repr(float(v)) for k, v in sorted(params.items())}},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


# ---------------------------------------------------------------------------
# tasks


@dataclass(frozen=True)
class Part:
    """Cells of one parameter combination: its key, its field values, tension values (ascending)."""

    key: str
    params: dict[str, float]
    tensions: np.ndarray


@dataclass(frozen=True)
class Task:
    """Cells sent to a worker together (picklable): one or more :class:`Part`."""

    raw: dict
    source: str | None
    parts: tuple[Part, ...]
    profile: tuple[tuple[float, ...], tuple[float, ...]] | None
    samples: int
    grid_points: int | None
    switch_s: tuple[float, ...] | None

    @property
    def size(self) -> int:
        return sum(p.tensions.size for p in self.parts)

    def token(self) -> str:
        """A deterministic name of the task (its cells), e.g. for Dask."""
        h = hashlib.sha256()
        for p in self.parts:
            h.update(p.key.encode())
            h.update(np.ascontiguousarray(p.tensions, "<f8").tobytes())
        return "mcsynth-sweep-" + h.hexdigest()[:20]


_BASES: dict[str, Any] = {}
_LINES: dict[str, Any] = {}


def _base_problem(task: Task) -> Any:
    """The task's problem before its parameters (parsed once per worker process)."""
    # the models and programs (casadi, 0.4 s) load where cells are evaluated, not to parse arguments
    from problems import problem_from_dict

    ident = hashlib.sha256(json.dumps([task.raw, task.source], sort_keys=True, default=str).encode()).hexdigest()
    if ident not in _BASES:
        _BASES.clear()
        _BASES[ident] = problem_from_dict(task.raw, None if task.source is None else pathlib.Path(task.source))
    return _BASES[ident]


def _motion_lines(problem: Any, part: Part, task: Task) -> Any:
    """The margin lines of a parameter combination (kept for the next task of the same one)."""
    # the models and programs (casadi, 0.4 s) load where cells are evaluated, not to parse arguments
    from optimizer.fixed_geometry.tension import motion_lines

    lines = _LINES.get(part.key)
    if lines is None:
        profile = None
        if task.profile is not None:
            pt, pv = (np.asarray(v, float) for v in task.profile)
            profile = lambda t: np.interp(t, pt, pv)  # noqa: E731
        lines = motion_lines(problem, task.samples, profile)
        if len(_LINES) >= 8:
            _LINES.pop(next(iter(_LINES)))
        _LINES[part.key] = lines
    return lines


def _closed_form(problem: Any, part: Part, task: Task, tol: float) -> CellBatch:
    # the models and programs (casadi, 0.4 s) load where cells are evaluated, not to parse arguments
    from optimizer.fixed_geometry.tension import lower_envelope

    lines = _motion_lines(problem, part, task)
    margin, line = lower_envelope(lines.intercept, lines.slope, part.tensions)
    reach_ok = lines.reach_margin >= -1e-6
    feasible = (margin >= -tol) & reach_ok
    used, inverse = np.unique(line, return_inverse=True)
    labels, codes = np.unique(np.array([lines.label(int(u)) for u in used], dtype=object), return_inverse=True)
    binding = codes[inverse].astype(np.int32)
    binding_labels = [str(v) for v in labels]
    if not reach_ok:  # the reach fails whatever the tension: it binds wherever the margin does not
        binding[margin >= -tol] = len(binding_labels)
        binding_labels.append(lines.reach_where)
    return CellBatch(part.tensions, feasible, margin, binding, binding_labels,
                     np.where(feasible, 0, 1).astype(np.int32), ["feasible", "infeasible"],
                     np.full(part.tensions.size, lines.reach_margin))


_GEOMETRY: dict[str, tuple[tuple[float, ...] | None, float, float]] = {}


def lp_geometry(problem: Any, grid_points: int | None, switch_s: Sequence[float] | None
                ) -> tuple[tuple[float, ...] | None, float, float]:
    """What every LP cell of one parameter combination shares: (switch points, how far
    the LP may still move them [m] (0: settled here), the smallest reach margin over the
    grid [m]).

    Where the problem frees its switch points and none are given, they come from the
    recursion baseline and may settle within
    :data:`~optimizer.fixed_geometry.programs.BASELINE_SWITCH_WINDOW`, as ``solve --solver qp``
    does; given ones are estimates that a switch between two fixed phase curves leaves
    for their crossing. The reach margin does not depend on the tension: the grid's.
    """
    # the models and programs (casadi, 0.4 s) load where cells are evaluated, not to parse arguments
    from optimizer.fixed_geometry.programs import BASELINE_SWITCH_WINDOW, build_grid

    window = 0.0
    points = None if switch_s is None else tuple(float(v) for v in switch_s)
    if problem.search.switch_points:
        if points is None:
            from optimizer.solvers import _baseline_switch_points

            points, window = tuple(_baseline_switch_points(problem)), BASELINE_SWITCH_WINDOW
        else:
            window = math.inf
    grid = build_grid(problem, grid_points, points, switch_window=window)
    if window > 0.0:  # settled once: every cell's LP then stands on this grid
        points, window = tuple(float(v) for v in grid.switch_s), 0.0
    reach = math.inf if grid.reach_margin is None else float(np.min(grid.reach_margin))
    return points, window, reach


def _lp_cells(problem: Any, part: Part, task: Task, tol: float) -> CellBatch:
    # the models and programs (casadi, 0.4 s) load where cells are evaluated, not to parse arguments
    from optimizer.fixed_geometry.programs import max_margin

    geometry = _GEOMETRY.get(part.key)
    if geometry is None:
        geometry = lp_geometry(problem, task.grid_points, task.switch_s)
        if len(_GEOMETRY) >= 64:
            _GEOMETRY.pop(next(iter(_GEOMETRY)))
        _GEOMETRY[part.key] = geometry
    switch_s, window, reach = geometry
    margin, binding, status, feasible = [], [], [], []
    for t in part.tensions.tolist():
        mg, where, st = max_margin(problem, t, task.grid_points, switch_s, switch_window=window)
        ok = bool(math.isfinite(mg) and mg >= -tol and st.value == "optimal")
        margin.append(mg)
        binding.append(where)
        status.append("feasible" if ok else st.value)
        feasible.append(ok)
    return CellBatch.from_labels(part.tensions, feasible, margin, binding, status, reach)


def evaluate_task(task: Task) -> list[CellBatch]:
    """The cells of every part of a task; an error in a part's problem makes its cells "error", not a crash."""
    out = []
    for part in task.parts:
        try:
            problem = apply_params(_base_problem(task), part.params)
            tol = 1e-6 * problem.body.mass * problem.body.gravity
            out.append(_closed_form(problem, part, task, tol) if problem.motion is not None
                       else _lp_cells(problem, part, task, tol))
        except McsynthError as exc:
            n = part.tensions.size
            out.append(CellBatch(part.tensions, np.zeros(n, bool), np.full(n, math.nan), np.zeros(n, np.int32),
                                 [str(exc).splitlines()[0]], np.zeros(n, np.int32), ["error"], np.full(n, math.nan)))
    return out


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


