"""The grid of the fixed-geometry layer: s discretised along a fixed path (docs/physics.md §8).

With the path, the contacts and the phase-switch points fixed, :func:`build_grid` lays
grid points s_j [m] along the path and gives a :class:`FixedGrid`: per point the force
rows of its active contacts (affine in the path acceleration u_j, b_j = s_dot_j^2 and the
tension, :mod:`models.force_rows`), the speed scale |p'(s_j)| and the bounds on b_j.
Phase switches are grid points taken twice, once per phase, with the same s and b;
corners of a polyline are taken twice too, with the corner rule's jump ``b+ = rho b-``
(:class:`CornerJump`, docs/physics.md §10.3), and so are the points where p'' jumps (the ends
of a rounded corner's blend). Where a phase's apex speed is given, its grid point carries
that speed; a switch point the problem frees is settled onto the crossing of the grid's
own phase curves (Newton steps, :func:`_settle_switches`).

Every program on a fixed geometry reads this grid: the LP/QP of
:mod:`optimizer.fixed_geometry.programs`, the cone programs of
:mod:`optimizer.fixed_geometry.convex` and the band of :mod:`optimizer.fixed_geometry.band`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.corners import corner_ratio
from models.errors import McsynthError, SolverError
from models.force_rows import ForceRows, phase_rows
from models.moment import moment_about_com, needs_time
from models.paths import Corner, Polyline

logger = logging.getLogger(__name__)

#: [m/s] The fastest CoM speed the layer considers: keeps every LP bounded.
SPEED_CAP = 20.0
#: [m/s] Least CoM speed at interior grid points, so that the motion moves
#: (two consecutive points at rest would take infinite time).
SPEED_FLOOR = 1e-3
#: Grid points per phase when none are asked for. The layer is first order in
#: the grid spacing; 1000 per phase keeps the samples' time integration within
#: the checker's 2 % on the shipped paths, at a few tenths of a second.
DEFAULT_POINTS_PER_PHASE = 1000
MIN_POINTS_PER_PHASE = 3
#: [-] relative: how closely a grid node holds an apex speed the problem fixes (1e-3 mm/s
#: at a walking speed). The one-contact stages step the exact phase curve to fourth order
#: on smooth paths, second on a cubic spline (:func:`_stage_maps`: about 1e-8 relative at
#: the default grid on ``arc_line``), so a consistent set of apex speeds and switch points
#: is met; a switch settled onto the grid's own curves (:func:`_settle_switches`) is met
#: on any grid.
APEX_SPEED_RTOL = 1e-6
#: Newton steps toward a crossing of two phase curves (quadratic: three are usually enough).
SWITCH_STEPS = 8
#: [m] a settled switch this close to a polyline corner is moved just before it, as the
#: recursion does (optimizer.recursion.plan.CORNER_SNAP, CORNER_SETBACK).
_CORNER_SNAP, _CORNER_SETBACK = 1e-9, 1e-7


@dataclass(frozen=True)
class CornerJump:
    """A polyline corner crossed by a corner rule (docs/physics.md §10.3).

    Attributes
    ----------
    stage: index j of the grid stage (j -> j + 1, both at the corner).
    s: [m] arc length of the corner.
    rule: the corner rule.
    speed_ratio: s_dot+ / s_dot- (> 0).
    t_in, t_out: (2,) unit tangents before and after.
    corner: the path's corner (its vertex index, for the reported impulse).
    """

    stage: int
    s: float
    rule: str
    speed_ratio: float
    t_in: np.ndarray
    t_out: np.ndarray
    corner: Corner | None = None


@dataclass(frozen=True)
class FixedGrid:
    """The discretisation of a fixed-geometry problem (docs/physics.md §8).

    Attributes
    ----------
    problem: the problem.
    s: [m], (N,), grid points in order; switch points, corners and curvature jumps
        (the ends of a rounded corner's blend) appear twice, once per side.
    phase: (N,) int, phase of each point.
    delta: [m], (N-1,), s_{j+1} - s_j (0 across a switch or a corner).
    ratio: (N-1,), b_{j+1} = ratio_j b_j + 2 delta_j u_j (1 but at corners).
    p, dp, ddp: [m], (N, 2), path at each point (the incoming tangent before a corner).
    moment: [N m], (N,).
    rows: per phase, its :class:`ForceRows` on its points.
    slices: per phase, the slice of its points in the grid.
    b_lo, b_hi: (N,), bounds on b = s_dot^2: speed floor and cap, start, end, apex.
    switch_s: [m], the switch points used.
    tension_limits: [N], (lo, hi) or None.
    corners: the corner jumps.
    reach_margin: [m], (N,), least reach margin of the active contacts (+inf where unset).
    reach_contact: (N,) name of the contact of that margin ("" where unset).
    stage_map: (N-1, 2), on one contact the exact step of the phase curve over stage j,
        ``b_{j+1} = stage_map[j, 0] b_j + stage_map[j, 1]`` (:func:`_stage_maps`); NaN
        on the stages the dynamics above govern (two contacts, corners, switches).
    apex_pins: (grid index, speed [m/s]) of each apex whose speed the problem fixes; the
        node holds it to :data:`APEX_SPEED_RTOL`.
    """

    problem: Any
    s: np.ndarray
    phase: np.ndarray
    delta: np.ndarray
    ratio: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    moment: np.ndarray
    rows: tuple[ForceRows, ...]
    slices: tuple[slice, ...]
    b_lo: np.ndarray
    b_hi: np.ndarray
    switch_s: tuple[float, ...]
    tension_limits: tuple[float, float] | None
    corners: tuple[CornerJump, ...] = field(default=())
    reach_margin: np.ndarray | None = None
    reach_contact: np.ndarray | None = None
    stage_map: np.ndarray | None = None
    apex_pins: tuple[tuple[int, float], ...] = ()

    @property
    def n(self) -> int:
        return int(self.s.shape[0])

    @property
    def speed_scale(self) -> np.ndarray:
        """|p'(s)| (N,): CoM speed = speed_scale * s_dot."""
        return np.linalg.norm(self.dp, axis=1)

    def tension_columns(self) -> tuple[np.ndarray, int]:
        """Where the programs on this grid keep the internal tension: the variables are u
        (N), b (N), then f_t at each two-contact point. Returns (column of f_t at each
        point, -1 on one contact; the number of variables so far, 2 N + those points)."""
        two = np.zeros(self.n, dtype=bool)
        for rows, sl in zip(self.rows, self.slices, strict=True):
            if rows.two_contacts:
                two[sl] = True
        t_index = np.full(self.n, -1)
        t_index[two] = 2 * self.n + np.arange(int(two.sum()))
        return t_index, 2 * self.n + int(two.sum())

    def where(self, j: int) -> str:
        """A grid point for a message: "sample 17 (phase takeoff, s = 0.312 m)"."""
        name = self.problem.phases[int(self.phase[j])].name
        return f"sample {j} (phase {name}, s = {self.s[j]:.4g} m)"


def sorted_unique(values: Any) -> np.ndarray:
    """``np.unique`` of numbers without NaN, (K,) float: sorted, each once. The same array;
    numpy 2's ``np.unique`` asks ``numpy.ma`` whether its argument is masked, which imports
    ``numpy.ma`` (about 40 ms of ``mcsynth solve leap``'s start, for nothing else)."""
    a = np.sort(np.asarray(values, float).ravel())
    return a[np.concatenate([[True], a[1:] != a[:-1]])] if a.size else a


def _switch_points(problem: Any, switch_s: Sequence[float] | None) -> list[float]:
    n_phases = len(problem.phases)
    if problem.search.switch_points:
        if switch_s is None:
            raise SolverError(
                f"the qp solver needs fixed switch points: problem {problem.name} frees them "
                "([search] switch_points = true); pass switch_s (one s per phase switch)"
            )
        points = [float(v) for v in switch_s]
    elif switch_s is not None:
        points = [float(v) for v in switch_s]
    else:
        points = [float(v) for v in problem.switch_s()]
    if len(points) != n_phases - 1:
        raise SolverError(f"switch_s needs {n_phases - 1} values (one per phase switch), got {len(points)}")
    lo, hi = problem.s_start, problem.s_stop
    prev = lo
    for i, v in enumerate(points):
        if not (math.isfinite(v) and prev < v < hi):
            raise SolverError(
                f"switch point {i} at s = {v} must lie strictly between {prev:.6g} and {hi:.6g} m"
            )
        prev = v
    return points


def _step_curve(grid: FixedGrid, j: int, b: float, forward: bool) -> float:
    """b after (forward) or before stage j of the grid's one-contact dynamics."""
    phi, gamma = grid.stage_map[j]
    if math.isfinite(phi):
        return phi * b + gamma if forward else (b - gamma) / phi
    return grid.ratio[j] * b if forward else b / grid.ratio[j]


def _switch_step(grid: FixedGrid, k: int) -> float | None:
    """Newton's step [m] for switch k toward the crossing of its two phases' curves.

    Only where both phases have one contact and an apex of fixed speed (so both curves
    are fixed); None elsewhere, or where the curves are parallel at the switch.
    """
    pins = dict(grid.apex_pins)
    ends = []
    for i, forward in ((k, True), (k + 1, False)):
        sl = grid.slices[i]
        rows = grid.rows[i]
        apex = [j for j in pins if sl.start <= j < sl.stop]
        if rows.two_contacts or not apex:
            return None
        j0 = apex[-1] if forward else apex[0]
        b = (pins[j0] / grid.speed_scale[j0]) ** 2
        stages = range(j0, sl.stop - 1) if forward else range(j0 - 1, sl.start - 1, -1)
        for j in stages:
            b = _step_curve(grid, j, b, forward)
        end = sl.stop - 1 if forward else sl.start
        ua, ub, um = (v[end - sl.start] for v in rows.u_single)
        ends.append((b, 2.0 * (ua + ub * b + um * grid.moment[end])))
    (b_in, slope_in), (b_out, slope_out) = ends
    gap = b_in - b_out
    if abs(gap) <= 1e-14 * max(b_in, b_out):
        return 0.0
    if abs(slope_in - slope_out) < 1e-12 * max(abs(slope_in), abs(slope_out), 1.0):
        return None
    return -gap / (slope_in - slope_out)


def _settle_switches(grid: FixedGrid, given: list[float], grid_points: int | None, speed_cap: float,
                     window: float) -> FixedGrid:
    """Move estimated switch points to the crossings of the grid's own phase curves.

    A switch between two one-contact phases whose apex speeds are fixed is over-determined:
    both curves are fixed, and the motion exists only where they cross. The recursion
    baseline gives that crossing to its own accuracy; Newton's method on the gap between
    the two curves at the switch (their slopes are 2 u there) finds it on this grid, and a
    switch that would move farther than ``window`` from the given value stays where it is
    (the LP then says whether that point works).
    """
    problem = grid.problem
    switches = list(given)
    for _ in range(SWITCH_STEPS):
        moved = False
        for k in range(len(switches)):
            step = _switch_step(grid, k)
            if step is None or step == 0.0:
                continue
            new = _off_corner(problem, switches[k] + step)
            lo = switches[k - 1] if k > 0 else problem.s_start
            hi = switches[k + 1] if k + 1 < len(switches) else problem.s_stop
            if abs(new - given[k]) > window or not lo < new < hi:
                logger.info("switch %d: the phase curves cross %.3g m from %.6g m, outside the %.3g m window",
                            k, new - given[k], given[k], window)
                continue
            moved |= abs(new - switches[k]) > 1e-13
            switches[k] = float(new)
        if not moved:
            break
        grid = _grid(problem, switches, grid_points, speed_cap)
    return grid


def _off_corner(problem: Any, s: float) -> float:
    """A switch on a polyline corner (the NLP's may end there: its phase curves cross on the
    corner) moved just before it, onto the incoming segment, as the recursion does."""
    if isinstance(problem.path, Polyline):
        for c in problem.path.corners():
            if abs(s - c.s) < _CORNER_SNAP:
                return float(c.s - _CORNER_SETBACK)
    return float(s)


def _moment_on_s(problem: Any, s: np.ndarray) -> np.ndarray:
    """m_y [N m] at ``s`` [m]; a table over time is refused (the grid has no times)."""
    if needs_time(problem.moment):
        raise SolverError(
            "the fixed-geometry layer takes a moment given over s only (moment.over = \"t\" needs the NLP, "
            "docs/physics.md §8)"
        )
    return moment_about_com(problem.moment, s)


def _stage_maps_of(problem: Any, contacts: Sequence[Any], points: Sequence[np.ndarray],
                   rows: Sequence[ForceRows]) -> list[np.ndarray]:
    """The exact step of a one-contact phase curve over each stage, (n-1, 2) (NaN where s
    repeats), for each of several layouts ``points`` of one phase (their rows ``rows``): the
    midpoints' rows of all of them in one evaluation.

    On one contact b = s_dot^2 obeys the linear ODE ``db/ds = 2 u = 2 (ua + ub b + um m)``
    (docs/physics.md §4). One classical Runge-Kutta step over [s_j, s_{j+1}], with the
    closed form at both ends (each point's own side of a corner or blend end) and at the
    midpoint, is affine in b_j: ``b_{j+1} = phi_j b_j + gamma_j``, fourth order in the
    spacing. Forward Euler (the two-contact dynamics) is first order, and a first-order
    curve from a fixed apex cannot meet a neighbour's at the switch point of the exact
    curves: the discretisation would make every walk with fixed apex speeds infeasible.
    """
    steps = [np.flatnonzero(np.diff(s) > 0) for s in points]
    mids = [0.5 * (s[j] + s[j + 1]) for s, j in zip(points, steps, strict=True)]
    cuts = np.cumsum([0, *(m.size for m in mids)])
    if cuts[-1]:
        mid = np.concatenate(mids)
        p, dp, ddp = (np.asarray(v, float).reshape(-1, 2) for v in problem.path.evaluate(mid))
        ma, mb, mm = phase_rows(p, dp, ddp, contacts, problem.body.mass, problem.body.gravity, mid).u_single
        am_all = 2.0 * (ma + mm * _moment_on_s(problem, mid))
        cm_all = 2.0 * mb
    out = []
    for k, (s, r) in enumerate(zip(points, rows, strict=True)):
        maps = np.full((s.size - 1, 2), np.nan)
        out.append(maps)
        j = steps[k]
        if j.size == 0:
            continue
        ua, ub, um = r.u_single
        a = 2.0 * (ua + um * _moment_on_s(problem, s))
        c = 2.0 * ub
        am, cm = am_all[cuts[k]:cuts[k + 1]], cm_all[cuts[k]:cuts[k + 1]]
        h = np.diff(s)[j]
        # Each Runge-Kutta stage k = kb b_j + k0, carried as (kb, k0).
        k1 = (c[j], a[j])
        k2 = (cm * (1.0 + 0.5 * h * k1[0]), am + 0.5 * h * cm * k1[1])
        k3 = (cm * (1.0 + 0.5 * h * k2[0]), am + 0.5 * h * cm * k2[1])
        k4 = (c[j + 1] * (1.0 + h * k3[0]), a[j + 1] + h * c[j + 1] * k3[1])
        maps[j, 0] = 1.0 + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        maps[j, 1] = h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    return out


def build_grid(
    problem: Any,
    grid_points: int | None = None,
    switch_s: Sequence[float] | None = None,
    speed_cap: float = SPEED_CAP,
    switch_window: float = 0.0,
    phase_points: Sequence[int] | None = None,
) -> FixedGrid:
    """Discretise a fixed-geometry problem (docs/physics.md §8).

    Parameters
    ----------
    problem: a problem without a ``[motion]``.
    grid_points: total points (shared among phases by length, at least 3 each);
        default :data:`DEFAULT_POINTS_PER_PHASE` per phase.
    switch_s: [m], the switch points, needed where the problem frees them.
    speed_cap: [m/s], the fastest CoM speed considered.
    switch_window: [m], how far a switch point given as an estimate (the recursion
        baseline's crossing, where the problem frees the switch points) may move: a
        switch between two one-contact phases whose apex speeds are both fixed goes
        to the crossing of their phase curves on this grid, if that lies within the
        window (:func:`_settle_switches`); 0 keeps every switch where it is given.
    phase_points: points of each phase (at least 3 each; corners and curvature jumps
        add theirs), instead of sharing ``grid_points`` by length: grids of several
        switch points with the same structure (:func:`optimizer.fixed_geometry.convex.structure_of`).

    Raises
    ------
    SolverError: a prescribed motion, free switch points without ``switch_s``,
        a moment over time, a polyline corner the rule cannot cross.
    SingularConfigurationError: angle of attack zero on a one-contact point.
    """
    if problem.motion is not None:
        raise SolverError(
            f"problem {problem.name} prescribes its motion ([motion]): the grid in s needs a free, monotone "
            "motion; use optimizer.fixed_geometry.motion.motion_tension_interval"
        )
    switches = [_off_corner(problem, v) for v in _switch_points(problem, switch_s)]
    grid = _grid(problem, switches, grid_points, speed_cap, phase_points)
    if switch_window > 0.0:
        grid = _settle_switches(grid, switches, grid_points, speed_cap, switch_window)
    return grid


@dataclass(frozen=True)
class _PhasePart:
    """One phase's share of a grid (see :func:`_phase_part`): its points and what lies on
    them; ``jumps`` hold their stage within the phase."""

    s: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    rows: ForceRows
    stage_map: np.ndarray
    delta: np.ndarray
    ratio: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray
    reach_margin: np.ndarray
    reach_contact: np.ndarray
    jumps: tuple[CornerJump, ...]


#: Phase parts kept for grids to come: (id(problem), phase, ends, points, speed cap) ->
#: (problem, part). A phase's share of a grid depends on its own ends only, so the cells of
#: a search (optimizer/search.py) that share a switch place share the phases on either side
#: of it (the force rows are most of a grid's cost: 4.7 ms a leap cell of 30 points a phase).
_PARTS: dict[tuple, tuple[Any, _PhasePart]] = {}
#: Grid points of the kept parts at most, the oldest going first: a few hundred of a
#: search's small cells, or a few phases of the default 1000 points (about 0.6 kB a point
#: on two contacts), whatever a sweep over many problems lays out.
PHASE_POINTS_KEPT = 20_000
_kept_points = 0


def _phase_part(problem: Any, i: int, a: float, b: float, n_i: int, speed_cap: float, corners: list,
                rule: str | None, curvature_breaks: list[float]) -> _PhasePart:
    """Phase i of ``problem`` laid out on [a, b] with ``n_i`` points (kept: :data:`_PARTS`)."""
    key = (id(problem), i, a, b, n_i, speed_cap)
    hit = _PARTS.get(key)
    if hit is not None and hit[0] is problem:
        return hit[1]
    part = _make_phase_part(problem, i, a, b, n_i, speed_cap, corners, rule, curvature_breaks)
    _keep(key, problem, part)
    return part


def forget_phase_parts() -> None:
    """Drop every kept phase part (:data:`_PARTS`)."""
    global _kept_points
    _PARTS.clear()
    _kept_points = 0


def _keep(key: tuple, problem: Any, part: _PhasePart) -> None:
    """Keep a part within :data:`PHASE_POINTS_KEPT` (a part larger than that is not kept)."""
    global _kept_points
    size = int(part.s.size)
    if size > PHASE_POINTS_KEPT:
        return
    old = _PARTS.pop(key, None)
    if old is not None:
        _kept_points -= int(old[1].s.size)
    while _PARTS and _kept_points + size > PHASE_POINTS_KEPT:
        _kept_points -= int(_PARTS.pop(next(iter(_PARTS)))[1].s.size)
    _PARTS[key] = (problem, part)
    _kept_points += size


def _make_phase_part(problem: Any, i: int, a: float, b: float, n_i: int, speed_cap: float, corners: list,
                     rule: str | None, curvature_breaks: list[float]) -> _PhasePart:
    return _make_phase_parts(problem, i, [(a, b, n_i)], speed_cap, corners, rule, curvature_breaks)[0]


def _part_points(problem: Any, i: int, a: float, b: float, n_i: int, corners: list,
                 curvature_breaks: list[float]) -> tuple[np.ndarray, list[tuple[int, float, Any]]]:
    """Phase i's points on [a, b] (``n_i`` of them, an apex of the phase on one, each corner
    and curvature jump taken twice) and, per corner or jump, (its first point, s, corner or
    None for a curvature jump)."""
    s_i = np.linspace(a, b, n_i)
    if problem.phases[i].apex is not None:
        s_apex = problem.apex_s(i)
        if a + 1e-9 < s_apex < b - 1e-9 and n_i > 2:
            # the nearest interior point: an apex within half a step of the phase's edge
            # moves the point next to the edge, not the edge
            k = min(max(int(np.argmin(np.abs(s_i - s_apex))), 1), n_i - 2)
            s_i[k] = s_apex
    phase_corners = [c for c in corners if a < c.s < b]
    phase_breaks = [v for v in curvature_breaks if a < v < b and all(abs(v - c.s) > 1e-9 for c in phase_corners)]
    splits = sorted([(c.s, c) for c in phase_corners] + [(v, None) for v in phase_breaks], key=lambda t: t[0])
    if splits:
        near = np.zeros(s_i.shape, dtype=bool)
        for v, _ in splits:
            near |= np.abs(s_i - v) < 1e-9
        near[[0, -1]] = False
        s_i = sorted_unique(np.concatenate([s_i[~near], [v for v, _ in splits]]))
    split_pos = [int(np.argmin(np.abs(s_i - v))) for v, _ in splits]
    # A corner (tangent jump) or a curvature jump is taken twice at one s:
    # first with the incoming segment's derivatives, then with the outgoing.
    order = np.repeat(np.arange(s_i.size), [2 if k in split_pos else 1 for k in range(s_i.size)])
    marks = [(int(np.searchsorted(order, k, side="left")), v, corner)
             for (v, corner), k in zip(splits, split_pos, strict=True)]
    return s_i[order], marks


def _make_phase_parts(problem: Any, i: int, spans: Sequence[tuple[float, float, int]], speed_cap: float,
                      corners: list, rule: str | None, curvature_breaks: list[float]) -> list[_PhasePart]:
    """Phase i laid out on each (a, b, points) of ``spans``: the path, the force rows and
    the one-contact stage maps of all of them evaluated together (every quantity is one
    point's own, so each part is what it is alone; a call has about 1 ms of overhead and
    a search asks for dozens of parts)."""
    path = problem.path
    mass, gravity = problem.body.mass, problem.body.gravity
    contacts = problem.phase_contacts(i)
    laid = [_part_points(problem, i, a, b, n_i, corners, curvature_breaks) for a, b, n_i in spans]
    sizes = [s_i.size for s_i, _ in laid]
    cuts = np.cumsum([0, *sizes])
    s_all = np.concatenate([s_i for s_i, _ in laid])
    p, dp, ddp = (np.asarray(v, float).reshape(-1, 2).copy() for v in path.evaluate(s_all))
    jumps: list[list[CornerJump]] = [[] for _ in spans]
    breaks = [(cuts[k] + pos, max(v - 1e-9, spans[k][0]))
              for k, (_, marks) in enumerate(laid) for pos, v, corner in marks if corner is None]
    if breaks:
        ddp[[j for j, _ in breaks]] = np.asarray(path.evaluate(np.array([v for _, v in breaks]))[2],
                                                 float).reshape(-1, 2)
    for k, (_, marks) in enumerate(laid):
        for pos, _, corner in marks:
            if corner is not None:
                dp[cuts[k] + pos] = corner.t_in
                jumps[k].append(CornerJump(pos, corner.s, rule, corner_ratio(rule, corner, contacts),
                                           corner.t_in.copy(), corner.t_out.copy(), corner))
    rows_all = phase_rows(p, dp, ddp, contacts, mass, gravity, s_all)
    rows = [_rows_slice(rows_all, slice(cuts[k], cuts[k + 1])) for k in range(len(spans))]
    if rows_all.two_contacts:
        maps = [np.full((n - 1, 2), np.nan) for n in sizes]
    else:
        maps = _stage_maps_of(problem, contacts, [s_i for s_i, _ in laid], rows)
    margins_all = np.column_stack([c.reach_margin(p) for c in contacts])
    scale_all = np.linalg.norm(dp, axis=1)
    out = []
    for k, (s_i, _) in enumerate(laid):
        sl = slice(cuts[k], cuts[k + 1])
        n_i = sizes[k]
        r = np.ones(n_i - 1)
        for jmp in jumps[k]:
            if 0 <= jmp.stage < n_i - 1:
                r[jmp.stage] = jmp.speed_ratio**2
        scale = scale_all[sl]
        b_hi = (speed_cap / scale) ** 2
        b_lo = np.minimum((SPEED_FLOOR / scale) ** 2, b_hi)
        margins = margins_all[sl]
        kmin = np.argmin(margins, axis=1)
        reach_contact = np.array([contacts[m].name if np.isfinite(margins[j, m]) else "" for j, m in enumerate(kmin)],
                                 dtype=object)
        out.append(_PhasePart(s=s_i, p=p[sl], dp=dp[sl], ddp=ddp[sl], rows=rows[k], stage_map=maps[k],
                              delta=np.diff(s_i), ratio=r, b_lo=b_lo, b_hi=b_hi,
                              reach_margin=margins[np.arange(n_i), kmin], reach_contact=reach_contact,
                              jumps=tuple(jumps[k])))
    return out


def _rows_slice(rows: ForceRows, sl: slice) -> ForceRows:
    """The rows of ``rows``'s points ``sl`` (their own copies)."""
    return ForceRows(
        contacts=rows.contacts, names=rows.names, row_contact=rows.row_contact,
        c0=rows.c0[sl].copy(), cu=rows.cu[sl].copy(), cb=rows.cb[sl].copy(), ct=rows.ct[sl].copy(),
        cm=rows.cm[sl].copy(),
        force={name: {t: v[sl].copy() for t, v in f.items()} for name, f in rows.force.items()},
        u_single=None if rows.u_single is None else tuple(v[sl].copy() for v in rows.u_single),
        reach_margin=rows.reach_margin[sl].copy(),
    )


def _path_breaks(problem: Any, edges: Sequence[float]) -> tuple[list, str | None, list[float]]:
    """The polyline corners between the path's ends ``edges[0]``, ``edges[-1]``, its corner
    rule, and where p'' jumps (the ends of a rounded corner's blend, where the acceleration
    jumps too).

    Raises
    ------
    SolverError: a corner on a switch point (``edges[1:-1]``), corners without a rule.
    """
    path = problem.path
    corners = []
    rule = None
    if isinstance(path, Polyline):
        corners = [c for c in path.corners() if edges[0] < c.s < edges[-1]]
        rule = path.corner_rule
        for c in corners:
            if any(abs(c.s - e) < 1e-9 for e in edges[1:-1]):
                raise SolverError(f"the corner at s = {c.s:.4g} m coincides with a phase switch; move the switch")
        if corners and rule is None:
            raise SolverError(
                f"the polyline has corners (first at s = {corners[0].s:.4g} m) and no path.corner_rule; "
                "give one (keep_xdot, keep_zdot, leg_impulse) or use kind = \"rounded\""
            )
    curvature_breaks: list[float] = []
    if hasattr(path, "blends"):
        for blend in path.blends():
            curvature_breaks += [float(blend.s_start), float(blend.s_end)]
    return corners, rule, curvature_breaks


def lay_out_phases(problem: Any, switch_sets: Sequence[Sequence[float]], phase_points: Sequence[int],
                   speed_cap: float = SPEED_CAP) -> None:
    """Lay out ahead, together, the phases of the grids ``build_grid(problem, switch_s=sw,
    phase_points=phase_points)`` of each ``sw`` in ``switch_sets`` will ask for (kept as
    :data:`_PARTS`; the grids are the same as without it). A phase's points are laid out in
    one evaluation of the path and the force rows for all the cells: a search's stage of
    dozens of cells, each of whose phases costs about 1.2 ms alone (the evaluation's
    overhead) and a few microseconds a point. Cells whose switch points the grid refuses
    are left to :func:`build_grid` to refuse."""
    n_phases = len(problem.phases)
    wanted: dict[int, dict[tuple, tuple[float, float, int]]] = {i: {} for i in range(n_phases)}
    breaks = None
    for sw in switch_sets:
        try:
            edges = [problem.s_start, *(_off_corner(problem, v) for v in _switch_points(problem, sw)),
                     problem.s_stop]
            if breaks is None:
                breaks = _path_breaks(problem, [edges[0], edges[-1]])
            _path_breaks(problem, edges)  # a corner on a switch: refused by build_grid
        except McsynthError:
            continue
        for i in range(n_phases):
            a, b = edges[i], edges[i + 1]
            n_i = max(MIN_POINTS_PER_PHASE, int(phase_points[i]))
            key = (id(problem), i, a, b, n_i, speed_cap)
            hit = _PARTS.get(key)
            if hit is None or hit[0] is not problem:
                wanted[i][key] = (a, b, n_i)
    if breaks is None:
        return
    for i, spans in wanted.items():
        if len(spans) < 2:
            continue  # nothing gained: build_grid lays it out
        try:
            parts = _make_phase_parts(problem, i, list(spans.values()), speed_cap, *breaks)
        except McsynthError:
            continue  # e.g. a singular point in one of them: build_grid says where
        for key, part in zip(spans, parts, strict=True):
            _keep(key, problem, part)


def _grid(problem: Any, switches: list[float], grid_points: int | None, speed_cap: float,
          phase_points: Sequence[int] | None = None) -> FixedGrid:
    """The grid of :func:`build_grid` on checked switch points."""
    n_phases = len(problem.phases)
    edges = [problem.s_start, *switches, problem.s_stop]
    total = edges[-1] - edges[0]
    if grid_points is None:
        grid_points = DEFAULT_POINTS_PER_PHASE * n_phases
    if grid_points < MIN_POINTS_PER_PHASE * n_phases:
        raise SolverError(f"grid_points must be at least {MIN_POINTS_PER_PHASE * n_phases}, got {grid_points}")
    corners, rule, curvature_breaks = _path_breaks(problem, edges)
    s_parts, phase_parts, delta_parts, ratio_parts = [], [], [], []
    p_parts, dp_parts, ddp_parts = [], [], []
    rows: list[ForceRows] = []
    slices: list[slice] = []
    b_lo_parts, b_hi_parts = [], []
    jumps: list[CornerJump] = []
    reach_m, reach_c = [], []
    map_parts: list[np.ndarray] = []
    offset = 0
    for i in range(n_phases):
        a, b = edges[i], edges[i + 1]
        if phase_points is not None:
            n_i = max(MIN_POINTS_PER_PHASE, int(phase_points[i]))
        else:
            n_i = max(MIN_POINTS_PER_PHASE, int(round(grid_points * (b - a) / total)))
        part = _phase_part(problem, i, a, b, n_i, speed_cap, corners, rule, curvature_breaks)
        n_i = part.s.shape[0]
        rows.append(part.rows)
        map_parts.append(part.stage_map)
        if i < n_phases - 1:
            map_parts.append(np.full((1, 2), np.nan))
        slices.append(slice(offset, offset + n_i))
        jumps += [dataclasses.replace(jmp, stage=offset + jmp.stage) for jmp in part.jumps]
        s_parts.append(part.s)
        phase_parts.append(np.full(n_i, i))
        delta_parts.append(part.delta)
        ratio_parts.append(part.ratio)
        if i < n_phases - 1:
            delta_parts.append(np.zeros(1))
            ratio_parts.append(np.ones(1))
        p_parts.append(part.p)
        dp_parts.append(part.dp)
        ddp_parts.append(part.ddp)
        b_lo_parts.append(part.b_lo)
        b_hi_parts.append(part.b_hi)
        reach_m.append(part.reach_margin)
        reach_c.append(part.reach_contact)
        offset += n_i
    s = np.concatenate(s_parts)
    dp = np.concatenate(dp_parts)
    scale = np.linalg.norm(dp, axis=1)
    b_lo = np.concatenate(b_lo_parts)
    b_hi = np.concatenate(b_hi_parts)
    b_lo[0] = 0.0
    b_lo[-1] = 0.0
    for end, speed in ((0, problem.start.speed), (-1, problem.end.speed)):
        if speed is not None:
            b = (float(speed) / scale[end]) ** 2
            if b > b_hi[end]:
                raise SolverError(f"a boundary speed of {speed} m/s is above the speed cap {speed_cap} m/s")
            b_lo[end] = b_hi[end] = b
    phase = np.concatenate(phase_parts)
    pins = []
    for i, ph in enumerate(problem.phases):
        if ph.apex is None:
            continue
        s_apex = problem.apex_s(i)
        idx = np.flatnonzero((phase == i) & np.isclose(s, s_apex, atol=1e-9, rtol=0))
        if idx.size == 0:
            raise SolverError(f"the apex of phase {ph.name} (s = {s_apex:.4g} m) lies outside the phase")
        if problem.search.apex_speed is not None:
            lo, hi = problem.search.apex_speed
        else:
            # A fixed apex speed is met to the accuracy of the discrete phase curves, not
            # to round-off: exactly, it and a switch point over-determine a one-contact phase.
            speed = float(ph.apex.speed)
            lo, hi = speed * (1.0 - APEX_SPEED_RTOL), speed * (1.0 + APEX_SPEED_RTOL)
            pins += [(int(j), speed) for j in idx]
        for j in idx:  # an apex range from 0 m/s leaves the point's floor as it is
            b_lo[j] = max(b_lo[j], (lo / scale[j]) ** 2)
            b_hi[j] = min(b_hi[j], (hi / scale[j]) ** 2)
    moment = _moment_on_s(problem, s)
    # A moment varies along s: the rows hold c_m, so it enters at solve time.
    return FixedGrid(
        problem=problem, s=s, phase=phase, delta=np.concatenate(delta_parts), ratio=np.concatenate(ratio_parts),
        p=np.concatenate(p_parts), dp=dp, ddp=np.concatenate(ddp_parts), moment=moment, rows=tuple(rows),
        slices=tuple(slices), b_lo=b_lo, b_hi=b_hi, switch_s=tuple(switches),
        tension_limits=problem.limits.tension, corners=tuple(jumps),
        reach_margin=np.concatenate(reach_m), reach_contact=np.concatenate(reach_c),
        stage_map=np.concatenate(map_parts), apex_pins=tuple(pins),
    )
