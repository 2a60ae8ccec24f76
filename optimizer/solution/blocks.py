"""The typed blocks of a solution: objective, metrics, solve info, limits, failure.

Each block is a frozen record with its unit in each field's documentation, read from and
written to its part of solution.json (SOLUTION_SCHEMA.md) by ``from_dict`` and ``to_dict``:

- :class:`Objective`: what the solver minimised and its value;
- :class:`Metrics`: figures the solver measured on its own answer;
- :class:`SolveInfo`: how the solve ran (backend, iterations, time), with the
  :class:`SearchRecord` of the search over switch places (its :class:`SearchCell`,
  :class:`SearchMap` and the NLP's :class:`Start` s);
- :class:`Limits`: the problem's ``[limits]`` as solved;
- :class:`Failure`: the constraint, contact and sample that broke (in memory only: the
  file says it in ``message``).

A block writes its keys in the schema's order and leaves out an optional field that is
None, so a solution written from these records is byte for byte the file the solvers wrote
as dicts. Keys a block does not know (a newer writer's, or a solver's own figures) are kept
in its ``details`` (``extra``) and written after the known ones, so old and new files load
and round-trip. Reading errors are :class:`SolutionFormatError` naming the field.

The blocks of the motion itself (phases, transitions, corners crossed) are
:mod:`optimizer.solution.phases`, written the same way.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

from optimizer.solution.jsonform import as_mapping, as_number, as_str, format_error, require


def _optional_number(d: Mapping[str, Any], key: str, where: str) -> float | None:
    value = d.get(key)
    return None if value is None else as_number(value, f"{where}.{key}")


def _rest(d: Mapping[str, Any], known: Sequence[str]) -> dict[str, Any]:
    """The keys of ``d`` a block does not know, deep-copied, in their order."""
    return {k: copy.deepcopy(v) for k, v in d.items() if k not in known}


def _ordered(d: Mapping[str, Any], order: Sequence[str]) -> dict[str, Any]:
    """``d`` with the keys of ``order`` first, in that order, then the others as they come."""
    rank = {k: i for i, k in enumerate(order)}
    return dict(sorted(d.items(), key=lambda kv: rank.get(kv[0], len(order))))


# ---------------------------------------------------------------------------
# objective and metrics


@dataclass(frozen=True)
class Objective:
    """What the solver minimised.

    name: the objective's kind ("effort", "time", "tension", "fit", "feasibility", ...).
    value: its value, in ``unit``: effort [N^2 s] (the integral of sum |f_c|^2 over t),
        time [s], path effort [N^2 m], a weighted sum of SI terms for the NLP's mixed
        objectives, 0 for feasibility.
    unit: the unit of ``value``, where the solver names it.
    extra: further keys, kept on a round trip.
    """

    name: str
    value: float
    unit: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "value": self.value}
        if self.unit is not None:
            d["unit"] = self.unit
        return {**d, **copy.deepcopy(dict(self.extra))}

    @classmethod
    def from_dict(cls, d: Any, where: str = "objective") -> Objective:
        d = as_mapping(d, where)
        value = require(d, "value", where)
        return cls(name=as_str(require(d, "name", where), f"{where}.name"),
                   value=float("nan") if value is None else as_number(value, f"{where}.value"),
                   unit=as_str(d.get("unit"), f"{where}.unit", optional=True),
                   extra=_rest(d, ("name", "value", "unit")))


@dataclass(frozen=True)
class Metrics:
    """Figures a solver measured on its own answer (each None where it measured none).

    max_cone_violation_N: [N], worst shortfall of a force-set row at the samples.
    max_balance_residual_N: [N], worst force-balance miss at the samples.
    duration_s: [s], the motion's duration.
    epsilon_s: [s], the recursion's time step.
    dense_max_cone_violation_N: [N], worst shortfall on the dense block (the NLP).
    max_constraint_violation_scaled: [-], the NLP's worst constraint miss as IPOPT sees it.
    refinement_rounds: the NLP's mesh refinement rounds.
    objective_terms: the NLP's objective terms by name, each in its SI unit.
    apex: the NLP's apex points by phase name: s [m], x [m], speed [m/s].
    moment_mismatch_Nm: [N m], the NLP's worst moment miss on a prescribed motion.
    fit_rms_speed_error_m_s: [m/s], the fit objective's RMS speed error to its reference.
    details: further figures by name, kept in their order.
    """

    max_cone_violation_N: float | None = None
    max_balance_residual_N: float | None = None
    duration_s: float | None = None
    epsilon_s: float | None = None
    dense_max_cone_violation_N: float | None = None
    max_constraint_violation_scaled: float | None = None
    refinement_rounds: int | None = None
    objective_terms: Mapping[str, float] | None = None
    apex: Mapping[str, Mapping[str, float]] | None = None
    moment_mismatch_Nm: float | None = None
    fit_rms_speed_error_m_s: float | None = None
    details: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {**_typed_items(self), **copy.deepcopy(dict(self.details))}

    def with_(self, **values: Any) -> Metrics:
        """A copy with ``values`` set: known figures by field, others into ``details``."""
        return _with(self, values)

    @classmethod
    def from_dict(cls, d: Any, where: str = "metrics") -> Metrics:
        return _typed_from(cls, as_mapping(d, where), where)


def _typed_items(block: Any, always: Sequence[str] = ()) -> dict[str, Any]:
    """The block's typed fields (not ``details``) that are set, or named in ``always``."""
    return {f.name: _plain(getattr(block, f.name)) for f in fields(block)
            if f.name != "details" and (getattr(block, f.name) is not None or f.name in always)}


def _plain(value: Any) -> Any:
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, tuple) and value and hasattr(value[0], "to_dict"):
        return [v.to_dict() for v in value]
    return copy.deepcopy(value)


def _with(block: Any, values: Mapping[str, Any]) -> Any:
    typed = {f.name for f in fields(block)} - {"details"}
    known = {k: v for k, v in values.items() if k in typed}
    rest = {k: v for k, v in values.items() if k not in typed}
    return replace(block, **known, details={**block.details, **rest}) if rest else replace(block, **known)


def _typed_from(cls: type, d: Mapping[str, Any], where: str) -> Any:
    """A block of plain typed fields (numbers, names, mappings) from its JSON object."""
    typed = [f.name for f in fields(cls) if f.name != "details"]
    values = {k: copy.deepcopy(d[k]) for k in typed if k in d}
    return cls(**values, details=_rest(d, typed))


# ---------------------------------------------------------------------------
# solve info and the search record


@dataclass(frozen=True)
class Start:
    """One start the NLP was run from.

    start: where its initial guess came from ("search cell s = ..., board at ...",
        "recursion", "the NLP's own guess", ...).
    status: how that solve ended (a :class:`Status` value, or "error").
    objective: the answer's objective value, in the objective's unit; None where it erred.
    wall_time_s: [s], that solve's wall time, where recorded.
    message: the error's first line, where it erred.
    """

    start: str
    status: str
    objective: float | None = None
    wall_time_s: float | None = None
    message: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"start": self.start, "status": self.status}
        if self.message is None:
            d["objective"] = self.objective
        if self.wall_time_s is not None:
            d["wall_time_s"] = self.wall_time_s
        if self.message is not None:
            d["message"] = self.message
        return d

    @classmethod
    def from_dict(cls, d: Any, where: str) -> Start:
        d = as_mapping(d, where)
        objective = d.get("objective")
        return cls(start=as_str(require(d, "start", where), f"{where}.start"),
                   status=as_str(require(d, "status", where), f"{where}.status"),
                   objective=None if objective is None else as_number(objective, f"{where}.objective"),
                   wall_time_s=_optional_number(d, "wall_time_s", where),
                   message=as_str(d.get("message"), f"{where}.message", optional=True))


def _starts(value: Any, where: str) -> tuple[Start, ...] | None:
    if value is None:
        return None
    if not isinstance(value, (list, tuple)):
        raise format_error(where, "must be a list")
    return tuple(Start.from_dict(v, f"{where}[{i}]") for i, v in enumerate(value))


def _position(value: Any, where: str) -> dict[str, tuple[float, float]]:
    value = as_mapping(value, where)
    return {k: tuple(as_number(c, f"{where}.{k}") for c in v) for k, v in value.items()}  # type: ignore[misc]


@dataclass(frozen=True)
class SearchCell:
    """A cell of the search: switch places and the free contacts' placement.

    switch_s: [m], path parameter of each switch.
    position: [m], contact name -> (x, z) of each free contact.
    """

    switch_s: tuple[float, ...]
    position: Mapping[str, tuple[float, float]]

    def to_dict(self) -> dict[str, Any]:
        return {"switch_s": list(self.switch_s), "position": {k: list(v) for k, v in self.position.items()}}

    @classmethod
    def from_dict(cls, d: Any, where: str) -> SearchCell:
        d = as_mapping(d, where)
        return cls(switch_s=tuple(as_number(v, f"{where}.switch_s") for v in require(d, "switch_s", where)),
                   position=_position(require(d, "position", where), f"{where}.position"))


@dataclass(frozen=True)
class SearchMap:
    """The cells at the best cell's placement, for the figure of the objective over the switches.

    position: [m], the placement, contact name -> (x, z).
    switch_s: [m], each cell's switch places.
    value: each cell's objective value (effort [N^2 s] or time [s]); None where no motion holds.
    stage: each cell's stage of the search: "grid", "placement" or "refine".
    screen_value: each cell's value on the coarser screen, where the screen is all there is
        (None elsewhere); None where the search ran no screen.
    """

    position: Mapping[str, tuple[float, float]]
    switch_s: tuple[tuple[float, ...], ...]
    value: tuple[float | None, ...]
    stage: tuple[str, ...]
    screen_value: tuple[float | None, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        d = {"position": {k: list(v) for k, v in self.position.items()},
             "switch_s": [list(v) for v in self.switch_s], "value": list(self.value), "stage": list(self.stage)}
        if self.screen_value is not None:
            d["screen_value"] = list(self.screen_value)
        return d

    @classmethod
    def from_dict(cls, d: Any, where: str) -> SearchMap:
        d = as_mapping(d, where)
        return cls(position=_position(require(d, "position", where), f"{where}.position"),
                   switch_s=tuple(tuple(float(x) for x in v) for v in require(d, "switch_s", where)),
                   value=tuple(None if v is None else float(v) for v in require(d, "value", where)),
                   stage=tuple(str(v) for v in require(d, "stage", where)),
                   screen_value=None if d.get("screen_value") is None else tuple(
                       None if v is None else float(v) for v in d["screen_value"]))


@dataclass(frozen=True)
class SearchRecord:
    """What the search over switch places and placements did (SOLUTION_SCHEMA.md, issue 11).

    objective: what the cells minimised: "effort" [N^2 s] or "time" [s].
    cells_tried: every cell laid out.
    cells_solved: cells given a cone program.
    cells_screened: cells left out before any program (no motion can hold there).
    cells_feasible: cells with a motion.
    nodes_per_phase: grid points of each phase in a cell.
    screen_nodes_per_phase: grid points of each phase on the coarser screen (0: no screen);
        None in files written before the screen.
    cells_on_screen: cells solved on the screen.
    wall_time_s: [s], the search's wall time.
    best_value: the best cell's objective, None where no cell is feasible.
    best_cell: the best cell, None where no cell is feasible.
    map: the cells at the best cell's placement, None where no cell is feasible.
    starts: the NLP's starts in the order tried (nlp solver only).
    nlp_improvement: [-], (best cell - NLP answer) / best cell (nlp solver only).
    extra: further keys, kept on a round trip.
    """

    objective: str
    cells_tried: int
    cells_solved: int
    cells_screened: int
    cells_feasible: int
    nodes_per_phase: int
    wall_time_s: float
    screen_nodes_per_phase: int | None = None
    cells_on_screen: int | None = None
    best_value: float | None = None
    best_cell: SearchCell | None = None
    map: SearchMap | None = None
    starts: tuple[Start, ...] | None = None
    nlp_improvement: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    _COUNTS = ("cells_tried", "cells_solved", "cells_screened", "cells_feasible", "nodes_per_phase")
    _SCREEN = ("screen_nodes_per_phase", "cells_on_screen")
    _KEYS = ("objective", *_COUNTS, *_SCREEN, "wall_time_s", "best_value", "best_cell", "map", "starts",
             "nlp_improvement")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"objective": self.objective, **{k: getattr(self, k) for k in self._COUNTS}}
        d.update({k: getattr(self, k) for k in self._SCREEN if getattr(self, k) is not None})
        d.update({"wall_time_s": self.wall_time_s, "best_value": self.best_value,
                  "best_cell": None if self.best_cell is None else self.best_cell.to_dict()})
        if self.map is not None:
            d["map"] = self.map.to_dict()
        if self.starts is not None:
            d["starts"] = [s.to_dict() for s in self.starts]
        if self.nlp_improvement is not None:
            d["nlp_improvement"] = self.nlp_improvement
        return {**d, **copy.deepcopy(dict(self.extra))}

    @classmethod
    def from_dict(cls, d: Any, where: str = "solve.search") -> SearchRecord:
        d = as_mapping(d, where)
        best_cell, found_map = d.get("best_cell"), d.get("map")
        return cls(
            objective=as_str(require(d, "objective", where), f"{where}.objective"),
            **{k: int(as_number(require(d, k, where), f"{where}.{k}")) for k in cls._COUNTS},
            wall_time_s=as_number(require(d, "wall_time_s", where), f"{where}.wall_time_s"),
            **{k: None if d.get(k) is None else int(as_number(d[k], f"{where}.{k}")) for k in cls._SCREEN},
            best_value=_optional_number(d, "best_value", where),
            best_cell=None if best_cell is None else SearchCell.from_dict(best_cell, f"{where}.best_cell"),
            map=None if found_map is None else SearchMap.from_dict(found_map, f"{where}.map"),
            starts=_starts(d.get("starts"), f"{where}.starts"),
            nlp_improvement=_optional_number(d, "nlp_improvement", where),
            extra=_rest(d, cls._KEYS),
        )


#: The order of the ``solve`` block's keys, as the solvers have always written them: the
#: recursion's, the fixed-geometry programs' and the NLP's keys interleave in this one order.
SOLVE_KEY_ORDER = (
    "backend", "return_status", "iterations", "wall_time_s", "ipopt_wall_time_s", "build_time_s",
    "backend_time_s", "converged", "backend_status", "transcription", "nodes_per_phase", "graph",
    "warm_start", "n_variables", "n_constraints", "attempts", "grid_points", "objective", "switch_s",
    "program_value", "min_duration", "switch_s_given", "flight_seeds_tried", "starts", "explored_from",
    "warm_start_from", "search",
)


@dataclass(frozen=True)
class SolveInfo:
    """How a solve ran.

    backend: what solved it: "recursion", "ipopt", "clarabel", "osqp", "clarabel-socp", ...;
        None only in an empty block (a hand-made solution; written as ``{}``).
    iterations: the backend's iterations, None where it has none (the recursion, the LP/QP).
    wall_time_s: [s], the whole solve's wall time.
    converged: whether the backend ended on an answer.
    return_status: the NLP's IPOPT return status ("Solve_Succeeded", ...).
    ipopt_wall_time_s: [s], time inside IPOPT.
    build_time_s: [s], time to build the NLP.
    warm_start: what the NLP's initial guess was built from.
    attempts: the NLP's IPOPT runs (each its settings, return_status, iterations, wall_time_s).
    starts: the NLP's own starts in the order tried.
    warm_start_from: the NLP's initial guess: a search cell, "recursion", "qp", "none" or
        "given" (SOLUTION_SCHEMA.md).
    search: the search over switch places and placements, where one ran.
    details: the backend's further figures by name (grid_points, backend_status,
        program_value, min_duration, switch_s, ...: SOLUTION_SCHEMA.md), kept in their order.
    """

    backend: str | None = None
    iterations: int | None = None
    wall_time_s: float | None = None
    converged: bool | None = None
    return_status: str | None = None
    ipopt_wall_time_s: float | None = None
    build_time_s: float | None = None
    warm_start: str | None = None
    attempts: tuple[Mapping[str, Any], ...] | None = None
    starts: tuple[Start, ...] | None = None
    warm_start_from: str | None = None
    search: SearchRecord | None = None
    details: Mapping[str, Any] = field(default_factory=dict)

    _ALWAYS = ("backend", "iterations", "wall_time_s", "converged")

    def to_dict(self) -> dict[str, Any]:
        d = _typed_items(self, self._ALWAYS if self.backend is not None else ())
        if self.attempts is not None:
            d["attempts"] = [copy.deepcopy(dict(a)) for a in self.attempts]
        return _ordered({**d, **copy.deepcopy(dict(self.details))}, SOLVE_KEY_ORDER)

    def with_(self, **values: Any) -> SolveInfo:
        """A copy with ``values`` set: known fields by name, a backend's figures into ``details``."""
        return _with(self, values)

    def detail(self, name: str, default: Any = None) -> Any:
        """A backend's figure from ``details``, ``default`` where it gave none."""
        return self.details.get(name, default)

    @classmethod
    def from_dict(cls, d: Any, where: str = "solve") -> SolveInfo:
        d = as_mapping(d, where)
        search, attempts = d.get("search"), d.get("attempts")
        iterations = d.get("iterations")
        if attempts is not None and not isinstance(attempts, (list, tuple)):
            raise format_error(f"{where}.attempts", "must be a list")
        typed = [f.name for f in fields(cls) if f.name != "details"]
        return cls(
            backend=as_str(d.get("backend"), f"{where}.backend", optional=True),
            iterations=None if iterations is None else int(as_number(iterations, f"{where}.iterations")),
            wall_time_s=_optional_number(d, "wall_time_s", where),
            converged=None if d.get("converged") is None else bool(d["converged"]),
            return_status=as_str(d.get("return_status"), f"{where}.return_status", optional=True),
            ipopt_wall_time_s=_optional_number(d, "ipopt_wall_time_s", where),
            build_time_s=_optional_number(d, "build_time_s", where),
            warm_start=as_str(d.get("warm_start"), f"{where}.warm_start", optional=True),
            attempts=None if attempts is None else tuple(copy.deepcopy(dict(a)) for a in attempts),
            starts=_starts(d.get("starts"), f"{where}.starts"),
            warm_start_from=as_str(d.get("warm_start_from"), f"{where}.warm_start_from", optional=True),
            search=None if search is None else SearchRecord.from_dict(search, f"{where}.search"),
            details=_rest(d, typed),
        )


# ---------------------------------------------------------------------------
# limits and failure


@dataclass(frozen=True)
class Limits:
    """The problem's ``[limits]`` as solved.

    tension: [N], (lo, hi) bounds on the tension f_t where two contacts are active
        (either may be infinite in memory; the file holds finite bounds), None where
        the problem bounds it not.
    """

    tension: tuple[float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"tension": None if self.tension is None else list(self.tension)}

    @classmethod
    def from_dict(cls, d: Any, where: str = "limits") -> Limits:
        d = as_mapping(d, where)
        value = d.get("tension")
        if value is None:
            return cls(None)
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise format_error(f"{where}.tension", f"must be [lo, hi] or null, got {value!r}")
        lo, hi = (as_number(v, f"{where}.tension[{i}]") for i, v in enumerate(value))
        if lo > hi:
            raise format_error(f"{where}.tension", f"must have lo <= hi, got [{lo}, {hi}]")
        return cls((float(lo), float(hi)))


@dataclass(frozen=True)
class Failure:
    """Why an answer is not a usable motion: what broke, on which contact, at which sample.

    constraint: the rule that broke: an invariant of the check ("balance_force", "cone",
        "reach", "tension_limits", "kinematics", ...; optimizer.solution.check.INVARIANTS),
        or a fixed-geometry program's or the NLP's row ("friction+", "f_max", "tension", "start
        speed" ...; the NLP's other rows by kind: "reach", "attack", "dynamics", "link", ...).
    contact: the contact (or "c1,c2" pair) concerned; None where none is.
    sample: index of the sample (of ``samples``, or of ``dense`` where ``dense``) where
        it broke; None where no one sample is to blame.
    phase: the name of that sample's phase, where known.
    value: how far it misses, in the rule's unit ([N] for forces, [m] for reach, ...).
    dense: the sample is one of the ``dense`` block.
    """

    constraint: str
    contact: str | None = None
    sample: int | None = None
    phase: str | None = None
    value: float | None = None
    dense: bool = False

    @classmethod
    def from_violation(cls, violation: Any) -> Failure:
        """The failure a check's :class:`~optimizer.solution.check.Violation` names."""
        name = violation.invariant
        dense = name.startswith("dense.")
        return cls(constraint=name.removeprefix("dense."), contact=violation.contact, sample=violation.sample,
                   phase=violation.phase, value=violation.value, dense=dense)
