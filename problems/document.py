"""The problem document as written (PROBLEM_FORMAT.md), as pydantic models.

One model per TOML table, each key with its type, range and unit, so that pydantic does the
checking and ``mcsynth schema`` prints the JSON Schema an editor completes and checks a file
with. What is checked here:

- every key's type (a number is a TOML integer or float, never a boolean or a string; a count
  is an integer), range (``Field(gt=0)`` ...), choices (``Literal``), finiteness
  (``allow_inf_nan=False``), unknown keys (``extra="forbid"``) and missing ones;
- the ``kind`` of ``[path]``, ``[motion]`` and ``[moment]`` selects the keys the table takes
  (unions discriminated on ``kind``);
- the rules inside one table (model validators): a contact's normal given once and not zero,
  a surface's mu and f_max > f_min, a grasp's force boxes; a phase's one or two contacts and
  its duration floor below :data:`MAX_PHASE_DURATION_S`; a searched contact's box or segment;
  a weighted objective's weights and a fit's reference; a motion table's and a moment
  table's lengths, a constant moment's number; and the ``[path]`` table's values, checked by
  building the path (``models.paths``), which the builder reuses.

Rules between tables (a phase's contacts must exist, switch points increase along the path,
a place given by x needs a path with monotone x, ...) and the reading of the fit reference
are the builder's (``problems.build``). A rule broken here is a pydantic error whose location,
type and context ``problems.messages`` turns into the one-line message of the rule; the
rules' own messages are carried by :func:`rule` errors.

Over 600 lines because it is the format in one place, table by table in the order of
PROBLEM_FORMAT.md, each key with its unit: split, the format would read as fragments.
"""

from __future__ import annotations

import json
import math
import re
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Strict,
    Tag,
    WithJsonSchema,
    model_validator,
)
from pydantic_core import PydanticCustomError

from models.contacts import GRASP, SURFACE
from models.errors import McsynthError, ProblemError
from models.moment import MOMENT_KINDS
from models.paths import CORNER_RULES, PATH_KINDS, Path, path_from_dict

PATH_KEYS_BY_KIND: dict[str, tuple[str, ...]] = {
    "polyline": ("points", "corner_rule"),
    "rounded": ("points", "corner_radius"),
    "arc": ("center", "radius", "angles_deg"),
    "sinusoid": ("x_range", "z0", "amplitude", "wavelength", "phase_deg"),
    "spline": ("points",),
}
OBJECTIVE_KINDS = ("effort", "tension", "acceleration", "time", "fit", "weighted")
OBJECTIVE_TERMS = ("effort", "tension", "acceleration", "time", "fit")
TRANSCRIPTIONS = ("trapezoidal", "hermite_simpson")
TWO_CONTACT_RULES = ("fastest", "least_effort")
MOTION_KINDS = ("oscillation", "table")
MOTION_KEYS_BY_KIND = {"oscillation": ("center_s", "amplitude", "period", "cycles"), "table": ("t", "s")}
APEX_PLACES = ("s", "x", "over_contact", "highest")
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
#: A problem's name becomes a folder, ``results/<name>/...``: one plain path component.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")


# --------------------------------------------------------------------------- rule errors


def rule(text: str, key: str = "", stage: str = "") -> PydanticCustomError:
    """A broken rule, as a pydantic error: ``text`` is the rule's message (what follows the
    field name), ``key`` a key inside the table the validator checks (``normal`` of a
    contact). ``stage`` is empty for a rule of one value (reported in file order with the
    type and range errors), else the table's name for a rule between its keys (reported
    once every value of the document is checked, as the builder's rules are)."""
    return PydanticCustomError("mcsynth_rule", "{text}", {"text": text, "key": key, "stage": stage})


def show(value: Any) -> str:
    """A value as the user wrote it, for an error message (TOML-like spelling)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(int(value))
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if value.is_integer() and abs(value) < 1e15:
            return str(int(value))
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, dict) for v in value):
            return "an array of tables"
        return "[" + ", ".join(show(v) for v in value) + "]"
    return repr(value)


def g6(value: float) -> str:
    """A computed number, short (6 significant digits)."""
    return f"{float(value):.6g}"


# --------------------------------------------------------------------------- value types


class What:
    """How a message names what a list holds (``[x, z]``, ``contact names``): metadata that
    ``problems.messages`` reads from the field."""

    def __init__(self, text: str) -> None:
        self.text = text


class Why:
    """Why a bound is what it is, said after the bound in its message."""

    def __init__(self, text: str) -> None:
        self.text = text


def _length(n_min: int, n_max: int | None, what: str):
    """A list's length, checked before its entries (a short list is reported as short)."""

    def check(value: Any) -> Any:
        if n_max is not None and n_min == n_max and (not isinstance(value, list) or len(value) != n_min):
            raise rule(f"must be {what} ({n_min} numbers), got {show(value)}")
        if not isinstance(value, list):
            raise rule(f"must be a list of {what}, got {show(value)}")
        if len(value) < n_min:
            raise rule(f"needs at least {n_min} {what}, got {len(value)}")
        return value

    return BeforeValidator(check)


def _increasing(values: list[float]) -> list[float]:
    for i in range(1, len(values)):
        if not values[i] > values[i - 1]:
            raise rule(f"must be strictly increasing, got {show(values[i])} after {show(values[i - 1])} at index {i}")
    return values


def _interval(floor: float | None):
    def check(v: tuple[float, float]) -> tuple[float, float]:
        lo, hi = v
        if lo > hi:
            raise rule(f"lower bound {show(lo)} is above upper bound {show(hi)}")
        if floor is not None and lo < floor:
            raise rule(f"lower bound must be >= {show(floor)}, got {show(lo)}")
        return v

    return AfterValidator(check)


def _box(v: tuple) -> tuple:
    lo, hi = v
    for axis, a, b in (("x", lo[0], hi[0]), ("z", lo[1], hi[1])):
        if a > b:
            raise rule(f"{axis}_min {show(a)} is above {axis}_max {show(b)}")
    return v


def _segment(v: tuple) -> tuple:
    a, b = v
    if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-9:
        raise rule(f"must have two distinct ends, got {show(list(a))} twice")
    return v


def _nonempty(v: str) -> str:
    if not v.strip():
        raise rule("must not be empty")
    return v


def check_name(v: str) -> str:
    """A problem's name: non-empty, one plain folder name."""
    _nonempty(v)
    if not NAME_PATTERN.fullmatch(v):
        raise rule("must be a plain folder name (letters, digits, '_', '-' and '.', not starting with '.' or '-', "
                   f"at most 100 characters), got {show(v)}")
    return v


Num = Annotated[float, Strict()]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]
NonEmpty = Annotated[str, Strict(), AfterValidator(_nonempty)]
Name = Annotated[str, Strict(), AfterValidator(check_name), WithJsonSchema(
    {"type": "string", "pattern": "^" + NAME_PATTERN.pattern + "$"})]


def Vec(what: str = "[x, z]"):  # noqa: N802 - a type
    """A fixed pair of numbers, e.g. a point ``[x, z]``."""
    return Annotated[tuple[Num, Num], _length(2, 2, what), What(what)]


Point = Vec()
Interval = Annotated[Vec("[lo, hi]"), _interval(None)]
NonNegInterval = Annotated[Vec("[lo, hi]"), _interval(0.0)]


def _pairs(what: str):
    def check(value: Any) -> Any:
        if not isinstance(value, list) or len(value) != 2:
            raise rule(f"must be {what}, got {show(value)}")
        return value

    return BeforeValidator(check)


Box = Annotated[tuple[Point, Point], _pairs("[[x_min, z_min], [x_max, z_max]]"), AfterValidator(_box)]
Segment = Annotated[tuple[Point, Point], _pairs("[[x0, z0], [x1, z1]]"), AfterValidator(_segment)]


def NumList(n_min: int = 0, increasing: bool = False):  # noqa: N802 - a type
    """A list of numbers, at least ``n_min`` of them, optionally strictly increasing."""
    parts: list[Any] = [list[Num], _length(n_min, None, "numbers"), What("numbers")]
    if increasing:
        parts.append(AfterValidator(_increasing))
    if n_min:
        parts.append(Field(min_length=n_min))
    return Annotated[tuple(parts)]


def _number_or_list(v: Any) -> str:
    return "list" if isinstance(v, list) else "number"


#: A number or a list of numbers (a moment's ``value``); the kind decides which it must be.
NumOrList = Annotated[Annotated[Num, Tag("number")] | Annotated[NumList(), Tag("list")],
                      Discriminator(_number_or_list)]

#: Path values are checked by the path constructors (``models.paths``), so the document takes
#: them as written and tells an editor their shape.
_POINTS = WithJsonSchema({"type": "array", "minItems": 2, "items": {"type": "array", "items": {"type": "number"},
                                                                     "minItems": 2, "maxItems": 2}})
_PAIR = WithJsonSchema({"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2})
_NUMBER = WithJsonSchema({"type": "number"})


class Doc(BaseModel):
    """A table of the document: unknown keys, NaN and inf refused; immutable once read."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, defer_build=True)
    #: How a message names the table (``[contacts.<name>]``).
    label: ClassVar[str] = ""

    def given(self, key: str) -> bool:
        """True where the file gives ``key`` (a default does not count)."""
        return key in self.model_fields_set



# --------------------------------------------------------------------------- tables


class Body(Doc):
    """The actor as a point mass; gravity acts along -z."""

    label = "[body]"
    mass: Num = Field(gt=0.0, description="[kg] body mass")
    gravity: Num = Field(9.81, gt=0.0, description="[m/s^2] gravitational acceleration, acting along -z")


class _PathTable(Doc):
    label = "[path]"
    kinds: ClassVar[tuple[str, ...]] = PATH_KINDS
    _path: Path | None = PrivateAttr(None)

    @property
    def path(self) -> Path:
        """The path these keys describe, built once (``models.paths``)."""
        return self._path

    @model_validator(mode="after")
    def _build(self):
        table = {"kind": self.kind, **{k: getattr(self, k) for k in type(self).model_fields
                                        if k != "kind" and self.given(k)}}
        try:
            path = path_from_dict(table, "path")
        except ProblemError as exc:
            raise PydanticCustomError("mcsynth_path", "{text}", {"field": exc.field, "text": exc.rule}) from None
        except McsynthError as exc:  # a PathError from a constructor: same rule, named by the table
            raise PydanticCustomError("mcsynth_path", "{text}", {"field": "path", "text": str(exc)}) from None
        if self.kind == "polyline" and not self.given("corner_rule") and path.corners():
            c = path.corners()[0]
            raise rule(f"is required for a polyline with corners (the first at vertex {c.index}, s = {c.s:.4g} m): "
                       f"every solver refuses a sharp corner without a rule; give one of {', '.join(CORNER_RULES)} "
                       '(docs/physics.md §3.1), or use kind = "rounded" with a corner_radius', key="corner_rule")
        self._path = path
        return self


_POINTS_FIELD = Annotated[Any, _POINTS]


class PolylinePath(_PathTable):
    """A piecewise-linear CoM path through ``points``; a corner needs a ``corner_rule``."""

    kind: Literal["polyline"]
    points: _POINTS_FIELD = Field(description="[m] vertices (x, z), at least 2")
    corner_rule: Literal[CORNER_RULES] | None = Field(None, description="how the speed passes a corner "
                                                                          "(docs/physics.md §3.1)")


class RoundedPath(_PathTable):
    """A polyline whose corners are rounded by circular blends of ``corner_radius``."""

    kind: Literal["rounded"]
    points: _POINTS_FIELD = Field(description="[m] vertices (x, z), at least 2")
    corner_radius: Annotated[Any, _NUMBER] = Field(description="[m] blend radius, > 0; must fit its segments")


class ArcPath(_PathTable):
    """A circular arc about ``center`` from ``angles_deg[0]`` to ``angles_deg[1]``."""

    kind: Literal["arc"]
    center: Annotated[Any, _PAIR] = Field(description="[m] centre (x, z)")
    radius: Annotated[Any, _NUMBER] = Field(description="[m] radius, > 0")
    angles_deg: Annotated[Any, _PAIR] = Field(description="[deg] from, to; from +x towards +z")


class SinusoidPath(_PathTable):
    """z = z0 + amplitude sin(2 pi x / wavelength + phase) for x in ``x_range``."""

    kind: Literal["sinusoid"]
    x_range: Annotated[Any, _PAIR] = Field(description="[m] a, b with b > a")
    z0: Annotated[Any, _NUMBER] = Field(description="[m] mean height")
    amplitude: Annotated[Any, _NUMBER] = Field(description="[m] amplitude")
    wavelength: Annotated[Any, _NUMBER] = Field(description="[m] wavelength, > 0")
    phase_deg: Annotated[Any, _NUMBER] = Field(None, description="[deg] phase, default 0")


class SplinePath(_PathTable):
    """A C2 cubic spline through ``points``."""

    kind: Literal["spline"]
    points: _POINTS_FIELD = Field(description="[m] knots (x, z), at least 2")


PathTable = Annotated[PolylinePath | RoundedPath | ArcPath | SinusoidPath | SplinePath,
                      Field(discriminator="kind", description="the seeded CoM path p(s)")]


class Contact(Doc):
    """A point contact: a surface pushes (friction cone), a grasp holds (force box)."""

    label = "[contacts.<name>]"
    position: Point = Field(description="[m] contact point (x, z)")
    normal_angle_deg: Num | None = Field(None, description="[deg] outward normal, from +x towards +z "
                                                           "(or give normal)")
    normal: Vec("[nx, nz]") | None = Field(None, description="outward normal vector (or give normal_angle_deg)")
    mu: Num | None = Field(None, gt=0.0, description="friction coefficient, > 0 (required for a surface)")
    kind: Literal[SURFACE, GRASP] = Field(SURFACE, description="surface (pushes only) or grasp (can pull)")
    f_min: Num | None = Field(None, ge=0.0, description="[N] least normal force of a surface, >= 0")
    f_max: Num | None = Field(None, description="[N] largest normal force of a surface, > f_min")
    max_reach: Num | None = Field(None, gt=0.0, description="[m] largest |CoM - contact| (leg or arm length)")
    normal_force: Interval | None = Field(None, description="[N] grasp only: bounds on f . n (lo may be < 0)")
    tangential_force: Interval | None = Field(None, description="[N] grasp only: bounds on f . t")

    @model_validator(mode="after")
    def _rules(self):
        if self.given("normal") and self.given("normal_angle_deg"):
            raise rule("gives both normal and normal_angle_deg; keep one", stage="contact")
        if self.given("normal"):
            if math.hypot(*self.normal) < 1e-12:
                raise rule(f"must not be the zero vector, got {show(list(self.normal))}", "normal", "contact")
        elif not self.given("normal_angle_deg"):
            raise rule("is required (normal = [nx, nz] or normal_angle_deg = ...)", "normal", "contact")
        if self.kind == SURFACE:
            for key in ("normal_force", "tangential_force"):
                if self.given(key):
                    raise rule('is for kind = "grasp" only (a surface has a friction cone)', key, "contact")
            if not self.given("mu"):
                raise rule("is required", "mu", "contact")
            f_min = self.f_min if self.given("f_min") else 0.0
            if self.given("f_max") and not self.f_max > f_min:
                raise rule(f"must be > f_min = {show(f_min)}, got {show(self.f_max)}", "f_max", "contact")
        else:
            for key in ("f_min", "f_max"):
                if self.given(key):
                    raise rule('is for kind = "surface" only (a grasp bounds its force with normal_force)',
                               key, "contact")
            for key in ("normal_force", "tangential_force"):
                if not self.given(key):
                    raise rule('is required for kind = "grasp" ([lo, hi] in N)', key, "contact")
        return self


class Apex(Doc):
    """Where in its phase the CoM speed is given: exactly one of s, x, over_contact, highest."""

    label = "[[phases]] apex"
    s: Num | None = Field(None, description="[m] path parameter of the apex")
    x: Num | None = Field(None, description="[m] x of the apex (paths with monotone x only)")
    over_contact: Bool | None = Field(None, description="the apex is over the phase's one contact")
    highest: Bool | None = Field(None, description="the apex is the top of the path")
    speed: Num = Field(ge=0.0, description="[m/s] CoM speed |v| there, >= 0")

    @property
    def places(self) -> list[str]:
        """The places the file gives (one in a valid apex)."""
        return [k for k in ("s", "x") if self.given(k)] + [k for k in ("over_contact", "highest") if getattr(self, k)]


class Phase(Doc):
    """One phase of the contact plan, in time order."""

    label = "[[phases]]"
    name: NonEmpty | None = Field(None, description="the phase's name (default phase<i>)")
    contacts: Annotated[list[Str], What("contact names")] = Field(
        description="the one or two active contacts; the first is contact 1 of the tension f_t")
    s_end: Num | None = Field(None, description="[m] where the phase ends (not on the last phase)")
    t_end: Num | None = Field(None, description="[s] when the phase ends, with [motion] only")
    apex: Apex | None = Field(None, description="the apex state of the phase")
    min_duration: Num | None = Field(None, ge=0.0, description="[s] least duration the optimizer may give the phase")

    @model_validator(mode="after")
    def _rules(self):
        cs = self.contacts
        if not 1 <= len(cs) <= 2:
            listed = f" ({', '.join(cs)})" if cs else ""
            raise rule(f"must name one or two contacts, got {len(cs)}{listed}", "contacts", "phase")
        if self.min_duration is not None and not self.min_duration < MAX_PHASE_DURATION_S:
            raise rule(f"must be < {MAX_PHASE_DURATION_S:g} s (the longest phase mcsynth plans), "
                       f"got {show(self.min_duration)}", "min_duration", "phase")
        return self


class Place(Doc):
    """A boundary condition: a place on the path (s, or x where x is monotone) and a speed."""

    s: Num | None = Field(None, description="[m] path parameter")
    x: Num | None = Field(None, description="[m] x (paths with monotone x only)")
    speed: Num | None = Field(None, ge=0.0, description="[m/s] CoM speed |v|, >= 0")


class Start(Place):
    """Where and how fast the motion starts (default: s = 0, speed free)."""

    label = "[start]"


class End(Place):
    """Where and how fast the motion ends (default: the end of the path, speed free)."""

    label = "[end]"


class Limits(Doc):
    """The actor's strength."""

    label = "[limits]"
    tension: Interval | None = Field(None, description="[N] bounds on the internal tension between two contacts")


class SearchContact(Doc):
    """How far the optimizer may move one contact: a box or a surface segment, not both."""

    label = "[search.contacts.<name>]"
    position_box: Box | None = Field(None, description="[m] [[x_min, z_min], [x_max, z_max]]")
    along: Segment | None = Field(None, description="[m] [[x0, z0], [x1, z1]], a surface to slide on")

    @model_validator(mode="after")
    def _one(self):
        if self.given("position_box") == self.given("along"):
            raise rule("needs exactly one of position_box and along", stage="search")
        return self


class Search(Doc):
    """What the optimizer may choose; absent means fixed."""

    label = "[search]"
    switch_points: Bool = Field(False, description="the phase-switch points are free")
    apex_speed: NonNegInterval | None = Field(None, description="[m/s] bounds on apex speeds")
    contacts: dict[str, SearchContact] = Field(default_factory=dict, description="contact name -> its freedom")


Weight = Annotated[Num, Field(ge=0.0)]


class Objective(Doc):
    """What the optimizer minimises."""

    label = "[objective]"
    kind: Literal[OBJECTIVE_KINDS] = Field("effort", description="a single term, or weighted: a sum of terms")
    weights: dict[Literal[OBJECTIVE_TERMS], Weight] | None = Field(
        None, description="kind = weighted: term -> weight >= 0, at least one > 0")
    reference: NonEmpty | None = Field(None, description="a fit's CSV (columns s, speed), relative to the file")
    tension_rate_weight: Num = Field(0.0, ge=0.0, description="[1/(N/s)^2] penalty on the rate of change of tension")

    @model_validator(mode="after")
    def _rules(self):
        if self.kind == "weighted":
            if not self.given("weights"):
                raise rule('is required for kind = "weighted" (e.g. { effort = 1.0, time = 200.0 })', "weights",
                           "objective")
            if not any(w > 0 for w in self.weights.values()):
                raise rule("must give at least one term a weight > 0", "weights", "objective")
        elif self.given("weights"):
            raise rule(f'is for kind = "weighted" only, not {show(self.kind)}', "weights", "objective")
        if self.term_weights.get("fit", 0.0) > 0:
            if not self.given("reference"):
                raise rule("is required for a fit (a CSV file with columns s, speed)", "reference", "objective")
        elif self.given("reference"):
            raise rule('is for kind = "fit" (or a weighted fit term) only', "reference", "objective")
        return self

    @property
    def term_weights(self) -> dict[str, float]:
        """Term -> weight; a single-term kind is that term with weight 1."""
        return dict(self.weights) if self.kind == "weighted" else {self.kind: 1.0}


class Solver(Doc):
    """Settings of the collocation NLP."""

    label = "[solver]"
    transcription: Literal[TRANSCRIPTIONS] = Field("trapezoidal", description="collocation rule")
    nodes_per_phase: Annotated[Int, Why(" (the NLP's node budget)")] = Field(
        100, ge=2, le=MAX_NODES, description=f"collocation nodes in each phase, >= 2 (at most {MAX_NODES} in all)")
    tolerance: Num = Field(1e-8, gt=0.0, description="IPOPT tolerance, > 0")
    max_iterations: Int = Field(3000, ge=1, description="IPOPT iteration budget, >= 1")
    max_wall_time: Num = Field(60.0, gt=0.0, description="[s] wall-time budget, > 0")


class Baseline(Doc):
    """Settings of the phase-curve recursion planner."""

    label = "[baseline]"
    epsilon: Num = Field(1e-3, gt=0.0, description="[s] time step of the recursion, > 0")
    max_steps: Annotated[Int, Why(" (a phase curve's arrays are allocated for them)")] = Field(
        200000, ge=1, le=MAX_BASELINE_STEPS, description="step budget of one phase curve")
    two_contact_rule: Literal[TWO_CONTACT_RULES] = Field("fastest", description="the (u, f_t) choice with two "
                                                                                "contacts")
    flight_seed_s: Num | None = Field(None, ge=0.0, description="[m] where the single-contact search starts")
    flight_speed_range: NonNegInterval = Field((0.0, 4.0), description="[m/s] speeds searched at the seed")


class _Motion(Doc):
    label = "[motion]"
    kinds: ClassVar[tuple[str, ...]] = MOTION_KINDS


class Oscillation(_Motion):
    """s(t) = center_s + amplitude sin(2 pi t / period), t in [0, cycles * period]."""

    kind: Literal["oscillation"]
    center_s: Num = Field(description="[m] centre of the oscillation along the path")
    amplitude: Num = Field(gt=0.0, description="[m] amplitude along the path, > 0")
    period: Num = Field(gt=0.0, description="[s] period, > 0")
    cycles: Num = Field(gt=0.0, description="number of periods (may be fractional), > 0")


class MotionTable(_Motion):
    """s(t) through the samples (t, s): a C2 cubic spline."""

    kind: Literal["table"]
    t: NumList(2, increasing=True) = Field(description="[s] sample times, strictly increasing")
    s: NumList(2) = Field(description="[m] path parameter at those times")

    @model_validator(mode="after")
    def _lengths(self):
        if len(self.s) != len(self.t):
            raise rule(f"must have as many entries as motion.t ({len(self.t)}), got {len(self.s)}", "s", "motion")
        return self


Motion = Annotated[Oscillation | MotionTable, Field(discriminator="kind",
                                                          description="a prescribed CoM motion s(t)")]


class _Moment(Doc):
    label = "[moment]"
    kinds: ClassVar[tuple[str, ...]] = MOMENT_KINDS


class MomentTable(_Moment):
    """m_y through (at, value) over time or path parameter: a C2 cubic spline, not extrapolated."""

    kind: Literal["table"]
    over: Literal["t", "s"] = Field(description="the knots are times [s] or path parameters [m]")
    at: NumList(2, increasing=True) = Field(description="[s] or [m] knots, strictly increasing")
    value: NumOrList = Field(description="[N*m] m_y at the knots")

    @model_validator(mode="after")
    def _rules(self):
        if not isinstance(self.value, list):
            raise rule(f'must be a list of numbers for kind = "table", got {show(self.value)}', "value", "moment")
        if len(self.value) != len(self.at):
            raise rule(f"must have as many entries as moment.at ({len(self.at)}), got {len(self.value)}", "value",
                       "moment")
        return self


class MomentConstant(_Moment):
    """A constant m_y."""

    kind: Literal["constant"]
    over: Literal["t", "s"] = Field("s", description="t or s (a constant does not depend on it)")
    value: NumOrList = Field(description="[N*m] m_y")

    @model_validator(mode="after")
    def _number(self):
        if isinstance(self.value, list):
            raise rule(f'must be a number for kind = "constant", got {show(self.value)}', "value", "moment")
        return self


Moment = Annotated[MomentTable | MomentConstant, Field(discriminator="kind",
                                                             description="the moment m_y about the CoM")]


class Document(Doc):
    """A problem file (PROBLEM_FORMAT.md): a multi-contact maneuver of a point mass, SI units."""

    label = "the top level"
    model_config = ConfigDict(title="mcsynth problem", json_schema_extra={
        "$schema": "https://json-schema.org/draft/2020-12/schema"})
    name: Name | None = Field(None, description="names the result folders (default: the file's stem)")
    description: Str = Field("", description="one line shown by mcsynth list")
    body: Body = Field(description="the actor as a point mass")
    path: PathTable
    contacts: Annotated[dict[str, Contact], Field(min_length=1)] = Field(description="name -> contact, at least one")
    phases: Annotated[list[Phase], Field(min_length=1)] = Field(description="the contact plan, in time order")
    start: Start | None = Field(None, description="where the motion starts")
    end: End | None = Field(None, description="where the motion ends")
    limits: Limits | None = Field(None, description="the actor's strength")
    search: Search | None = Field(None, description="what the optimizer may choose")
    objective: Objective | None = Field(None, description="what the optimizer minimises")
    solver: Solver | None = Field(None, description="settings of the collocation NLP")
    baseline: Baseline | None = Field(None, description="settings of the recursion planner")
    motion: Motion | None = None
    moment: Moment | None = None


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of problem files: every table, key, type, range and unit
    (in the descriptions), for an editor to complete and check a file with.

    TOML has no null: an optional key is one the file leaves out, so the schema offers no
    ``null`` alternative and no ``null`` default; a kind's tag is an ``enum`` of one value.
    The rules between keys and tables (a phase's contacts must exist, ...) are not in it:
    ``mcsynth show`` checks those.
    """
    return _without_null(Document.model_json_schema())


def _without_null(node: Any) -> Any:
    if isinstance(node, list):
        return [_without_null(v) for v in node]
    if not isinstance(node, dict):
        return node
    out = {k: _without_null(v) for k, v in node.items() if not (k == "default" and v is None)}
    if "const" in out:  # a kind's tag: an enum of one, which older drafts (taplo's) read too
        out["enum"] = [out.pop("const")]
    alternatives = [a for a in out.get("anyOf", []) if a != {"type": "null"}]
    if "anyOf" in out and len(alternatives) == 1:
        del out["anyOf"]
        out = {**alternatives[0], **out}
    elif "anyOf" in out:
        out["anyOf"] = alternatives
    return out
