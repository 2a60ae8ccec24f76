"""The recursion's rules: what the phase-curve integrator asks at each state (docs/physics.md §4-§5).

- the moment about the CoM along the path, m_y(s) [N m] (the problem's ``[moment]``;
  :func:`_moment_function`, many s at once by :func:`_moment_values`);
- on one contact, the path acceleration u = s_ddot [m/s^2 of s] in closed form from the
  contact's balance (docs/physics.md §4, :func:`single_contact_rule`), tabulated along the path
  as u = n0(s) + n1(s) s_dot^2 over d(s) for the compiled stepper (:func:`single_contact_table`);
- on two contacts, a feasible (u, f_t) pair chosen by the two-contact rule (``fastest`` or
  ``least_effort``, :func:`two_contact_rule`) from the exact feasible u interval with the
  tension f_t [N] eliminated (:func:`optimizer.fixed_geometry.tension.u_interval`), the
  rows tabulated once along the path (:class:`RowTable`); the tension in its interval at a
  chosen u (:func:`pick_tension`);
- the speed a phase may reach and still leave its force sets before the horizon
  (:func:`speed_cap`, from the reachable sets of :mod:`optimizer.fixed_geometry.band`).

The planners that integrate with them are :mod:`optimizer.recursion.plan`.
"""

from __future__ import annotations

import dataclasses
import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from models.contacts import Contact
from models.errors import AccelerationUnavailable, SolverError
from models.force_rows import TERMS, phase_rows
from models.moment import moment_about_com, needs_time
from models.single_contact import ATTACK_TOL, acceleration_terms, attack_denominator, path_acceleration
from optimizer.fixed_geometry.band import sets_from_rows
from optimizer.fixed_geometry.tension import tension_interval, u_interval
from problems import Problem


def _moment_function(problem: Problem) -> Callable[[float], float]:
    """m_y [N m] as a function of s (:func:`models.moment.moment_about_com`), with its
    ``vectorized`` form; a moment given over time needs absolute time, which the
    apex-anchored curves of the baseline do not have until the plan is assembled."""
    m = problem.moment
    if needs_time(m):
        raise SolverError(
            "the recursion baseline takes moments as a constant or a table over s; "
            "moment.over = \"t\" needs the NLP (--solver nlp)"
        )
    if m is None or m.kind == "constant":
        value = float(moment_about_com(m, 0.0))

        def constant(s: float) -> float:  # the integrator's inner loop: no lookup per step
            return value

        constant.vectorized = lambda s: moment_about_com(m, s)
        return constant

    def table(s: float) -> float:
        return float(moment_about_com(m, s))

    # one spline call for many knots (the tabulated stepper, the samples): see _moment_values
    table.vectorized = lambda s: moment_about_com(m, np.asarray(s, float))
    return table


def _moment_values(moment: Callable[[float], float], s: np.ndarray) -> np.ndarray:
    """m_y [N m] at many s at once: one call where the moment function offers it, else one per point."""
    vectorized = getattr(moment, "vectorized", None)
    if vectorized is not None:
        return np.asarray(vectorized(np.asarray(s, float)), float).reshape(np.shape(s))
    return np.array([moment(x) for x in np.asarray(s, float)], float).reshape(np.shape(s))


def single_contact_rule(problem: Problem, contact: Contact, moment: Callable[[float], float]):
    """u(s, s_dot) of the closed form of docs/physics.md §4 on the problem's path."""
    path, mass, g = problem.path, problem.body.mass, problem.body.gravity

    def accel(s: float, sdot: float) -> float:
        p, dp, ddp = path.evaluate(min(max(s, 0.0), path.s_max))
        return float(path_acceleration(p, dp, ddp, sdot * sdot, contact, mass, g, moment(s), s=s))

    def denominator(s: float) -> float:
        p, dp, _ = path.evaluate(min(max(s, 0.0), path.s_max))
        return float(attack_denominator(p, dp, contact))

    accel.denominator = denominator  # lets the integrator see a step across a singular point
    return accel


@dataclass(frozen=True)
class AccelerationTable:
    """u = (n0 + n1 b)/d of one contact tabulated on knots (for the tabulated stepper)."""

    knots: np.ndarray
    n0: np.ndarray
    n1: np.ndarray
    d: np.ndarray
    d_min: np.ndarray


#: path object -> {(lo, hi, points): the knots of :func:`single_contact_table` and the path on them}.
#: A path does not change once built, and the App. A recursion replans on one path with a new
#: moment each iteration: the knots and the path's values there are found once per path and span.
_KNOTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _knots_on(path, lo: float, hi: float, points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The knots over [lo, hi] of :func:`single_contact_table` (``points`` evenly spaced, and both
    sides of every break) and the path's (p, p', p'') there, read-only, kept per path object."""
    found = _KNOTS.setdefault(path, {})
    key = (float(lo), float(hi), int(points))
    if key not in found:
        breaks = [b for b in path.breakpoints() if lo < b < hi]
        gap = 1e-9
        knots = np.unique(np.concatenate([np.linspace(lo, hi, points), [b - gap for b in breaks], breaks]))
        arrays = (knots, *path.evaluate(knots))
        for arr in arrays:
            arr.setflags(write=False)
        found[key] = arrays
    return found[key]


def single_contact_table(problem: Problem, contact: Contact, moment: Callable[[float], float],
                         lo: float, hi: float, points: int = 4001) -> AccelerationTable:
    """Tabulate the closed form of docs/physics.md §4 over [lo, hi] for :func:`integrate_table`.

    Knots sit on both sides of every break of the path (polyline vertices, blend ends), so
    that linear interpolation never mixes two pieces; between breaks n0, n1 and d are linear
    on polylines (exact) and smooth elsewhere (second-order error, about 1e-8 relative here).
    """
    path, mass, g = problem.path, problem.body.mass, problem.body.gravity
    knots, p, dp, ddp = _knots_on(path, lo, hi, points)
    mom = _moment_values(moment, knots)
    n0, n1, d = (np.asarray(v, float) * np.ones(len(knots)) for v in
                 acceleration_terms(p, dp, ddp, contact, mass, g, mom))
    scale = np.linalg.norm(contact.position - p, axis=1) * np.linalg.norm(dp, axis=1)
    return AccelerationTable(knots, n0, n1, d, ATTACK_TOL * scale)


def pick_tension(rows, u, b, moment, bounds, rule: str) -> np.ndarray:
    """The tension [N] at each point for a chosen motion (u, b): the middle of its feasible
    interval (``fastest``), or the value in it that minimises the summed squared forces
    (``least_effort``; they are quadratic in f_t). Where the interval has closed (round-off at
    the fastest u) its middle is taken all the same; the physics check judges the result."""
    u, b, moment = (np.broadcast_to(np.asarray(v, float), (rows.c0.shape[0],)) for v in (u, b, moment))
    lo, hi, _, _ = tension_interval(rows, u, b, moment, bounds)
    finite = np.isfinite(lo) & np.isfinite(hi)
    middle = np.where(finite, 0.5 * (lo + hi), np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0)))
    if rule == "fastest":
        return middle
    f = rows.force
    quad = sum(np.sum(f[c.name]["ct"] ** 2, axis=1) for c in rows.contacts)
    lin = sum(np.sum((f[c.name]["c0"] + f[c.name]["cu"] * u[:, None] + f[c.name]["cb"] * b[:, None]
                      + f[c.name]["cm"] * moment[:, None]) * f[c.name]["ct"], axis=1) for c in rows.contacts)
    best = np.where(quad > 0, -lin / np.where(quad > 0, quad, 1.0), middle)
    return np.where(lo <= hi, np.clip(best, np.minimum(lo, hi), np.maximum(lo, hi)), middle)


@dataclass(frozen=True)
class RowTable:
    """A two-contact phase's force rows tabulated on knots, read by linear interpolation.

    Knots sit on both sides of every break of the path. The integrator's steps read it (a
    table look-up instead of building the rows at every step); the samples of the plan get
    their tensions from the exact rows again (:func:`pick_tension`), and the physics check
    judges the forces from those. Every array of the rows is packed into one (K, W) table, so
    a look-up is one interpolation of one row of it.
    """

    knots: np.ndarray
    rows: object  # ForceRows on the knots
    packed: np.ndarray  # (K, W): the rows' arrays side by side, in the order of ``fields``
    fields: tuple  # ((owner, key, start, stop, shape), ...): where each array sits in a packed row

    @classmethod
    def build(cls, problem: Problem, contacts, lo: float, hi: float, points: int = 16001) -> RowTable:
        path = problem.path
        breaks = [x for x in path.breakpoints() if lo < x < hi]
        knots = np.unique(np.concatenate([np.linspace(lo, hi, points), [x - 1e-9 for x in breaks], breaks]))
        p, dp, ddp = path.evaluate(knots)
        rows = phase_rows(p, dp, ddp, contacts, problem.body.mass, problem.body.gravity, s=knots)
        arrays = [(None, term, getattr(rows, term)) for term in TERMS]
        arrays += [(name, term, arr) for name, terms in rows.force.items() for term, arr in terms.items()]
        fields, start = [], 0
        for owner, key, arr in arrays:
            width = int(np.prod(arr.shape[1:]))
            fields.append((owner, key, start, start + width, (1, *arr.shape[1:])))
            start += width
        packed = np.concatenate([arr.reshape(len(knots), -1) for _, _, arr in arrays], axis=1)
        return cls(knots, rows, packed, tuple(fields))

    def at(self, s: float):
        """ForceRows of one point (shape (1, R)) interpolated at s (the reach margin is the
        knot's below s)."""
        k = int(np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.knots) - 2))
        w = (s - self.knots[k]) / (self.knots[k + 1] - self.knots[k])
        lo, hi = self.packed[k], self.packed[k + 1]
        row = lo + w * (hi - lo)
        terms: dict = {}
        force: dict = {}
        for owner, key, start, stop, shape in self.fields:
            value = row[start:stop].reshape(shape)
            (terms if owner is None else force.setdefault(owner, {}))[key] = value
        return dataclasses.replace(self.rows, **terms, force=force, reach_margin=self.rows.reach_margin[k][None])


def two_contact_rule(
    problem: Problem, contacts: tuple[Contact, Contact], moment: Callable[[float], float],
    forward: bool, rule: str, cap: SpeedCap | None = None, epsilon: float = 0.0,
    table: RowTable | None = None,
):
    """The path acceleration u(s, s_dot) a two-contact phase takes by its rule.

    ``fastest``: u_fast, the feasible u farthest in the direction of travel; ``least_effort``:
    halfway from u_slow, the feasible u nearest zero, to u_fast. With a ``cap``
    (:func:`speed_cap`), u is also limited so that the state after the next step of
    ``epsilon`` [s] stays below it. With a ``table`` the rows are read from it. The tension
    that goes with u is chosen on the samples of the plan, from the exact rows
    (:func:`pick_tension`); the returned function carries the rule as ``.rule``.
    """
    path, mass, g = problem.path, problem.body.mass, problem.body.gravity
    bounds = problem.limits.tension

    def rows_at(s: float):
        if table is not None:
            return table.at(s)
        p, dp, ddp = path.evaluate(min(max(s, 0.0), path.s_max))
        return phase_rows(p[None], dp[None], ddp[None], contacts, mass, g, s=np.array([s]))

    def accel(s: float, sdot: float) -> float:
        rows = rows_at(s)
        b, m = sdot * sdot, moment(s)
        u_lo, u_hi, bind_lo, bind_hi = u_interval(rows, b, m, bounds)
        names = " and ".join(c.name for c in contacts)
        if u_lo > u_hi:
            raise AccelerationUnavailable(
                f"no (acceleration, tension) pair keeps {names} inside their force sets at s = {s:.4f} "
                f"({bind_lo} against {bind_hi})"
            )
        u_fast = u_hi if forward else u_lo
        if not math.isfinite(u_fast):
            raise AccelerationUnavailable(
                f"the fastest acceleration at s = {s:.4f} is unbounded (set [limits] tension)"
            )
        u_slow = min(max(0.0, u_lo), u_hi)
        u = u_fast if rule == "fastest" else 0.5 * (u_slow + u_fast)
        if cap is not None and epsilon != 0.0:
            # (s_dot + u eps)^2 <= cap(s + s_dot eps): the speed after one step stays controllable
            limit = math.sqrt(max(cap(s + sdot * epsilon), 0.0))
            u_cap = (limit - sdot) / epsilon
            u = min(u, u_cap) if forward else max(u, u_cap)
        # stay a little inside the binding rows: rounding, and the table's interpolation
        # (the samples' forces come from the exact rows), must not put a force outside its set
        u -= math.copysign(1e-5 * max(1.0, abs(u_hi - u_lo)), 1.0 if forward else -1.0)
        return min(max(u, u_lo), u_hi)

    accel.rule = rule
    return accel


@dataclass(frozen=True)
class SpeedCap:
    """Largest b = s_dot^2 on a grid from which a two-contact phase can go on to its horizon."""

    s: np.ndarray
    b_max: np.ndarray

    def __call__(self, s: float) -> float:
        # the smaller of the two grid values around s: conservative between stages
        i = int(np.clip(np.searchsorted(self.s, s) - 1, 0, len(self.s) - 2))
        return float(min(self.b_max[i], self.b_max[i + 1]))


def speed_cap(
    problem: Problem, contacts: tuple[Contact, Contact], moment: Callable[[float], float],
    anchor: float, horizon: float, points: int = 1201, b_ceiling: float = 100.0, safety: float = 0.95,
) -> SpeedCap:
    """The controllable (or, integrating backward, reachable) speed bound of a two-contact phase.

    On a grid between the anchor and the horizon, the largest b = s_dot^2 at each point from
    which some sequence of feasible (u, f_t) carries the state to the horizon (any speed there),
    moving along b_{i+1} = b_i + 2 u_i ds: the controllable sets of the fixed-geometry band
    (:func:`optimizer.fixed_geometry.band.sets_from_rows`, docs/physics.md §8) for a forward phase, the reachable
    sets from the horizon for a phase integrated backward. A phase that stays below this
    bound can always go on; one that rises above it must leave its force sets before the
    horizon (the fastest greedy choice does exactly that on a tight bend). The bound is scaled
    by ``safety`` < 1: the stages hold u over a grid step, the integrator does not.
    """
    path, mass, g = problem.path, problem.body.mass, problem.body.gravity
    forward = horizon > anchor
    grid = np.linspace(min(anchor, horizon), max(anchor, horizon), points)
    p, dp, ddp = path.evaluate(grid)
    rows = phase_rows(p, dp, ddp, contacts, mass, g, s=grid)
    _, reach, control = sets_from_rows([rows], [_moment_values(moment, grid)], np.zeros(points),
                                       np.full(points, b_ceiling), mass * g, np.diff(grid), problem.limits.tension)
    bound = (control if forward else reach)[:, 1]
    return SpeedCap(grid, safety * np.where(np.isfinite(bound), bound, -1.0))
