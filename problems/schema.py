"""The problem schema: validation rules, the frozen data model and its builder.

A problem file (PROBLEM_FORMAT.md) is checked in two passes:

1. a small declarative pass: every table lists its keys with a type and a range
   (``_Table``, ``_Num``, ``_Interval`` ...); unknown keys, wrong types, missing
   keys, NaN and inf are caught here, each with the field's dotted path;
2. cross-field rules written out by hand in :func:`problem_from_dict`: phase
   contacts that must exist, switch points that must increase along the path,
   places given by ``x`` that need a path with monotone x, a prescribed
   ``[motion]`` that excludes ``[start]``/``[end]``, and so on.

Every failure is a :class:`~models.errors.ProblemError` whose message is one
line naming the field and the rule, e.g. ``contacts.board.mu must be > 0, got 0``.
Array entries are named with zero-based indices: ``phases[1]`` is the second
``[[phases]]`` table of the file.
"""

from __future__ import annotations

import copy
import csv
import difflib
import json
import math
import pathlib
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.contacts import GRASP, SURFACE, Contact, unit_normal
from models.errors import McsynthError, ProblemError
from models.paths import Path, Polyline, path_from_dict

__all__ = [
    "Apex",
    "BaselineOptions",
    "Body",
    "Boundary",
    "ContactSearch",
    "Limits",
    "Moment",
    "Motion",
    "Objective",
    "Phase",
    "Problem",
    "Search",
    "SolverOptions",
    "problem_from_dict",
]

PATH_KINDS = ("polyline", "rounded", "arc", "sinusoid", "spline")
PATH_KEYS_BY_KIND: dict[str, tuple[str, ...]] = {
    "polyline": ("points", "corner_rule"),
    "rounded": ("points", "corner_radius"),
    "arc": ("center", "radius", "angles_deg"),
    "sinusoid": ("x_range", "z0", "amplitude", "wavelength", "phase_deg"),
    "spline": ("points",),
}
CORNER_RULES = ("keep_xdot", "keep_zdot", "leg_impulse")
OBJECTIVE_KINDS = ("effort", "tension", "acceleration", "time", "fit", "weighted")
OBJECTIVE_TERMS = ("effort", "tension", "acceleration", "time", "fit")
TRANSCRIPTIONS = ("trapezoidal", "hermite_simpson")
TWO_CONTACT_RULES = ("fastest", "least_effort")
MOTION_KINDS = ("oscillation", "table")
MOTION_KEYS_BY_KIND = {"oscillation": ("center_s", "amplitude", "period", "cycles"), "table": ("t", "s")}
MOMENT_KINDS = ("constant", "table")
#: [s] the longest phase the optimizer plans (its bound on a stage's duration): no maneuver
#: mcsynth plans lasts minutes, and a floor above it could never be met.
MAX_PHASE_DURATION_S = 120.0
#: Collocation nodes of the NLP, over all phases: about 0.4 MiB of memory and, on a 2-core
#: machine, tens of milliseconds of IPOPT per node (the leap at 3 x 4000 nodes peaks at
#: 1.8 GB and takes five minutes), so 20000 nodes are some 8 GB; the trapezoidal error is
#: already far below the check's tolerances at a few hundred.
MAX_NODES = 20000
#: Steps of one recursion phase curve: its arrays are allocated for the whole budget
#: (five float arrays, 40 bytes a step: 200 MB at this bound; at the default time step
#: of 1 ms, an hour and a half of motion).
MAX_BASELINE_STEPS = 5_000_000
APEX_PLACES = ("s", "x", "over_contact", "highest")

# Where a file puts a place on the path by x, the contact position of a sliding
# contact, etc., we accept round-off of this size [m].
_PLACE_TOL = 1e-9
_ALONG_TOL = 1e-3

# Words people type for our keys; used only to suggest the right one.
_SYNONYMS = {
    "friction": "mu",
    "friction_coefficient": "mu",
    "coefficient_of_friction": "mu",
    "weight": "mass",
    "g": "gravity",
    "pos": "position",
    "location": "position",
    "normal_angle": "normal_angle_deg",
    "angle_deg": "normal_angle_deg",
    "type": "kind",
    "reach": "max_reach",
    "leg_length": "max_reach",
    "velocity": "speed",
    "v": "speed",
    "nodes": "nodes_per_phase",
    "tol": "tolerance",
    "method": "transcription",
    "rule": "corner_rule",
    "eps": "epsilon",
    "dt": "epsilon",
    "strength": "tension",
    "switch": "switch_points",
    "duration": "period",
}

_ABSENT = object()


# --------------------------------------------------------------------------- messages


def _show(value: Any) -> str:
    """A value as the user wrote it, for an error message (TOML-like spelling)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v.is_integer() and abs(v) < 1e15:
            return str(int(v))
        return repr(v)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, Mapping) for v in value):
            return "an array of tables"
        return "[" + ", ".join(_show(v) for v in value) + "]"
    return repr(value)


def _g(value: float) -> str:
    """A computed number, short (6 significant digits)."""
    return f"{float(value):.6g}"


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _named_error(field_name: str, message: str) -> ProblemError:
    """A ProblemError whose one-line message does not start with the field name
    (``unknown key ...``) but which still records the field for callers."""
    err = ProblemError("", message)
    err.field = field_name
    return err


def _suggest(word: str, known: Sequence[str]) -> str | None:
    """The closest known key (or the key a synonym stands for), if any is close."""
    candidates: dict[str, str] = {k: k for k in known}
    for synonym, target in _SYNONYMS.items():
        if target in known:
            candidates.setdefault(synonym, target)
    match = difflib.get_close_matches(word.lower(), list(candidates), n=1, cutoff=0.6)
    return candidates[match[0]] if match else None


def _unknown_key(where: str, key: str, known: Sequence[str], label: str) -> ProblemError:
    homes = [home for home in _KEY_HOMES.get(key, []) if home != label]
    if homes:
        hint = "it belongs in " + " or ".join(homes[:4])
    else:
        close = _suggest(key, known)
        hint = f"did you mean {close}?" if close else "known: " + ", ".join(known)
    if where:
        return _named_error(_join(where, key), f"unknown key {_join(where, key)} ({hint})")
    return _named_error(key, f"unknown key {key} at the top level ({hint})")


def _one_of(where: str, value: str, choices: Sequence[str]) -> ProblemError:
    close = difflib.get_close_matches(value, list(choices), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return ProblemError(where, f"must be one of {', '.join(choices)}, got {_show(value)}{hint}")


# --------------------------------------------------------------------------- declarative specs


class _Spec:
    """One rule for one value; ``check`` returns the value in its Python form."""

    def check(self, value: Any, where: str) -> Any:  # pragma: no cover - interface
        raise NotImplementedError


class _Num(_Spec):
    """A finite real number (TOML int or float, not a boolean) with optional bounds."""

    def __init__(self, gt: float | None = None, ge: float | None = None) -> None:
        self.gt, self.ge = gt, ge

    def check(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProblemError(where, f"must be a number, got {_show(value)}")
        v = float(value)
        if not math.isfinite(v):
            raise ProblemError(where, f"must be finite, got {_show(v)}")
        if self.gt is not None and not v > self.gt:
            raise ProblemError(where, f"must be > {_show(self.gt)}, got {_show(value)}")
        if self.ge is not None and not v >= self.ge:
            raise ProblemError(where, f"must be >= {_show(self.ge)}, got {_show(value)}")
        return v


class _Int(_Spec):
    """An integer (a float such as 100.0 is refused: counts are whole)."""

    def __init__(self, ge: int | None = None, le: int | None = None, why: str = "") -> None:
        self.ge, self.le, self.why = ge, le, why

    def check(self, value: Any, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            shown = repr(value) if isinstance(value, float) else _show(value)  # keep the ".0" visible
            raise ProblemError(where, f"must be an integer, got {shown}")
        if self.ge is not None and value < self.ge:
            raise ProblemError(where, f"must be >= {self.ge}, got {value}")
        if self.le is not None and value > self.le:
            raise ProblemError(where, f"must be <= {self.le}{self.why}, got {value}")
        return int(value)


class _Bool(_Spec):
    def check(self, value: Any, where: str) -> bool:
        if not isinstance(value, bool):
            raise ProblemError(where, f"must be true or false, got {_show(value)}")
        return value


class _Str(_Spec):
    def __init__(self, choices: Sequence[str] | None = None, nonempty: bool = False) -> None:
        self.choices, self.nonempty = choices, nonempty

    def check(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise ProblemError(where, f"must be a string, got {_show(value)}")
        if self.nonempty and not value.strip():
            raise ProblemError(where, "must not be empty")
        if self.choices is not None and value not in self.choices:
            raise _one_of(where, value, self.choices)
        return value


class _Name(_Str):
    """A problem's name: it becomes a folder, ``results/<name>/...``, so it must be one plain
    path component (no separators, not ``.`` or ``..``, nothing hidden)."""

    PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")

    def __init__(self) -> None:
        super().__init__(nonempty=True)

    def check(self, value: Any, where: str) -> str:
        value = super().check(value, where)
        if not self.PATTERN.fullmatch(value):
            raise ProblemError(where, "must be a plain folder name (letters, digits, '_', '-' and '.', not "
                                      f"starting with '.' or '-', at most 100 characters), got {_show(value)}")
        return value


class _List(_Spec):
    """A list whose entries follow ``item``; optional length bounds."""

    def __init__(self, item: _Spec, what: str, min_len: int = 0) -> None:
        self.item, self.what, self.min_len = item, what, min_len

    def check(self, value: Any, where: str) -> tuple:
        if not isinstance(value, list):
            raise ProblemError(where, f"must be a list of {self.what}, got {_show(value)}")
        if len(value) < self.min_len:
            raise ProblemError(where, f"needs at least {self.min_len} {self.what}, got {len(value)}")
        return tuple(self.item.check(v, f"{where}[{i}]") for i, v in enumerate(value))


class _NumList(_List):
    """A list of numbers, optionally strictly increasing."""

    def __init__(self, min_len: int = 0, increasing: bool = False) -> None:
        super().__init__(_Num(), "numbers", min_len)
        self.increasing = increasing

    def check(self, value: Any, where: str) -> tuple[float, ...]:
        out = super().check(value, where)
        if self.increasing:
            for i in range(1, len(out)):
                if not out[i] > out[i - 1]:
                    raise ProblemError(
                        where,
                        f"must be strictly increasing, got {_show(out[i])} after {_show(out[i - 1])} "
                        f"at index {i}",
                    )
        return out


class _Vec(_Spec):
    """A fixed-length list of numbers, e.g. a point ``[x, z]``."""

    def __init__(self, n: int = 2, what: str = "[x, z]") -> None:
        self.n, self.what = n, what

    def check(self, value: Any, where: str) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != self.n:
            raise ProblemError(where, f"must be {self.what} ({self.n} numbers), got {_show(value)}")
        return tuple(_Num().check(v, f"{where}[{i}]") for i, v in enumerate(value))


class _Interval(_Spec):
    """``[lo, hi]`` with ``lo <= hi`` and an optional floor on ``lo``."""

    def __init__(self, ge: float | None = None) -> None:
        self.ge = ge

    def check(self, value: Any, where: str) -> tuple[float, float]:
        lo, hi = _Vec(2, "[lo, hi]").check(value, where)
        if lo > hi:
            raise ProblemError(where, f"lower bound {_show(lo)} is above upper bound {_show(hi)}")
        if self.ge is not None and lo < self.ge:
            raise ProblemError(where, f"lower bound must be >= {_show(self.ge)}, got {_show(lo)}")
        return lo, hi


class _Box(_Spec):
    """``[[x_min, z_min], [x_max, z_max]]``; a zero extent fixes that coordinate."""

    def check(self, value: Any, where: str) -> tuple[tuple[float, float], tuple[float, float]]:
        if not isinstance(value, list) or len(value) != 2:
            raise ProblemError(where, f"must be [[x_min, z_min], [x_max, z_max]], got {_show(value)}")
        lo = _Vec().check(value[0], f"{where}[0]")
        hi = _Vec().check(value[1], f"{where}[1]")
        for axis, a, b in (("x", lo[0], hi[0]), ("z", lo[1], hi[1])):
            if a > b:
                raise ProblemError(where, f"{axis}_min {_show(a)} is above {axis}_max {_show(b)}")
        return lo, hi


class _Segment(_Spec):
    """``[[x0, z0], [x1, z1]]`` with distinct ends."""

    def check(self, value: Any, where: str) -> tuple[tuple[float, float], tuple[float, float]]:
        if not isinstance(value, list) or len(value) != 2:
            raise ProblemError(where, f"must be [[x0, z0], [x1, z1]], got {_show(value)}")
        a = _Vec().check(value[0], f"{where}[0]")
        b = _Vec().check(value[1], f"{where}[1]")
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-9:
            raise ProblemError(where, f"must have two distinct ends, got {_show(list(a))} twice")
        return a, b


class _NumOrList(_Spec):
    """A number or a list of numbers (a moment's ``value``); the kind decides which."""

    def check(self, value: Any, where: str) -> float | tuple[float, ...]:
        if isinstance(value, list):
            return _NumList().check(value, where)
        return _Num().check(value, where)


@dataclass(frozen=True)
class _F:
    spec: _Spec
    required: bool = False
    default: Any = _ABSENT


class _Table(_Spec):
    """A TOML table with a fixed set of keys."""

    def __init__(self, label: str, fields: dict[str, _F]) -> None:
        self.label, self.fields = label, fields

    def check(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise ProblemError(where or "problem", f"must be a table, got {_show(value)}")
        known = list(self.fields)
        out: dict[str, Any] = {}
        for key, item in value.items():
            if key not in self.fields:
                raise _unknown_key(where, key, known, self.label)
            out[key] = self.fields[key].spec.check(item, _join(where, key))
        for key, f in self.fields.items():
            if key in out:
                continue
            if f.required:
                raise ProblemError(_join(where, key), "is required")
            if f.default is not _ABSENT:
                out[key] = f.default
        return out


class _Map(_Spec):
    """A table of user-named entries (``[contacts.<name>]``), each following ``item``."""

    def __init__(self, item: _Spec, label: str, min_len: int = 0, keys: Sequence[str] | None = None) -> None:
        self.item, self.label, self.min_len, self.keys = item, label, min_len, keys

    def check(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise ProblemError(where, f"must be a table, got {_show(value)}")
        if len(value) < self.min_len:
            raise ProblemError(where, f"needs at least {self.min_len} entry, got none")
        out = {}
        for key, item in value.items():
            if self.keys is not None and key not in self.keys:
                raise _unknown_key(where, key, list(self.keys), self.label)
            out[key] = self.item.check(item, _join(where, key))
        return out


class _Array(_Spec):
    """An array of tables (``[[phases]]``)."""

    def __init__(self, item: _Table, min_len: int = 0) -> None:
        self.item, self.min_len = item, min_len

    def check(self, value: Any, where: str) -> tuple[dict[str, Any], ...]:
        if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
            raise ProblemError(where, f"must be an array of tables ([[{where}]]), got {_show(value)}")
        if len(value) < self.min_len:
            raise ProblemError(where, f"needs at least {self.min_len} table ([[{where}]]), got none")
        return tuple(self.item.check(v, f"{where}[{i}]") for i, v in enumerate(value))


class _PathTable(_Spec):
    """The ``[path]`` table: keys are checked here, values by ``models.paths``."""

    label = "[path]"

    @property
    def keys(self) -> list[str]:
        out = ["kind"]
        for keys in PATH_KEYS_BY_KIND.values():
            out.extend(k for k in keys if k not in out)
        return out

    def check(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise ProblemError(where, f"must be a table, got {_show(value)}")
        for key in value:
            if key not in self.keys:
                raise _unknown_key(where, key, self.keys, self.label)
        if "kind" not in value:
            raise ProblemError(f"{where}.kind", f"is required (one of {', '.join(PATH_KINDS)})")
        kind = _Str(PATH_KINDS).check(value["kind"], f"{where}.kind")
        for key in value:
            if key != "kind" and key not in PATH_KEYS_BY_KIND[kind]:
                owners = [k for k, keys in PATH_KEYS_BY_KIND.items() if key in keys]
                raise ProblemError(
                    f"{where}.{key}",
                    f"is for kind = {' or '.join(json.dumps(k) for k in owners)} only, "
                    f"not {json.dumps(kind)}",
                )
        if kind == "polyline":
            if "corner_rule" in value:
                _Str(CORNER_RULES).check(value["corner_rule"], f"{where}.corner_rule")
            else:
                corners = _polyline_corners(value, where)
                if corners:
                    raise ProblemError(
                        f"{where}.corner_rule",
                        f'is required for a polyline with corners (the first at vertex {corners[0].index}, '
                        f"s = {corners[0].s:.4g} m): every solver refuses a sharp corner without a rule; give one "
                        f"of {', '.join(CORNER_RULES)} (docs/physics.md, corners), "
                        'or use kind = "rounded" with a corner_radius',
                    )
        return dict(value)


def _polyline_corners(value: Mapping[str, Any], where: str) -> list:
    """The corners of a polyline table's points (none where the points are bad: building the
    path reports those, naming the field)."""
    if "points" not in value:
        return []
    try:
        return Polyline(value["points"], None, field=where).corners()
    except McsynthError:
        return []


def _apex_table() -> _Table:
    return _Table(
        "[[phases]] apex",
        {
            "s": _F(_Num()),
            "x": _F(_Num()),
            "over_contact": _F(_Bool()),
            "highest": _F(_Bool()),
            "speed": _F(_Num(ge=0.0), required=True),
        },
    )


def _boundary_table(label: str) -> _Table:
    return _Table(label, {"s": _F(_Num()), "x": _F(_Num()), "speed": _F(_Num(ge=0.0))})


_CONTACT = _Table(
    "[contacts.<name>]",
    {
        "position": _F(_Vec(), required=True),
        "normal_angle_deg": _F(_Num()),
        "normal": _F(_Vec(2, "[nx, nz]")),
        "mu": _F(_Num(gt=0.0)),
        "kind": _F(_Str((SURFACE, GRASP)), default=SURFACE),
        "f_min": _F(_Num(ge=0.0)),
        "f_max": _F(_Num()),
        "max_reach": _F(_Num(gt=0.0)),
        "normal_force": _F(_Interval()),
        "tangential_force": _F(_Interval()),
    },
)

_TOP = _Table(
    "the top level",
    {
        "name": _F(_Name()),
        "description": _F(_Str(), default=""),
        "body": _F(
            _Table(
                "[body]",
                {"mass": _F(_Num(gt=0.0), required=True), "gravity": _F(_Num(gt=0.0), default=9.81)},
            ),
            required=True,
        ),
        "path": _F(_PathTable(), required=True),
        "contacts": _F(_Map(_CONTACT, "[contacts]", min_len=1), required=True),
        "phases": _F(
            _Array(
                _Table(
                    "[[phases]]",
                    {
                        "name": _F(_Str(nonempty=True)),
                        "contacts": _F(_List(_Str(), "contact names"), required=True),
                        "s_end": _F(_Num()),
                        "t_end": _F(_Num()),
                        "apex": _F(_apex_table()),
                        "min_duration": _F(_Num(ge=0.0)),
                    },
                ),
                min_len=1,
            ),
            required=True,
        ),
        "start": _F(_boundary_table("[start]")),
        "end": _F(_boundary_table("[end]")),
        "limits": _F(_Table("[limits]", {"tension": _F(_Interval())})),
        "search": _F(
            _Table(
                "[search]",
                {
                    "switch_points": _F(_Bool(), default=False),
                    "apex_speed": _F(_Interval(ge=0.0)),
                    "contacts": _F(
                        _Map(
                            _Table(
                                "[search.contacts.<name>]",
                                {"position_box": _F(_Box()), "along": _F(_Segment())},
                            ),
                            "[search.contacts]",
                        )
                    ),
                },
            )
        ),
        "objective": _F(
            _Table(
                "[objective]",
                {
                    "kind": _F(_Str(OBJECTIVE_KINDS), default="effort"),
                    "weights": _F(_Map(_Num(ge=0.0), "[objective] weights", keys=OBJECTIVE_TERMS)),
                    "reference": _F(_Str(nonempty=True)),
                    "tension_rate_weight": _F(_Num(ge=0.0), default=0.0),
                },
            )
        ),
        "solver": _F(
            _Table(
                "[solver]",
                {
                    "transcription": _F(_Str(TRANSCRIPTIONS), default="trapezoidal"),
                    "nodes_per_phase": _F(_Int(ge=2, le=MAX_NODES, why=" (the NLP's node budget)"), default=100),
                    "tolerance": _F(_Num(gt=0.0), default=1e-8),
                    "max_iterations": _F(_Int(ge=1), default=3000),
                    "max_wall_time": _F(_Num(gt=0.0), default=60.0),
                },
            )
        ),
        "baseline": _F(
            _Table(
                "[baseline]",
                {
                    "epsilon": _F(_Num(gt=0.0), default=1e-3),
                    "max_steps": _F(_Int(ge=1, le=MAX_BASELINE_STEPS, why=" (a phase curve's arrays are "
                                                                             "allocated for them)"),
                                    default=200000),
                    "two_contact_rule": _F(_Str(TWO_CONTACT_RULES), default="fastest"),
                    "flight_seed_s": _F(_Num(ge=0.0)),
                    "flight_speed_range": _F(_Interval(ge=0.0), default=(0.0, 4.0)),
                },
            )
        ),
        "motion": _F(
            _Table(
                "[motion]",
                {
                    "kind": _F(_Str(MOTION_KINDS), required=True),
                    "center_s": _F(_Num()),
                    "amplitude": _F(_Num(gt=0.0)),
                    "period": _F(_Num(gt=0.0)),
                    "cycles": _F(_Num(gt=0.0)),
                    "t": _F(_NumList(min_len=2, increasing=True)),
                    "s": _F(_NumList(min_len=2)),
                },
            )
        ),
        "moment": _F(
            _Table(
                "[moment]",
                {
                    "kind": _F(_Str(MOMENT_KINDS), required=True),
                    "over": _F(_Str(("t", "s"))),
                    "at": _F(_NumList(min_len=2, increasing=True)),
                    "value": _F(_NumOrList(), required=True),
                },
            )
        ),
    },
)


def _collect_homes(spec: _Spec, homes: dict[str, list[str]]) -> None:
    """Index every key of the schema by the tables that accept it (for hints)."""
    if isinstance(spec, _Table):
        for key, f in spec.fields.items():
            if spec.label not in homes.setdefault(key, []):
                homes[key].append(spec.label)
            _collect_homes(f.spec, homes)
    elif isinstance(spec, _PathTable):
        for key in spec.keys:
            homes.setdefault(key, []).append(spec.label)
    elif isinstance(spec, (_Map, _Array)):
        _collect_homes(spec.item, homes)


_KEY_HOMES: dict[str, list[str]] = {}
_collect_homes(_TOP, _KEY_HOMES)


# --------------------------------------------------------------------------- the data model


@dataclass(frozen=True)
class Body:
    """The actor as a point mass.

    Parameters
    ----------
    mass: [kg], > 0.
    gravity: [m/s^2], > 0; gravity acts along -z (SPEC section 2).
    """

    mass: float
    gravity: float = 9.81


@dataclass(frozen=True)
class Apex:
    """A place on the path where a phase's speed is given (SPEC section 3).

    Parameters
    ----------
    where: ``"s"``, ``"x"``, ``"over_contact"`` (p_x = c_x of the phase's one
        contact) or ``"highest"`` (the top of the path).
    value: [m] the s or x given; None for ``over_contact`` and ``highest``.
    speed: [m/s] CoM speed |v| there, >= 0.
    """

    where: str
    value: float | None
    speed: float


@dataclass(frozen=True)
class Phase:
    """One phase of the contact plan.

    Parameters
    ----------
    name: the phase's name.
    contacts: names of the one or two active contacts, in file order (the first
        is contact 1 of the tension f_t = e12 . (f1 - f2), SPEC section 2).
    s_end: [m] path parameter where the phase ends (None on the last phase, or
        where switch points are free and no seed was given).
    t_end: [s] time where the phase ends, with a prescribed ``[motion]`` only.
    apex: the apex state of the phase, if given.
    min_duration: [s] least duration the optimizer may give the phase (None: no floor).
        A minimum-effort leap otherwise shrinks its one-contact flight to nothing, since
        two contacts share the load.
    """

    name: str
    contacts: tuple[str, ...]
    s_end: float | None
    t_end: float | None
    apex: Apex | None
    min_duration: float | None = None


@dataclass(frozen=True)
class Boundary:
    """A boundary condition; an x given in the file is converted to s at load.

    Parameters
    ----------
    s: [m] path parameter, or None (free / the end of the path).
    speed: [m/s] CoM speed there, or None (free).
    """

    s: float | None = None
    speed: float | None = None


@dataclass(frozen=True)
class Limits:
    """The actor's strength.

    Parameters
    ----------
    tension: [N], (lo, hi) bounds on the internal tension between two contacts,
        or None (unbounded).
    """

    tension: tuple[float, float] | None = None


@dataclass(frozen=True)
class ContactSearch:
    """How far the optimizer may move one contact (thesis section 3.2.2: +/- 5 cm).

    Parameters
    ----------
    position_box: [m], ((x_min, z_min), (x_max, z_max)), or None.
    along: [m], ((x0, z0), (x1, z1)), a surface segment to slide on, or None.
    """

    position_box: tuple[tuple[float, float], tuple[float, float]] | None = None
    along: tuple[tuple[float, float], tuple[float, float]] | None = None


@dataclass(frozen=True)
class Search:
    """What the optimizer may choose (SPEC section 9); absent means fixed.

    Parameters
    ----------
    switch_points: the phase-switch points are free.
    apex_speed: [m/s], (lo, hi) bounds on apex speeds, or None (as given).
    contacts: contact name -> its freedom.
    """

    switch_points: bool = False
    apex_speed: tuple[float, float] | None = None
    contacts: dict[str, ContactSearch] = field(default_factory=dict)


@dataclass(frozen=True)
class Objective:
    """What the optimizer minimises (SPEC section 9).

    Parameters
    ----------
    kind: effort | tension | acceleration | time | fit | weighted.
    weights: term -> weight; for a single-term kind this is ``{kind: 1.0}``.
    reference: absolute path of the reference CSV (columns s, speed) for a fit
        term, or None.
    tension_rate_weight: [1/(N/s)^2] penalty on the rate of change of tension.
    """

    kind: str = "effort"
    weights: dict[str, float] = field(default_factory=lambda: {"effort": 1.0})
    reference: pathlib.Path | None = None
    tension_rate_weight: float = 0.0


@dataclass(frozen=True)
class SolverOptions:
    """Settings of the collocation NLP (SPEC section 9).

    Parameters
    ----------
    transcription: trapezoidal | hermite_simpson.
    nodes_per_phase: collocation nodes in each phase, >= 2.
    tolerance: IPOPT tolerance, > 0.
    max_iterations: IPOPT iteration budget, >= 1.
    max_wall_time: [s] wall-time budget, > 0.
    """

    transcription: str = "trapezoidal"
    nodes_per_phase: int = 100
    tolerance: float = 1e-8
    max_iterations: int = 3000
    max_wall_time: float = 60.0


@dataclass(frozen=True)
class BaselineOptions:
    """Settings of the phase-curve recursion planner (SPEC section 5).

    Parameters
    ----------
    epsilon: [s] time step magnitude of the recursion (T2.22-T2.23), > 0.
    max_steps: step budget, >= 1.
    two_contact_rule: fastest | least_effort, the (u, f_t) choice in two-contact phases.
    flight_seed_s: [m] where the single-contact search starts, or None.
    flight_speed_range: [m/s], (lo, hi) speeds searched at the seed.
    """

    epsilon: float = 1e-3
    max_steps: int = 200000
    two_contact_rule: str = "fastest"
    flight_seed_s: float | None = None
    flight_speed_range: tuple[float, float] = (0.0, 4.0)


def _check_times(t: Any, t0: float, t1: float, what: str) -> np.ndarray:
    tt = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(tt)):
        raise ProblemError(what, "can only be evaluated at finite values")
    span = max(t1 - t0, 1.0)
    bad = (tt < t0 - 1e-9 * span) | (tt > t1 + 1e-9 * span)
    if np.any(bad):
        first = float(tt.reshape(-1)[np.argmax(bad.reshape(-1))])
        raise ProblemError(what, f"is defined from {_g(t0)} to {_g(t1)}, asked at {_g(first)}")
    return tt


@dataclass(frozen=True)
class Motion:
    """A prescribed CoM motion s(t) along the path (PROBLEM_FORMAT.md, [motion]).

    ``oscillation``: s(t) = center_s + amplitude sin(2 pi t / period) for
    t in [0, cycles * period]. ``table``: a C2 cubic spline (not-a-knot)
    through (t, s). The motion may reverse along the path (s-dot changes sign).

    Parameters
    ----------
    kind: oscillation | table.
    center_s: [m] centre of the oscillation.
    amplitude: [m] amplitude along the path.
    period: [s] period.
    cycles: number of periods (may be fractional).
    t: [s], (N,), sample times of a table, strictly increasing.
    s: [m], (N,), path parameter at those times.
    """

    kind: str
    center_s: float | None = None
    amplitude: float | None = None
    period: float | None = None
    cycles: float | None = None
    t: tuple[float, ...] | None = None
    s: tuple[float, ...] | None = None
    _spline: Any = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        if self.kind == "table":
            from scipy.interpolate import CubicSpline  # imported where used: it costs start-up time

            object.__setattr__(self, "_spline", CubicSpline(np.asarray(self.t), np.asarray(self.s)))

    @property
    def t_start(self) -> float:
        """[s] first time of the motion."""
        return 0.0 if self.kind == "oscillation" else float(self.t[0])

    @property
    def t_stop(self) -> float:
        """[s] last time of the motion."""
        return float(self.cycles * self.period) if self.kind == "oscillation" else float(self.t[-1])

    @property
    def duration(self) -> float:
        """[s] length of the motion."""
        return self.t_stop - self.t_start

    def s_of_t(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path parameter and its first two time derivatives at times ``t``.

        Parameters
        ----------
        t: [s], scalar or (N,), inside [t_start, t_stop].

        Returns
        -------
        (s [m], sdot [m/s], sddot [m/s^2]), each shaped like ``t``.
        """
        tt = _check_times(t, self.t_start, self.t_stop, "motion")
        if self.kind == "oscillation":
            w = 2.0 * math.pi / self.period
            sin, cos = np.sin(w * tt), np.cos(w * tt)
            return (
                self.center_s + self.amplitude * sin,
                self.amplitude * w * cos,
                -self.amplitude * w * w * sin,
            )
        spline = self._spline
        return spline(tt), spline(tt, 1), spline(tt, 2)

    def sample_s(self, t0: float | None = None, t1: float | None = None, n: int = 2001) -> np.ndarray:
        """[m], (n,), s(t) on a uniform grid over [t0, t1] (default: the whole motion)."""
        a = self.t_start if t0 is None else t0
        b = self.t_stop if t1 is None else t1
        return self.s_of_t(np.linspace(a, b, n))[0]


@dataclass(frozen=True)
class Moment:
    """The moment m_y about the CoM (SPEC section 2, sign of T2.10; App. A-C).

    Parameters
    ----------
    kind: constant | table.
    over: ``"t"`` (a function of time) or ``"s"`` (of the path parameter).
    at: [s] or [m], (N,), strictly increasing knots of a table; None for a constant.
    value: [N*m], a number (constant) or (N,) values at the knots (C2 cubic spline).
    """

    kind: str
    over: str
    at: tuple[float, ...] | None
    value: float | tuple[float, ...]
    _spline: Any = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        if self.kind == "table":
            from scipy.interpolate import CubicSpline

            object.__setattr__(self, "_spline", CubicSpline(np.asarray(self.at), np.asarray(self.value)))

    def value_at(self, x: Any) -> np.ndarray:
        """m_y [N*m] at ``x`` ([s] or [m] according to ``over``), shaped like ``x``.

        A table is not extrapolated: asking outside its knots is an error.
        """
        if self.kind == "constant":
            xx = np.asarray(x, dtype=float)
            if not np.all(np.isfinite(xx)):
                raise ProblemError("moment", "can only be evaluated at finite values")
            return np.full(xx.shape, float(self.value))
        xx = _check_times(x, self.at[0], self.at[-1], "moment.at")
        return self._spline(xx)


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated multi-contact maneuver (PROBLEM_FORMAT.md).

    The CoM moves on ``path`` p(s), s in [0, path.s_max]; phase k has one or
    two active contacts; in a phase with one contact the path acceleration is
    fixed by the moment balance (SPEC section 4), with two the internal tension
    f_t is free within ``limits.tension`` (SPEC sections 6 and 8). Speeds are CoM
    speeds |v| [m/s]. Either the motion is free (``start``, ``end``, phase ends
    at ``s_end``, apex states) or it is prescribed (``motion``, phase ends at
    ``t_end``).

    Build one with :func:`problem_from_dict` or :func:`problems.load_problem`;
    never by hand (the builder enforces the cross-field rules).
    """

    name: str
    description: str
    source: pathlib.Path | None
    body: Body
    path: Path
    contacts: dict[str, Contact]
    phases: tuple[Phase, ...]
    start: Boundary
    end: Boundary
    limits: Limits
    search: Search
    objective: Objective
    solver: SolverOptions
    baseline: BaselineOptions
    motion: Motion | None
    moment: Moment | None
    raw: dict
    _apex_cache: dict = field(init=False, repr=False, default_factory=dict)

    # ----------------------------------------------------------------- queries

    @property
    def s_start(self) -> float:
        """[m] where the motion starts along the path (``start.s``, else 0)."""
        return 0.0 if self.start.s is None else self.start.s

    @property
    def s_stop(self) -> float:
        """[m] where the motion ends along the path (``end.s``, else ``path.s_max``)."""
        return float(self.path.s_max) if self.end.s is None else self.end.s

    def phase_contacts(self, i: int) -> tuple[Contact, ...]:
        """The Contact objects of phase ``i``, in the phase's order."""
        return tuple(self.contacts[name] for name in self._phase(i).contacts)

    def switch_s(self) -> list[float | None]:
        """[m] ``s_end`` of every phase but the last (None where free and unseeded)."""
        return [p.s_end for p in self.phases[:-1]]

    def phase_s_range(self, i: int) -> tuple[float, float]:
        """[m] the (lowest, highest) s the CoM visits in phase ``i``.

        Without a motion: from the previous phase's ``s_end`` (or ``s_start``) to
        this phase's (or ``s_stop``); a free, unseeded switch point falls back on
        the ends of the motion. With a motion: the range of s(t) over the
        phase's time window.
        """
        self._phase(i)
        if self.motion is not None:
            t0, t1 = self.phase_t_range(i)
            s = self.motion.sample_s(t0, t1)
            return float(s.min()), float(s.max())
        lo = self.phases[i - 1].s_end if i > 0 else None
        hi = self.phases[i].s_end if i < len(self.phases) - 1 else None
        return (self.s_start if lo is None else lo), (self.s_stop if hi is None else hi)

    def phase_t_range(self, i: int) -> tuple[float, float]:
        """[s] (t0, t1) of phase ``i`` under a prescribed motion."""
        self._phase(i)
        if self.motion is None:
            raise ProblemError(f"phases[{i}]", "has no time window: the problem has no [motion]")
        t0 = self.phases[i - 1].t_end if i > 0 else self.motion.t_start
        t1 = self.phases[i].t_end if i < len(self.phases) - 1 else self.motion.t_stop
        return float(t0), float(t1)

    def apex_s(self, i: int) -> float:
        """[m] the path parameter of phase ``i``'s apex (SPEC section 3).

        ``x`` is converted with the path's inverse; ``over_contact`` is the s
        where p_x(s) = c_x inside the phase's range (the root nearest the middle
        of the range), or, if there is none, the s of the range nearest to it;
        ``highest`` is ``path.highest_s()``.
        """
        apex = self._phase(i).apex
        if apex is None:
            raise ProblemError(f"phases[{i}].apex", "is not given")
        if i not in self._apex_cache:
            if apex.where == "s":
                s = float(apex.value)
            elif apex.where == "x":
                s = float(self.path.s_from_x(apex.value))
            elif apex.where == "highest":
                s = float(self.path.highest_s())
            else:
                contact = self.phase_contacts(i)[0]
                s = _s_over(self.path, float(contact.position[0]), *self.phase_s_range(i))
            self._apex_cache[i] = s
        return self._apex_cache[i]

    def with_overrides(self, overrides: Mapping[str, Any]) -> Problem:
        """A copy with some fields replaced, validated again from scratch.

        Parameters
        ----------
        overrides: dotted field name -> new value, as in the file, e.g.
            ``{"contacts.board.mu": 0.5, "phases[1].apex.speed": 0.7,
            "limits.tension": [-250.0, -250.0]}``. A table that the file lacks
            is created. An unknown name raises :class:`ProblemError` naming it.
        """
        raw = copy.deepcopy(self.raw)
        for name, value in overrides.items():
            _set_dotted(raw, name, value)
        return problem_from_dict(raw, self.source)

    def _phase(self, i: int) -> Phase:
        if not isinstance(i, (int, np.integer)) or not -len(self.phases) <= i < len(self.phases):
            raise ProblemError("phases", f"has {len(self.phases)} entries, asked for index {i}")
        return self.phases[i]


# --------------------------------------------------------------------------- path helpers


def _px(path: Path, s: float) -> float:
    p = path.evaluate(float(s))[0]
    return float(np.asarray(p, dtype=float).reshape(-1)[0])


def _s_over(path: Path, c_x: float, lo: float, hi: float) -> float:
    """[m] s in [lo, hi] with p_x(s) = c_x (root nearest the middle), else the nearest s."""
    from scipy.optimize import brentq, minimize_scalar

    if hi <= lo:
        return lo
    grid = np.linspace(lo, hi, 401)
    gap = np.asarray(path.evaluate(grid)[0], dtype=float)[:, 0] - c_x
    roots = [float(grid[k]) for k in np.flatnonzero(gap == 0.0)]
    for k in np.flatnonzero(gap[:-1] * gap[1:] < 0.0):
        roots.append(brentq(lambda s: _px(path, s) - c_x, grid[k], grid[k + 1], xtol=1e-12))
    if roots:
        middle = 0.5 * (lo + hi)
        return min(roots, key=lambda r: abs(r - middle))
    k = int(np.argmin(np.abs(gap)))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    res = minimize_scalar(lambda s: abs(_px(path, s) - c_x), bounds=(a, b), method="bounded",
                          options={"xatol": 1e-12})
    return float(res.x)


def _x_range(path: Path) -> tuple[float, float]:
    a, b = _px(path, 0.0), _px(path, float(path.s_max))
    return min(a, b), max(a, b)


def _s_from_place(path: Path, table: Mapping[str, Any], where: str) -> float | None:
    """[m] s of a place given by ``s`` or ``x`` (x only on monotone-x paths)."""
    if "s" in table and "x" in table:
        raise ProblemError(where, "gives both s and x; keep one")
    s_max = float(path.s_max)
    if "s" in table:
        s = table["s"]
        if not -_PLACE_TOL <= s <= s_max + _PLACE_TOL:
            raise ProblemError(f"{where}.s", f"must lie on the path (0 <= s <= {_g(s_max)}), got {_show(s)}")
        return min(max(s, 0.0), s_max)
    if "x" in table:
        x = table["x"]
        if not path.x_is_monotone:
            raise ProblemError(
                f"{where}.x",
                f"needs a path with monotone x; this {path.kind} path reverses in x, so give s instead",
            )
        x0, x1 = _x_range(path)
        if not x0 - _PLACE_TOL <= x <= x1 + _PLACE_TOL:
            raise ProblemError(
                f"{where}.x", f"must lie on the path ({_g(x0)} <= x <= {_g(x1)}), got {_show(x)}"
            )
        try:
            return float(path.s_from_x(min(max(x, x0), x1)))
        except McsynthError as exc:
            raise ProblemError(f"{where}.x", f"cannot be placed on the path: {exc}") from exc
    return None


def _build_path(table: dict[str, Any]) -> Path:
    try:
        return path_from_dict(table, "path")
    except ProblemError:
        raise
    except McsynthError as exc:  # a PathError from a constructor: same rule, our type
        raise ProblemError("path", str(exc)) from exc


# --------------------------------------------------------------------------- overrides


_TOKEN = re.compile(r"^([^.\[\]]+)((?:\[\d+\])*)$")


def _set_dotted(raw: dict, name: str, value: Any) -> None:
    """Set ``raw[...]`` at a dotted field name, checking each step against the schema."""
    if not isinstance(name, str) or not name:
        raise ProblemError("override", f"names must be non-empty strings, got {_show(name)}")
    spec: _Spec = _TOP
    node: Any = raw
    where = ""
    parts = name.split(".")
    for n, part in enumerate(parts):
        m = _TOKEN.match(part)
        if m is None:
            raise _named_error(name, f"unknown key {name} (cannot read {part!r})")
        key, indices = m.group(1), [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
        last = n == len(parts) - 1
        if isinstance(spec, _Table):
            if key not in spec.fields:
                raise _unknown_key(where, key, list(spec.fields), spec.label)
            child = spec.fields[key].spec
        elif isinstance(spec, _PathTable):
            if key not in spec.keys:
                raise _unknown_key(where, key, spec.keys, spec.label)
            child = _Spec()
        elif isinstance(spec, _Map):
            known = list(spec.keys) if spec.keys is not None else list(node) if where == "contacts" else None
            if where == "search.contacts":
                known = list(raw.get("contacts", {}))
            if known is not None and key not in known:
                close = _suggest(key, known)
                hint = f"did you mean {close}?" if close else "known: " + ", ".join(known)
                raise _named_error(name, f"unknown key {_join(where, key)} ({hint})")
            child = spec.item
        else:
            raise _named_error(name, f"unknown key {name} ({where} holds a value, not a table)")
        where = _join(where, key)
        if indices and not isinstance(child, _Array):
            raise _named_error(name, f"unknown key {name} ({where} is not an array)")
        if last and not indices:
            node[key] = copy.deepcopy(value)
            return
        if not isinstance(node.get(key, {}), (dict, list)):
            raise _named_error(name, f"unknown key {name} ({where} holds a value, not a table)")
        node = node.setdefault(key, [] if indices else {})
        if indices:
            if len(indices) != 1 or not indices[0] < len(node):
                raise _named_error(name, f"unknown key {name} ({where} has {len(node)} entries)")
            where = f"{where}[{indices[0]}]"
            if last:
                node[indices[0]] = copy.deepcopy(value)
                return
            node, child = node[indices[0]], child.item
        spec = child


# --------------------------------------------------------------------------- the builder


def _build_contact(name: str, c: dict[str, Any]) -> Contact:
    where = f"contacts.{name}"
    if "normal" in c and "normal_angle_deg" in c:
        raise ProblemError(where, "gives both normal and normal_angle_deg; keep one")
    if "normal" in c:
        nx, nz = c["normal"]
        if math.hypot(nx, nz) < 1e-12:
            raise ProblemError(f"{where}.normal", f"must not be the zero vector, got {_show([nx, nz])}")
        normal = unit_normal(vector=[nx, nz])
    elif "normal_angle_deg" in c:
        normal = unit_normal(angle_deg=c["normal_angle_deg"])
    else:
        raise ProblemError(f"{where}.normal", "is required (normal = [nx, nz] or normal_angle_deg = ...)")
    kind = c["kind"]
    if kind == SURFACE:
        for key in ("normal_force", "tangential_force"):
            if key in c:
                raise ProblemError(
                    f"{where}.{key}", 'is for kind = "grasp" only (a surface has a friction cone)'
                )
        if "mu" not in c:
            raise ProblemError(f"{where}.mu", "is required")
        f_min = c.get("f_min", 0.0)
        if "f_max" in c and not c["f_max"] > f_min:
            raise ProblemError(f"{where}.f_max", f"must be > f_min = {_show(f_min)}, got {_show(c['f_max'])}")
    else:
        for key in ("f_min", "f_max"):
            if key in c:
                raise ProblemError(
                    f"{where}.{key}",
                    'is for kind = "surface" only (a grasp bounds its force with normal_force)'
                )
        for key in ("normal_force", "tangential_force"):
            if key not in c:
                raise ProblemError(f"{where}.{key}", 'is required for kind = "grasp" ([lo, hi] in N)')
        f_min = 0.0
    return Contact(
        name=name,
        position=np.array(c["position"], dtype=float),
        normal=normal,
        mu=c.get("mu"),
        kind=kind,
        f_min=float(f_min),
        f_max=c.get("f_max"),
        max_reach=c.get("max_reach"),
        normal_force=c.get("normal_force"),
        tangential_force=c.get("tangential_force"),
    )


def _build_motion(m: dict[str, Any], path: Path) -> Motion:
    kind = m["kind"]
    for key in m:
        if key != "kind" and key not in MOTION_KEYS_BY_KIND[kind]:
            other = "table" if kind == "oscillation" else "oscillation"
            raise ProblemError(f"motion.{key}", f'is for kind = "{other}" only, not "{kind}"')
    for key in MOTION_KEYS_BY_KIND[kind]:
        if key not in m:
            raise ProblemError(f"motion.{key}", f'is required for kind = "{kind}"')
    if kind == "table" and len(m["s"]) != len(m["t"]):
        raise ProblemError(
            "motion.s", f"must have as many entries as motion.t ({len(m['t'])}), got {len(m['s'])}"
        )
    motion = Motion(kind=kind, **{k: m[k] for k in MOTION_KEYS_BY_KIND[kind]})
    # The spline may overshoot its knots, so the dense samples are what must stay on the path.
    s = motion.sample_s()
    s_max = float(path.s_max)
    if s.min() < -_PLACE_TOL or s.max() > s_max + _PLACE_TOL:
        raise ProblemError(
            "motion", f"reaches s = {_g(s.min())} to {_g(s.max())}, outside the path (0 <= s <= {_g(s_max)})"
        )
    return motion


def _build_moment(m: dict[str, Any], motion: Motion | None, s_lo: float, s_hi: float) -> Moment:
    kind = m["kind"]
    if kind == "constant":
        if "at" in m:
            raise ProblemError("moment.at", 'is for kind = "table" only, not "constant"')
        if not isinstance(m["value"], float):
            got = _show(list(m["value"]))
            raise ProblemError("moment.value", f'must be a number for kind = "constant", got {got}')
        return Moment("constant", m.get("over", "s"), None, m["value"])
    if "over" not in m:
        raise ProblemError("moment.over", 'is required for kind = "table" (t or s)')
    if "at" not in m:
        raise ProblemError("moment.at", 'is required for kind = "table"')
    value, at = m["value"], m["at"]
    if not isinstance(value, tuple):
        raise ProblemError(
            "moment.value", f'must be a list of numbers for kind = "table", got {_show(value)}'
        )
    if len(value) != len(at):
        raise ProblemError(
            "moment.value", f"must have as many entries as moment.at ({len(at)}), got {len(value)}"
        )
    # The table is never extrapolated, so it must cover what the problem will ask.
    if m["over"] == "t" and motion is not None:
        need, unit = (motion.t_start, motion.t_stop), "the motion's time"
    elif m["over"] == "s":
        if motion is not None:
            s = motion.sample_s()
            need = (float(s.min()), float(s.max()))
        else:
            need = (s_lo, s_hi)
        unit = "the s the CoM visits"
    else:
        need = None
    if need is not None:
        span = max(need[1] - need[0], 1.0)
        if at[0] > need[0] + 1e-9 * span or at[-1] < need[1] - 1e-9 * span:
            raise ProblemError(
                "moment.at",
                f"must cover {unit}, {_g(need[0])} to {_g(need[1])}, got {_show(at[0])} to {_show(at[-1])}",
            )
    return Moment("table", m["over"], at, value)


def _read_reference(reference: str, source: pathlib.Path | None) -> pathlib.Path:
    base = source.parent if source is not None else pathlib.Path.cwd()
    ref = (base / reference).resolve()
    if not ref.is_file():
        raise ProblemError(
            "objective.reference", f"file {ref} does not exist (paths are relative to the problem file)"
        )
    with ref.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header = [h.strip() for h in rows[0]] if rows else []
    if "s" not in header or "speed" not in header:
        got = ", ".join(header) or "none"
        raise ProblemError("objective.reference", f"{ref} needs columns s and speed, got {got}")
    js, jv = header.index("s"), header.index("speed")
    n = 0
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        for j in (js, jv):
            try:
                v = float(row[j])
            except (IndexError, ValueError):
                cell = row[j] if j < len(row) else ""
                raise ProblemError(
                    "objective.reference", f"{ref} line {line}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise ProblemError(
                    "objective.reference", f"{ref} line {line}: must be finite, got {_show(v)}"
                )
        n += 1
    if n < 2:
        raise ProblemError("objective.reference", f"{ref} needs at least 2 rows of s, speed, got {n}")
    return ref


def _known(contacts: Mapping[str, Contact]) -> str:
    return ", ".join(contacts)


def _check_phase_contacts(where: str, cs: tuple[str, ...], contacts: Mapping[str, Contact]) -> None:
    if not 1 <= len(cs) <= 2:
        listed = f" ({', '.join(cs)})" if cs else ""
        raise ProblemError(f"{where}.contacts", f"must name one or two contacts, got {len(cs)}{listed}")
    for c in cs:
        if c not in contacts:
            raise ProblemError(f"{where}.contacts", f"names unknown contact {c} (known: {_known(contacts)})")
    if len(cs) == 2 and cs[0] == cs[1]:
        raise ProblemError(f"{where}.contacts", f"names {cs[0]} twice")
    if len(cs) == 2 and np.allclose(contacts[cs[0]].position, contacts[cs[1]].position, atol=1e-9):
        raise ProblemError(f"{where}.contacts", f"{cs[0]} and {cs[1]} are at the same point")


def _phase_t_end(where: str, ph: dict, last: bool, motion: Motion, prev: float | None) -> float | None:
    """The end time of a phase under a prescribed motion (PROBLEM_FORMAT.md, [motion])."""
    if "s_end" in ph:
        raise ProblemError(f"{where}.s_end", "is not allowed with [motion] (phases end at t_end)")
    if "apex" in ph:
        raise ProblemError(f"{where}.apex", "is not allowed with [motion] (the motion fixes every speed)")
    t_end = ph.get("t_end")
    if last:
        if t_end is not None:
            raise ProblemError(
                f"{where}.t_end", "is not allowed on the last phase (it runs to the end of the motion)"
            )
        return None
    if t_end is None:
        raise ProblemError(
            f"{where}.t_end", "is required (with [motion], each phase but the last ends at a time)"
        )
    if prev is not None and not t_end > prev:
        raise ProblemError(
            f"{where}.t_end", f"must be > the previous phase's t_end = {_g(prev)}, got {_show(t_end)}"
        )
    lo = motion.t_start if prev is None else prev
    if not lo < t_end < motion.t_stop:
        raise ProblemError(
            f"{where}.t_end",
            f"must lie strictly between {_g(lo)} and {_g(motion.t_stop)}, got {_show(t_end)}",
        )
    return t_end


def _phase_s_end(
    where: str, ph: dict, last: bool, free_switch: bool, s_range: tuple[float, float], prev: float | None
) -> float | None:
    """The end place of a phase of a free motion; a seed where switch points are free."""
    if "t_end" in ph:
        raise ProblemError(f"{where}.t_end", "needs a [motion] (without one, phases end at s_end)")
    s_end = ph.get("s_end")
    if last:
        if s_end is not None:
            raise ProblemError(
                f"{where}.s_end", "is not allowed on the last phase (it runs to the end of the path)"
            )
        return None
    if s_end is None:
        if free_switch:
            return None
        raise ProblemError(
            f"{where}.s_end",
            "is required (each phase but the last ends at a given s, unless [search] switch_points = true)",
        )
    if prev is not None and not s_end > prev:
        raise ProblemError(
            f"{where}.s_end", f"must be > the previous phase's s_end = {_g(prev)}, got {_show(s_end)}"
        )
    lo, hi = s_range
    if not lo < s_end < hi:
        raise ProblemError(
            f"{where}.s_end", f"must lie strictly between {_g(lo)} and {_g(hi)}, got {_show(s_end)}"
        )
    return s_end


def _build_phases(
    tables: Sequence[dict],
    contacts: Mapping[str, Contact],
    motion: Motion | None,
    free_switch: bool,
    s_range: tuple[float, float],
) -> list[Phase]:
    phases: list[Phase] = []
    seen: dict[str, int] = {}
    prev: float | None = None
    start: float | None = None  # [s] under [motion]: when the phase starts (None: the motion's start)
    for i, ph in enumerate(tables):
        where = f"phases[{i}]"
        name = ph.get("name", f"phase{i}")
        if name in seen:
            raise ProblemError(f"{where}.name", f"{_show(name)} is already used by phases[{seen[name]}]")
        seen[name] = i
        cs = tuple(ph["contacts"])
        _check_phase_contacts(where, cs, contacts)
        last = i == len(tables) - 1
        s_end = t_end = None
        if motion is not None:
            t_end = _phase_t_end(where, ph, last, motion, prev)
            prev = t_end if t_end is not None else prev
        else:
            s_end = _phase_s_end(where, ph, last, free_switch, s_range, prev)
            prev = s_end if s_end is not None else prev
        floor = ph.get("min_duration")
        if floor is not None:
            _check_min_duration(where, floor, motion, None if motion is None else (start, t_end))
        start = t_end
        phases.append(Phase(name, cs, s_end, t_end, None, floor))
    return phases


def check_node_budget(nodes_per_phase: int, n_phases: int, where: str) -> None:
    """The NLP's size rule (:data:`MAX_NODES` over all phases); ``where`` names the setting."""
    if nodes_per_phase * n_phases > MAX_NODES:
        raise ProblemError(where, f"must be <= {MAX_NODES // n_phases} for {n_phases} phases (at most {MAX_NODES} "
                                  f"collocation nodes in all, some 8 GB), got {nodes_per_phase}")


def _check_min_duration(where: str, floor: float, motion: Motion | None,
                        span: tuple[float | None, float | None] | None) -> None:
    """A phase's duration floor must be one a plan can meet: below the longest phase the
    optimizer plans (:data:`MAX_PHASE_DURATION_S`) and, under a prescribed motion, no
    longer than the phase, whose times the motion fixes."""
    if not floor < MAX_PHASE_DURATION_S:
        raise ProblemError(f"{where}.min_duration", f"must be < {MAX_PHASE_DURATION_S:g} s (the longest phase "
                                                    f"mcsynth plans), got {_show(floor)}")
    if motion is not None and span is not None:
        lo = motion.t_start if span[0] is None else span[0]
        hi = motion.t_stop if span[1] is None else span[1]
        if floor > hi - lo:
            raise ProblemError(f"{where}.min_duration",
                               f"must be <= the phase's duration under [motion], {_g(hi - lo)} s, got {_show(floor)}")


def _build_apexes(
    tables: Sequence[dict], phases: list[Phase], path: Path, free_switch: bool, s_range: tuple[float, float]
) -> list[Phase]:
    """The phases with their apex states (read once every phase end is known)."""
    out = list(phases)
    for i, ph in enumerate(tables):
        if "apex" not in ph:
            continue
        where = f"phases[{i}].apex"
        a = ph["apex"]
        given = [k for k in ("s", "x") if k in a] + [k for k in ("over_contact", "highest") if a.get(k)]
        if len(given) != 1:
            got = " and ".join(given) if given else "none"
            raise ProblemError(
                where, f"needs exactly one of s, x, over_contact = true, highest = true; got {got}"
            )
        place = given[0]
        if place == "over_contact" and len(phases[i].contacts) != 1:
            raise ProblemError(
                f"{where}.over_contact",
                f"needs a one-contact phase, this one has {' and '.join(phases[i].contacts)}",
            )
        value = None
        if place in ("s", "x"):
            value = a[place]
            s_apex = _s_from_place(path, a, where)
            lo = phases[i - 1].s_end if i > 0 and phases[i - 1].s_end is not None else s_range[0]
            hi = phases[i].s_end if phases[i].s_end is not None else s_range[1]
            # With free switch points the ends are only seeds, so the apex may lie beyond them.
            if not free_switch and not lo - _PLACE_TOL <= s_apex <= hi + _PLACE_TOL:
                raise ProblemError(
                    f"{where}.{place}",
                    f"puts the apex at s = {_g(s_apex)}, outside the phase (s from {_g(lo)} to {_g(hi)})",
                )
        p = phases[i]
        out[i] = Phase(p.name, p.contacts, p.s_end, p.t_end, Apex(place, value, a["speed"]), p.min_duration)
    return out


def _build_search(t: dict[str, Any], contacts: Mapping[str, Contact], motion: Motion | None) -> Search:
    if motion is not None:
        for key in ("apex_speed", "contacts"):
            if key in t:
                raise ProblemError(
                    f"search.{key}", "is not allowed with [motion] (a prescribed motion frees only tensions)"
                )
        if t["switch_points"]:
            raise ProblemError("search.switch_points", "must be false with [motion] (phases end at t_end)")
    free: dict[str, ContactSearch] = {}
    for name, cs in t.get("contacts", {}).items():
        where = f"search.contacts.{name}"
        if name not in contacts:
            raise ProblemError("search.contacts", f"names unknown contact {name} (known: {_known(contacts)})")
        if ("position_box" in cs) == ("along" in cs):
            raise ProblemError(where, "needs exactly one of position_box and along")
        pos = contacts[name].position
        at = f"[{_g(pos[0])}, {_g(pos[1])}]"
        if "position_box" in cs:
            (x0, z0), (x1, z1) = cs["position_box"]
            inside_x = x0 - _PLACE_TOL <= pos[0] <= x1 + _PLACE_TOL
            inside_z = z0 - _PLACE_TOL <= pos[1] <= z1 + _PLACE_TOL
            if not (inside_x and inside_z):
                raise ProblemError(f"{where}.position_box", f"must contain the contact's position {at}")
        else:
            a, b = np.array(cs["along"][0]), np.array(cs["along"][1])
            w = np.clip(np.dot(pos - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            gap = float(np.linalg.norm(a + w * (b - a) - pos))
            if gap > _ALONG_TOL:
                raise ProblemError(
                    f"{where}.along",
                    f"must pass through the contact's position {at} (it misses by {_g(gap)} m)",
                )
        free[name] = ContactSearch(cs.get("position_box"), cs.get("along"))
    return Search(t["switch_points"], t.get("apex_speed"), free)


def _build_objective(o: dict[str, Any], source: pathlib.Path | None) -> Objective:
    kind = o["kind"]
    if kind == "weighted":
        if "weights" not in o:
            raise ProblemError(
                "objective.weights", 'is required for kind = "weighted" (e.g. { effort = 1.0, time = 200.0 })'
            )
        weights = dict(o["weights"])
        if not any(w > 0 for w in weights.values()):
            raise ProblemError("objective.weights", "must give at least one term a weight > 0")
    else:
        if "weights" in o:
            raise ProblemError("objective.weights", f'is for kind = "weighted" only, not {json.dumps(kind)}')
        weights = {kind: 1.0}
    reference = None
    if weights.get("fit", 0.0) > 0:
        if "reference" not in o:
            raise ProblemError(
                "objective.reference", "is required for a fit (a CSV file with columns s, speed)"
            )
        reference = _read_reference(o["reference"], source)
    elif "reference" in o:
        raise ProblemError("objective.reference", 'is for kind = "fit" (or a weighted fit term) only')
    return Objective(kind, weights, reference, o["tension_rate_weight"])


def problem_from_dict(d: Mapping[str, Any], source: pathlib.Path | None = None) -> Problem:
    """Validate a parsed problem (a TOML document as a dict) and build the Problem.

    Parameters
    ----------
    d: the document, as ``tomllib`` returns it.
    source: the file it came from; relative paths (the fit reference) are
        resolved against its folder (else the working directory), and the name
        defaults to its stem.

    Raises
    ------
    ProblemError: the first rule broken (types and ranges first, in file order
        within each table; then the cross-field rules).
    """
    whole = str(source) if source is not None else "problem"
    if not isinstance(d, Mapping):
        raise ProblemError(whole, f"must be a table, got {_show(d)}")
    if not d:
        raise ProblemError(whole, "is empty")
    v = _TOP.check(d, "")
    if "name" in v:
        name = v["name"]
    elif source is not None:
        name = _Name().check(pathlib.Path(source).stem, "name (the file's stem, there being no name key)")
    else:
        raise ProblemError("name", "is required")

    body = Body(**v["body"])
    path = _build_path(v["path"])
    s_max = float(path.s_max)
    contacts = {cname: _build_contact(cname, c) for cname, c in v["contacts"].items()}

    motion = _build_motion(v["motion"], path) if "motion" in v else None
    if motion is not None:
        for key in ("start", "end"):
            if key in v:
                raise ProblemError(
                    key, "is not allowed with [motion] (the motion fixes the start and the end)"
                )
    start_t, end_t = v.get("start", {}), v.get("end", {})
    start = Boundary(_s_from_place(path, start_t, "start"), start_t.get("speed"))
    end = Boundary(_s_from_place(path, end_t, "end"), end_t.get("speed"))
    s_range = (0.0 if start.s is None else start.s, s_max if end.s is None else end.s)
    if not s_range[1] > s_range[0]:
        raise ProblemError("end.s", f"must be > start.s = {_g(s_range[0])}, got {_g(s_range[1])}")

    search_t = v.get("search", {"switch_points": False})
    search = _build_search(search_t, contacts, motion)
    phases = _build_phases(v["phases"], contacts, motion, search.switch_points, s_range)
    phases = _build_apexes(v["phases"], phases, path, search.switch_points, s_range)

    objective = _build_objective(v.get("objective", {"kind": "effort", "tension_rate_weight": 0.0}), source)
    baseline_t = dict(v.get("baseline", {}))
    seed = baseline_t.get("flight_seed_s")
    if seed is not None and not seed <= s_max + _PLACE_TOL:
        raise ProblemError(
            "baseline.flight_seed_s", f"must lie on the path (0 <= s <= {_g(s_max)}), got {_show(seed)}"
        )
    moment = _build_moment(v["moment"], motion, *s_range) if "moment" in v else None

    check_node_budget(v.get("solver", {}).get("nodes_per_phase", 100), len(phases), "solver.nodes_per_phase")
    problem = Problem(
        name=name,
        description=v["description"],
        source=None if source is None else pathlib.Path(source),
        body=body,
        path=path,
        contacts=contacts,
        phases=tuple(phases),
        start=start,
        end=end,
        limits=Limits(v.get("limits", {}).get("tension")),
        search=search,
        objective=objective,
        solver=SolverOptions(**v.get("solver", {})),
        baseline=BaselineOptions(**baseline_t),
        motion=motion,
        moment=moment,
        raw=copy.deepcopy(dict(d)),
    )
    # Resolve every apex now, so that a place the path cannot give (a path
    # without a top) is reported at load, naming the phase.
    for i, ph in enumerate(problem.phases):
        if ph.apex is not None:
            try:
                problem.apex_s(i)
            except ProblemError:
                raise
            except McsynthError as exc:
                raise ProblemError(f"phases[{i}].apex.{ph.apex.where}", f"cannot be placed: {exc}") from exc
    return problem
