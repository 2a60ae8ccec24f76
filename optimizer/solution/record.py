"""The one result type of every solver: :class:`Solution`, its :class:`Status` and its file.

Every solver (recursion baseline, fixed-geometry LP/QP, collocation NLP) returns a
:class:`Solution`: the problem's path and contacts as solved, the phases, the samples (the
nodes where the solver enforced its constraints) and the typed blocks of
:mod:`optimizer.solution.phases` (phases, transitions, corners crossed) and of
:mod:`optimizer.solution.blocks` (objective, metrics, solve info, limits).
A solution carries enough to be checked alone: :meth:`Solution.check` recomputes every
invariant of SOLUTION_SCHEMA.md from the samples (:mod:`optimizer.solution.check`),
whatever the solver claimed.

Files are JSON (``"schema": "mcsynth.solution/1"``), SI units, NaN written as ``null`` and
never as a ``NaN`` token; a file is written whole or not at all
(:mod:`optimizer.solution.jsonform`).
"""

from __future__ import annotations

import copy
import enum
import math
import os
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.contacts import Contact
from models.errors import PathError, ProblemError
from models.paths import Path as ComPath
from models.paths import path_from_dict
from optimizer.solution.blocks import Failure, Limits, Metrics, Objective, SolveInfo
from optimizer.solution.check import TIME_TOLERANCE, check_solution
from optimizer.solution.jsonform import (
    SCHEMA,
    SOLUTION_FILE,
    as_mapping,
    as_number,
    as_str,
    dumps,
    format_error,
    jsonable,
    read_json,
    require,
    write_text_whole,
)
from optimizer.solution.phases import CornerImpulse, Phase, Transition
from optimizer.solution.report import CheckReport
from optimizer.solution.samples import Samples


class Status(str, enum.Enum):  # noqa: UP042 -- the brief fixes (str, Enum); str() is not used
    """How a solve ended. Backend statuses are mapped onto these."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    FAILED = "failed"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"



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


def _read_list(read: Any, name: str) -> Any:
    def reader(value: Any) -> list:
        if not isinstance(value, (list, tuple)):
            raise format_error(name, "must be a list")
        return [v if isinstance(v, read) else read.from_dict(v, f"{name}[{i}]") for i, v in enumerate(value)]
    return reader


def _read_block(read: Any, name: str, optional: bool) -> Any:
    def reader(value: Any) -> Any:
        if value is None and optional:
            return None
        if isinstance(value, read):
            return value
        if not isinstance(value, Mapping):
            raise format_error(name, f"must be an object{' or null' if optional else ''}")
        return read.from_dict(value, name)
    return reader


#: Solution field -> what reads its JSON form into its record (at construction and assignment)
_BLOCK_READERS = {
    "phases": _read_list(Phase, "phases"),
    "transitions": _read_list(Transition, "transitions"),
    "corner_impulses": _read_list(CornerImpulse, "corner_impulses"),
    "objective": _read_block(Objective, "objective", optional=True),
    "metrics": _read_block(Metrics, "metrics", optional=False),
    "solve": _read_block(SolveInfo, "solve", optional=False),
    "limits": _read_block(Limits, "limits", optional=True),
}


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
    phases: in time order, each a :class:`~optimizer.solution.phases.Phase` (name, contacts,
        t0, t1 [s]); the first of two contacts is contact 1 of the tension
        f_t = e12 . (f1 - f2) (docs/physics.md §2).
    samples: the nodes where the solver enforced its constraints.
    transitions: where phases meet, each a :class:`~optimizer.solution.phases.Transition`.
    corner_impulses: polyline corners crossed, each a :class:`~optimizer.solution.phases.CornerImpulse`
        (its speeds either side and the impulse [N s]).
    objective: what the solver minimised (:class:`~optimizer.solution.blocks.Objective`), or None.
    metrics: figures the solver measured (:class:`~optimizer.solution.blocks.Metrics`).
    solve: how the solve ran, with the search record (:class:`~optimizer.solution.blocks.SolveInfo`).
    dense: optional samples refined between the nodes.
    band, tension_interval: optional blocks (docs/physics.md §8).
    limits: the problem's ``[limits]`` as solved (:class:`~optimizer.solution.blocks.Limits`,
        the tension's bounds [N]), or None where the problem has none; the check holds every
        two-contact sample's tension inside them. Files written before the field existed
        load with None.
    extra: any further top-level fields, preserved on a round trip.
    failure: why the answer is not a usable motion (the constraint, contact and sample
        that broke), where a solver or the check found it; not part of solution.json (its
        ``message`` says it in words), so None on a solution read from a file.

    A block given in its JSON form (a mapping, or a list of mappings for ``phases``,
    ``transitions`` and ``corner_impulses``), at construction or by assignment, is read into its record, errors
    naming the field.
    Construction validates the structure (and raises :class:`SolutionFormatError` naming
    the field); :meth:`check` tests the physics. An optimal or feasible solution needs at
    least one sample.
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
    phases: list[Phase]
    samples: Samples
    transitions: list[Transition] = field(default_factory=list)
    corner_impulses: list[CornerImpulse] = field(default_factory=list)
    objective: Objective | None = None
    metrics: Metrics = field(default_factory=Metrics)
    solve: SolveInfo = field(default_factory=SolveInfo)
    dense: Samples | None = None
    band: dict[str, Any] | None = None
    tension_interval: dict[str, Any] | None = None
    limits: Limits | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    failure: Failure | None = field(default=None, repr=False, compare=False)
    #: the last :meth:`check` of this answer (not part of solution.json): after
    #: :func:`optimizer.solve`, the check that decided its status
    report: CheckReport | None = field(default=None, repr=False, compare=False)

    def __setattr__(self, name: str, value: Any) -> None:
        read = _BLOCK_READERS.get(name)
        super().__setattr__(name, value if read is None else read(value))

    def __post_init__(self) -> None:
        try:
            self.status = Status(self.status)
        except ValueError:
            allowed = ", ".join(s.value for s in Status)
            raise format_error("status", f"must be one of {allowed}, got {self.status!r}") from None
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
        fields.setdefault("limits", None if tension is None else Limits((float(tension[0]), float(tension[1]))))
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
        as_str(self.problem, "problem")
        as_str(self.problem_file, "problem_file", optional=True)
        as_str(self.solver, "solver")
        as_str(self.message, "message")
        for name in ("mass", "gravity"):
            v = as_number(getattr(self, name), name)
            if v <= 0:
                raise format_error(name, f"must be > 0, got {v}")
        self.path_object()
        contacts = self.contact_objects()
        self._validate_phases(contacts)
        if not isinstance(self.samples, Samples):
            raise format_error("samples", f"must be a Samples, got {type(self.samples).__name__}")
        if self.is_feasible_status and len(self.samples) == 0:
            raise format_error("samples", f"is empty, but the status is {self.status.value}")
        self._validate_samples(self.samples, "samples", contacts, strict_phase=False)
        if self.dense is not None:
            if not isinstance(self.dense, Samples):
                raise format_error("dense", f"must be a Samples, got {type(self.dense).__name__}")
            self._validate_samples(self.dense, "dense", contacts, strict_phase=True)
        if not isinstance(self.corner_impulses, list):
            raise format_error("corner_impulses", "must be a list")
        if not isinstance(self.extra, Mapping):
            raise format_error("extra", "must be an object")
        for name in ("band", "tension_interval"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Mapping):
                raise format_error(name, "must be an object or null")
        self.tension_limits()
        clash = sorted(set(self.extra) & set(_TOP_KEYS))
        if clash:
            raise format_error("extra", f"must not redefine the schema's fields {clash}")

    def tension_limits(self) -> tuple[float, float] | None:
        """[N] (lo, hi) of ``limits.tension``, or None where unbounded; raise
        :class:`SolutionFormatError` naming the field where it is malformed."""
        if self.limits is None or self.limits.tension is None:
            return None
        lo, hi = self.limits.tension
        if math.isnan(lo) or math.isnan(hi) or lo > hi:
            raise format_error("limits.tension", f"must have lo <= hi, got [{lo}, {hi}]")
        return float(lo), float(hi)

    def _validate_phases(self, contacts: dict[str, Contact]) -> None:
        """The rules between a phase and the rest (each phase's own fields are read by
        :meth:`Phase.from_dict`): unique names, known and distinct contacts, time order."""
        names: set[str] = set()
        previous_t1 = -math.inf
        for j, phase in enumerate(self.phases):
            where = f"phases[{j}]"
            name, active, t0, t1 = phase.name, list(phase.contacts), phase.t0, phase.t1
            if name in names:
                raise format_error(f"{where}.name", f"repeats the phase name {name!r}")
            names.add(name)
            if len(active) > 2 or len(set(active)) != len(active):
                raise format_error(
                    f"{where}.contacts", f"must name at most two distinct contacts, got {active}"
                )
            for c in active:
                if c not in contacts:
                    raise format_error(f"{where}.contacts", f"names {c!r}, which is not in contacts")
            if len(active) == 2:
                gap = float(np.linalg.norm(contacts[active[1]].position - contacts[active[0]].position))
                if gap < 1e-9:
                    raise format_error(f"{where}.contacts", f"{active} coincide; the tension is undefined")
            if t1 < t0 - TIME_TOLERANCE:
                raise format_error(f"{where}.t1", f"must be >= t0 = {t0}, got {t1}")
            if t0 < previous_t1 - TIME_TOLERANCE:
                raise format_error(
                    f"{where}.t0", f"must be >= the previous phase's t1 = {previous_t1}, got {t0}"
                )
            previous_t1 = t1

    def _validate_samples(
        self, samples: Samples, where: str, contacts: dict[str, Contact], strict_phase: bool
    ) -> None:
        unknown = sorted(set(samples.forces) - set(contacts))
        if unknown:
            raise format_error(f"{where}.forces", f"names contacts {unknown} that are not in contacts")
        for phase in self.phases:
            missing = [c for c in phase.contacts if c not in samples.forces]
            if missing:
                raise format_error(f"{where}.forces", f"lacks {missing}, active in phase {phase.name!r}")
        n_phases = len(self.phases)
        phase = np.asarray(samples.phase)
        known = (phase >= 0) & (phase < n_phases)
        two_contacts = np.array([len(ph.contacts) == 2 for ph in self.phases], bool)
        two_at = np.zeros(len(phase), bool)
        two_at[known] = two_contacts[phase[known].astype(int)]
        # the samples that break a rule, in order; the loop below names the first one
        suspect = (~known if strict_phase else np.zeros(len(phase), bool)) | (
            known & (two_at != np.isfinite(np.asarray(samples.tension, float))))
        for k in np.flatnonzero(suspect)[:1].tolist():
            j = samples.phase[k]
            if not 0 <= j < n_phases:
                raise format_error(f"{where}.phase[{k}]", f"must be in 0..{n_phases - 1}, got {j}")
            two = len(self.phases[j].contacts) == 2
            has = math.isfinite(samples.tension[k])
            if two and not has:
                raise format_error(
                    f"{where}.tension[{k}]",
                    f"is null, but phase {self.phases[j].name!r} has two contacts",
                )
            if not two and has:
                raise format_error(
                    f"{where}.tension[{k}]",
                    "must be null where fewer than two contacts are active "
                    f"(phase {self.phases[j].name!r})",
                )

    def path_object(self) -> ComPath:
        """The embedded path as a :class:`models.paths.Path`."""
        if not isinstance(self.path, Mapping):
            raise format_error("path", "must be an object")
        try:
            return path_from_dict(dict(self.path), "path")
        except ProblemError as err:
            raise format_error(err.field or "path", err.rule) from err
        except PathError as err:
            raise format_error("path", str(err)) from err

    def contact_objects(self) -> dict[str, Contact]:
        """The embedded contacts as :class:`models.contacts.Contact` objects."""
        if not isinstance(self.contacts, Mapping):
            raise format_error("contacts", "must be an object")
        out: dict[str, Contact] = {}
        for name, d in self.contacts.items():
            where = f"contacts.{name}"
            d = as_mapping(d, where)
            for key in ("position", "normal"):
                require(d, key, where)
            try:
                out[name] = Contact.from_dict(name, d)
            except ProblemError as err:
                raise format_error(err.field or where, err.rule) from err
            except (KeyError, TypeError, ValueError, IndexError) as err:
                raise format_error(where, f"is malformed: {err}") from err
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
            "transitions": [t.to_dict() for t in self.transitions],
            "corner_impulses": [c.to_dict() for c in self.corner_impulses],
            "contacts": self.contacts,
            "phases": [p.to_dict() for p in self.phases],
            "limits": None if self.limits is None else self.limits.to_dict(),
            "samples": None,  # keeps the schema's order; filled below
            "objective": None if self.objective is None else self.objective.to_dict(),
            "metrics": self.metrics.to_dict(),
            "solve": self.solve.to_dict(),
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
        d = jsonable(self._raw_dict(), "")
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
        return jsonable(mine, "", False) == jsonable(theirs, "", False)

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def from_dict(cls, d: Any) -> Solution:
        """Inverse of :meth:`to_dict`; :class:`SolutionFormatError` names the broken field."""
        d = as_mapping(d, "solution")
        schema = require(d, "schema", "")
        if schema != SCHEMA:
            raise format_error("schema", f"must be {SCHEMA!r}, got {schema!r}")
        dense = d.get("dense")
        extra = {k: copy.deepcopy(v) for k, v in d.items() if k not in _TOP_KEYS}
        return cls(
            problem=as_str(require(d, "problem", ""), "problem"),
            problem_file=as_str(d.get("problem_file"), "problem_file", optional=True),
            solver=as_str(require(d, "solver", ""), "solver"),
            status=as_str(require(d, "status", ""), "status"),  # type: ignore[arg-type]
            message=as_str(require(d, "message", ""), "message"),
            mass=as_number(require(d, "mass", ""), "mass"),
            gravity=as_number(require(d, "gravity", ""), "gravity"),
            path=copy.deepcopy(as_mapping(require(d, "path", ""), "path")),
            contacts=copy.deepcopy(as_mapping(require(d, "contacts", ""), "contacts")),
            phases=require(d, "phases", ""),
            samples=Samples.from_dict(require(d, "samples", ""), "samples"),
            transitions=d.get("transitions", []),
            corner_impulses=d.get("corner_impulses", []),
            objective=d.get("objective"),
            metrics=d.get("metrics", {}),
            solve=d.get("solve", {}),
            dense=None if dense is None else Samples.from_dict(dense, "dense"),
            band=copy.deepcopy(d.get("band")),
            tension_interval=copy.deepcopy(d.get("tension_interval")),
            limits=d.get("limits"),
            extra=extra,
        )

    def write(self, path: str | os.PathLike[str]) -> pathlib.Path:
        """Write solution.json whole or not at all (:func:`~optimizer.solution.jsonform.write_text_whole`);
        return the file written. ``path`` is the file, or an existing folder (then
        ``solution.json`` inside it)."""
        target = pathlib.Path(path)
        if target.is_dir():
            target = target / SOLUTION_FILE
        return write_text_whole(target, dumps(self.to_dict()) + "\n")

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> Solution:
        """Read a solution.json (or the one in a folder).

        A file that cannot be read, is not JSON, holds NaN/Infinity tokens or
        breaks the schema raises :class:`SolutionFormatError`.
        """
        source = pathlib.Path(path)
        if source.is_dir():
            source = source / SOLUTION_FILE
        return cls.from_dict(read_json(source))

    # -- physics check -------------------------------------------------------


    # -- physics check -------------------------------------------------------

    def check(self, dense: bool = False) -> CheckReport:
        """The physics check of this answer (:func:`optimizer.solution.check.check_solution`,
        whose docstring lists each invariant and its tolerance), kept as :attr:`report`.

        Parameters
        ----------
        dense: also check balance and cones on the ``dense`` block (reported as
            ``dense.balance_force``, ``dense.balance_moment`` and ``dense.cone`` and counted
            in ``passed``).
        """
        self.validate()
        report = check_solution(self, dense)
        self.report, self._checked_as = report, (self.status, dense)
        return report
