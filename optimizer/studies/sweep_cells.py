"""The cells of a sweep: their keys, the tasks that carry them, and how a task is evaluated.

A cell is one combination of swept values; the cells of one parameter combination (a
*part* of a :class:`Task`) share a group key, a hash of the problem, its parameters, the
evaluation settings and the code version (:func:`group_key`, :func:`code_version`: the
text of every module of the project). :func:`evaluate_task` answers a task
where it runs (this process, a pool worker or a Dask worker, which import it by name):

* a prescribed motion: one lower envelope of the margin lines answers every tension value
  of a part at once (:func:`optimizer.fixed_geometry.motion.motion_lines`);
* a free motion with fixed switch points: the fixed-geometry LP with the tension held at
  the cell's value, maximising the worst margin (:func:`optimizer.fixed_geometry.programs.max_margin`).
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass
from importlib.metadata import version
from typing import Any

import numpy as np

from models.errors import McsynthError
from optimizer.studies.sweep_spec import apply_params
from optimizer.studies.sweep_store import CellBatch

#: The packages whose text defines the "code version" of a cell.
_CODE_PACKAGES = ("models", "problems", "optimizer")


def code_version(root: pathlib.Path | None = None) -> str:
    """A hash of the package version and of the text of every module of the project.

    Every module, not a list of those a cell's value depends on: a cell's switch points come
    from the recursion baseline, its rows from the grid, its speed cap from the band, and
    what those reach through imports is most of the tree. A list kept by hand fell behind
    (it missed the recursion); hashing too much only costs recomputed cells after an edit.
    The texts' digests are sorted before they are combined, so a module moved unchanged (a
    rename, a file into a package) keeps every key.
    """
    h = hashlib.sha256()
    try:
        h.update(version("mcsynth").encode())
    except Exception:  # an uninstalled tree still has its sources
        h.update(b"unversioned")
    root = root or pathlib.Path(__file__).resolve().parents[2]
    digests = sorted(hashlib.sha256(path.read_bytes()).hexdigest()
                     for package in _CODE_PACKAGES for path in (root / package).rglob("*.py"))
    h.update("".join(digests).encode())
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
    from optimizer.fixed_geometry.motion import motion_lines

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
    from optimizer.fixed_geometry.motion import lower_envelope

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
