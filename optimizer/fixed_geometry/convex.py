"""Exact effort and time on a fixed geometry, as second-order cone programs (docs/physics.md §8).

With the path, the contacts and the switch points fixed, every reaction force at a grid
point j is affine in (u_j, b_j, f_t,j) (:mod:`models.force_rows`), b = s_dot^2. The time a
stage j -> j + 1 of length delta_j takes at constant path acceleration is
``dt_j = 2 delta_j / (s_dot_j + s_dot_{j+1})``, so the trapezoid in time of the squared
forces is

    E = sum_j delta_j (|F_j|^2 + |F_{j+1}|^2) / (y_j + y_{j+1}),    y_j <= sqrt(b_j)   [N^2 s]

(F_j: every active contact's force at j stacked). A squared norm of an affine map over
a positive affine function is convex (quadratic over linear), and y <= sqrt(b) is a
convex set, so least effort is convex in (u, b, f_t, y): the optimum has y = sqrt(b)
wherever the effort depends on it. Minimum time, ``T = sum_j 2 delta_j / (y_j + y_{j+1})``
[s], is convex the same way (Verscheure, Demeulenaere, Swevers, De Schutter, Diehl, IEEE
TAC 54(10), 2009, time-optimal path tracking; Lipp & Boyd, 2014, minimum-time speed
optimisation). Both are written as second-order cone programs for Clarabel's own API:

* ``e_j >= |v|^2 / w`` with ``v = sqrt(delta_j) (F_j, F_{j+1})`` and ``w = y_j + y_{j+1}``
  is the cone ``||(2 v, e_j - w)|| <= e_j + w``;
* ``y_j^2 <= b_j`` is ``||(2 y_j, b_j - 1)|| <= b_j + 1``;
* the time of a stage, ``e_j >= 2 delta_j / w``, is ``||(2 sqrt(2 delta_j), e_j - w)|| <= e_j + w``;

next to the layer's linear rows: the dynamics ``b_{j+1} = rho_j b_j + delta_j (u_j + u_{j+1})``
(db/ds = 2u by the trapezoidal rule, second order like the NLP's trapezoidal
transcription; rho_j is a corner's jump, 1 elsewhere), every cone row and tension limit,
and bounds on b. Forces are in body weights W = M g and tensions in tau = f_t / W, so an
effort of 1 is W^2 s.

The program is kept small, every step exact (the same optimum; an interior-point method's
work per iteration grows with the rows of its KKT system, and its iterations with
degenerate rows):

* on one contact u is not a variable: the closed form u = ua + ub b + um m_y is
  substituted into the dynamics (and the roughness), its constant moved to the right-hand
  side, and u is recomputed from b in the answer;
* a surface's unilateral row f.n >= 0 is left out where f_min = 0: its two friction rows
  imply it (:attr:`models.contacts.Contact.essential_rows`);
* b >= b_lo is written as y >= sqrt(b_lo): with y^2 <= b it holds b >= b_lo, and every
  cone of the objective only gains from a larger y, so the least value is the same; one
  row instead of b >= b_lo and y >= 0;
* the effort has no quadratic term (its roughness weight is 0): P is empty.

A phase's least duration (``[[phases]] min_duration``) is not convex in the motion (the
duration is a convex function of b; a floor on it is a superlevel set). Two convex
restrictions guarantee it, so that every answer is achievable: the speed cap
s_dot <= L / T_min on the phase's points (L its length: every stage takes at least
delta_j / (L / T_min)), and the tangent plane of the duration at a reference motion (a
convex function lies above its tangents), tight where the cap is loose since the speed
of a one-contact flight varies along it. :func:`solve_with_floors` tries them in turn;
the NLP, started from the answer, then uses the exact floor. On one contact the floor
is exact and linear: the phase's b are increasing affine functions of its entry b, so
its duration falls as the entry speed rises and the floor is a bound on the entry b
(:func:`one_contact_entry_bound`).

The cone matrices keep only their nonzero entries (a coefficient that is zero for this
geometry, such as b's in the forces where the path is straight, costs the interior-point
method as much as any), so their pattern is fixed by the structure (points per phase, where
the zero-length stages lie, which points carry a tension) and by where those zeros fall. A
new geometry with the same pattern (other switch points or contact positions, the same
points per phase, on the same kind of path piece) is a data update of the same Clarabel
solver (:meth:`ConvexProgram.update`); another is set up afresh.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import SolverError
from models.force_rows import ForceRows
from optimizer.fixed_geometry.grid import FixedGrid
from optimizer.solution import Status

#: What a convex program can minimise, and the unit of its value.
CONVEX_OBJECTIVES = {"effort": "N^2 s", "time": "s"}
#: [1/m] weight of the path-acceleration roughness (a tie-breaker among equal answers,
#: as in the LP/QP layer; the reported value leaves it out). The effort is strictly convex
#: in (u, f_t) at a two-contact point and u is fixed on one contact: no tie to break.
ROUGHNESS_WEIGHT = {"effort": 0.0, "time": 1e-6}
_SETTINGS = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, "max_iter": 200,
             "presolve_enable": False, "verbose": False}


@dataclass(frozen=True)
class ConvexResult:
    """One solve of a :class:`ConvexProgram`.

    Attributes
    ----------
    status: OPTIMAL (Clarabel solved), INFEASIBLE (primal infeasible certificate), or
        MAX_ITERATIONS / FAILED.
    value: the objective [N^2 s] or [s] (NaN unless OPTIMAL), roughness left out.
    x: the layer's vector (u, b, tau) (see :class:`optimizer.fixed_geometry.lp._Program`), or None.
    duration: [s] the motion's duration from its speeds (NaN unless OPTIMAL).
    raw: Clarabel's status text.
    iterations: Clarabel's iterations.
    solve_time: [s] wall time of the solve (setup or data update included).
    """

    status: Status
    value: float
    x: np.ndarray | None
    duration: float
    raw: str
    iterations: int
    solve_time: float


def structure_of(grid: FixedGrid) -> tuple:
    """What fixes the sparsity pattern of a grid's cone program, but for where its zero coefficients fall."""
    two = tuple(r.two_contacts for r in grid.rows)
    nrows = tuple(len(r.names) for r in grid.rows)
    sizes = tuple(sl.stop - sl.start for sl in grid.slices)
    zero = tuple(np.flatnonzero(grid.delta == 0.0).tolist())
    return sizes, two, nrows, zero, grid.tension_limits is not None, tuple(np.isfinite(grid.b_hi))


def speed_caps(grid: FixedGrid, floors: Mapping[str, float]) -> np.ndarray:
    """[1/s^2 m^2] upper bound on b per point from the phases' least durations: (L / T_min)^2.

    ``floors``: phase name -> T_min [s]. Points of phases without a floor get +inf.
    """
    cap = np.full(grid.n, np.inf)
    names = [ph.name for ph in grid.problem.phases]
    for name, least in floors.items():
        if not least or least <= 0:
            continue
        if name not in names:
            raise SolverError(f"min_duration names phase {name!r}; the phases are {', '.join(names)}")
        sl = grid.slices[names.index(name)]
        length = float(grid.s[sl.stop - 1] - grid.s[sl.start])
        cap[sl] = (length / least) ** 2
    return cap


def phase_durations(grid: FixedGrid, b: np.ndarray) -> np.ndarray:
    """[s] the duration of each phase of a motion with b = s_dot^2 on the grid's points."""
    r = np.sqrt(np.maximum(b, 0.0))
    out = np.zeros(len(grid.slices))
    for i, sl in enumerate(grid.slices):
        d = grid.delta[sl.start:sl.stop - 1]
        w = r[sl.start:sl.stop - 1] + r[sl.start + 1:sl.stop]
        moving = d > 0
        out[i] = float(np.sum(2.0 * d[moving] / np.maximum(w[moving], 1e-300)))
    return out


def _essential(rows: ForceRows) -> np.ndarray:
    """Indices of a phase's force rows that the others do not imply (a surface's unilateral
    row is implied by its two friction rows where f_min = 0: :attr:`Contact.essential_rows`)."""
    keep = []
    for c, contact in enumerate(rows.contacts):
        own = np.flatnonzero(rows.row_contact == c)
        keep.extend(own[list(contact.essential_rows)].tolist())
    return np.array(sorted(keep), int)


def _one_contact(grid: FixedGrid, name: str) -> bool:
    names = [ph.name for ph in grid.problem.phases]
    return not grid.rows[names.index(name)].two_contacts


def one_contact_entry_bound(grid: FixedGrid, name: str, least: float) -> tuple[int, float]:
    """(entry point j, the largest entry b that lets one-contact phase ``name`` last ``least`` s).

    On one contact u = ua + ub b, so the trapezoidal dynamics b_{j+1} = rho_j b_j +
    delta_j (u_j + u_{j+1}) make every b of the phase an increasing affine function of the
    entry b (while 1 - delta ub > 0 and the steps keep their sign), and its duration a
    decreasing function: ``least`` holds exactly when the entry b is at most the root of
    duration(b) = least, found by bisection. An exact floor, and a linear bound.
    """
    names = [ph.name for ph in grid.problem.phases]
    i = names.index(name)
    sl = grid.slices[i]
    ua, ub, um = grid.rows[i].u_single
    m = grid.moment[sl]
    ua = ua + um * m
    d = grid.delta[sl.start:sl.stop - 1]
    rho = grid.ratio[sl.start:sl.stop - 1]
    den = 1.0 - d * ub[1:]
    a = (rho + d * ub[:-1]) / den
    c = d * (ua[:-1] + ua[1:]) / den
    hi_b = float(grid.b_hi[sl.start])

    A = np.concatenate([[1.0], np.cumprod(a)])
    C = np.zeros(A.size)
    for k in range(a.size):
        C[k + 1] = a[k] * C[k] + c[k]

    moving = np.flatnonzero(d > 0)
    after = moving + 1
    twice = 2.0 * d[moving]
    least_of, total = np.minimum.reduce, np.add.reduce  # b.min(), np.sum: the same, less wrapped

    def duration(b0: float) -> float:  # called some 50 times a cell: kept lean
        b = A * b0 + C
        if least_of(b) < 0:
            return math.inf
        r = np.sqrt(b)
        w = r[moving] + r[after]
        if w.size and least_of(w) <= 0:
            return math.inf
        return float(total(twice / w))

    if np.any(den <= 0) or np.any(a <= 0) or duration(hi_b) >= least:
        return sl.start, hi_b
    lo, hi = 0.0, hi_b
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):  # the bracket is two neighbouring numbers: no step changes it
            break
        if duration(mid) >= least:
            lo = mid
        else:
            hi = mid
    return sl.start, lo


def _tangent_rows(grid: FixedGrid, floors: Mapping[str, float], b0: np.ndarray):
    """Per floored phase, the tangent restriction of its floor at b0, as ``row . b[cols] <= h``.

    The phase's duration h(b) = sum_j 2 delta_j / (sqrt b_j + sqrt b_{j+1}) is convex in b
    (one over a positive concave function), so it lies above its tangent plane at any b0:
    ``h(b0) + grad h(b0) . (b - b0) >= T_min`` is linear in b and guarantees h(b) >= T_min.
    """
    names = [ph.name for ph in grid.problem.phases]
    floor_b = np.maximum(b0, 1e-12)
    r = np.sqrt(floor_b)
    for name, least in floors.items():
        sl = grid.slices[names.index(name)]
        cols = np.arange(sl.start, sl.stop)
        d = grid.delta[sl.start:sl.stop - 1]
        w = r[sl.start:sl.stop - 1] + r[sl.start + 1:sl.stop]
        term = np.where(d > 0, 2.0 * d / np.maximum(w, 1e-300), 0.0)
        dterm = np.where(d > 0, -2.0 * d / np.maximum(w, 1e-300) ** 2, 0.0)  # d term / d w
        grad = np.zeros(cols.size)
        grad[:-1] += dterm / (2.0 * r[sl.start:sl.stop - 1])
        grad[1:] += dterm / (2.0 * r[sl.start + 1:sl.stop])
        value = float(term.sum())
        # value + grad . (b - b0) >= T  <=>  -grad . b <= value - grad . b0 - T
        yield -grad, cols, value - float(grad @ floor_b[cols]) - least


def solve_with_floors(grid: FixedGrid, objective: str = "effort", floors: Mapping[str, float] | None = None,
                      rounds: int = 2) -> tuple[ConvexResult, str]:
    """The best answer this module can certify under the phases' least durations.

    First without the floors: where every floor holds already, that is the exact optimum.
    Else the tangent restriction at that motion (:func:`_tangent_rows`), repeated at each
    new answer (each one meets the floors, and each is no worse than the last), and the
    speed cap of :func:`speed_caps` where the first tangent has no answer.

    A floor on a one-contact phase is exact instead (:func:`one_contact_entry_bound`): where
    every floor is of that kind, one program answers.

    Returns the result and how the floors were met: "none" (no floor), "exact", "free" (not
    binding), "tangent", "cap"; or the infeasible / failed result and "free" (no motion
    with the floors, exact, or even without them) or "restricted" (only the restrictions
    have none).
    """
    floors = {k: float(v) for k, v in (problem_floors(grid.problem) if floors is None else floors).items()
              if v and v > 0}
    if not floors:
        return ConvexProgram(grid, objective, {}).solve(), "none"
    if all(_one_contact(grid, k) for k in floors):
        res = ConvexProgram(grid, objective, floors).solve()
        return res, "exact" if res.status == Status.OPTIMAL else "free"
    free = ConvexProgram(grid, objective, {}).solve()
    if free.status != Status.OPTIMAL:
        return free, "free"
    names = [ph.name for ph in grid.problem.phases]
    b_of = lambda res: res.x[grid.n:2 * grid.n]  # noqa: E731
    if all(phase_durations(grid, b_of(free))[names.index(k)] >= v for k, v in floors.items()):
        return free, "free"
    best, how = None, "restricted"
    ref = b_of(free)
    for _ in range(max(1, rounds)):
        res = ConvexProgram(grid, objective, floors, reference_b=ref).solve()
        if res.status != Status.OPTIMAL:
            break
        if best is None or res.value <= best.value:
            best, how = res, "tangent"
        ref = b_of(res)
    if best is None:
        cap = ConvexProgram(grid, objective, floors).solve()
        if cap.status == Status.OPTIMAL:
            best, how = cap, "cap"
            res = ConvexProgram(grid, objective, floors, reference_b=b_of(cap)).solve()
            if res.status == Status.OPTIMAL and res.value <= cap.value:
                best, how = res, "tangent"
        else:
            return cap, "restricted"
    return best, how


def problem_floors(problem: Any) -> dict[str, float]:
    """Phase name -> its ``min_duration`` [s], for the phases that set one."""
    return {ph.name: float(ph.min_duration) for ph in problem.phases if getattr(ph, "min_duration", None)}


@dataclass(frozen=True)
class _Csc:
    """A compressed-column matrix in Clarabel's own layout (``data``, ``indices``, ``indptr``,
    ``shape``): what its Python interface reads of a ``scipy.sparse.csc_matrix``, made here
    with numpy alone. ``scipy.sparse`` costs 0.2-0.5 s to import (it loads most of numpy's
    optional submodules), and a search or a cell's motion needs it for nothing else."""

    data: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    shape: tuple[int, int]
    #: sorted row indices within each column, no duplicates (Clarabel asks)
    has_canonical_format: bool = True

    @property
    def nnz(self) -> int:
        return int(self.data.size)

    def to_scipy(self) -> Any:
        """The same matrix as a ``scipy.sparse.csc_matrix`` (for a Clarabel that takes no other)."""
        import scipy.sparse as sp  # only where this Clarabel refuses the matrix as it is (see the class)

        return sp.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)


def _csc(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, shape: tuple[int, int]) -> _Csc:
    """The compressed-column form of triplets, as ``scipy.sparse.csc_matrix((vals, (rows,
    cols)))`` followed by ``sum_duplicates`` (the cone programs' triplets meet at most in
    pairs: the same bits); an explicit zero is kept in the pattern, so that a data update of
    the same structure fits."""
    rows = np.asarray(rows, np.int64)
    cols = np.asarray(cols, np.int64)
    vals = np.asarray(vals, float)
    order = np.lexsort((rows, cols))  # by column, then row; stable among duplicates
    r, c, v = rows[order], cols[order], vals[order]
    if r.size:
        first = np.concatenate([[True], (r[1:] != r[:-1]) | (c[1:] != c[:-1])])
        if not first.all():
            starts = np.flatnonzero(first)
            v = np.add.reduceat(v, starts)
            r, c = r[starts], c[starts]
    indptr = np.zeros(shape[1] + 1, np.int64)
    np.cumsum(np.bincount(c, minlength=shape[1]), out=indptr[1:])
    return _Csc(v, r, indptr, (int(shape[0]), int(shape[1])))


class _Builder:
    """Triplets of the constraint matrix A (s = b - A x) and the cone list, row by row."""

    def __init__(self) -> None:
        self.ri: list[np.ndarray] = []
        self.ci: list[np.ndarray] = []
        self.vv: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.rows = 0
        self._shift_rows: list[np.ndarray] = []
        self._shift_vals: list[np.ndarray] = []

    def block(self, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> None:
        self.ri.append(np.asarray(rows, int).ravel())
        self.ci.append(np.asarray(cols, int).ravel())
        self.vv.append(np.asarray(vals, float).ravel())

    def rhs(self, values: np.ndarray) -> np.ndarray:
        """Reserve len(values) rows with right-hand side ``values``; their row indices."""
        values = np.asarray(values, float).ravel()
        idx = self.rows + np.arange(values.size)
        self.b.append(values)
        self.rows += values.size
        return idx

    def shift(self, rows: np.ndarray, values: np.ndarray) -> None:
        """Add ``values`` to the right-hand side of rows ``rows`` (a substituted constant)."""
        self._shift_rows.append(np.asarray(rows, int).ravel())
        self._shift_vals.append(np.asarray(values, float).ravel())

    def apply_shifts(self, bvec: np.ndarray) -> None:
        if self._shift_rows:
            np.add.at(bvec, np.concatenate(self._shift_rows), np.concatenate(self._shift_vals))


class _Layout:
    """Where a cone program keeps its unknowns: u at the two-contact points (on one contact u
    is the closed form ``ua + ub b + um m``, substituted), then b (N), tau (one per two-contact
    point), y (N) and e (one per stage of nonzero length)."""

    def __init__(self, grid: FixedGrid, t_index: np.ndarray, stages: np.ndarray) -> None:
        n = grid.n
        two = t_index >= 0
        nu = int(two.sum())
        self.n, self.two, self.stages = n, two, stages
        self.ucol = np.where(two, np.cumsum(two) - 1, -1)
        self.tcol = np.where(two, t_index - 2 * n + nu + n, -1)
        self.b0, self.y0 = nu, 2 * nu + n
        self.e0 = self.y0 + n
        self.nx = self.e0 + stages.size
        # the closed form on one contact, per point (zeros on two contacts)
        ua, ub = np.zeros(n), np.zeros(n)
        for rows, sl in zip(grid.rows, grid.slices, strict=True):
            if not rows.two_contacts:
                a, bb, um = rows.u_single
                ua[sl] = a + um * grid.moment[sl]
                ub[sl] = bb
        self.ua, self.ub = ua, ub

    def u(self, j: np.ndarray) -> np.ndarray:
        return self.ucol[j]

    def b(self, j: np.ndarray) -> np.ndarray:
        return self.b0 + np.asarray(j)

    def t(self, j: np.ndarray) -> np.ndarray:
        return self.tcol[j]

    def y(self, j: np.ndarray) -> np.ndarray:
        return self.y0 + np.asarray(j)

    def e(self, js: np.ndarray) -> np.ndarray:
        return self.e0 + np.searchsorted(self.stages, js)

    def u_affine(self, j: np.ndarray, coef: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``coef * u_j`` as ``coefs * x[cols] + const``: u_j's own column on two contacts,
        b_j's with ``coef * ub_j`` and the constant ``coef * ua_j`` on one."""
        two = self.two[j]
        cols = np.where(two, self.ucol[j], self.b0 + j)
        return cols, np.where(two, coef, coef * self.ub[j]), np.where(two, 0.0, coef * self.ua[j])

    def u_terms(self, bld: _Builder, rows: np.ndarray, j: np.ndarray, coef: np.ndarray) -> None:
        """Add ``coef * u_j`` to rows ``rows`` of A (a one-contact constant to their right-hand side)."""
        cols, coefs, const = self.u_affine(j, coef)
        bld.block(rows, cols, coefs)
        bld.shift(rows, -const)

    def full_x(self, x: np.ndarray) -> np.ndarray:
        """The answer in the layer's layout (u (N), b (N), tau): see :mod:`optimizer.fixed_geometry.lp`."""
        b = x[self.b0:self.b0 + self.n]
        u = self.ua + self.ub * b
        u[self.two] = x[:self.b0]
        return np.concatenate([u, b, x[self.b0 + self.n:self.y0]])


class ConvexProgram:
    """The cone program of a grid: least effort or least time, re-solvable with new data.

    Parameters
    ----------
    grid: a :class:`FixedGrid` (``build_grid``), its switch points on grid points.
    objective: ``"effort"`` [N^2 s] or ``"time"`` [s].
    floors: phase name -> least duration [s] (default the problem's ``min_duration``s),
        imposed by the speed cap of the module docstring.

    :meth:`solve` solves it; :meth:`update` takes another grid of the same
    :func:`structure_of` and re-solves with the new data only (where its zero coefficients
    fall in the same places: module docstring).
    """

    def __init__(self, grid: FixedGrid, objective: str = "effort", floors: Mapping[str, float] | None = None,
                 reference_b: np.ndarray | None = None):
        if objective not in CONVEX_OBJECTIVES:
            raise SolverError(f"unknown convex objective {objective!r}; known: {', '.join(CONVEX_OBJECTIVES)}")
        self.objective = objective
        self.floors = {k: float(v) for k, v in (problem_floors(grid.problem) if floors is None else floors).items()
                       if v and v > 0}
        self.reference_b = reference_b
        self._solver: Any = None
        self._load(grid)

    # -- layout -----------------------------------------------------------------

    def _load(self, grid: FixedGrid) -> None:
        n = grid.n
        weight = grid.problem.body.mass * grid.problem.body.gravity
        t_index, _ = grid.tension_columns()
        stages = np.flatnonzero(grid.delta > 0.0)
        # -- the columns: u at two-contact points only (on one contact u = ua + ub b + um m
        # is substituted: module docstring), then b, tau, y, e
        lay = _Layout(grid, t_index, stages)
        bld = _Builder()
        # -- equalities: the dynamics b_{j+1} - rho_j b_j - delta_j (u_j + u_{j+1}) = 0, a
        # one-contact u replaced by its closed form (its constant moved to the right-hand side)
        k = np.arange(n - 1)
        r = bld.rhs(np.zeros(n - 1))
        bld.block(np.concatenate([r, r]), lay.b(np.concatenate([k + 1, k])),
                  np.concatenate([np.ones(n - 1), -grid.ratio]))
        mv = grid.delta > 0  # a stage of zero length (a switch, a corner) reads no u
        for end in (k[mv], k[mv] + 1):
            lay.u_terms(bld, r[mv], end, -grid.delta[mv])
        n_eq = n - 1
        # -- bounds on b: the grid's, the floors' (module docstring); where b is fixed
        # (start, end, apex), b and y = sqrt(b) are equalities: a pair of opposite
        # inequalities has no interior, which slows an interior-point method down
        exact = {k: v for k, v in self.floors.items() if _one_contact(grid, k)}
        rest = {k: v for k, v in self.floors.items() if k not in exact}
        caps = grid.b_hi.copy()
        for name, least in exact.items():
            j, bound = one_contact_entry_bound(grid, name, least)
            caps[j] = min(caps[j], bound)
        if self.reference_b is None:
            caps = np.minimum(caps, speed_caps(grid, rest))
        b_lo = grid.b_lo.copy()
        if np.any(b_lo > caps * (1 + 1e-12)):
            j = int(np.argmax(b_lo - caps))
            self._infeasible_bounds = (f"the bound a min_duration floor sets at {grid.where(j)} is below the "
                                       "speed the problem fixes there")
        else:
            self._infeasible_bounds = None
        caps = np.maximum(caps, b_lo)
        fixed = caps <= b_lo * (1 + 1e-12) + 1e-15
        jf = np.flatnonzero(fixed)
        r = bld.rhs(b_lo[jf])
        bld.block(r, lay.b(jf), np.ones(jf.size))
        r = bld.rhs(np.sqrt(b_lo[jf]))
        bld.block(r, lay.y(jf), np.ones(jf.size))
        n_eq += 2 * jf.size
        # -- inequalities (s = b - A x >= 0): the force rows the others do not imply
        n_ineq = 0
        for rows, sl in zip(grid.rows, grid.slices, strict=True):
            keep = _essential(rows)
            idx = np.arange(sl.start, sl.stop)
            n_r = keep.size
            base = (rows.c0[:, keep] + rows.cm[:, keep] * grid.moment[idx][:, None]) / weight
            r = bld.rhs(base).reshape(idx.size, n_r)
            j = np.repeat(idx[:, None], n_r, axis=1)
            if rows.two_contacts:
                bld.block(r, lay.u(j), -rows.cu[:, keep] / weight)
                bld.block(r, lay.t(j), -rows.ct[:, keep])
            bld.block(r, lay.b(j), -rows.cb[:, keep] / weight)
            n_ineq += r.size
            if rows.two_contacts and grid.tension_limits is not None:
                lo, hi = grid.tension_limits
                for sign, bound in ((-1.0, -lo), (1.0, hi)):
                    r = bld.rhs(np.full(idx.size, bound / weight))
                    bld.block(r, lay.t(idx), np.full(idx.size, sign))
                    n_ineq += idx.size
        if self.reference_b is not None:
            for row, cols, h in _tangent_rows(grid, rest, self.reference_b):
                r = bld.rhs(np.array([h]))
                bld.block(np.full(cols.size, r[0]), lay.b(cols), row)
                n_ineq += 1
        # b >= b_lo as y >= sqrt(b_lo): with y^2 <= b below it holds b >= b_lo, and a larger
        # y never hurts a cone of the objective, so (u, b, tau) may be the same; one row, not
        # the two of b >= b_lo and y >= 0
        jj = np.flatnonzero(~fixed)
        r = bld.rhs(-np.sqrt(b_lo[jj]))
        bld.block(r, lay.y(jj), -np.ones(jj.size))
        finite = jj[np.isfinite(caps[jj])]
        r = bld.rhs(caps[finite])
        bld.block(r, lay.b(finite), np.ones(finite.size))
        n_ineq += jj.size + finite.size
        cones_lin = (n_eq, n_ineq)
        # -- y_j^2 <= b_j: (b + 1, 2 y, b - 1) in the second-order cone (b not fixed)
        r = bld.rhs(np.tile([1.0, 0.0, -1.0], jj.size)).reshape(jj.size, 3)
        bld.block(r, np.column_stack([lay.b(jj), lay.y(jj), lay.b(jj)]), np.tile([-1.0, -2.0, -1.0], (jj.size, 1)))
        soc: list[int] = [3] * jj.size
        # -- the stages: e_j >= |v|^2 / (y_j + y_{j+1}), phase by phase (stages in grid order)
        for ph, (rows, sl) in enumerate(zip(grid.rows, grid.slices, strict=True)):
            js = stages[grid.phase[stages] == ph]
            if js.size == 0:
                continue
            K = js.size
            w = np.column_stack([lay.e(js), lay.y(js), lay.y(js + 1)])
            if self.objective == "effort":
                forces = list(rows.force.values())
                m = 2 * len(forces)  # components of one node's forces
                dim = 2 + 2 * m
                scale = 2.0 * np.sqrt(grid.delta[js])
                rhs = np.zeros((K, dim))
                # v's components in the order (node j then j + 1, force, x then z), each a
                # column of (K, m): its constant, and its coefficients of u, b and tau
                nodes = (js, js + 1)
                terms = ("c0", "cm", "cu", "cb", "ct") if rows.two_contacts else ("c0", "cm", "cb")
                v = {t: np.concatenate([f[t][node - sl.start] for node in nodes for f in forces], axis=1)
                     for t in terms}
                at = np.concatenate([np.repeat(node[:, None], m, axis=1) for node in nodes], axis=1)
                rhs[:, 1:-1] = scale[:, None] * ((v["c0"] + v["cm"] * grid.moment[at]) / weight)
                r = bld.rhs(rhs).reshape(K, dim)
                bld.block(np.repeat(r[:, :1], 3, axis=1), w, np.full((K, 3), -1.0))
                inner = r[:, 1:-1]
                if rows.two_contacts:
                    bld.block(inner, lay.u(at), -scale[:, None] * (v["cu"] / weight))
                    bld.block(inner, lay.t(at), -scale[:, None] * v["ct"])
                bld.block(inner, lay.b(at), -scale[:, None] * (v["cb"] / weight))
                bld.block(np.repeat(r[:, -1:], 3, axis=1), w, np.tile([-1.0, 1.0, 1.0], (K, 1)))
            else:
                dim = 3
                rhs = np.column_stack([np.zeros(K), 2.0 * np.sqrt(2.0 * grid.delta[js]), np.zeros(K)])
                r = bld.rhs(rhs).reshape(K, 3)
                bld.block(np.repeat(r[:, :1], 3, axis=1), w, np.full((K, 3), -1.0))
                bld.block(np.repeat(r[:, 2:], 3, axis=1), w, np.tile([-1.0, 1.0, 1.0], (K, 1)))
            soc += [dim] * K
        vals = np.concatenate(bld.vv)
        nonzero = vals != 0.0  # e.g. b's coefficients in the forces where the path is straight (p'' = 0)
        A = _csc(np.concatenate(bld.ri)[nonzero], np.concatenate(bld.ci)[nonzero], vals[nonzero],
                 (bld.rows, lay.nx))
        bvec = np.concatenate(bld.b)
        bld.apply_shifts(bvec)
        q = np.zeros(lay.nx)
        q[lay.e0:] = 1.0
        P = self._roughness(grid, lay, q)
        self.grid, self.weight, self.t_index, self.nx = grid, weight, t_index, lay.nx
        self.layout, self.stages = lay, stages
        self._A, self._b, self._q, self._P = A, bvec, q, P
        self._cones = (cones_lin, soc)

    def _roughness(self, grid: FixedGrid, lay: _Layout, q: np.ndarray) -> Any:
        """Upper triangle of P: weight * sum ((u_{j+1} - u_j) / g)^2 / delta_j (inside a phase),
        a one-contact u in its closed form (its constant's cross term added to ``q``); none
        where the weight is 0."""
        if ROUGHNESS_WEIGHT[self.objective] == 0.0:
            return _csc(np.zeros(0), np.zeros(0), np.zeros(0), (lay.nx, lay.nx))
        g = grid.problem.body.gravity
        j = np.flatnonzero((grid.delta > 0) & (grid.phase[:-1] == grid.phase[1:]))
        j = j[j + 1 < grid.n]
        w = ROUGHNESS_WEIGHT[self.objective] / (g * g * grid.delta[j])
        # u_{j+1} - u_j = c + coef . x[cols], one column per end
        ends, signs = np.concatenate([j + 1, j]), np.concatenate([np.ones(j.size), -np.ones(j.size)])
        cols, coefs, const = lay.u_affine(ends, signs)
        cols = cols.reshape(2, j.size).T
        coefs = coefs.reshape(2, j.size).T
        const = const.reshape(2, j.size).sum(axis=0)
        # 1/2 x' P x + q' x = w (c + g . x)^2 up to a constant: P += 2 w g g', q += 2 w c g
        ii = np.repeat(cols, 2, axis=1)
        kk = np.tile(cols, (1, 2))
        vals = 2.0 * w[:, None] * np.repeat(coefs, 2, axis=1) * np.tile(coefs, (1, 2))
        upper = ii <= kk
        np.add.at(q, cols.ravel(), (2.0 * w * const)[:, None].repeat(2, axis=1).ravel() * coefs.ravel())
        return _csc(ii[upper], kk[upper], vals[upper], (lay.nx, lay.nx))

    # -- solving ----------------------------------------------------------------

    def _make_solver(self) -> Any:
        import clarabel  # the solver's library: loaded when a cone program is solved

        (n_eq, n_ineq), soc = self._cones
        cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(n_ineq)]
        cones += [clarabel.SecondOrderConeT(d) for d in soc]
        settings = clarabel.DefaultSettings()
        for k, v in _SETTINGS.items():
            setattr(settings, k, v)
        try:
            return clarabel.DefaultSolver(self._P, self._q, self._A, self._b, cones, settings)
        except (AttributeError, TypeError, ValueError):  # a Clarabel that takes scipy's matrices only
            return clarabel.DefaultSolver(self._P.to_scipy(), self._q, self._A.to_scipy(), self._b, cones, settings)

    def update(self, grid: FixedGrid) -> ConvexResult:
        """Load a grid of the same structure and solve again (data update, no new setup).

        A grid of another structure, or whose zero coefficients fall elsewhere (module
        docstring), is set up afresh.
        """
        old = (self._A.indptr, self._A.indices, self._P.indptr, self._P.indices, self._cones)
        self._load(grid)
        same = (self._solver is not None and np.array_equal(old[0], self._A.indptr)
                and np.array_equal(old[1], self._A.indices) and np.array_equal(old[2], self._P.indptr)
                and np.array_equal(old[3], self._P.indices) and old[4] == self._cones)
        if same:
            started = time.perf_counter()
            self._solver.update(P=self._P.data, q=self._q, A=self._A.data, b=self._b)
            return self._finish(started)
        self._solver = None
        return self.solve()

    def solve(self) -> ConvexResult:
        """Solve (setting the solver up on first use)."""
        started = time.perf_counter()
        if self._infeasible_bounds is not None:
            return ConvexResult(Status.INFEASIBLE, math.nan, None, math.nan, "bounds", 0, 0.0)
        if self._solver is None:
            self._solver = self._make_solver()
        return self._finish(started)

    def _finish(self, started: float) -> ConvexResult:
        if self._infeasible_bounds is not None:
            return ConvexResult(Status.INFEASIBLE, math.nan, None, math.nan, "bounds", 0, 0.0)
        sol = self._solver.solve()
        raw = str(sol.status).split(".")[-1]
        wall = time.perf_counter() - started
        status = clarabel_status(sol.status)
        if status == Status.OPTIMAL:
            x = np.asarray(sol.x, float)
            e = x[self.layout.e0:]
            scale = self.weight**2 if self.objective == "effort" else 1.0
            value = float(e.sum()) * scale
            full = self.layout.full_x(x)
            y = np.sqrt(np.maximum(full[self.grid.n:2 * self.grid.n], 0.0))
            d = self.grid.delta
            moving = d > 0
            duration = float(np.sum(2.0 * d[moving] / np.maximum(y[:-1] + y[1:], 1e-300)[moving]))
            return ConvexResult(Status.OPTIMAL, value, full, duration, raw, int(sol.iterations), wall)
        return ConvexResult(status, math.nan, None, math.nan, raw, int(sol.iterations), wall)


def clarabel_status(code: Any) -> Status:
    """Our :class:`Status` of a ``clarabel.SolverStatus`` (read by its enum, not its text):
    Solved and AlmostSolved (solved to Clarabel's reduced tolerances) are OPTIMAL, a primal
    infeasibility certificate (or almost one) INFEASIBLE, the iteration and time limits
    MAX_ITERATIONS and TIME_LIMIT, anything else (dual infeasible, numerical error,
    insufficient progress) FAILED."""
    import clarabel  # the solver's library, loaded by the solve whose status this reads

    S = clarabel.SolverStatus
    table = {S.Solved: Status.OPTIMAL, S.AlmostSolved: Status.OPTIMAL, S.PrimalInfeasible: Status.INFEASIBLE,
             S.AlmostPrimalInfeasible: Status.INFEASIBLE, S.MaxIterations: Status.MAX_ITERATIONS,
             S.MaxTime: Status.TIME_LIMIT}
    return table.get(code, Status.FAILED)


__all__ = ["CONVEX_OBJECTIVES", "ConvexProgram", "ConvexResult", "clarabel_status", "one_contact_entry_bound",
           "phase_durations", "problem_floors", "solve_with_floors", "speed_caps", "structure_of"]
