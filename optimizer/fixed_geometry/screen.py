"""Where no motion can hold on a fixed path, found before any program is solved.

Two screens, both necessary conditions (a cell they pass may still fail its program):

* :func:`dead_places`: on one contact the tangential acceleration follows from
  b = s-dot^2, so each force row is c0(s) + cb(s) b >= 0; a place is dead for a phase
  where these half-lines of b >= 0 have no common point (the contact alone would have to
  pull), where the leg lies nearly along the path (|sin(angle of attack)| <
  :data:`ATTACK_MARGIN`, docs/physics.md §4), or where a contact is out of reach. The
  recursion reads it to seed its flight, the search to drop switch places.
  :func:`screen_cells` leaves out a cell with a dead place inside a phase, or a phase
  whose apex lies outside it.
* :class:`FeasibilityMap`: the sets of b a first phase can reach from the start and a
  last phase can bring to the end, whether or not the end's speed is given (the band,
  :func:`optimizer.fixed_geometry.band.sets_from_rows`, over the whole path; a phase's
  apex a point of the map, b there within the ``[search] apex_speed`` range where it is
  free, else the phase's own apex speed, widened by :data:`MAP_SLACK`), and for a
  one-contact middle phase, whose b is an increasing affine map of its entry value, the
  entry interval and the longest duration from every start to every end. A pair of
  switch places is left out where these sets do not meet (or the middle phase cannot
  last its ``min_duration``), up to :data:`MAP_SLACK`.

Units: s in m, b in m^2/s^2 of path parameter, durations in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import SingularConfigurationError
from models.force_rows import phase_rows
from models.single_contact import attack_denominator

#: Relative slack of the feasibility map's comparisons of b: the map is first order on its
#: own grid, the cells second order on theirs; a screen errs on the side of solving.
MAP_SLACK = 0.02


#: [-] least |sin(angle of attack)| of a one-contact phase in a cell: wider than the NLP's
#: 0.02, since next to a place where the leg lies along the path the dynamics are stiff and
#: a cell's coarse grid follows them badly (cells there priced motions no finer grid keeps);
#: the NLP, started from the best cell, polishes into that margin.
ATTACK_MARGIN = 0.05


def dead_places(problem: Any, s: np.ndarray) -> list[np.ndarray]:
    """Per phase, (len(s),) bool: where no state of the phase holds, whatever the speed.

    On one contact u follows from b, so each row is c0 + cb b >= 0 along the path: a place
    is dead where these intervals of b >= 0 do not meet (the contact alone cannot carry
    the CoM there, e.g. it would have to pull), where the leg lies (nearly) along the path
    (|sin(angle of attack)| < :data:`ATTACK_MARGIN`), or where a contact is out of reach.
    """
    p, dp, ddp = (np.asarray(v, float).reshape(-1, 2) for v in problem.path.evaluate(s))
    mass, gravity = problem.body.mass, problem.body.gravity
    out = []
    tol = 1e-9 * mass * gravity
    for i in range(len(problem.phases)):
        contacts = problem.phase_contacts(i)
        reach = np.column_stack([c.reach_margin(p) for c in contacts]).min(axis=1)
        dead = reach < -1e-6
        if len(contacts) == 1:
            # a one-contact phase cannot pass a place where the leg lies along the path (docs/physics.md
            # §4), nor come close to it on a cell's grid (ATTACK_MARGIN)
            sine = np.asarray(attack_denominator(p, dp, contacts[0]), float).reshape(-1)
            dead |= np.abs(sine) < ATTACK_MARGIN
            try:
                rows = phase_rows(p, dp, ddp, contacts, mass, gravity, s)
            except SingularConfigurationError:
                rows = None
            if rows is None:
                ok = np.ones(s.size, dtype=bool)
                for j in range(s.size):
                    try:
                        rj = phase_rows(p[j:j + 1], dp[j:j + 1], ddp[j:j + 1], contacts, mass, gravity, s[j:j + 1])
                    except SingularConfigurationError:
                        ok[j] = False
                        continue
                    ok[j] = _some_b(rj.c0[0], rj.cb[0], tol)
                dead |= ~ok
            else:
                dead |= ~_some_b_each(rows.c0, rows.cb, tol)
        out.append(dead)
    return out


def _some_b_each(c0: np.ndarray, cb: np.ndarray, tol: float) -> np.ndarray:
    """:func:`_some_b` of each point, (N,) from rows (N, R): the same comparisons at once."""
    zero = np.abs(cb) < 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = (-tol - c0) / cb
    # fmax / fmin skip a NaN bound as the scalar max / min do (a NaN is never larger)
    lo = np.fmax.reduce(np.where(~zero & (cb > 0), bound, -np.inf), axis=1, initial=0.0)
    hi = np.fmin.reduce(np.where(~zero & (cb <= 0), bound, np.inf), axis=1, initial=np.inf)
    return ~np.any(zero & (c0 < -tol), axis=1) & (lo <= hi)


def _some_b(c0: np.ndarray, cb: np.ndarray, tol: float) -> bool:
    """Whether some b >= 0 has c0 + cb b >= -tol for every row."""
    lo, hi = 0.0, math.inf
    for a, k in zip(c0, cb, strict=True):
        if abs(k) < 1e-15:
            if a < -tol:
                return False
        elif k > 0:
            lo = max(lo, (-tol - a) / k)
        else:
            hi = min(hi, (-tol - a) / k)
    return lo <= hi


def screen_cells(problem: Any, switches: np.ndarray, dead: list[np.ndarray], s_fine: np.ndarray) -> list[str | None]:
    """Per cell (a row of ``switches``, (K, phases - 1)), why it cannot hold whatever the
    motion: the first phase whose apex lies outside its edges (a cell's grid holds each
    phase's apex), else the first with a dead place between them (None where none is)."""
    k = len(switches)
    if not k:
        return []
    switches = np.asarray(switches, float).reshape(k, -1)
    edges = np.column_stack([np.full(k, problem.s_start), switches, np.full(k, problem.s_stop)])
    out: list[str | None] = [None] * k
    for i, ph in enumerate(problem.phases):
        if ph.apex is None:
            continue
        # the phase holds its apex (a cell's grid places it there, and cannot where it is outside)
        s_apex = problem.apex_s(i)
        for c in np.flatnonzero((edges[:, i] > s_apex) | (edges[:, i + 1] < s_apex)):
            if out[c] is None:
                out[c] = (f"phase {ph.name} from s = {edges[c, i]:.4g} to {edges[c, i + 1]:.4g} m misses its apex "
                          f"at s = {s_apex:.4g} m")
    for i, d in enumerate(dead):
        counts = _dead_counts(d)
        a = np.searchsorted(s_fine, edges[:, i], side="left")
        b = np.searchsorted(s_fine, edges[:, i + 1], side="right")
        for c in np.flatnonzero(counts[b] > counts[a]):
            if out[c] is None:
                j = a[c] + int(np.argmax(d[a[c]:b[c]]))
                names = "+".join(x.name for x in problem.phase_contacts(i))
                out[c] = f"phase {problem.phases[i].name} ({names}) cannot hold at s = {s_fine[j]:.4g} m at any speed"
    return out


_COUNTS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _dead_counts(dead: np.ndarray) -> np.ndarray:
    """Prefix counts of dead places (cached per array: the screen asks for them per cell)."""
    hit = _COUNTS.get(id(dead))
    if hit is None or hit[0] is not dead:
        hit = (dead, np.concatenate([[0], np.cumsum(dead)]))
        _COUNTS[id(dead)] = hit
        if len(_COUNTS) > 64:
            _COUNTS.pop(next(iter(_COUNTS)))
    return hit[1]


@dataclass
class FeasibilityMap:
    """Which switch places can hold at all, from the phases' sets of b on a fine grid.

    For a first phase the set of b reachable at s from the start does not depend on where
    the phase ends, nor for a last phase the set controllable to the end on where it
    starts (the band over the whole path, each apex bounding b where it lies: a phase's
    apex is inside it, or :func:`screen_cells` leaves the cell out). On a middle phase
    with one contact, b follows from its entry value by an increasing affine map, so the
    entry interval of every start is pushed through the phase's own sets at once, with
    the least duration its lowest track can take (never below the phase's real one).
    A cell is left out only where these sets do not meet: the screen is necessary, not
    sufficient, and the cone program decides the rest.

    Attributes
    ----------
    s: [m], (N,) the fine grid.
    first, last: (N, 2) b sets of the first phase (reachable) and the last (controllable).
    middle: for three phases, (N, N, 2): [i, k] the interval of entry b at s_i of the middle
        phase that keeps it feasible up to s_k and lands in the last phase's set there (NaN
        where empty); None where the middle phase has two contacts.
    middle_time: (N, N) [s], the least duration bound of that phase from i to k.
    """

    s: np.ndarray
    first: np.ndarray
    last: np.ndarray
    middle: np.ndarray | None
    middle_time: np.ndarray | None

    def why_not(self, problem: Any, switches: Sequence[float]) -> str | None:
        """Why no motion switches at ``switches`` (None where one may)."""
        return self.why_not_many(problem, np.asarray([switches], float))[0]

    def why_not_many(self, problem: Any, switches: np.ndarray) -> list[str | None]:
        """:meth:`why_not` of each row of ``switches`` (K, phases - 1), at once."""
        out: list[str | None] = [None] * len(switches)
        if not out:
            return out
        sw = np.asarray(switches, float).reshape(len(switches), -1)
        # the nearest map point of each switch (the first of two as near)
        idx = np.abs(self.s[None, None, :] - sw[:, :, None]).argmin(axis=2)
        names = [ph.name for ph in problem.phases]
        slack = 1 + MAP_SLACK

        def say(bad: np.ndarray, text) -> None:
            for c in np.flatnonzero(bad):
                if out[c] is None:
                    out[c] = text(c)

        i = idx[:, 0]
        lo, hi = self.first[i, 0], self.first[i, 1]
        say(~(lo <= hi * slack + 1e-9), lambda c: f"phase {names[0]} cannot reach s = {sw[c, 0]:.4g} m from the start")
        if sw.shape[1] == 1:
            klo, khi = self.last[i, 0], self.last[i, 1]
            say(~((klo <= khi * slack + 1e-9) & (klo <= hi * slack + 1e-9) & (lo <= khi * slack + 1e-9)),
                lambda c: f"no speed at s = {sw[c, 0]:.4g} m both reachable and controllable to the end")
            return out
        k = idx[:, 1]
        klo, khi = self.last[k, 0], self.last[k, 1]
        say(~(klo <= khi * slack + 1e-9),
            lambda c: f"phase {names[2]} cannot come to the end from s = {sw[c, 1]:.4g} m")
        if self.middle is None:
            return out
        mlo, mhi = self.middle[i, k, 0], self.middle[i, k, 1]  # entry speeds that keep the phase and land
        say(~(mlo <= mhi * slack + 1e-9),
            lambda c: (f"phase {names[1]} entered at s = {sw[c, 0]:.4g} m reaches s = {sw[c, 1]:.4g} m at no "
                       f"speed phase {names[2]} can take"))
        least = problem.phases[1].min_duration
        if least:
            longest = self.middle_time[i, k]
            say(longest < least * (1 - MAP_SLACK),
                lambda c: (f"phase {names[1]} from s = {sw[c, 0]:.4g} to {sw[c, 1]:.4g} m lasts at most "
                           f"{longest[c]:.3g} s (min_duration {least:g} s)"))
        return out


def feasibility_map(problem: Any, s: np.ndarray) -> FeasibilityMap:
    """The :class:`FeasibilityMap` of a problem (two or three phases) on the grid ``s``."""
    # the programs load when a search runs: dead_places, read by the recursion, needs none
    from optimizer.fixed_geometry.band import sets_from_rows
    from optimizer.fixed_geometry.grid import SPEED_CAP, sorted_unique

    n_ph = len(problem.phases)
    apex_s = {i: problem.apex_s(i) for i in range(n_ph) if problem.phases[i].apex is not None}
    if apex_s:  # each apex a point of the map, where its speed bounds b
        s, at = np.asarray(s, float), np.array(list(apex_s.values()))
        far = np.min(np.abs(s[:, None] - at[None, :]), axis=1) > 1e-9
        s = sorted_unique(np.concatenate([s[far], at]))
    p, dp, ddp = (np.asarray(v, float).reshape(-1, 2) for v in problem.path.evaluate(s))
    mass, gravity = problem.body.mass, problem.body.gravity
    weight = mass * gravity
    scale = np.linalg.norm(dp, axis=1)
    limits = problem.limits.tension
    n = s.size

    def rows_of(i: int):
        return phase_rows(p, dp, ddp, problem.phase_contacts(i), mass, gravity, s)

    def sets(i: int, start: float | None, end: float | None) -> tuple[np.ndarray, ...]:
        """(X, L, K) of phase i over the whole path: the speed cap everywhere, the start's
        and the end's speed where given, the apex speed (or the search's range) at its apex."""
        b_lo, b_hi = np.zeros(n), (SPEED_CAP / scale) ** 2
        for j, speed in ((0, start), (n - 1, end)):
            if speed is not None:
                b_lo[j] = b_hi[j] = (speed / scale[j]) ** 2
        if i in apex_s:
            lo, hi = _apex_speeds(problem, i)
            j = int(np.argmin(np.abs(s - apex_s[i])))
            b_lo[j] = max(b_lo[j], (lo / scale[j]) ** 2 / (1 + MAP_SLACK))
            b_hi[j] = min(b_hi[j], (hi / scale[j]) ** 2 * (1 + MAP_SLACK))
        return sets_from_rows([rows_of(i)], [0.0], b_lo, b_hi, weight, np.diff(s), limits)

    # the first phase's set is the one reachable from the start, the last one's the one
    # controllable to the end (whether or not the end's speed is given)
    first = sets(0, problem.start.speed, None)[1]
    last = sets(n_ph - 1, None, problem.end.speed)[2]
    middle = middle_time = None
    if n_ph == 3 and len(problem.phase_contacts(1)) == 1:
        middle, middle_time = _middle_sets(problem, rows_of(1), sets(1, None, None)[0], s, scale, first, last)
    return FeasibilityMap(s, first, last, middle, middle_time)


def _apex_speeds(problem: Any, i: int) -> tuple[float, float]:
    """[m/s] the least and the greatest speed of phase i at its apex: the ``[search]
    apex_speed`` range where it frees them, else the phase's own (to a cell's tolerance)."""
    # the programs load when a search runs: dead_places, read by the recursion, needs none
    from optimizer.fixed_geometry.grid import APEX_SPEED_RTOL

    if problem.search.apex_speed is not None:
        lo, hi = problem.search.apex_speed
        return float(lo), float(hi)
    speed = float(problem.phases[i].apex.speed)
    return speed * (1.0 - APEX_SPEED_RTOL), speed * (1.0 + APEX_SPEED_RTOL)


def _middle_sets(problem, rows, X, s, scale, first, last):
    """Entry intervals and longest durations of a one-contact middle phase, every (i, k).

    b_j = A_ij b_i + C_ij along the phase (its own dynamics, u = ua + ub b), so the
    entries b_i that keep every b_j in the phase's feasible set X_j up to k, and land in
    the last phase's controllable set at k, form an interval; its lowest entry gives the
    longest the phase can last from i to k (a lower b is slower everywhere).
    """
    # the programs load when a search runs: dead_places, read by the recursion, needs none
    from optimizer.fixed_geometry.programs import SPEED_CAP

    ua, ub, _ = rows.u_single
    n = s.size
    d = np.diff(s)
    cap = (SPEED_CAP / scale) ** 2
    x_lo = np.where(np.isnan(X[:, 0]), np.inf, X[:, 0])
    x_hi = np.where(np.isnan(X[:, 1]), -np.inf, np.minimum(X[:, 1], cap))
    k_lo = np.where(np.isnan(last[:, 0]), np.inf, last[:, 0])
    k_hi = np.where(np.isnan(last[:, 1]), -np.inf, last[:, 1])
    A = np.full((n, n), np.nan)
    C = np.full((n, n), np.nan)
    A[np.arange(n), np.arange(n)] = 1.0
    C[np.arange(n), np.arange(n)] = 0.0
    for j in range(n - 1):
        a = 1.0 + 2.0 * d[j] * ub[j]
        A[: j + 1, j + 1] = a * A[: j + 1, j]
        C[: j + 1, j + 1] = a * C[: j + 1, j] + 2.0 * d[j] * ua[j]
    upper = np.triu(np.ones((n, n), dtype=bool))
    pos = upper & (A > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        need_lo = np.where(pos, (x_lo[None, :] - C) / A, np.where(upper, np.inf, -np.inf))
        need_hi = np.where(pos, (x_hi[None, :] - C) / A, np.where(upper, -np.inf, np.inf))
        land_lo = np.where(pos, (k_lo[None, :] - C) / A, np.inf)
        land_hi = np.where(pos, (k_hi[None, :] - C) / A, -np.inf)
    f_lo = np.where(np.isnan(first[:, 0]), np.inf, first[:, 0])
    f_hi = np.where(np.isnan(first[:, 1]), -np.inf, first[:, 1])
    lo = np.maximum(np.maximum.accumulate(need_lo, axis=1), f_lo[:, None])
    hi = np.minimum(np.minimum.accumulate(need_hi, axis=1), f_hi[:, None])
    lo = np.maximum(np.maximum(lo, land_lo), 0.0)
    hi = np.minimum(hi, land_hi)
    ok = upper & (lo <= hi * (1 + MAP_SLACK) + 1e-9)
    # Near a singular point of the contact (its leg along the path) ub grows without bound
    # and an explicit step of this grid no longer follows the dynamics: from there on the
    # map knows nothing, and leaves the cells to the cone programs.
    stiff = np.abs(2.0 * d * ub[:-1]) > 0.2
    count = np.concatenate([[0], np.cumsum(stiff)])
    unknown = upper & ((count[None, :] - count[:, None]) > 0)
    middle = np.full((n, n, 2), np.nan)
    middle[ok, 0] = lo[ok]
    middle[ok, 1] = hi[ok]
    middle[unknown, 0] = 0.0
    middle[unknown, 1] = np.inf
    # the longest duration from i to k: entry lo[i, k]
    least = np.zeros((n, n))
    if problem.phases[1].min_duration:
        for i in np.flatnonzero(ok.any(axis=1)):
            ks = np.flatnonzero(ok[i])
            b = A[i, None, i:] * lo[i, ks, None] + C[i, None, i:]  # (k, j)
            r = np.sqrt(np.maximum(b, 0.0))
            step = 2.0 * d[i:][None, :] / np.maximum(r[:, :-1] + r[:, 1:], 1e-300)
            cols = np.arange(i, n - 1)[None, :]
            least[i, ks] = np.sum(np.where(cols < ks[:, None], step, 0.0), axis=1)
    else:
        least[:] = np.inf
    least[unknown] = np.inf
    return middle, least
