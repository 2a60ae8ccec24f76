"""The typed blocks of the motion's own course: its phases, where they meet, the corners crossed.

Each is a frozen record read from and written to its part of solution.json
(SOLUTION_SCHEMA.md) by ``from_dict`` and ``to_dict``, as the blocks of
:mod:`optimizer.solution.blocks` are (keys in the schema's order, an optional field that is
None left out, unknown keys kept in ``extra``):

- :class:`Phase`: a phase as solved, its one or two contacts and its span t0, t1 [s];
- :class:`Transition` (with the recursion's :class:`Polyfit`): where two phases meet, its
  path parameter s [m] and the CoM speed [m/s] there;
- :class:`CornerImpulse`: a polyline corner crossed (docs/physics.md §10.3), the CoM speeds
  [m/s] either side and the impulse M (v+ - v-) [N s] the contacts must give.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optimizer.solution.blocks import _optional_number, _rest
from optimizer.solution.jsonform import as_mapping, as_number, as_str, format_error, require

# ---------------------------------------------------------------------------
# phases


@dataclass(frozen=True)
class Phase:
    """One phase of the motion as solved: its contacts and when it holds.

    name: the problem's phase name.
    contacts: the active contacts' names, one or two; of two, the first is contact 1 of the
        tension f_t = e12 . (f1 - f2) (docs/physics.md §2).
    t0, t1: [s], when the phase begins and ends.
    extra: further keys, kept on a round trip.
    """

    name: str
    contacts: tuple[str, ...]
    t0: float
    t1: float
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("name", "contacts", "t0", "t1")

    def to_dict(self) -> dict[str, Any]:
        d = {"name": self.name, "contacts": list(self.contacts), "t0": self.t0, "t1": self.t1}
        return {**d, **copy.deepcopy(dict(self.extra))}

    @classmethod
    def from_dict(cls, d: Any, where: str = "phases") -> Phase:
        d = as_mapping(d, where)
        name = as_str(require(d, "name", where), f"{where}.name")
        active = require(d, "contacts", where)
        if not isinstance(active, (list, tuple)) or not all(isinstance(c, str) for c in active):
            raise format_error(f"{where}.contacts", f"must be a list of contact names, got {active!r}")
        return cls(name=name, contacts=tuple(active), t0=as_number(require(d, "t0", where), f"{where}.t0"),
                   t1=as_number(require(d, "t1", where), f"{where}.t1"), extra=_rest(d, cls._KEYS))


# ---------------------------------------------------------------------------
# transitions


@dataclass(frozen=True)
class Polyfit:
    """The recursion's second estimate of a crossing, from polynomial fits of the two curves.

    s: [m], path parameter of the crossing of the fits.
    speed: [m/s], CoM speed there.
    poor: the fits miss the exact crossing by more than the recursion trusts.
    """

    s: float
    speed: float
    poor: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"s": self.s, "speed": self.speed, "poor": self.poor}

    @classmethod
    def from_dict(cls, d: Any, where: str) -> Polyfit:
        d = as_mapping(d, where)
        return cls(s=as_number(require(d, "s", where), f"{where}.s"),
                   speed=as_number(require(d, "speed", where), f"{where}.speed"), poor=bool(d.get("poor", False)))


@dataclass(frozen=True)
class Transition:
    """Where one phase hands over to the next.

    from_phase, to_phase: the phases' names ("from", "to" in the file).
    s: [m], path parameter of the switch.
    speed: [m/s], CoM speed |v| at the switch (the end of ``from_phase`` where the
        speed jumps).
    method: how it was found: "exact" (the recursion's crossing of phase curves),
        "fixed" (a grid point of the fixed-geometry programs), "nlp".
    t: [s], time of the switch, where the solver gives it (the NLP).
    speed_after: [m/s], CoM speed at the start of ``to_phase`` (the NLP).
    polyfit: the recursion's polynomial-fit estimate, None where the fits found none; the
        recursion's crossings (method "exact") write it, null included.
    extra: further keys, kept on a round trip.
    """

    from_phase: str
    to_phase: str
    s: float
    speed: float
    method: str
    t: float | None = None
    speed_after: float | None = None
    polyfit: Polyfit | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("from", "to", "s", "t", "speed", "speed_after", "method", "polyfit")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"from": self.from_phase, "to": self.to_phase, "s": self.s}
        if self.t is not None:
            d["t"] = self.t
        d["speed"] = self.speed
        if self.speed_after is not None:
            d["speed_after"] = self.speed_after
        d["method"] = self.method
        if self.polyfit is not None or self.method == "exact":
            d["polyfit"] = None if self.polyfit is None else self.polyfit.to_dict()
        return {**d, **copy.deepcopy(dict(self.extra))}

    @classmethod
    def from_dict(cls, d: Any, where: str = "transitions") -> Transition:
        d = as_mapping(d, where)
        polyfit = d.get("polyfit")
        return cls(
            from_phase=as_str(require(d, "from", where), f"{where}.from"),
            to_phase=as_str(require(d, "to", where), f"{where}.to"),
            s=as_number(require(d, "s", where), f"{where}.s"),
            speed=as_number(require(d, "speed", where), f"{where}.speed"),
            method=as_str(d.get("method", "exact"), f"{where}.method"),
            t=_optional_number(d, "t", where),
            speed_after=_optional_number(d, "speed_after", where),
            polyfit=None if polyfit is None else Polyfit.from_dict(polyfit, f"{where}.polyfit"),
            extra=_rest(d, cls._KEYS),
        )


# ---------------------------------------------------------------------------
# corners crossed


@dataclass(frozen=True)
class CornerImpulse:
    """The crossing of a polyline corner, as every solver reports it (docs/physics.md §10.3).

    s: [m], path parameter of the vertex.
    speed_before, speed_after: [m/s], CoM speed |v| either side of the corner.
    impulse: [N s], (J_x, J_z) = M (v+ - v-), what the contacts must give there.
    t: [s], when the corner is crossed, where the solver gives it.
    vertex: the vertex's index in the path's points, where given.
    rule: the corner rule the speed carried over by (``path.corner_rule``), where given.
    extra: further keys, kept on a round trip.
    """

    s: float
    speed_before: float
    speed_after: float
    impulse: tuple[float, float]
    t: float | None = None
    vertex: int | None = None
    rule: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("s", "t", "vertex", "rule", "speed_before", "speed_after", "impulse")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"s": self.s}
        if self.t is not None:
            d["t"] = self.t
        if self.vertex is not None:
            d["vertex"] = self.vertex
        if self.rule is not None:
            d["rule"] = self.rule
        d.update({"speed_before": self.speed_before, "speed_after": self.speed_after, "impulse": list(self.impulse)})
        return {**d, **copy.deepcopy(dict(self.extra))}

    @classmethod
    def from_dict(cls, d: Any, where: str = "corner_impulses") -> CornerImpulse:
        d = as_mapping(d, where)
        impulse = require(d, "impulse", where)
        if isinstance(impulse, (str, bytes, Mapping)) or not hasattr(impulse, "__len__") or len(impulse) != 2:
            raise format_error(f"{where}.impulse", f"must be a pair [J_x, J_z], got {impulse!r}")
        vertex = d.get("vertex")
        if vertex is not None and (isinstance(vertex, bool) or not isinstance(vertex, (int, np.integer))):
            raise format_error(f"{where}.vertex", f"must be an integer, got {vertex!r}")
        return cls(
            s=as_number(require(d, "s", where), f"{where}.s"),
            speed_before=as_number(require(d, "speed_before", where), f"{where}.speed_before"),
            speed_after=as_number(require(d, "speed_after", where), f"{where}.speed_after"),
            impulse=(as_number(impulse[0], f"{where}.impulse[0]"), as_number(impulse[1], f"{where}.impulse[1]")),
            t=_optional_number(d, "t", where),
            vertex=None if vertex is None else int(vertex),
            rule=as_str(d.get("rule"), f"{where}.rule", optional=True),
            extra=_rest(d, cls._KEYS),
        )
