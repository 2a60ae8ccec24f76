"""The one result type of every solver (SOLUTION_SCHEMA.md, SPEC section 12).

Every solver (recursion baseline, fixed-geometry LP/QP, collocation NLP)
returns a :class:`Solution`: the problem's path and contacts as solved, the
phases, and the samples (the nodes where the solver enforced its constraints).
A solution carries enough to be checked alone: :meth:`Solution.check`
recomputes every invariant of SOLUTION_SCHEMA.md from the samples, whatever
the solver claimed, and names the contact, row and sample of the worst
violation of each.

Files are JSON (``"schema": "mcsynth.solution/1"``), SI units, NaN written as
``null`` and never as a ``NaN`` token; a file is written whole or not at all.
"""

from __future__ import annotations

import contextlib
import copy
import enum
import json
import logging
import math
import os
import pathlib
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np

from models.contacts import Contact
from models.errors import PathError, ProblemError, SolutionFormatError
from models.paths import Path as ComPath
from models.paths import path_from_dict
from optimizer.io.files import make_plain

logger = logging.getLogger(__name__)

SCHEMA = "mcsynth.solution/1"
SOLUTION_FILE = "solution.json"

#: Tolerances of :meth:`Solution.check` (SOLUTION_SCHEMA.md). Forces are
#: relative to the body weight M g; the moment uses M g times a 1 m lever.
FORCE_TOLERANCE_PER_WEIGHT = 1e-6  # [-], times M g [N]
MOMENT_LEVER = 1.0  # [m]
KINEMATICS_FRACTION = 0.02  # [-] of the quantity's range over the motion
PATH_TOLERANCE = 1e-6  # [m]
REACH_TOLERANCE = 1e-6  # [m]
TIME_TOLERANCE = 1e-9  # [s]
PARAMETER_TOLERANCE = 1e-9  # [m] of path parameter, as models.paths clips
PHASE_INDEX_TOLERANCE = 0.5  # [-]: an index is right or off by at least one
# A motion that does not move in x (a static stance) has a zero range; the
# floor keeps the relative kinematic error finite without loosening real checks.
RANGE_FLOOR = 1e-6  # [m] or [m/s]

INVARIANTS = (
    "balance_force",
    "balance_moment",
    "cone",
    "reach",
    "tension",
    "tension_limits",
    "kinematics",
    "phases",
    "path",
)
DENSE_INVARIANTS = ("dense.balance_force", "dense.balance_moment", "dense.cone")
# Invariants an infeasible (or failed) answer is expected to break.
_FEASIBILITY_INVARIANTS = ("cone", "reach", "tension_limits", "dense.cone")


def _format_error(field_name: str, rule: str) -> SolutionFormatError:
    return SolutionFormatError(field_name, rule)


def _fmt(value: float) -> str:
    """A number for a message: three significant digits, no exponent above 100."""
    if not math.isfinite(value):
        return str(value)
    return f"{value:.1f}" if abs(value) >= 100 else f"{value:.3g}"


class Status(str, enum.Enum):  # noqa: UP042 -- the brief fixes (str, Enum); str() is not used
    """How a solve ended. Backend statuses are mapped onto these."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    FAILED = "failed"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"


# ---------------------------------------------------------------------------
# JSON conversion


def _jsonable(obj: Any, where: str, strict: bool = True) -> Any:
    """A deep copy of ``obj`` made of dict/list/str/int/float/bool/None only.

    NaN becomes None. Infinity has no JSON form: with ``strict`` it raises
    :class:`SolutionFormatError` naming ``where``; without, it is kept (for
    comparisons in memory).
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, enum.Enum):
        return _jsonable(obj.value, where, strict)
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v) and strict:
            raise _format_error(where or "solution", f"is {v}; JSON has no infinity (use null or a bound)")
        return v
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "iub" or (obj.dtype.kind == "f" and np.isfinite(obj).all()):
            return obj.tolist()  # already plain ints, bools and finite floats: nothing to convert
        if obj.dtype.kind == "f" and obj.ndim == 1 and not np.isinf(obj).any():
            return [None if v != v else v for v in obj.tolist()]  # NaN (v != v) becomes None
        return [_jsonable(v, f"{where}[{i}]", strict) for i, v in enumerate(obj.tolist())]
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise _format_error(where or "solution", f"has a non-string key {key!r}")
            out[key] = _jsonable(value, f"{where}.{key}" if where else key, strict)
        return out
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]", strict) for i, v in enumerate(obj)]
    if isinstance(obj, (pathlib.PurePath,)):
        return str(obj)
    raise _format_error(where or "solution", f"holds a {type(obj).__name__}, which has no JSON form")


def _flat(items: Any) -> bool:
    """True where none of ``items`` is a dict or a list (checked once per type, not per item)."""
    return not any(issubclass(kind, (dict, list)) for kind in set(map(type, items)))


def _dumps(obj: Any, level: int = 0) -> str:
    """JSON text with nested objects indented and arrays of numbers on one line.

    One number per line would make a solution of a few thousand samples
    unreadable; one line for everything would too.
    """
    pad, inner = " " * level, " " * (level + 1)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        if _flat(obj.values()):
            flat = json.dumps(obj, allow_nan=False)
            if len(flat) <= 100:
                return flat
        items = [f"{inner}{json.dumps(k)}: {_dumps(v, level + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list):
        kinds = set(map(type, obj))
        if not any(issubclass(kind, dict) for kind in kinds) and (
                not any(issubclass(kind, list) for kind in kinds)
                or all(_flat(v) for v in obj if isinstance(v, list))):
            return json.dumps(obj, allow_nan=False)
        items = [f"{inner}{_dumps(v, level + 1)}" for v in obj]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(obj, allow_nan=False)


# ---------------------------------------------------------------------------
# reading helpers (every error names its field)


def _require(d: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in d:
        raise _format_error(f"{where}.{key}" if where else key, "is missing")
    return d[key]


def _as_mapping(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _format_error(where, f"must be an object, got {type(value).__name__}")
    return dict(value)


def _as_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _format_error(where, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise _format_error(where, f"must be finite, got {v}")
    return v


def _as_str(value: Any, where: str, optional: bool = False) -> str | None:
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise _format_error(where, f"must be a string, got {value!r}")
    return value


def _float_array(value: Any, where: str) -> np.ndarray:
    """A list of numbers (null read as NaN) as a float array (N,)."""
    if isinstance(value, np.ndarray):
        return np.asarray(value, dtype=float).reshape(-1)
    if not isinstance(value, (list, tuple)):
        raise _format_error(where, f"must be a list of numbers, got {type(value).__name__}")
    out = np.empty(len(value))
    for i, v in enumerate(value):
        if v is None:
            out[i] = np.nan
        elif isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise _format_error(f"{where}[{i}]", f"must be a number or null, got {v!r}")
        else:
            out[i] = float(v)
    return out


def _force_array(value: Any, where: str) -> np.ndarray:
    """A list of [fx, fz] pairs as a float array (N, 2)."""
    if isinstance(value, np.ndarray):
        return np.asarray(value, dtype=float)
    if not isinstance(value, (list, tuple)):
        raise _format_error(where, f"must be a list of [fx, fz] pairs, got {type(value).__name__}")
    out = np.empty((len(value), 2))
    for i, pair in enumerate(value):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise _format_error(f"{where}[{i}]", f"must be a pair [fx, fz], got {pair!r}")
        out[i] = _float_array(list(pair), f"{where}[{i}]")
    return out


# ---------------------------------------------------------------------------
# samples

_FLOAT_FIELDS = ("t", "s", "x", "z", "xd", "zd", "xdd", "zdd")
_SAMPLE_KEYS = (*_FLOAT_FIELDS, "phase", "moment", "tension", "forces")


@dataclass(eq=False)
class Samples:
    """Time-ordered samples of a motion, each array of length N.

    Parameters
    ----------
    t: [s], (N,), time; two samples may share a t at a corner impulse.
    s: [m], (N,), path parameter.
    x, z: [m], (N,), CoM position.
    xd, zd: [m/s], (N,), CoM velocity.
    xdd, zdd: [m/s^2], (N,), CoM acceleration.
    phase: (N,) int, index into the solution's phases.
    moment: [N m], (N,), m_y about the CoM (zeros for a point mass).
    tension: [N], (N,), f_t = e12 . (f1 - f2) where two contacts are active,
        NaN where fewer are (null in JSON).
    forces: contact name -> [N], (N, 2), reaction force on the body; zeros
        where the contact is not active.
    extra: further per-sample fields, kept as given on a round trip.
    where: label used in error messages ("samples" or "dense").

    Every array but ``tension`` must be finite; ``tension`` may hold NaN but
    never infinity. Violations raise :class:`SolutionFormatError` naming the
    field and the index.
    """

    t: np.ndarray
    s: np.ndarray
    x: np.ndarray
    z: np.ndarray
    xd: np.ndarray
    zd: np.ndarray
    xdd: np.ndarray
    zdd: np.ndarray
    phase: np.ndarray
    moment: np.ndarray
    tension: np.ndarray
    forces: dict[str, np.ndarray]
    extra: dict[str, Any] = field(default_factory=dict)
    where: InitVar[str] = "samples"

    def __post_init__(self, where: str) -> None:
        n = np.asarray(self.t).reshape(-1).shape[0]
        for name in (*_FLOAT_FIELDS, "moment", "tension"):
            arr = np.array(getattr(self, name), dtype=float).reshape(-1)
            if arr.shape[0] != n:
                raise _format_error(f"{where}.{name}", f"has {arr.shape[0]} values, expected {n} (as t)")
            bad = ~np.isfinite(arr) if name != "tension" else np.isinf(arr)
            if bad.any():
                k = int(np.argmax(bad))
                raise _format_error(f"{where}.{name}[{k}]", f"must be finite, got {arr[k]}")
            setattr(self, name, arr)
        phase = np.asarray(self.phase).reshape(-1)
        if phase.shape[0] != n:
            raise _format_error(f"{where}.phase", f"has {phase.shape[0]} values, expected {n} (as t)")
        phase_f = np.asarray(phase, dtype=float)
        not_int = ~np.isfinite(phase_f) | (phase_f != np.round(phase_f))
        if not_int.any():
            k = int(np.argmax(not_int))
            raise _format_error(f"{where}.phase[{k}]", f"must be an integer, got {phase[k]}")
        self.phase = phase_f.astype(int)
        if not isinstance(self.forces, Mapping):
            raise _format_error(f"{where}.forces", "must map contact names to (N, 2) force arrays")
        forces: dict[str, np.ndarray] = {}
        for name, value in self.forces.items():
            f = np.array(value, dtype=float)
            if f.size == 0 and n == 0:
                f = f.reshape(0, 2)
            if f.shape != (n, 2):
                raise _format_error(f"{where}.forces.{name}", f"must have shape ({n}, 2), got {f.shape}")
            bad = ~np.isfinite(f).all(axis=1)
            if bad.any():
                k = int(np.argmax(bad))
                raise _format_error(f"{where}.forces.{name}[{k}]", f"must be finite, got {list(f[k])}")
            forces[name] = f
        self.forces = forces
        self.extra = dict(self.extra)
        clash = sorted(set(self.extra) & set(_SAMPLE_KEYS))
        if clash:
            raise _format_error(f"{where}.extra", f"must not redefine the schema's fields {clash}")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Samples):
            return NotImplemented
        if set(self.forces) != set(other.forces):
            return False
        arrays_equal = all(
            np.array_equal(getattr(self, k), getattr(other, k), equal_nan=True)
            for k in (*_FLOAT_FIELDS, "phase", "moment", "tension")
        ) and all(np.array_equal(self.forces[k], other.forces[k]) for k in self.forces)
        return arrays_equal and _jsonable(self.extra, "", False) == _jsonable(other.extra, "", False)

    __hash__ = None  # type: ignore[assignment]

    @property
    def position(self) -> np.ndarray:
        """[m], (N, 2), CoM positions (x, z)."""
        return np.column_stack([self.x, self.z])

    @property
    def velocity(self) -> np.ndarray:
        """[m/s], (N, 2), CoM velocities."""
        return np.column_stack([self.xd, self.zd])

    @property
    def acceleration(self) -> np.ndarray:
        """[m/s^2], (N, 2), CoM accelerations."""
        return np.column_stack([self.xdd, self.zdd])

    @classmethod
    def from_path_motion(
        cls,
        path: ComPath,
        t: Any,
        s: Any,
        sdot: Any,
        sddot: Any,
        phase: Any,
        forces: Mapping[str, Any],
        tension: Any = None,
        moment: Any = None,
    ) -> Samples:
        """Samples of a motion along a path, from s(t) and its derivatives (SPEC section 3).

        ``p = p(s)``, ``v = p'(s) sdot``, ``a = p'(s) sddot + p''(s) sdot^2``.

        Parameters
        ----------
        path: the CoM path.
        t: [s], (N,).
        s: [m], (N,), path parameter.
        sdot: [m/s] (per unit of s), (N,), ds/dt (not the CoM speed |v|).
        sddot: [m/s^2] (per unit of s), (N,), d2s/dt2.
        phase: (N,) int, phase index per sample.
        forces: contact name -> [N], (N, 2).
        tension: [N], (N,), or None for all NaN (no two-contact phase).
        moment: [N m], (N,), or None for a point mass (zeros).
        """
        s_arr = np.asarray(s, dtype=float).reshape(-1)
        n = s_arr.shape[0]
        sdot_arr = np.asarray(sdot, dtype=float).reshape(-1)
        sddot_arr = np.asarray(sddot, dtype=float).reshape(-1)
        for name, arr in (("sdot", sdot_arr), ("sddot", sddot_arr)):
            if arr.shape[0] != n:
                raise _format_error(f"samples.{name}", f"has {arr.shape[0]} values, expected {n} (as s)")
        p, dp, ddp = (np.asarray(v, dtype=float).reshape(n, 2) for v in path.evaluate(s_arr))
        velocity = dp * sdot_arr[:, None]
        acceleration = dp * sddot_arr[:, None] + ddp * (sdot_arr**2)[:, None]
        return cls(
            t=np.asarray(t, dtype=float),
            s=s_arr,
            x=p[:, 0],
            z=p[:, 1],
            xd=velocity[:, 0],
            zd=velocity[:, 1],
            xdd=acceleration[:, 0],
            zdd=acceleration[:, 1],
            phase=np.asarray(phase),
            moment=np.zeros(n) if moment is None else np.asarray(moment, dtype=float),
            tension=np.full(n, np.nan) if tension is None else np.asarray(tension, dtype=float),
            forces=dict(forces),
        )

    def to_dict(self) -> dict[str, Any]:
        """The samples block of solution.json; NaN tension becomes None."""
        d: dict[str, Any] = {k: getattr(self, k) for k in _FLOAT_FIELDS}
        d["phase"] = [int(v) for v in self.phase]
        d["moment"] = self.moment
        d["tension"] = self.tension
        d["forces"] = dict(self.forces)
        d.update(self.extra)
        return _jsonable(d, "samples")

    @classmethod
    def from_dict(cls, d: Any, field_name: str = "samples") -> Samples:
        """Inverse of :meth:`to_dict`; errors name ``field_name.<key>[index]``."""
        d = _as_mapping(d, field_name)
        arrays = {k: _float_array(_require(d, k, field_name), f"{field_name}.{k}") for k in _FLOAT_FIELDS}
        for k in ("moment", "tension"):
            arrays[k] = _float_array(_require(d, k, field_name), f"{field_name}.{k}")
        phase = _float_array(_require(d, "phase", field_name), f"{field_name}.phase")
        raw_forces = _as_mapping(_require(d, "forces", field_name), f"{field_name}.forces")
        forces = {
            name: _force_array(value, f"{field_name}.forces.{name}") for name, value in raw_forces.items()
        }
        extra = {k: copy.deepcopy(v) for k, v in d.items() if k not in _SAMPLE_KEYS}
        return cls(**arrays, phase=phase, forces=forces, extra=extra, where=field_name)


# ---------------------------------------------------------------------------
# check report


@dataclass(frozen=True)
class Violation:
    """The worst breach of one invariant.

    Parameters
    ----------
    invariant: one of :data:`INVARIANTS` (or :data:`DENSE_INVARIANTS`).
    contact: the contact (or "c1,c2" pair) concerned, None where none is.
    sample: index of the sample (the first of a pair for kinematics).
    phase: name of the sample's phase, None where its index is invalid.
    value: how far the check misses, in the check's unit.
    tolerance: the allowed miss, same unit.
    message: one sentence naming the place, e.g. "friction+ of board at
        sample 17 (phase takeoff, t = 0.31 s) short by 35.2 N".
    """

    invariant: str
    contact: str | None
    sample: int
    phase: str | None
    value: float
    tolerance: float
    message: str

    @property
    def ratio(self) -> float:
        """value / tolerance: above 1 is a failure."""
        return self.value / self.tolerance


@dataclass
class CheckReport:
    """Residuals of every invariant of a solution (SOLUTION_SCHEMA.md).

    ``residuals[name]`` is the worst miss of the invariant, in
    ``units[name]``, and ``tolerances[name]`` the tolerance of the check that
    produced it (an invariant made of several checks, like "kinematics" or
    "phases", reports whichever comes closest to its tolerance). Invariants in
    ``not_counted`` are reported but do not decide ``passed`` (cones and reach
    of an answer whose status is not optimal/feasible).
    """

    residuals: dict[str, float]
    tolerances: dict[str, float]
    violations: list[Violation]
    worst: Violation | None
    passed: bool
    units: dict[str, str] = field(default_factory=dict)
    not_counted: tuple[str, ...] = ()

    @property
    def failed(self) -> list[str]:
        """Names of the invariants that failed, counted or not."""
        return [v.invariant for v in self.violations]

    def violation(self, invariant: str) -> Violation | None:
        """The worst violation of ``invariant``, or None where it held."""
        return next((v for v in self.violations if v.invariant == invariant), None)

    def summary(self) -> str:
        """A few readable lines: invariant / worst / tolerance / ok, then the verdict."""
        failed = set(self.failed)
        lines = [f"{'invariant':<22}{'worst':>16}  {'tolerance':>16}  ok"]
        for name, value in self.residuals.items():
            unit = self.units.get(name, "")
            ok = "FAIL" if name in failed else "yes"
            if name in self.not_counted:
                ok += " (not counted: status not optimal/feasible)"
            worst = f"{value:.3g} {unit}".rstrip()
            tol = f"{self.tolerances[name]:.3g} {unit}".rstrip()
            lines.append(f"{name:<22}{worst:>16}  {tol:>16}  {ok}")
        counted_failures = [n for n in self.failed if n not in self.not_counted]
        lines.append("passed" if self.passed else f"FAILED: {', '.join(counted_failures)}")
        if self.worst is not None:
            lines.append(f"worst: {self.worst.message}")
        return "\n".join(lines)


class _Worst:
    """Keeps, for one invariant, the check that comes closest to (or furthest past) its tolerance."""

    def __init__(self, invariant: str, tolerance: float, unit: str) -> None:
        self.invariant = invariant
        self.value = 0.0
        self.tolerance = tolerance
        self.unit = unit
        self.ratio = 0.0
        # (sample, contact, message) of the worst item past the tolerance
        self.found: tuple[int, str | None, str] | None = None

    def offer(
        self,
        values: np.ndarray,
        tolerance: float,
        unit: str,
        describe: Callable[[int, float], tuple[int, str | None, str]],
    ) -> None:
        """Consider per-item misses ``values`` (>= 0) against ``tolerance``.

        ``describe(i, value)`` gives (sample, contact, message) for item i; it
        is called only for the item that becomes the worst violation.
        """
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size == 0:
            return
        # A non-finite miss is a failure to report, never a silent pass.
        values = np.where(np.isfinite(values), values, np.inf)
        i = int(np.argmax(values))
        value = float(values[i])
        ratio = value / tolerance
        if ratio <= self.ratio:
            return
        self.value, self.tolerance, self.unit, self.ratio = value, tolerance, unit, ratio
        if value > tolerance:
            self.found = describe(i, value)


class _Checker:
    """Recomputes the invariants on one block of samples."""

    def __init__(self, solution: Solution, samples: Samples, label: str) -> None:
        self.solution = solution
        self.samples = samples
        self.label = label
        self.mass = solution.mass
        self.gravity = solution.gravity
        self.force_tol = FORCE_TOLERANCE_PER_WEIGHT * self.mass * self.gravity
        self.moment_tol = self.force_tol * MOMENT_LEVER
        self.contacts = solution.contact_objects()
        self.phases = solution.phases
        n_phases = len(self.phases)
        phase = samples.phase
        self.valid = (phase >= 0) & (phase < n_phases)
        self.phase_names = [str(p["name"]) for p in self.phases]
        self.phase_contacts = [list(p["contacts"]) for p in self.phases]

    def where(self, k: int) -> str:
        j = int(self.samples.phase[k])
        t = float(self.samples.t[k])
        if 0 <= j < len(self.phases):
            return f"{self.label} {k} (phase {self.phase_names[j]}, t = {t:.4g} s)"
        return f"{self.label} {k} (phase index {j}, t = {t:.4g} s)"

    def phase_of(self, k: int) -> str | None:
        j = int(self.samples.phase[k])
        return self.phase_names[j] if 0 <= j < len(self.phases) else None

    def active_mask(self, name: str) -> np.ndarray:
        act = np.array([name in c for c in self.phase_contacts] + [False], dtype=bool)
        idx = np.where(self.valid, self.samples.phase, len(self.phases))
        return act[idx]

    # -- balance (SPEC sections 2 and 4, T4.1) -------------------------------

    def balance(self, force: _Worst, moment: _Worst) -> None:
        """sum f_i = M (a + (0, g)) [N] and sum (c_i - p) x f_i = m_y [N m] (SPEC section 2, T4.1, T2.10)."""
        smp = self.samples
        n = len(smp)
        p = smp.position
        total = np.zeros((n, 2))
        torque = np.zeros(n)
        for name, f in smp.forces.items():
            r = self.contacts[name].position - p
            total += f
            torque += r[:, 1] * f[:, 0] - r[:, 0] * f[:, 1]
        need = self.mass * (smp.acceleration + np.array([0.0, self.gravity]))
        miss = np.linalg.norm(total - need, axis=1)
        force.offer(
            miss,
            self.force_tol,
            "N",
            lambda k, v: (k, None, f"force balance at {self.where(k)} off by {_fmt(v)} N"),
        )
        moment_miss = np.abs(torque - smp.moment)
        moment.offer(
            moment_miss,
            self.moment_tol,
            "N m",
            lambda k, v: (
                k,
                None,
                f"moment balance at {self.where(k)} off by {_fmt(v)} N m "
                f"(forces give {_fmt(float(torque[k]))} N m, moment is {_fmt(float(smp.moment[k]))} N m)",
            ),
        )

    # -- cones and bounds (SPEC section 7) -----------------------------------

    def cones(self, cone: _Worst) -> None:
        """Every row G f <= h of every active contact (SPEC section 7), shortfall in [N]."""
        for name, f in self.samples.forces.items():
            contact = self.contacts[name]
            idx = np.flatnonzero(self.active_mask(name))
            if idx.size == 0:
                continue
            short = -contact.margins(f[idx])  # (n, R)
            row = np.argmax(short, axis=1)
            worst = np.maximum(short[np.arange(idx.size), row], 0.0)

            def describe(i: int, v: float, idx=idx, row=row, name=name, contact=contact):
                k = int(idx[i])
                row_name = contact.row_names[int(row[i])]
                return k, name, f"{row_name} of {name} at {self.where(k)} short by {_fmt(v)} N"

            cone.offer(worst, self.force_tol, "N", describe)

    def reach(self, reach: _Worst) -> None:
        """|p - c| <= max_reach [m] where the contact is active (SPEC section 7)."""
        p = self.samples.position
        for name in self.samples.forces:
            contact = self.contacts[name]
            if contact.max_reach is None:
                continue
            idx = np.flatnonzero(self.active_mask(name))
            if idx.size == 0:
                continue
            excess = np.maximum(-contact.reach_margin(p[idx]), 0.0)

            def describe(i: int, v: float, idx=idx, name=name, contact=contact):
                k = int(idx[i])
                return k, name, (
                    f"reach of {name} at {self.where(k)} exceeded by {_fmt(v)} m "
                    f"(max_reach {_fmt(float(contact.max_reach))} m)"
                )

            reach.offer(excess, REACH_TOLERANCE, "m", describe)

    # -- tension (SPEC section 2) -------------------------------------------

    def tension(self, tension: _Worst) -> None:
        """f_t = e12 . (f1 - f2) [N] in two-contact phases, e12 from contact 1 to 2 (SPEC section 2)."""
        smp = self.samples
        for j, names in enumerate(self.phase_contacts):
            if len(names) != 2:
                continue
            idx = np.flatnonzero(self.valid & (smp.phase == j))
            if idx.size == 0:
                continue
            c1, c2 = (self.contacts[n] for n in names)
            e12 = (c2.position - c1.position) / np.linalg.norm(c2.position - c1.position)
            zero = np.zeros((len(smp), 2))
            f1 = smp.forces.get(names[0], zero)[idx]
            f2 = smp.forces.get(names[1], zero)[idx]
            expected = (f1 - f2) @ e12
            miss = np.abs(smp.tension[idx] - expected)

            def describe(i: int, v: float, idx=idx, expected=expected, names=names):
                k = int(idx[i])
                return k, f"{names[0]},{names[1]}", (
                    f"tension at {self.where(k)} is {_fmt(float(smp.tension[k]))} N but "
                    f"e12 . (f_{names[0]} - f_{names[1]}) is {_fmt(float(expected[i]))} N, "
                    f"off by {_fmt(v)} N"
                )

            tension.offer(miss, self.force_tol, "N", describe)

    def tension_limits(self, limit: _Worst) -> None:
        """f_t [N] inside the solution's ``limits.tension`` where two contacts are active."""
        bounds = self.solution.tension_limits()
        if bounds is None:
            return
        lo, hi = bounds
        smp = self.samples
        two = np.zeros(len(smp), dtype=bool)
        for j, names in enumerate(self.phase_contacts):
            if len(names) == 2:
                two |= self.valid & (smp.phase == j)
        idx = np.flatnonzero(two & np.isfinite(smp.tension))
        if idx.size == 0:
            return
        f = smp.tension[idx]
        excess = np.maximum(f - hi, lo - f)

        def describe(i: int, v: float) -> tuple[int, str | None, str]:
            k = int(idx[i])
            names = self.phase_contacts[int(smp.phase[k])]
            side = f"above its upper limit {_fmt(hi)}" if f[i] > hi else f"below its lower limit {_fmt(lo)}"
            return k, f"{names[0]},{names[1]}", (
                f"tension at {self.where(k)} is {_fmt(float(f[i]))} N, {side} N (limits.tension) by {_fmt(v)} N"
            )

        limit.offer(np.maximum(excess, 0.0), self.force_tol, "N", describe)

    # -- kinematics ----------------------------------------------------------

    def kinematics(self, kin: _Worst) -> None:
        """Positions, velocities and accelerations agree by trapezoidal integration over t."""
        smp = self.samples
        if len(smp) < 2:
            return
        dt = np.diff(smp.t)
        backwards = np.maximum(-dt, 0.0)
        kin.offer(
            backwards,
            TIME_TOLERANCE,
            "s",
            lambda k, v: (
                k,
                None,
                f"time runs backwards from {self.where(k)} to sample {k + 1} "
                f"(t = {float(smp.t[k + 1]):.6g} s), by {_fmt(v)} s",
            ),
        )
        step = dt > TIME_TOLERANCE
        shared = np.abs(dt) <= TIME_TOLERANCE
        for q_name, rate_name, unit in (
            ("x", "xd", "m"),
            ("z", "zd", "m"),
            ("xd", "xdd", "m/s"),
            ("zd", "zdd", "m/s"),
        ):
            q = getattr(smp, q_name)
            rate = getattr(smp, rate_name)
            span = max(float(np.ptp(q)), RANGE_FLOOR)
            miss = np.where(step, np.diff(q) - 0.5 * (rate[:-1] + rate[1:]) * dt, 0.0) / span

            def describe(k: int, v: float, q_name=q_name, rate_name=rate_name, unit=unit, span=span):
                return k, None, (
                    f"{q_name} and {rate_name} disagree from {self.where(k)} to sample {k + 1}: "
                    f"trapezoidal integration misses by {_fmt(v * span)} {unit}, "
                    f"{_fmt(100 * v)}% of the range of {q_name}"
                )

            kin.offer(np.abs(miss), KINEMATICS_FRACTION, "of range", describe)
            # On a fine grid each step moves q by a small part of its range, so
            # the per-step test alone passes a rate off by a constant factor;
            # the accumulated miss (shared-t jumps excluded) catches it.
            drift = np.abs(np.cumsum(miss))

            def describe_drift(k: int, v: float, q_name=q_name, rate_name=rate_name, unit=unit, span=span):
                return k + 1, None, (
                    f"{q_name} drifts from the integral of {rate_name}: from sample 0 to "
                    f"{self.where(k + 1)} the trapezoidal integral misses by {_fmt(v * span)} {unit}, "
                    f"{_fmt(100 * v)}% of the range of {q_name}"
                )

            kin.offer(drift, KINEMATICS_FRACTION, "of range", describe_drift)
        jump = np.where(shared, np.hypot(np.diff(smp.x), np.diff(smp.z)), 0.0)
        kin.offer(
            jump,
            PATH_TOLERANCE,
            "m",
            lambda k, v: (
                k,
                None,
                f"{self.where(k)} and sample {k + 1} share a time but their positions differ by {_fmt(v)} m",
            ),
        )

    # -- phases --------------------------------------------------------------

    def phase_membership(self, ph: _Worst) -> None:
        """Valid phase indices, t inside [t0, t1] [s], zero force [N] on inactive contacts."""
        smp = self.samples
        n_phases = len(self.phases)
        off = np.where(smp.phase < 0, -smp.phase, np.maximum(smp.phase - (n_phases - 1), 0)).astype(float)
        ph.offer(
            off,
            PHASE_INDEX_TOLERANCE,
            "index",
            lambda k, v: (
                k,
                None,
                f"{self.where(k)} has phase index {int(smp.phase[k])}, outside 0..{n_phases - 1}",
            ),
        )
        if n_phases:
            j = np.where(self.valid, smp.phase, 0)
            t0 = np.array([float(p["t0"]) for p in self.phases])[j]
            t1 = np.array([float(p["t1"]) for p in self.phases])[j]
            early_or_late = np.maximum.reduce([t0 - smp.t, smp.t - t1, np.zeros(len(smp))])
            outside = np.where(self.valid, early_or_late, 0.0)
            ph.offer(
                outside,
                TIME_TOLERANCE,
                "s",
                lambda k, v: (
                    k,
                    None,
                    f"{self.where(k)} lies {_fmt(v)} s outside its phase's time range "
                    f"[{float(t0[k]):.6g}, {float(t1[k]):.6g}] s",
                ),
            )
        for name, f in smp.forces.items():
            idle = np.flatnonzero(self.valid & ~self.active_mask(name))
            if idle.size == 0:
                continue
            magnitude = np.linalg.norm(f[idle], axis=1)

            def describe(i: int, v: float, idle=idle, name=name):
                k = int(idle[i])
                return k, name, f"{name} is not active at {self.where(k)} but carries {_fmt(v)} N"

            ph.offer(magnitude, self.force_tol, "N", describe)

    # -- path (SPEC section 3) -----------------------------------------------

    def path(self, pth: _Worst) -> None:
        """(x, z) = p(s) and (x, z) on the embedded path, within 1e-6 m (SPEC section 3)."""
        smp = self.samples
        if len(smp) == 0:
            return
        geometry = self.solution.path_object()
        s_max = float(geometry.s_max)
        outside = np.maximum.reduce([-smp.s, smp.s - s_max, np.zeros(len(smp))])
        pth.offer(
            outside,
            PARAMETER_TOLERANCE,
            "m of s",
            lambda k, v: (
                k,
                None,
                f"s = {float(smp.s[k]):.6g} at {self.where(k)} lies outside the path's range "
                f"[0, {s_max:.6g}]",
            ),
        )
        p = smp.position
        at_s = np.asarray(geometry.evaluate(np.clip(smp.s, 0.0, s_max))[0], dtype=float).reshape(-1, 2)
        gap = np.linalg.norm(at_s - p, axis=1)
        pth.offer(
            gap,
            PATH_TOLERANCE,
            "m",
            lambda k, v: (
                k,
                None,
                f"(x, z) at {self.where(k)} is {_fmt(v)} m from p(s = {float(smp.s[k]):.6g})",
            ),
        )
        _, distance = geometry.closest_s(p)
        pth.offer(
            np.asarray(distance, dtype=float),
            PATH_TOLERANCE,
            "m",
            lambda k, v: (k, None, f"(x, z) at {self.where(k)} lies {_fmt(v)} m off the path"),
        )


# ---------------------------------------------------------------------------
# solution

_TOP_KEYS = (
    "schema",
    "problem",
    "problem_file",
    "solver",
    "status",
    "message",
    "mass",
    "gravity",
    "path",
    "transitions",
    "corner_impulses",
    "contacts",
    "phases",
    "limits",
    "samples",
    "objective",
    "metrics",
    "solve",
    "dense",
    "band",
    "tension_interval",
)


@dataclass(eq=False)
class Solution:
    """The result of a solve, as written to solution.json (SOLUTION_SCHEMA.md).

    Parameters
    ----------
    problem: the problem's name.
    problem_file: the problem file solved, or None.
    solver: "nlp", "qp", "recursion", ...
    status: how the solve ended (a :class:`Status` or its value).
    message: one human sentence; on failure it names the constraint, contact
        and sample that broke.
    mass: [kg], body mass M.
    gravity: [m/s^2], g.
    path: the ``[path]`` table as solved (``Path.to_dict()``).
    contacts: name -> ``Contact.to_dict()``, every contact as solved.
    phases: in time order, each ``{"name", "contacts", "t0", "t1"}`` with
        t0, t1 [s]; the first of two contacts is contact 1 of the tension
        f_t = e12 . (f1 - f2) (SPEC section 2).
    samples: the nodes where the solver enforced its constraints.
    transitions, corner_impulses: where phases meet / velocity jumps at
        polyline corners, as in the schema.
    objective, metrics, solve: as in the schema.
    dense: optional samples refined between the nodes.
    band, tension_interval: optional blocks (SPEC section 8).
    limits: the problem's ``[limits]`` as solved, ``{"tension": [lo, hi]}`` [N] (the
        tension's bounds, null where unbounded), or None where the problem has none;
        the check holds every two-contact sample's tension inside them. Files written
        before the field existed load with None.
    extra: any further top-level fields, preserved on a round trip.

    Construction validates the structure (and raises
    :class:`SolutionFormatError` naming the field); :meth:`check` tests the
    physics. An optimal or feasible solution needs at least one sample.
    """

    problem: str
    problem_file: str | None
    solver: str
    status: Status
    message: str
    mass: float
    gravity: float
    path: dict[str, Any]
    contacts: dict[str, dict[str, Any]]
    phases: list[dict[str, Any]]
    samples: Samples
    transitions: list[dict[str, Any]] = field(default_factory=list)
    corner_impulses: list[dict[str, Any]] = field(default_factory=list)
    objective: dict[str, Any] | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    solve: dict[str, Any] = field(default_factory=dict)
    dense: Samples | None = None
    band: dict[str, Any] | None = None
    tension_interval: dict[str, Any] | None = None
    limits: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    #: the last :meth:`check` of this answer (not part of solution.json): after
    #: :func:`optimizer.solve`, the check that decided its status
    report: CheckReport | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            self.status = Status(self.status)
        except ValueError:
            allowed = ", ".join(s.value for s in Status)
            raise _format_error("status", f"must be one of {allowed}, got {self.status!r}") from None
        self.validate()

    # -- structure -----------------------------------------------------------

    @classmethod
    def for_problem(cls, problem: Any, solver: str, status: Status, message: str, phases: list[dict],
                    samples: Samples, contacts: Mapping[str, Any] | None = None, **fields: Any) -> Solution:
        """A solver's Solution of a problem: its name, file, body, path and contacts filled in.

        ``contacts`` (name -> :class:`models.contacts.Contact`) replaces the problem's where a
        solver moved them; the other schema fields (transitions, objective, metrics ...) are
        passed by name.
        """
        solved = problem.contacts if contacts is None else contacts
        tension = problem.limits.tension
        fields.setdefault("limits", None if tension is None else {"tension": [float(v) for v in tension]})
        return cls(
            problem=problem.name,
            problem_file=None if problem.source is None else str(problem.source),
            solver=solver, status=status, message=message,
            mass=problem.body.mass, gravity=problem.body.gravity,
            path=problem.path.to_dict(),
            contacts={name: c.to_dict() for name, c in solved.items()},
            phases=phases, samples=samples, **fields,
        )

    def validate(self) -> None:
        """Check the structure (not the physics); raise :class:`SolutionFormatError` naming the field."""
        _as_str(self.problem, "problem")
        _as_str(self.problem_file, "problem_file", optional=True)
        _as_str(self.solver, "solver")
        _as_str(self.message, "message")
        for name in ("mass", "gravity"):
            v = _as_number(getattr(self, name), name)
            if v <= 0:
                raise _format_error(name, f"must be > 0, got {v}")
        self.path_object()
        contacts = self.contact_objects()
        self._validate_phases(contacts)
        if not isinstance(self.samples, Samples):
            raise _format_error("samples", f"must be a Samples, got {type(self.samples).__name__}")
        if self.is_feasible_status and len(self.samples) == 0:
            raise _format_error("samples", f"is empty, but the status is {self.status.value}")
        self._validate_samples(self.samples, "samples", contacts, strict_phase=False)
        if self.dense is not None:
            if not isinstance(self.dense, Samples):
                raise _format_error("dense", f"must be a Samples, got {type(self.dense).__name__}")
            self._validate_samples(self.dense, "dense", contacts, strict_phase=True)
        for name in ("transitions", "corner_impulses"):
            if not isinstance(getattr(self, name), list):
                raise _format_error(name, "must be a list")
        for name in ("metrics", "solve", "extra"):
            if not isinstance(getattr(self, name), Mapping):
                raise _format_error(name, "must be an object")
        for name in ("objective", "band", "tension_interval"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Mapping):
                raise _format_error(name, "must be an object or null")
        self.tension_limits()
        clash = sorted(set(self.extra) & set(_TOP_KEYS))
        if clash:
            raise _format_error("extra", f"must not redefine the schema's fields {clash}")

    def tension_limits(self) -> tuple[float, float] | None:
        """[N] (lo, hi) of ``limits.tension``, or None where unbounded; raise
        :class:`SolutionFormatError` naming the field where it is malformed."""
        if self.limits is None:
            return None
        limits = _as_mapping(self.limits, "limits")
        value = limits.get("tension")
        if value is None:
            return None
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise _format_error("limits.tension", f"must be [lo, hi] or null, got {value!r}")
        lo, hi = (_as_number(v, f"limits.tension[{i}]") for i, v in enumerate(value))
        if math.isnan(lo) or math.isnan(hi) or lo > hi:
            raise _format_error("limits.tension", f"must have lo <= hi, got [{lo}, {hi}]")
        return float(lo), float(hi)

    def _validate_phases(self, contacts: dict[str, Contact]) -> None:
        if not isinstance(self.phases, list):
            raise _format_error("phases", "must be a list")
        names: set[str] = set()
        previous_t1 = -math.inf
        for j, phase in enumerate(self.phases):
            where = f"phases[{j}]"
            phase = _as_mapping(phase, where)
            name = _as_str(_require(phase, "name", where), f"{where}.name")
            if name in names:
                raise _format_error(f"{where}.name", f"repeats the phase name {name!r}")
            names.add(name)
            active = _require(phase, "contacts", where)
            if not isinstance(active, list) or not all(isinstance(c, str) for c in active):
                raise _format_error(f"{where}.contacts", f"must be a list of contact names, got {active!r}")
            if len(active) > 2 or len(set(active)) != len(active):
                raise _format_error(
                    f"{where}.contacts", f"must name at most two distinct contacts, got {active}"
                )
            for c in active:
                if c not in contacts:
                    raise _format_error(f"{where}.contacts", f"names {c!r}, which is not in contacts")
            if len(active) == 2:
                gap = float(np.linalg.norm(contacts[active[1]].position - contacts[active[0]].position))
                if gap < 1e-9:
                    raise _format_error(f"{where}.contacts", f"{active} coincide; the tension is undefined")
            t0 = _as_number(_require(phase, "t0", where), f"{where}.t0")
            t1 = _as_number(_require(phase, "t1", where), f"{where}.t1")
            if t1 < t0 - TIME_TOLERANCE:
                raise _format_error(f"{where}.t1", f"must be >= t0 = {t0}, got {t1}")
            if t0 < previous_t1 - TIME_TOLERANCE:
                raise _format_error(
                    f"{where}.t0", f"must be >= the previous phase's t1 = {previous_t1}, got {t0}"
                )
            previous_t1 = t1

    def _validate_samples(
        self, samples: Samples, where: str, contacts: dict[str, Contact], strict_phase: bool
    ) -> None:
        unknown = sorted(set(samples.forces) - set(contacts))
        if unknown:
            raise _format_error(f"{where}.forces", f"names contacts {unknown} that are not in contacts")
        for phase in self.phases:
            missing = [c for c in phase["contacts"] if c not in samples.forces]
            if missing:
                raise _format_error(f"{where}.forces", f"lacks {missing}, active in phase {phase['name']!r}")
        n_phases = len(self.phases)
        phase = np.asarray(samples.phase)
        known = (phase >= 0) & (phase < n_phases)
        two_contacts = np.array([len(ph["contacts"]) == 2 for ph in self.phases], bool)
        two_at = np.zeros(len(phase), bool)
        two_at[known] = two_contacts[phase[known].astype(int)]
        # the samples that break a rule, in order; the loop below names the first one
        suspect = (~known if strict_phase else np.zeros(len(phase), bool)) | (
            known & (two_at != np.isfinite(np.asarray(samples.tension, float))))
        for k in np.flatnonzero(suspect)[:1].tolist():
            j = samples.phase[k]
            if not 0 <= j < n_phases:
                raise _format_error(f"{where}.phase[{k}]", f"must be in 0..{n_phases - 1}, got {j}")
            two = len(self.phases[j]["contacts"]) == 2
            has = math.isfinite(samples.tension[k])
            if two and not has:
                raise _format_error(
                    f"{where}.tension[{k}]",
                    f"is null, but phase {self.phases[j]['name']!r} has two contacts",
                )
            if not two and has:
                raise _format_error(
                    f"{where}.tension[{k}]",
                    "must be null where fewer than two contacts are active "
                    f"(phase {self.phases[j]['name']!r})",
                )

    def path_object(self) -> ComPath:
        """The embedded path as a :class:`models.paths.Path`."""
        if not isinstance(self.path, Mapping):
            raise _format_error("path", "must be an object")
        try:
            return path_from_dict(dict(self.path), "path")
        except ProblemError as err:
            raise _format_error(err.field or "path", err.rule) from err
        except PathError as err:
            raise _format_error("path", str(err)) from err

    def contact_objects(self) -> dict[str, Contact]:
        """The embedded contacts as :class:`models.contacts.Contact` objects."""
        if not isinstance(self.contacts, Mapping):
            raise _format_error("contacts", "must be an object")
        out: dict[str, Contact] = {}
        for name, d in self.contacts.items():
            where = f"contacts.{name}"
            d = _as_mapping(d, where)
            for key in ("position", "normal"):
                _require(d, key, where)
            try:
                out[name] = Contact.from_dict(name, d)
            except ProblemError as err:
                raise _format_error(err.field or where, err.rule) from err
            except (KeyError, TypeError, ValueError, IndexError) as err:
                raise _format_error(where, f"is malformed: {err}") from err
        return out

    @property
    def is_feasible_status(self) -> bool:
        """True for status optimal or feasible."""
        return self.status in (Status.OPTIMAL, Status.FEASIBLE)

    @property
    def found(self) -> bool:
        """True where the answer is a motion one can use: status optimal or feasible (after
        :func:`optimizer.solve`, which turns an answer that fails its check into "failed",
        that means its physics check passed too)."""
        return self.is_feasible_status

    def checked(self, dense: bool = False) -> CheckReport:
        """:meth:`check`, unless the last check was made of this status and ``dense`` (a
        solver that screens its attempts by their check hands that check on with the answer)."""
        if self.report is not None and getattr(self, "_checked_as", None) == (self.status, dense):
            return self.report
        return self.check(dense)

    # -- JSON ----------------------------------------------------------------

    def _raw_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "schema": SCHEMA,
            "problem": self.problem,
            "problem_file": self.problem_file,
            "solver": self.solver,
            "status": self.status.value,
            "message": self.message,
            "mass": self.mass,
            "gravity": self.gravity,
            "path": self.path,
            "transitions": self.transitions,
            "corner_impulses": self.corner_impulses,
            "contacts": self.contacts,
            "phases": self.phases,
            "limits": self.limits,
            "samples": None,  # keeps the schema's order; filled below
            "objective": self.objective,
            "metrics": self.metrics,
            "solve": self.solve,
        }
        if self.dense is not None:
            d["dense"] = None  # filled by to_dict, like samples
        for name in ("band", "tension_interval"):
            value = getattr(self, name)
            if value is not None:
                d[name] = value
        d.update(self.extra)
        return d

    def to_dict(self) -> dict[str, Any]:
        """The solution as a JSON-safe dict, ``"schema"`` first.

        numpy arrays and scalars become lists and floats, NaN becomes None;
        an infinite value raises :class:`SolutionFormatError` naming its field.
        """
        d = _jsonable(self._raw_dict(), "")
        d["samples"] = self.samples.to_dict()
        if self.dense is not None:
            d["dense"] = self.dense.to_dict()
        return d

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Solution):
            return NotImplemented
        if self.samples != other.samples or self.dense != other.dense:
            return False
        mine, theirs = self._raw_dict(), other._raw_dict()
        for d in (mine, theirs):
            d.pop("samples")
            d.pop("dense", None)
        return _jsonable(mine, "", False) == _jsonable(theirs, "", False)

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def from_dict(cls, d: Any) -> Solution:
        """Inverse of :meth:`to_dict`; :class:`SolutionFormatError` names the broken field."""
        d = _as_mapping(d, "solution")
        schema = _require(d, "schema", "")
        if schema != SCHEMA:
            raise _format_error("schema", f"must be {SCHEMA!r}, got {schema!r}")
        dense = d.get("dense")
        extra = {k: copy.deepcopy(v) for k, v in d.items() if k not in _TOP_KEYS}
        return cls(
            problem=_as_str(_require(d, "problem", ""), "problem"),
            problem_file=_as_str(d.get("problem_file"), "problem_file", optional=True),
            solver=_as_str(_require(d, "solver", ""), "solver"),
            status=_as_str(_require(d, "status", ""), "status"),  # type: ignore[arg-type]
            message=_as_str(_require(d, "message", ""), "message"),
            mass=_as_number(_require(d, "mass", ""), "mass"),
            gravity=_as_number(_require(d, "gravity", ""), "gravity"),
            path=copy.deepcopy(_as_mapping(_require(d, "path", ""), "path")),
            contacts=copy.deepcopy(_as_mapping(_require(d, "contacts", ""), "contacts")),
            phases=copy.deepcopy(_require(d, "phases", "")),
            samples=Samples.from_dict(_require(d, "samples", ""), "samples"),
            transitions=copy.deepcopy(d.get("transitions", [])),
            corner_impulses=copy.deepcopy(d.get("corner_impulses", [])),
            objective=copy.deepcopy(d.get("objective")),
            metrics=copy.deepcopy(d.get("metrics", {})),
            solve=copy.deepcopy(d.get("solve", {})),
            dense=None if dense is None else Samples.from_dict(dense, "dense"),
            band=copy.deepcopy(d.get("band")),
            tension_interval=copy.deepcopy(d.get("tension_interval")),
            limits=copy.deepcopy(d.get("limits")),
            extra=extra,
        )

    def write(self, path: str | os.PathLike[str]) -> pathlib.Path:
        """Write solution.json atomically; return the file written.

        ``path`` is the file, or an existing folder (then ``solution.json``
        inside it). The text goes to a temporary file in the same folder,
        is fsynced and moved over the target with :func:`os.replace`; on any
        exception the temporary file is removed and the target is untouched
        (absent, or its previous content).
        """
        target = pathlib.Path(path)
        if target.is_dir():
            target = target / SOLUTION_FILE
        text = _dumps(self.to_dict()) + "\n"
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        try:
            make_plain(tmp_name)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp_name, target)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp_name)
            raise
        # Make the rename itself durable; not every platform can open a folder.
        with contextlib.suppress(OSError):
            dir_fd = os.open(target.parent, os.O_RDONLY)
            try:
                os.fsync(dir_fd)
            finally:
                os.close(dir_fd)
        logger.info("wrote %s", target)
        return target

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> Solution:
        """Read a solution.json (or the one in a folder).

        A file that cannot be read, is not JSON, holds NaN/Infinity tokens or
        breaks the schema raises :class:`SolutionFormatError`.
        """
        source = pathlib.Path(path)
        if source.is_dir():
            source = source / SOLUTION_FILE

        def reject(token: str) -> Any:
            raise _format_error(str(source), f"holds the token {token}, which is not JSON (write null)")

        try:
            text = source.read_text(encoding="utf-8")
        except OSError as err:
            raise _format_error(str(source), f"cannot be read: {err.strerror or err}") from err
        try:
            data = json.loads(text, parse_constant=reject)
        except json.JSONDecodeError as err:
            raise _format_error(str(source), f"is not JSON: {err.msg} at line {err.lineno}") from err
        return cls.from_dict(data)

    # -- physics check -------------------------------------------------------

    def check(self, dense: bool = False) -> CheckReport:
        """Recompute every invariant of SOLUTION_SCHEMA.md from the samples.

        Tolerances, with W = M g the body weight [N]:

        - ``balance_force``: |sum f_i - M (a + (0, g))| <= 1e-6 W [N];
        - ``balance_moment``: |sum (c_i - p) x f_i - m_y| <= 1e-6 W x 1 m
          [N m] (SPEC section 2: (r x f)_y = r_z f_x - r_x f_z);
        - ``cone``: every row of every active contact's force set
          (:meth:`Contact.rows`, friction and unilateral for surfaces, the box
          for grasps, f_max) short by at most 1e-6 W [N];
        - ``reach``: |p - c| - max_reach <= 1e-6 m where active and set;
        - ``tension``: |f_t - e12 . (f1 - f2)| <= 1e-6 W [N] where two
          contacts are active (contact 1 is the phase's first);
        - ``tension_limits``: f_t inside ``limits.tension`` within 1e-6 W [N]
          where two contacts are active and the limits are given;
        - ``kinematics``: for consecutive samples with dt > 0, the trapezoid
          |q_{k+1} - q_k - (qd_k + qd_{k+1}) dt / 2| for (x, xd), (z, zd),
          (xd, xdd), (zd, zdd) is at most 2% of q's range over the motion
          (residual reported as that fraction), and so is its sum from the
          first sample on (the drift: on a fine grid the per-step test alone
          would pass a velocity off by a constant factor); samples sharing a
          t (a corner impulse) are skipped but must share their position
          within 1e-6 m; time never runs backwards (by more than 1e-9 s);
        - ``phases``: each phase index is valid, each sample's t lies in its
          phase's [t0, t1] within 1e-9 s, inactive contacts carry at most
          1e-6 W [N];
        - ``path``: s in [0, s_max] (within 1e-9), |p(s) - (x, z)| <= 1e-6 m,
          and the distance from (x, z) to the path <= 1e-6 m.

        For a status other than optimal/feasible the motion is still meant to
        be physically consistent, but cones and reach are expected to break:
        they are reported and listed in ``not_counted``, and ``passed``
        ignores them.

        Parameters
        ----------
        dense: also check balance and cones on the ``dense`` block (not an
            invariant of the schema, which is why it is off by default);
            reported as ``dense.balance_force``, ``dense.balance_moment`` and
            ``dense.cone`` and counted in ``passed``.
        """
        self.validate()
        if dense and self.dense is None:
            raise _format_error("dense", "is absent; check(dense=True) needs a dense block")
        weight = self.mass * self.gravity
        force_tol = FORCE_TOLERANCE_PER_WEIGHT * weight
        trackers = {
            "balance_force": _Worst("balance_force", force_tol, "N"),
            "balance_moment": _Worst("balance_moment", force_tol * MOMENT_LEVER, "N m"),
            "cone": _Worst("cone", force_tol, "N"),
            "reach": _Worst("reach", REACH_TOLERANCE, "m"),
            "tension": _Worst("tension", force_tol, "N"),
            "tension_limits": _Worst("tension_limits", force_tol, "N"),
            "kinematics": _Worst("kinematics", KINEMATICS_FRACTION, "of range"),
            "phases": _Worst("phases", TIME_TOLERANCE, "s"),
            "path": _Worst("path", PATH_TOLERANCE, "m"),
        }
        checker = _Checker(self, self.samples, "sample")
        checker.balance(trackers["balance_force"], trackers["balance_moment"])
        checker.cones(trackers["cone"])
        checker.reach(trackers["reach"])
        checker.tension(trackers["tension"])
        checker.tension_limits(trackers["tension_limits"])
        checker.kinematics(trackers["kinematics"])
        checker.phase_membership(trackers["phases"])
        checker.path(trackers["path"])
        checkers = [(checker, trackers)]
        if dense:
            dense_trackers = {
                "dense.balance_force": _Worst("dense.balance_force", force_tol, "N"),
                "dense.balance_moment": _Worst("dense.balance_moment", force_tol * MOMENT_LEVER, "N m"),
                "dense.cone": _Worst("dense.cone", force_tol, "N"),
            }
            dense_checker = _Checker(self, self.dense, "dense sample")  # type: ignore[arg-type]
            dense_checker.balance(
                dense_trackers["dense.balance_force"], dense_trackers["dense.balance_moment"]
            )
            dense_checker.cones(dense_trackers["dense.cone"])
            checkers.append((dense_checker, dense_trackers))
            trackers = {**trackers, **dense_trackers}

        violations: list[Violation] = []
        for chk, group in checkers:
            for name, tracker in group.items():
                if tracker.found is None:
                    continue
                sample, contact, message = tracker.found
                violations.append(
                    Violation(
                        invariant=name,
                        contact=contact,
                        sample=int(sample),
                        phase=chk.phase_of(int(sample)),
                        value=tracker.value,
                        tolerance=tracker.tolerance,
                        message=message,
                    )
                )
        not_counted = () if self.is_feasible_status else tuple(
            n for n in _FEASIBILITY_INVARIANTS if n in trackers
        )
        worst = max(violations, key=lambda v: v.ratio, default=None)
        passed = not any(v.invariant not in not_counted for v in violations)
        report = CheckReport(
            residuals={n: t.value for n, t in trackers.items()},
            tolerances={n: t.tolerance for n, t in trackers.items()},
            violations=violations,
            worst=worst,
            passed=passed,
            units={n: t.unit for n, t in trackers.items()},
            not_counted=not_counted,
        )
        if not passed:
            logger.info("check of %s (%s) failed: %s", self.problem, self.solver, worst and worst.message)
        self.report, self._checked_as = report, (self.status, dense)
        return report
