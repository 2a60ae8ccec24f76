"""The frozen data model the planners read: a validated problem and its parts.

A :class:`Problem` is built from a validated document by ``problems.build`` (never by hand:
the builder enforces the rules between tables); every length is in m, time in s, speed
(a CoM speed |v|) in m/s, force in N, moment in N*m (docs/physics.md §2). The prescribed motion
and the moment table are C2 cubic splines (not-a-knot) through the file's samples.
"""

from __future__ import annotations

import copy
import math
import pathlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.contacts import Contact
from models.errors import ProblemError
from models.moment import table_spline
from models.paths import Path
from problems.document import g6 as _g

__all__ = ["Apex", "BaselineOptions", "Body", "Boundary", "ContactSearch", "Limits", "Moment", "Motion",
           "Objective", "Phase", "Problem", "Search", "SolverOptions"]


@dataclass(frozen=True)
class Body:
    """The actor as a point mass.

    Parameters
    ----------
    mass: [kg], > 0.
    gravity: [m/s^2], > 0; gravity acts along -z (docs/physics.md §2).
    """

    mass: float
    gravity: float = 9.81


@dataclass(frozen=True)
class Apex:
    """A place on the path where a phase's speed is given (docs/physics.md §3).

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
        is contact 1 of the tension f_t = e12 . (f1 - f2), docs/physics.md §2).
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
    """What the optimizer may choose (docs/physics.md §9); absent means fixed.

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
    """What the optimizer minimises (docs/physics.md §9).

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
    """Settings of the collocation NLP (docs/physics.md §9).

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
    """Settings of the phase-curve recursion planner (docs/physics.md §5).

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
    """The moment m_y about the CoM (docs/physics.md §2, sign of T2.10; App. A-C).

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
            object.__setattr__(self, "_spline", table_spline(tuple(self.at), tuple(self.value)))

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
    fixed by the moment balance (docs/physics.md §4), with two the internal tension
    f_t is free within ``limits.tension`` (docs/physics.md §6 and §8). Speeds are CoM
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
    #: How the problem was built: ``(document, source) -> Problem`` (``problems.build``), so that
    #: :meth:`with_overrides` validates its copy the same way.
    _rebuild: Callable[[dict, dict, pathlib.Path | None], Problem] = field(repr=False, default=None)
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
        """[m] the path parameter of phase ``i``'s apex (docs/physics.md §3).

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
        return self._rebuild(copy.deepcopy(self.raw), overrides, self.source)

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
    from scipy.optimize import brentq, minimize_scalar  # imported where used: it costs start-up time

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


