"""The builder: a validated document (``problems.document``) -> the frozen :class:`Problem`.

The document's models have checked every value and the rules inside each table; what is
checked here relates tables to each other and to the path's geometry, in this order:

- a prescribed ``[motion]`` stays on the path (its dense samples, as the spline may
  overshoot its knots) and excludes ``[start]``/``[end]``, free switch points, apex states
  and ``s_end``; phases then end at increasing ``t_end`` inside the motion;
- places given by ``x`` need a path with monotone x; every place lies on the path
  (round-off of 1e-9 m accepted), and ``end.s > start.s``;
- a searched contact exists, and its box contains it or its segment passes through it
  (within 1 mm);
- a phase names known contacts, each once, two at different points; phases end at increasing
  ``s_end`` strictly inside the motion's range (a seed only, where switch points are free);
  a duration floor fits the phase under ``[motion]``; an apex is placed by exactly one of
  s, x, over_contact (in a one-contact phase) and highest, inside its phase;
- the fit reference is a CSV with columns s and speed, at least two finite rows;
- a moment table covers what the problem asks of it (never extrapolated);
- the NLP's node budget (:data:`~problems.document.MAX_NODES` over all phases).

Each failure is a one-line :class:`~models.errors.ProblemError` naming the field.
"""

from __future__ import annotations

import copy
import csv
import math
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import ValidationError

from models.contacts import SURFACE, Contact, unit_normal
from models.errors import McsynthError, ProblemError
from models.paths import Path
from problems import document as d
from problems.document import MAX_NODES
from problems.document import g6 as _g
from problems.document import show as _show
from problems.messages import first_error, set_dotted
from problems.model import (
    Apex,
    BaselineOptions,
    Body,
    Boundary,
    ContactSearch,
    Limits,
    Moment,
    Motion,
    Objective,
    Phase,
    Problem,
    Search,
    SolverOptions,
)

__all__ = ["check_node_budget", "problem_from_dict"]

# Where a file puts a place on the path by x, the contact position of a sliding
# contact, etc., we accept round-off of this size [m].
_PLACE_TOL = 1e-9
_ALONG_TOL = 1e-3


def check_node_budget(nodes_per_phase: int, n_phases: int, where: str) -> None:
    """The NLP's size rule (:data:`MAX_NODES` over all phases); ``where`` names the setting."""
    if nodes_per_phase * n_phases > MAX_NODES:
        raise ProblemError(where, f"must be <= {MAX_NODES // n_phases} for {n_phases} phases (at most {MAX_NODES} "
                                  f"collocation nodes in all, some 8 GB), got {nodes_per_phase}")


# --------------------------------------------------------------------------- places on the path


def _px(path: Path, s: float) -> float:
    p = path.evaluate(float(s))[0]
    return float(np.asarray(p, dtype=float).reshape(-1)[0])


def _x_range(path: Path) -> tuple[float, float]:
    a, b = _px(path, 0.0), _px(path, float(path.s_max))
    return min(a, b), max(a, b)


def _s_from_place(path: Path, place: d.Place | d.Apex | None, where: str) -> float | None:
    """[m] s of a place given by ``s`` or ``x`` (x only on monotone-x paths)."""
    if place is None:
        return None
    if place.given("s") and place.given("x"):
        raise ProblemError(where, "gives both s and x; keep one")
    s_max = float(path.s_max)
    if place.given("s"):
        s = place.s
        if not -_PLACE_TOL <= s <= s_max + _PLACE_TOL:
            raise ProblemError(f"{where}.s", f"must lie on the path (0 <= s <= {_g(s_max)}), got {_show(s)}")
        return min(max(s, 0.0), s_max)
    if place.given("x"):
        x = place.x
        if not path.x_is_monotone:
            raise ProblemError(
                f"{where}.x",
                f"needs a path with monotone x; this {path.kind} path reverses in x, so give s instead",
            )
        x0, x1 = _x_range(path)
        if not x0 - _PLACE_TOL <= x <= x1 + _PLACE_TOL:
            raise ProblemError(f"{where}.x", f"must lie on the path ({_g(x0)} <= x <= {_g(x1)}), got {_show(x)}")
        try:
            return float(path.s_from_x(min(max(x, x0), x1)))
        except McsynthError as exc:
            raise ProblemError(f"{where}.x", f"cannot be placed on the path: {exc}") from exc
    return None


# --------------------------------------------------------------------------- the tables


def _contact(name: str, c: d.Contact) -> Contact:
    """The contact of a validated ``[contacts.<name>]`` table."""
    normal = unit_normal(vector=list(c.normal)) if c.given("normal") else unit_normal(angle_deg=c.normal_angle_deg)
    f_min = c.f_min if c.kind == SURFACE and c.given("f_min") else 0.0
    return Contact(
        name=name,
        position=np.array(c.position, dtype=float),
        normal=normal,
        mu=c.mu,
        kind=c.kind,
        f_min=float(f_min),
        f_max=c.f_max,
        max_reach=c.max_reach,
        normal_force=c.normal_force,
        tangential_force=c.tangential_force,
    )


def _motion(m: d.Oscillation | d.MotionTable, path: Path) -> Motion:
    if m.kind == "oscillation":
        motion = Motion("oscillation", center_s=m.center_s, amplitude=m.amplitude, period=m.period, cycles=m.cycles)
    else:
        motion = Motion("table", t=tuple(m.t), s=tuple(m.s))
    # The spline may overshoot its knots, so the dense samples are what must stay on the path.
    s = motion.sample_s()
    s_max = float(path.s_max)
    if s.min() < -_PLACE_TOL or s.max() > s_max + _PLACE_TOL:
        raise ProblemError(
            "motion", f"reaches s = {_g(s.min())} to {_g(s.max())}, outside the path (0 <= s <= {_g(s_max)})"
        )
    return motion


def _moment(m: d.MomentTable | d.MomentConstant, motion: Motion | None, s_lo: float, s_hi: float) -> Moment:
    if m.kind == "constant":
        return Moment("constant", m.over, None, m.value)
    at, value = tuple(m.at), tuple(m.value)
    # The table is never extrapolated, so it must cover what the problem will ask.
    if m.over == "t" and motion is not None:
        need, unit = (motion.t_start, motion.t_stop), "the motion's time"
    elif m.over == "s":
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
    return Moment("table", m.over, at, value)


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


def _objective(o: d.Objective, source: pathlib.Path | None) -> Objective:
    weights = o.term_weights
    reference = _read_reference(o.reference, source) if weights.get("fit", 0.0) > 0 else None
    return Objective(o.kind, weights, reference, o.tension_rate_weight)


def _known(contacts: Mapping[str, Contact]) -> str:
    return ", ".join(contacts)


def _search(t: d.Search, contacts: Mapping[str, Contact], motion: Motion | None) -> Search:
    if motion is not None:
        for key in ("apex_speed", "contacts"):
            if t.given(key):
                raise ProblemError(
                    f"search.{key}", "is not allowed with [motion] (a prescribed motion frees only tensions)"
                )
        if t.switch_points:
            raise ProblemError("search.switch_points", "must be false with [motion] (phases end at t_end)")
    free: dict[str, ContactSearch] = {}
    for name, cs in t.contacts.items():
        where = f"search.contacts.{name}"
        if name not in contacts:
            raise ProblemError("search.contacts", f"names unknown contact {name} (known: {_known(contacts)})")
        pos = contacts[name].position
        at = f"[{_g(pos[0])}, {_g(pos[1])}]"
        if cs.given("position_box"):
            (x0, z0), (x1, z1) = cs.position_box
            inside_x = x0 - _PLACE_TOL <= pos[0] <= x1 + _PLACE_TOL
            inside_z = z0 - _PLACE_TOL <= pos[1] <= z1 + _PLACE_TOL
            if not (inside_x and inside_z):
                raise ProblemError(f"{where}.position_box", f"must contain the contact's position {at}")
        else:
            a, b = np.array(cs.along[0]), np.array(cs.along[1])
            w = np.clip(np.dot(pos - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            gap = float(np.linalg.norm(a + w * (b - a) - pos))
            if gap > _ALONG_TOL:
                raise ProblemError(
                    f"{where}.along",
                    f"must pass through the contact's position {at} (it misses by {_g(gap)} m)",
                )
        free[name] = ContactSearch(cs.position_box, cs.along)
    return Search(t.switch_points, t.apex_speed, free)


# --------------------------------------------------------------------------- the phases


def _phase_t_end(where: str, ph: d.Phase, last: bool, motion: Motion, prev: float | None) -> float | None:
    """The end time of a phase under a prescribed motion (PROBLEM_FORMAT.md, [motion])."""
    if ph.given("s_end"):
        raise ProblemError(f"{where}.s_end", "is not allowed with [motion] (phases end at t_end)")
    if ph.given("apex"):
        raise ProblemError(f"{where}.apex", "is not allowed with [motion] (the motion fixes every speed)")
    t_end = ph.t_end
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
    where: str, ph: d.Phase, last: bool, free_switch: bool, s_range: tuple[float, float], prev: float | None
) -> float | None:
    """The end place of a phase of a free motion; a seed where switch points are free."""
    if ph.given("t_end"):
        raise ProblemError(f"{where}.t_end", "needs a [motion] (without one, phases end at s_end)")
    s_end = ph.s_end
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


def _check_min_duration(where: str, floor: float, motion: Motion | None,
                        span: tuple[float | None, float | None] | None) -> None:
    """A phase's duration floor must be one a plan can meet: under a prescribed motion, no
    longer than the phase, whose times the motion fixes (the document has checked it is below
    :data:`~problems.document.MAX_PHASE_DURATION_S`)."""
    if motion is not None and span is not None:
        lo = motion.t_start if span[0] is None else span[0]
        hi = motion.t_stop if span[1] is None else span[1]
        if floor > hi - lo:
            raise ProblemError(f"{where}.min_duration",
                               f"must be <= the phase's duration under [motion], {_g(hi - lo)} s, got {_show(floor)}")


def _phases(
    tables: list[d.Phase],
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
        name = ph.name if ph.name is not None else f"phase{i}"
        if name in seen:
            raise ProblemError(f"{where}.name", f"{_show(name)} is already used by phases[{seen[name]}]")
        seen[name] = i
        cs = tuple(ph.contacts)
        for c in cs:
            if c not in contacts:
                raise ProblemError(f"{where}.contacts", f"names unknown contact {c} (known: {_known(contacts)})")
        if len(cs) == 2 and cs[0] == cs[1]:
            raise ProblemError(f"{where}.contacts", f"names {cs[0]} twice")
        if len(cs) == 2 and np.allclose(contacts[cs[0]].position, contacts[cs[1]].position, atol=1e-9):
            raise ProblemError(f"{where}.contacts", f"{cs[0]} and {cs[1]} are at the same point")
        last = i == len(tables) - 1
        s_end = t_end = None
        if motion is not None:
            t_end = _phase_t_end(where, ph, last, motion, prev)
            prev = t_end if t_end is not None else prev
        else:
            s_end = _phase_s_end(where, ph, last, free_switch, s_range, prev)
            prev = s_end if s_end is not None else prev
        floor = ph.min_duration
        if floor is not None:
            _check_min_duration(where, floor, motion, None if motion is None else (start, t_end))
        start = t_end
        phases.append(Phase(name, cs, s_end, t_end, None, floor))
    return phases


def _apexes(
    tables: list[d.Phase], phases: list[Phase], path: Path, free_switch: bool, s_range: tuple[float, float]
) -> list[Phase]:
    """The phases with their apex states (read once every phase end is known)."""
    out = list(phases)
    for i, ph in enumerate(tables):
        if ph.apex is None:
            continue
        where = f"phases[{i}].apex"
        a = ph.apex
        if len(a.places) != 1:
            got = " and ".join(a.places) if a.places else "none"
            raise ProblemError(where, f"needs exactly one of s, x, over_contact = true, highest = true; got {got}")
        place = a.places[0]
        if place == "over_contact" and len(phases[i].contacts) != 1:
            raise ProblemError(
                f"{where}.over_contact",
                f"needs a one-contact phase, this one has {' and '.join(phases[i].contacts)}",
            )
        value = None
        if place in ("s", "x"):
            value = getattr(a, place)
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
        out[i] = Phase(p.name, p.contacts, p.s_end, p.t_end, Apex(place, value, a.speed), p.min_duration)
    return out


# --------------------------------------------------------------------------- the problem


def _validate(raw: Mapping[str, Any], source: pathlib.Path | None) -> tuple[d.Document, str]:
    """The validated document and the problem's name, or the first rule the file breaks."""
    try:
        doc = d.Document.model_validate(raw)
    except ValidationError as exc:
        err = first_error(exc, raw)
        if "name" not in raw and source is not None and err.cross_field:
            _stem_name(source)  # the name comes first of the rules between tables
        raise err from None
    return doc, doc.name if doc.given("name") else _stem_name(source)


def _stem_name(source: pathlib.Path | None) -> str:
    if source is None:
        raise ProblemError("name", "is required")
    stem = pathlib.Path(source).stem
    try:
        return d.check_name(stem)
    except ValueError as exc:  # the pydantic error of the rule: the same message, named by the stem
        raise ProblemError("name (the file's stem, there being no name key)", exc.message()) from None


def problem_from_dict(raw: Mapping[str, Any], source: pathlib.Path | None = None) -> Problem:
    """Validate a parsed problem (a TOML document as a dict) and build the Problem.

    Parameters
    ----------
    raw: the document, as ``tomllib`` returns it.
    source: the file it came from; relative paths (the fit reference) are
        resolved against its folder (else the working directory), and the name
        defaults to its stem.

    Raises
    ------
    ProblemError: the first rule broken (``problems.messages`` says which comes first).
    """
    whole = str(source) if source is not None else "problem"
    if not isinstance(raw, Mapping):
        raise ProblemError(whole, f"must be a table, got {_show(raw)}")
    if not raw:
        raise ProblemError(whole, "is empty")
    doc, name = _validate(raw, source)

    path = doc.path.path
    s_max = float(path.s_max)
    contacts = {cname: _contact(cname, c) for cname, c in doc.contacts.items()}

    motion = _motion(doc.motion, path) if doc.motion is not None else None
    if motion is not None:
        for key in ("start", "end"):
            if doc.given(key):
                raise ProblemError(key, "is not allowed with [motion] (the motion fixes the start and the end)")
    start_t, end_t = doc.start or d.Start(), doc.end or d.End()
    start = Boundary(_s_from_place(path, start_t, "start"), start_t.speed)
    end = Boundary(_s_from_place(path, end_t, "end"), end_t.speed)
    s_range = (0.0 if start.s is None else start.s, s_max if end.s is None else end.s)
    if not s_range[1] > s_range[0]:
        raise ProblemError("end.s", f"must be > start.s = {_g(s_range[0])}, got {_g(s_range[1])}")

    search = _search(doc.search or d.Search(), contacts, motion)
    phases = _phases(doc.phases, contacts, motion, search.switch_points, s_range)
    phases = _apexes(doc.phases, phases, path, search.switch_points, s_range)

    objective = _objective(doc.objective or d.Objective(), source)
    baseline_t = doc.baseline or d.Baseline()
    seed = baseline_t.flight_seed_s
    if seed is not None and not seed <= s_max + _PLACE_TOL:
        raise ProblemError(
            "baseline.flight_seed_s", f"must lie on the path (0 <= s <= {_g(s_max)}), got {_show(seed)}"
        )
    moment = _moment(doc.moment, motion, *s_range) if doc.moment is not None else None

    solver_t = doc.solver or d.Solver()
    check_node_budget(solver_t.nodes_per_phase, len(phases), "solver.nodes_per_phase")
    problem = Problem(
        name=name,
        description=doc.description,
        source=None if source is None else pathlib.Path(source),
        body=Body(doc.body.mass, doc.body.gravity),
        path=path,
        contacts=contacts,
        phases=tuple(phases),
        start=start,
        end=end,
        limits=Limits(doc.limits.tension if doc.limits is not None else None),
        search=search,
        objective=objective,
        solver=SolverOptions(solver_t.transcription, solver_t.nodes_per_phase, solver_t.tolerance,
                             solver_t.max_iterations, solver_t.max_wall_time),
        baseline=BaselineOptions(baseline_t.epsilon, baseline_t.max_steps, baseline_t.two_contact_rule,
                                 baseline_t.flight_seed_s, baseline_t.flight_speed_range),
        motion=motion,
        moment=moment,
        raw=copy.deepcopy(dict(raw)),
        _rebuild=_with_overrides,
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


def _with_overrides(raw: dict, overrides: Mapping[str, Any], source: pathlib.Path | None) -> Problem:
    """The problem of ``raw`` with dotted fields replaced (:meth:`Problem.with_overrides`)."""
    for name, value in overrides.items():
        set_dotted(raw, name, value)
    return problem_from_dict(raw, source)
