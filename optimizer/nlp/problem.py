"""The multi-phase direct-collocation NLP, in CasADi, solved by IPOPT (SPEC section 9).

Mathematics
-----------
The CoM moves on the problem's path ``p(s)`` with state ``(s, sdot)`` at the
nodes of each *stage* (a phase, or a piece of one cut at an apex or at a break
of a piecewise path: every stage lies on one analytic piece of path, see
:mod:`optimizer.nlp.layout`). Stage ``j`` has a free duration ``T_j`` and ``n_j``
nodes evenly spaced in time, ``h_j = T_j/(n_j - 1)``.

- Dynamics, trapezoidal: ``s_{i+1} - s_i = h/2 (sdot_i + sdot_{i+1})``,
  ``sdot_{i+1} - sdot_i = h/2 (u_i + u_{i+1})``; Hermite-Simpson adds midpoint
  states by Hermite interpolation and Simpson's rule, with controls at the
  midpoints.
- Two-contact stages: the path acceleration ``u`` and the tension ``f_t`` are free
  at every node; the reaction forces come from the planar Multi-Contact Matrix
  (SPEC section 6, :func:`models.multicontact.planar_reaction_forces`).
- One-contact stages: ``u`` is the closed form of SPEC section 4. It is imposed as
  the moment balance ``(c - p) x M (p' u + p'' sdot^2 + g_vec) = m_y`` at every node,
  which is the closed form multiplied by its denominator ``r x p'``; the normalised
  denominator (the sine of the angle of attack,
  :func:`models.single_contact.attack_denominator`) keeps the sign it has in the
  starting trajectory and stays at least :attr:`NlpOptions.attack_margin` away from
  zero. Nothing is ever divided by a quantity that can vanish, so no NaN or inf can
  reach IPOPT.
- At every node (and Hermite-Simpson midpoint): every row ``G f <= h`` of every
  active contact's force set (friction cone, unilateral and ``f_max``, or the grasp
  box; :meth:`models.contacts.Contact.rows`), reach ``|p - c| <= max_reach``,
  tension bounds (the actor's strength).
- Links between stages: ``s`` and ``sdot`` continuous, except across a polyline
  corner, where the declared corner rule sets the jump of ``sdot`` (SPEC 10.3).
- Boundary conditions, fixed or free switch points, apex place and speed (fixed
  or free within ``[search] apex_speed``), contact positions free within their
  boxes or along their segments.
- Objective terms, in SI units: effort ``int sum_i |f_i|^2 dt`` [N^2 s], tension
  ``int f_t^2 dt`` [N^2 s], acceleration ``int |a_com|^2 dt`` [m^2/s^3], time
  [s], fit ``int (|v| - v_ref(s))^2 ds`` [m^3/s^2]; a ``weighted`` objective is
  ``sum weight * term``; ``tension_rate_weight`` w [1/(N/s)^2] adds
  ``w (M g)^2 int (df_t/dt)^2 dt`` [N^2 s], so that w weighs seconds of rate against
  seconds of effort per squared body weight (the fixed-geometry layer's reading).
  Integrals use the transcription's own quadrature.

With a prescribed ``[motion]`` the state is fixed and only the tensions are
free: the NLP is then a (convex) QP, solved the same way.

Build once, solve many times: :func:`build_nlp` returns a :class:`BuiltNlp`
whose variables and constraints are named blocks (``built.describe()``), and
:func:`solve_nlp` runs it from a warm start (any solver's Solution) or from the
NLP's own cold guess. Collocation holds the force sets at the nodes only; the
answer is re-checked densely between them (:mod:`optimizer.nlp.result`), and a row
short there is tightened at its neighbouring nodes and the NLP solved again from
its answer (``NlpOptions.dense_rounds``). :func:`solve_problem` does both steps
and the searches over starts and stage layouts.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
import threading
import time
from collections.abc import Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from models.contacts import GRASP, Contact
from models.corners import corner_impulse, corner_ratio, corner_terms
from models.errors import McsynthError, SolverError
from models.moment import moment_about_com
from models.multicontact import planar_reaction_forces
from models.paths import Polyline
from models.single_contact import (
    attack_denominator,
    com_acceleration,
    cross_y,
    reaction_force,
)
from optimizer.nlp.layout import (
    Layout,
    Stage,
    StageStart,
    Trajectory,
    closed_form_u,
    cold_trajectory,
    hs_midpoints,
    make_layout,
    motion_trajectory,
    moved_contacts,
    stage_geometry,
    stage_starts,
    trajectory_from_solution,
)
from optimizer.nlp.native_output import captured
from optimizer.nlp.result import (
    Points,
    StageValues,
    build_samples,
    cone_violations,
    dense_states,
    describe_point,
    evaluate,
    node_points,
    worst_constraints,
)
from optimizer.runtime.interrupt import raised_after
from optimizer.solution import Failure, Metrics, Objective, Samples, Solution, SolveInfo, Start, Status, Transition
from problems import MAX_PHASE_DURATION_S

logger = logging.getLogger(__name__)

TRANSCRIPTIONS = ("trapezoidal", "hermite_simpson")
#: where optimizer.solve takes the NLP's initial guess from (NlpOptions.start)
STARTS = ("recursion", "qp", "none")
GRAPHS = ("sx", "mx")
OBJECTIVE_UNITS = {
    "effort": "N^2 s",
    "tension": "N^2 s",
    "acceleration": "m^2/s^3",
    "time": "s",
    "fit": "m^3/s^2",
}
#: [s] bounds of every stage's duration: a stage may shrink to almost nothing where a
#: free switch point wants it to, and no maneuver of this tool lasts minutes.
DURATION_MIN = 1e-3
DURATION_MAX = MAX_PHASE_DURATION_S
#: [s] least duration of a sliver stage (between a free switch and a corner on it,
#: :class:`optimizer.nlp.layout.Stage`): at walking speeds a switch within a nanometre of
#: the corner, where the phase curves cross on the corner itself (IPOPT's bound relaxation
#: may take it a little below zero; the samples read it as zero, see _stage_values).
SLIVER_DURATION_MIN = 1e-9
#: [m/s per unit s] upper bound of sdot: far above any human or robot CoM speed.
SDOT_MAX = 50.0
#: [m] least distance between a free contact's reachable positions and the path, or
#: between the two contacts of a stage; below it the dynamics are singular.
MIN_CLEARANCE = 1e-3
#: [m] room below ``max_reach`` that a stage's farthest reach must leave for its reach rows
#: to be left out of the NLP as never binding (:func:`_reach_never_binds`).
REACH_SCREEN_MARGIN = 1e-3
#: Dense re-check tolerance, per unit body weight (the schema's 1e-6 M g, with room).
DENSE_TOLERANCE_PER_WEIGHT = 0.5e-6
#: Largest back-off [N] per unit body weight added to a row in one refinement round.
MAX_BACKOFF_PER_WEIGHT = 0.05

#: IPOPT settings of the first attempt of a solve (``NlpOptions.fast_first``): the probing
#: barrier oracle (the default quality-function oracle solves the KKT system several
#: times an iteration) and MUMPS without its own scaling of the (already scaled) KKT
#: system. On the shipped problems: the same or fewer iterations, 20-30 % less time. On
#: hard problems (an infeasible fixed-switch leap) they can stall, hence the cap below
#: and the fallback to IPOPT's defaults.
FAST_IPOPT = {"mu_oracle": "probing", "mumps_scaling": 0, "mumps_permuting_scaling": 0}
#: [s] cap of the first attempt, in CPU time (IPOPT's max_cpu_time: the same attempt ends
#: the same way on a busy machine, where a wall-time cap cut off solves that were going
#: well and solved them again with the defaults): this much, or 1 ms per variable if more.
FAST_WALL_MIN = 1.0
FAST_WALL_PER_VARIABLE = 1e-3
#: Least relative gain of the objective for :func:`_explore` to look further: a move of a
#: switch across a break that gains less is kept, but ends the exploration (on a zigzag
#: walk, every corner's other side gains a few parts in a million, each costing a build
#: and a solve: ten of them took 16-37 s under load on five footholds).
EXPLORE_GAIN = 1e-4
#: Builds :func:`_explore` may try, per free switch of the problem.
EXPLORE_TRIES_PER_SWITCH = 2
#: IPOPT ends that are an answer; any other end of a first attempt is solved again.
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

# IPOPT return statuses -> ours; anything unlisted is "failed".
_STATUS = {
    "Solve_Succeeded": Status.OPTIMAL,
    "Solved_To_Acceptable_Level": Status.FEASIBLE,
    "Feasible_Point_Found": Status.FEASIBLE,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.MAX_ITERATIONS,
    "Maximum_CpuTime_Exceeded": Status.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": Status.TIME_LIMIT,
}


# ---------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------


def _bad(name: str, rule: str, value: Any) -> SolverError:
    return SolverError(f"solver option {name} {rule}, got {value!r}")


@dataclass(frozen=True)
class NlpOptions:
    """Settings of the NLP: the problem's ``[solver]`` table plus tool settings.

    Parameters
    ----------
    transcription: ``"trapezoidal"`` or ``"hermite_simpson"``.
    nodes_per_phase: collocation nodes per phase (>= 2); a phase cut into stages
        shares them (one more per cut).
    tolerance: IPOPT ``tol`` (> 0) on the scaled NLP.
    max_iterations: IPOPT ``max_iter`` (>= 1), over all refinement rounds.
    max_wall_time: [s] IPOPT ``max_wall_time`` (> 0) of each IPOPT run.
    graph: ``"sx"`` (expression graph expanded to scalars: fast) or ``"mx"``.
    verbose: let IPOPT print its log.
    attack_margin: [-] least |sin(angle of attack)| in one-contact stages, in (0, 1).
    dense_per_interval: sub-samples per collocation interval in the dense re-check.
    dense_rounds: refinement rounds: after a solve whose dense re-check finds a cone
        violated between nodes, the rows at those nodes are tightened by the
        violation and the NLP is solved again from its answer (0 disables).
    ipopt: further IPOPT options, passed as given (e.g. ``{"mu_strategy": "adaptive"}``).
    min_phase_duration: phase name -> [s] least duration of that phase (default none:
        every stage may shrink to :data:`DURATION_MIN`; a minimum-effort leap then
        shortens its one-contact flight to almost nothing, since two contacts share the
        load).
    multistart: :func:`solve_problem` given a warm start also solves from the built-in
        guess and keeps the better optimum (local optima differ where a phase switch can
        sit on either side of an infeasible stretch, as in the leap).
    explore_breaks: :func:`solve_problem` tries moving every free phase switch that ends
        up on a break of the path (where the stage layout pins it) to the other side of
        the break, and keeps any improvement (see :func:`solve_problem`).
    fast_first: solve first with :data:`FAST_IPOPT` under a short CPU-time cap, and
        again from the same start with IPOPT's default barrier settings if that attempt
        does not end in an answer (``solve.attempts`` lists both). Off where ``ipopt``
        sets any of those options itself.
    start: where :func:`optimizer.solve` given no warm start takes the initial guess from:
        ``"recursion"`` (the search over switch places and placements where it applies,
        else the recursion baseline), ``"qp"`` (the fixed-geometry feasibility LP) or
        ``"none"`` (the built-in guess).
    search: with ``start="recursion"``, run the search (:mod:`optimizer.search`) where it applies.
    scheduler: a Dask scheduler address (or ``distributed.Client``) for the search's cells;
        None: a local process pool.
    """

    transcription: str = "trapezoidal"
    nodes_per_phase: int = 100
    tolerance: float = 1e-8
    max_iterations: int = 3000
    max_wall_time: float = 60.0
    graph: str = "sx"
    verbose: bool = False
    attack_margin: float = 0.02
    dense_per_interval: int = 4
    dense_rounds: int = 3
    ipopt: Mapping[str, Any] = field(default_factory=dict)
    min_phase_duration: Mapping[str, float] = field(default_factory=dict)
    multistart: bool = False
    explore_breaks: bool = True
    fast_first: bool = True
    start: str = "recursion"
    search: bool = True
    scheduler: Any = None

    def __post_init__(self) -> None:
        if self.transcription not in TRANSCRIPTIONS:
            raise _bad("transcription", f"must be one of {', '.join(TRANSCRIPTIONS)}", self.transcription)
        integers = (("nodes_per_phase", 2), ("max_iterations", 1), ("dense_per_interval", 1), ("dense_rounds", 0))
        for name, low in integers:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise _bad(name, f"must be an integer >= {low}", value)
            object.__setattr__(self, name, int(value))
        for name in ("tolerance", "max_wall_time"):
            value = getattr(self, name)
            number = not isinstance(value, bool) and isinstance(value, (int, float))
            if not (number and math.isfinite(value) and value > 0):
                raise _bad(name, "must be a finite number > 0", value)
            object.__setattr__(self, name, float(value))
        a = self.attack_margin
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0.0 < a < 1.0:
            raise _bad("attack_margin", "must lie strictly between 0 and 1", a)
        if self.graph not in GRAPHS:
            raise _bad("graph", f"must be one of {', '.join(GRAPHS)}", self.graph)
        if not isinstance(self.verbose, bool):
            raise _bad("verbose", "must be true or false", self.verbose)
        if not isinstance(self.ipopt, Mapping) or not all(isinstance(k, str) for k in self.ipopt):
            raise _bad("ipopt", "must map IPOPT option names to values", self.ipopt)
        object.__setattr__(self, "ipopt", dict(self.ipopt))
        if not isinstance(self.min_phase_duration, Mapping):
            raise _bad("min_phase_duration", "must map phase names to durations [s]", self.min_phase_duration)
        for name, value in self.min_phase_duration.items():
            ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
            if not (isinstance(name, str) and ok and 0 <= value < DURATION_MAX):
                raise _bad(f"min_phase_duration[{name!r}]", f"must be a duration in [0, {DURATION_MAX:g}) s", value)
        object.__setattr__(self, "min_phase_duration", {k: float(v) for k, v in self.min_phase_duration.items()})
        if self.start not in STARTS:
            raise _bad("start", f"must be one of {', '.join(STARTS)}", self.start)
        for name in ("multistart", "explore_breaks", "fast_first", "search"):
            if not isinstance(getattr(self, name), bool):
                raise _bad(name, "must be true or false", getattr(self, name))

    @classmethod
    def from_problem(cls, problem, **overrides: Any) -> NlpOptions:
        """The problem's ``[solver]`` settings with ``overrides`` (None values ignored).

        Raises :class:`SolverError` for an unknown option name or a bad value.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise SolverError(f"unknown solver option {unknown[0]} (known: {', '.join(sorted(names))})")
        solver = problem.solver
        values: dict[str, Any] = {
            "transcription": solver.transcription,
            "nodes_per_phase": solver.nodes_per_phase,
            "tolerance": solver.tolerance,
            "max_iterations": solver.max_iterations,
            "max_wall_time": solver.max_wall_time,
        }
        floors = {ph.name: ph.min_duration for ph in problem.phases if getattr(ph, "min_duration", None)}
        if floors:
            values["min_phase_duration"] = floors
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    def replace(self, **changes: Any) -> NlpOptions:
        """A copy with some settings changed (validated again)."""
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------------------
# Named blocks
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class VariableBlock:
    """A named block of the decision vector.

    ``physical value = scaled value * scale``, in ``unit``. ``stage``/``phase``/
    ``contact`` say what it belongs to (None where nothing).
    """

    name: str
    kind: str
    offset: int
    size: int
    unit: str
    scale: float = 1.0
    stage: str | None = None
    phase: str | None = None
    contact: str | None = None

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


@dataclass(frozen=True)
class ConstraintBlock:
    """A named block of constraints ``lower <= g <= upper`` (bounds in scaled units).

    ``physical miss = scaled miss * scale``, in ``unit``; ``points[i]`` is the node of
    entry i inside its stage (``i + 0.5`` for a Hermite-Simpson midpoint; -1 where the
    block is not per node).
    """

    name: str
    kind: str
    offset: int
    size: int
    unit: str
    scale: float
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)
    stage: str | None = None
    phase: str | None = None
    contact: str | None = None
    row: str | None = None

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


class _Registry:
    """Collects variable blocks (bounds, scales) and then constraint blocks."""

    def __init__(self) -> None:
        self.vars: list[VariableBlock] = []
        self.lbx: list[np.ndarray] = []
        self.ubx: list[np.ndarray] = []
        self.nx = 0
        self.cons: list[ConstraintBlock] = []
        self.g: list[Any] = []
        self.ng = 0

    def var(self, name: str, kind: str, size: int, lb: Any, ub: Any, unit: str, scale: float = 1.0,
            **meta: Any) -> VariableBlock:
        block = VariableBlock(name, kind, self.nx, size, unit, scale, **meta)
        self.vars.append(block)
        self.lbx.append(np.broadcast_to(np.asarray(lb, dtype=float), (size,)).copy())
        self.ubx.append(np.broadcast_to(np.asarray(ub, dtype=float), (size,)).copy())
        self.nx += size
        return block

    def con(self, name: str, kind: str, expr: Any, lower: Any, upper: Any, unit: str, scale: float = 1.0,
            points: Any = None, **meta: Any) -> None:
        size = int(expr.numel())
        if size == 0:
            return
        pts = np.full(size, -1.0) if points is None else np.asarray(points, dtype=float).reshape(size)
        block = ConstraintBlock(
            name, kind, self.ng, size, unit, scale,
            np.broadcast_to(np.asarray(lower, dtype=float), (size,)).copy(),
            np.broadcast_to(np.asarray(upper, dtype=float), (size,)).copy(),
            pts, **meta,
        )
        self.cons.append(block)
        self.g.append(ca.vec(expr))
        self.ng += size


# ---------------------------------------------------------------------------
# Symbolic pieces
# ---------------------------------------------------------------------------


def _stage_path(problem, stage: Stage):
    """CasADi p, p', p'' of the stage's piece of path, as a function of a scalar s."""
    return lambda s: stage.piece.symbolic(problem.path, s)


@dataclass(frozen=True)
class _RowInfo:
    kind: str
    name: str
    unit: str
    scale: float
    lower: float
    upper: float
    contact: str | None = None
    row: str | None = None


def _contact_corners(problem, name: str) -> np.ndarray:
    """(K, 2) [m]: the points a contact may take: its position, or the corners of its search
    box, or the ends of its segment (a distance from a point of the path is largest at one)."""
    cs = problem.search.contacts.get(name)
    if cs is None:
        return np.asarray(problem.contacts[name].position, dtype=float).reshape(1, 2)
    if cs.position_box is not None:
        (x0, z0), (x1, z1) = cs.position_box
        return np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]], dtype=float)
    return np.asarray(cs.along, dtype=float)


def _reach_never_binds(problem, stage: Stage, name: str, samples: int = 257) -> bool:
    """True where the contact's reach limit cannot bind anywhere on the stage.

    The largest distance from the stage's stretch of path (its s bounds, widened by 2 % of
    the stretch for Hermite-Simpson midpoints) to the contact's possible positions, plus
    the most it can grow between samples (|p'| times half a sample step), stays below
    ``max_reach`` by a millimetre. Such a row is never active: leaving it out of the NLP
    changes nothing but IPOPT's work (measured on the leap: 23 iterations instead of 28),
    and the reach is still checked on every sample (``Solution.check``).
    """
    max_reach = problem.contacts[name].max_reach
    lo, hi = stage.s_bounds
    widen = 0.02 * max(hi - lo, 1e-6)
    s = np.linspace(lo - widen, hi + widen, samples)
    p, dp, _ = stage_geometry(problem, stage, s)
    corners = _contact_corners(problem, name)
    far = float(np.max(np.linalg.norm(p[:, None, :] - corners[None, :, :], axis=2)))
    slack = float(np.max(np.hypot(dp[:, 0], dp[:, 1]))) * 0.5 * (s[1] - s[0])
    return far + slack < float(max_reach) - REACH_SCREEN_MARGIN


def _node_function(problem, stage: Stage, uses_fit: bool, reference: Any,
                   reference_range: tuple[float, float] = (0.0, 0.0),
                   attack_margin: float = 0.02, reach: tuple[str, ...] | None = None,
                   ) -> tuple[ca.Function, list[_RowInfo]]:
    """The per-node physics of a stage as a CasADi Function of scalars (SX).

    ``reach``: the contacts whose reach rows the stage keeps (default: every contact with a
    ``max_reach``; see :func:`_reach_never_binds`).

    Inputs: s, sdot, u, tension/W, t, then each active contact's position (2,).
    Outputs: ``g`` (constraint entries, see the returned row list) and ``q`` =
    (sum |f_i|^2 [N^2], f_t^2 [N^2], |a|^2 [m^2/s^4], fit integrand [m^2/s^3]).
    """
    mass, gravity = problem.body.mass, problem.body.gravity
    weight = mass * gravity
    s, v, u, tau, t = (ca.SX.sym(n) for n in ("s", "sdot", "u", "tension", "t"))
    contacts = [problem.contacts[name] for name in stage.contacts]
    positions = [ca.SX.sym(f"c_{c.name}", 2) for c in contacts]
    p, dp, ddp = _stage_path(problem, stage)(s)
    b = v * v
    acc = com_acceleration(dp, ddp, u, b)
    m_y = moment_about_com(problem.moment, s, t)
    rows: list[_RowInfo] = []
    g: list[Any] = []
    if len(contacts) == 2:
        f1, f2 = planar_reaction_forces(positions[0], positions[1], p, mass, gravity, acc, m_y, tau * weight)
        forces = [f1, f2]
    else:
        forces = [reaction_force(mass, gravity, acc)]
    for c, pos, f in zip(contacts, positions, forces, strict=True):
        G, h = c.rows()
        for r in c.essential_rows:  # a redundant unilateral row is left to the checks
            row_name = c.row_names[r]
            g.append((float(G[r, 0]) * f[0] + float(G[r, 1]) * f[1] - float(h[r])) / weight)
            rows.append(_RowInfo("cone", f"cone.{c.name}.{row_name}", "N", weight, -math.inf, 0.0, c.name, row_name))
        if c.max_reach is not None and (reach is None or c.name in reach):
            reach2 = float(c.max_reach) ** 2
            g.append((ca.sumsqr(p - pos) - reach2) / reach2)
            rows.append(_RowInfo("reach", f"reach.{c.name}", "of max_reach^2", 1.0, -math.inf, 0.0, c.name))
    if len(contacts) == 1:
        pos, f = positions[0], forces[0]
        torque = cross_y(pos[0] - p[0], pos[1] - p[1], f[0], f[1])
        g.append((torque - m_y) / weight)
        rows.append(_RowInfo("moment_balance", "moment_balance", "N m", weight, 0.0, 0.0, contacts[0].name))
        attack = stage.attack_sign * attack_denominator(p, dp, pos)
        g.append(attack)
        rows.append(_RowInfo("attack", f"attack.{contacts[0].name}", "sin(angle of attack)", 1.0,
                             attack_margin, math.inf, contacts[0].name))
    speed = ca.norm_2(dp) * v
    if uses_fit:
        # Never extrapolate the reference: a B-spline beyond its data runs away.
        lo, hi = reference_range
        fit = (speed - reference(ca.fmin(ca.fmax(s, lo), hi))) ** 2 * v
    else:
        fit = 0.0 * s
    tension_sq = (tau * weight) ** 2 if len(contacts) == 2 else 0.0 * s
    q = ca.vertcat(sum(ca.sumsqr(f) for f in forces), tension_sq, ca.sumsqr(acc), fit)
    fn = ca.Function(f"node{stage.phase}_{stage.part}", [s, v, u, tau, t, *positions], [ca.vertcat(*g), q])
    return fn, rows


def _reference_function(problem) -> Any:
    """The fit's reference speed [m/s] as a smooth function of s (B-spline through the CSV)."""
    ref = problem.objective.reference
    with open(ref, newline="") as fh:
        reader = csv.DictReader(fh)
        rows = [(float(r["s"]), float(r["speed"])) for r in reader if r.get("s", "").strip()]
    rows.sort()
    s = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows])
    keep = np.concatenate([[True], np.diff(s) > 1e-12])
    s, v = s[keep], v[keep]
    if len(s) < 4:
        # A B-spline needs four knots; a straight line through two points does.
        s_fine = np.linspace(s[0], s[-1], 4)
        v = np.interp(s_fine, s, v)
        s = s_fine
    return ca.interpolant("reference", "bspline", [s], v), (s, v)


# ---------------------------------------------------------------------------
# The built NLP
# ---------------------------------------------------------------------------


@dataclass
class _StageSymbols:
    s: Any
    sdot: Any
    u: Any
    tension: Any
    u_mid: Any
    tension_mid: Any
    duration: Any
    t_start: Any
    blocks: dict[str, VariableBlock]


@dataclass(frozen=True, eq=False)
class BuiltNlp:
    """A built collocation NLP, ready to solve many times (see the module docstring): a
    frozen record of what :func:`build_nlp` made. What changes from solve to solve (the
    IPOPT instances made on demand, the objective's scale, the last answer to restart
    from) is its :class:`IpoptRun`, ``ipopt``.

    Attributes
    ----------
    problem, options: what it was built from.
    layout: the stages (:class:`optimizer.nlp.layout.Layout`); cuts: where the guide was cut.
    guide: the trajectory the layout was placed on (the default starting point).
    variables: the decision vector's named blocks, in order.
    constraints: the constraint vector's named blocks, in order.
    n_variables, n_constraints: sizes.
    lbx, ubx, lbg, ubg: the bounds, scaled.
    objective_scale, objective_kind: the objective's size at a typical motion, and its kind.
    build_time_s: [s] wall time of :func:`build_nlp`.
    ipopt: the run state (None where the NLP has no variable).
    """

    problem: Any
    options: NlpOptions
    layout: Layout
    cuts: list
    guide: Trajectory
    variables: list[VariableBlock]
    constraints: list[ConstraintBlock]
    n_variables: int
    n_constraints: int
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    objective_scale: float
    objective_kind: str
    ipopt: IpoptRun | None
    _objective_fn: ca.Function
    _terms: ca.Function
    _g_fn: ca.Function
    _stage_blocks: list[dict[str, VariableBlock]]
    _contact_blocks: dict[str, VariableBlock]
    _apex_blocks: dict[int, VariableBlock]
    _reference_data: tuple[np.ndarray, np.ndarray] | None = None
    _reference_fn: Any = None
    build_time_s: float = 0.0

    # -- inspection --------------------------------------------------------

    def variable(self, name: str) -> VariableBlock:
        """The variable block called ``name`` (e.g. ``"takeoff.tension"``)."""
        for block in self.variables:
            if block.name == name:
                return block
        raise SolverError(f"no NLP variable {name!r}; known: {', '.join(b.name for b in self.variables)}")

    def constraint(self, name: str) -> ConstraintBlock:
        """The constraint block called ``name`` (e.g. ``"flight.cone.board.friction+"``)."""
        for block in self.constraints:
            if block.name == name:
                return block
        raise SolverError(f"no NLP constraint {name!r}; known: {', '.join(b.name for b in self.constraints)}")

    def value(self, x: Any, name: str) -> np.ndarray:
        """Physical values of variable block ``name`` in a decision vector ``x``."""
        block = self.variable(name)
        return np.asarray(x, dtype=float).reshape(-1)[block.slice] * block.scale

    def describe(self) -> str:
        """Variables and constraints by name with their sizes, bounds and units."""
        p = self.problem
        lines = [
            f"NLP of {p.name}: {self.options.transcription}, {len(p.phases)} phases in "
            f"{len(self.layout.stages)} stages, {self.options.nodes_per_phase} nodes per phase, "
            f"{self.options.graph.upper()} graph, built in {self.build_time_s:.3f} s",
            f"objective: {self.objective_kind} ({'; '.join(self._objective_terms_text())}), "
            f"scaled by 1/{self.objective_scale:.4g}",
            f"variables: {self.n_variables}",
        ]
        width = max([len(b.name) for b in self.variables + self.constraints] + [10])
        for b in self.variables:
            lb, ub = self.lbx[b.slice] * b.scale, self.ubx[b.slice] * b.scale
            lines.append(f"  {b.name:<{width}} {b.size:>5}  [{_span(lb)}, {_span(ub, upper=True)}] {b.unit}")
        lines.append(f"constraints: {self.n_constraints}")
        for b in self.constraints:
            if np.all(b.lower == b.upper):
                rel = f"= {_span(b.lower * b.scale)}"
            elif np.all(np.isinf(b.lower)):
                rel = f"<= {_span(b.upper * b.scale, upper=True)}"
            elif np.all(np.isinf(b.upper)):
                rel = f">= {_span(b.lower * b.scale)}"
            else:
                rel = f"in [{_span(b.lower * b.scale)}, {_span(b.upper * b.scale, upper=True)}]"
            lines.append(f"  {b.name:<{width}} {b.size:>5}  {rel} {b.unit}")
        return "\n".join(lines)

    def _objective_terms_text(self) -> list[str]:
        obj = self.problem.objective
        out = [f"{w:g} x {k} [{OBJECTIVE_UNITS[k]}]" for k, w in obj.weights.items() if w > 0]
        if obj.tension_rate_weight > 0:
            out.append(f"{obj.tension_rate_weight:g} x tension rate^2 integral")
        return out

    # -- starting points ---------------------------------------------------

    def initial_point(self, traj: Trajectory) -> np.ndarray:
        """The scaled decision vector that starts IPOPT at ``traj``, inside the bounds."""
        problem = self.problem
        layout = self.layout
        hs = self.options.transcription == "hermite_simpson"
        starts = stage_starts(problem, layout, self.cuts, traj, midpoints=hs)
        x = np.zeros(self.n_variables)
        positions = {name: np.asarray(pos, dtype=float) for name, pos in traj.positions.items()}
        for name, block in self._contact_blocks.items():
            box = problem.search.contacts[name]
            if block.kind == "contact_position":
                x[block.slice] = positions[name]
            else:
                a, b = (np.asarray(v, dtype=float) for v in box.along)
                w = float(np.dot(positions[name] - a, b - a) / np.dot(b - a, b - a))
                x[block.slice] = min(max(w, 0.0), 1.0)
                positions[name] = a + x[block.slice][0] * (b - a)
        contacts = moved_contacts(problem, positions)
        mass, gravity = problem.body.mass, problem.body.gravity
        for stage, start, blocks in zip(layout.stages, starts, self._stage_blocks, strict=True):
            self._fill_stage(x, stage, start, blocks, contacts, mass, gravity)
        for k, block in self._apex_blocks.items():
            node = next(a for a in layout.apexes if a.phase == k)
            stage = layout.stages[node.stage]
            blocks = self._stage_blocks[node.stage]
            i = 0 if node.node == 0 else stage.nodes - 1
            s = x[blocks["s"].slice][i]
            sdot = x[blocks["sdot"].slice][i]
            dp = stage_geometry(problem, stage, np.array([s]))[1][0]
            x[block.slice] = float(np.hypot(*dp)) * sdot
        bad = ~np.isfinite(x)
        if bad.any():
            j = int(np.argmax(bad))
            owner = next(b.name for b in self.variables if b.offset <= j < b.offset + b.size)
            logger.warning("starting value of %s is not finite; using the middle of its bounds", owner)
            mid = np.where(np.isfinite(self.lbx) & np.isfinite(self.ubx), 0.5 * (self.lbx + self.ubx), 0.0)
            x = np.where(bad, mid, x)
        return np.clip(x, self.lbx, self.ubx)

    def _fill_stage(self, x, stage: Stage, start: StageStart, blocks, contacts, mass, gravity) -> None:
        problem = self.problem
        if "s" in blocks:
            x[blocks["s"].slice] = start.s
            x[blocks["sdot"].slice] = np.maximum(start.sdot, 0.0)
            u = start.u.copy()
            if len(stage.contacts) == 1:
                u = closed_form_u(problem, stage, start.s, start.sdot, start.t, contacts, mass, gravity, u)
            x[blocks["u"].slice] = u
            if "u_mid" in blocks:
                u_mid = start.u_mid.copy()
                if len(stage.contacts) == 1:
                    h = (start.t[-1] - start.t[0]) / (stage.nodes - 1)
                    s_m, v_m = hs_midpoints(start.s, start.sdot, u, u_mid, h)
                    tm = 0.5 * (start.t[:-1] + start.t[1:])
                    u_mid = closed_form_u(problem, stage, s_m, v_m, tm, contacts, mass, gravity, u_mid)
                x[blocks["u_mid"].slice] = u_mid
            x[blocks["duration"].slice] = max(start.t[-1] - start.t[0],
                                              SLIVER_DURATION_MIN if stage.sliver else DURATION_MIN)
        weight = mass * gravity
        if "tension" in blocks:
            x[blocks["tension"].slice] = start.tension / weight
        if "tension_mid" in blocks:
            x[blocks["tension_mid"].slice] = start.tension_mid / weight

    def terms(self, x: np.ndarray) -> dict[str, float]:
        """Objective terms (SI units) at a decision vector ``x``: effort, tension,
        acceleration, time, fit and tension_rate."""
        values = np.asarray(self._terms(x), dtype=float).reshape(-1)
        # tension_rate: int (df_t/dt)^2 dt [N^2/s]
        names = ("effort", "tension", "acceleration", "time", "fit", "tension_rate")
        return {n: float(v) for n, v in zip(names, values, strict=True)}


class IpoptRun:
    """The IPOPT side of a :class:`BuiltNlp`: its instances and what one solve leaves for the next.

    ``solver`` is the first instance, made by :func:`build_nlp` (with :data:`FAST_IPOPT` under
    a cap of ``fast_cap`` seconds of CPU time where ``NlpOptions.fast_first``; 0: no fast attempt). A
    second instance for restarts at a converged answer (:meth:`warm_solver`) is made on a
    thread beside the first solve, one with IPOPT's default barrier settings
    (:meth:`default_solver`) when a fast attempt fails; both share the first's derivative
    functions. ``scale`` divides the objective (its size at the start of the current solve);
    ``last`` is the last answer ``(solution, result, ubg)``, to restart from it with its
    multipliers and back-offs.
    """

    def __init__(self, nlp: dict[str, Any], ipopt_options: dict[str, Any], options: NlpOptions, solver: ca.Function,
                 fast_cap: float, lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray) -> None:
        self._nlp = nlp
        self._ipopt_options = ipopt_options
        self._options = options
        self.solver = solver
        self.fast_cap = fast_cap
        self.lbx, self.ubx, self.lbg = lbx, ubx, lbg
        self._warm: ca.Function | None = None
        self._pending: Future | None = None
        self._default: ca.Function | None = None
        self.scale = 1.0
        self.last: tuple[Solution, dict[str, Any], np.ndarray] | None = None

    def warm_solver(self) -> ca.Function:
        """A second IPOPT instance tuned to restart at a converged answer (see
        :meth:`prepare_warm_solver`; made here if no one has started it)."""
        if self._warm is None and self._pending is not None:
            try:
                self._warm = self._pending.result()
            except (RuntimeError, SolverError) as exc:  # made again below, where its error is raised
                logger.info("the warm-restart IPOPT instance made beside the solve failed: %s", exc)
            self._pending = None
        if self._warm is None:
            self._warm = self._make_warm_solver()
        return self._warm

    def prepare_warm_solver(self) -> None:
        """Start making the warm-restart instance on a thread while IPOPT runs its first solve.

        CasADi lets go of Python's lock inside IPOPT and inside ``nlpsol``, so on two cores
        the instance (about 0.1 s to make) is ready when the refinement round wants it, at
        no cost to the wall time of the solve.
        """
        if self.solver is None or self._warm is not None or self._pending is not None:
            return
        future: Future = Future()

        def make() -> None:
            try:
                future.set_result(self._make_warm_solver())
            except BaseException as exc:  # noqa: BLE001 - handed to whoever waits for it
                future.set_exception(exc)

        threading.Thread(target=make, name="mcsynth-warm-ipopt", daemon=True).start()
        self._pending = future

    def _sibling_solver(self, name: str, ipopt: dict[str, Any]) -> ca.Function:
        """Another IPOPT instance of this NLP with the options ``ipopt``, sharing the first
        instance's gradient, constraint Jacobian and Lagrangian Hessian functions (no second
        symbolic differentiation of the graph, so it costs a fraction of the first)."""
        shared = {option: self.solver.get_function(fn) for option, fn in
                  (("grad_f", "nlp_grad_f"), ("jac_g", "nlp_jac_g"), ("hess_lag", "nlp_hess_l"))
                  if self.solver.has_function(fn)}
        # Made on a thread beside a solve: nothing is captured here (a window of this thread
        # could outlast the solve and swallow what the command prints next); making an
        # instance prints nothing, its solves are captured in _run.
        return ca.nlpsol(name, "ipopt", self._nlp,
                         {"ipopt": ipopt, "print_time": self._options.verbose, "error_on_fail": False, **shared})

    def default_solver(self) -> ca.Function:
        """An instance with the barrier settings of IPOPT's defaults (no :data:`FAST_IPOPT`)
        and the full wall-time budget."""
        if self._default is None:
            self._default = self._sibling_solver("nlp_default", dict(self._ipopt_options))
        return self._default

    def _make_warm_solver(self) -> ca.Function:
        """The warm-restart instance: the NLP's options plus warm-start ones."""
        ipopt = dict(self._ipopt_options)
        ipopt.update({
            "warm_start_init_point": "yes",
            "mu_init": max(1e-9, 0.1 * self._options.tolerance),
            "warm_start_bound_push": 1e-9,
            "warm_start_bound_frac": 1e-9,
            "warm_start_slack_bound_push": 1e-9,
            "warm_start_slack_bound_frac": 1e-9,
            "warm_start_mult_bound_push": 1e-9,
        })
        ipopt.update(self._options.ipopt)
        return self._sibling_solver("nlp_warm", ipopt)

    def run(self, x0: np.ndarray, ubg: np.ndarray, lam_x0=None, lam_g0=None, default: bool = False,
             ) -> dict[str, Any]:
        """One IPOPT run; with multipliers, a restart at a converged answer on the
        warm-start instance (:meth:`warm_solver`); with ``default``, on the instance with
        IPOPT's default barrier settings (:meth:`default_solver`)."""
        args = {"x0": x0, "lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg, "ubg": ubg,
                "p": 1.0 / self.scale}
        solver = self.default_solver() if default else self.solver
        if lam_x0 is not None:
            args["lam_x0"], args["lam_g0"] = lam_x0, lam_g0
            solver = self.warm_solver()
        started = time.perf_counter()
        try:
            # IPOPT ends a Ctrl-C as NonIpopt_Exception_Thrown: raised_after stops, never a retry
            with captured(enabled=not self._options.verbose), raised_after():
                result = solver(**args)
        except RuntimeError as exc:
            raise SolverError(f"IPOPT could not run: {' '.join(str(exc).split())[:300]}") from exc
        wall = time.perf_counter() - started
        stats = solver.stats()
        return {
            "x": np.asarray(result["x"], dtype=float).reshape(-1),
            "g": np.asarray(result["g"], dtype=float).reshape(-1),
            "lam_x": np.asarray(result["lam_x"], dtype=float).reshape(-1),
            "lam_g": np.asarray(result["lam_g"], dtype=float).reshape(-1),
            "f": float(result["f"]),
            "status": str(stats.get("return_status", "unknown")),
            "iterations": int(stats.get("iter_count", 0)),
            "wall": wall,
        }


def _span(values: np.ndarray, upper: bool = False) -> str:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return "-"
    if 1 < v.size <= 3 and np.any(v != v[0]):
        return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
    lo, hi = float(np.min(v)), float(np.max(v))
    if lo == hi:
        return "inf" if math.isinf(lo) and lo > 0 else ("-inf" if math.isinf(lo) else f"{lo:.4g}")
    return f"{lo:.4g}..{hi:.4g}"


# ---------------------------------------------------------------------------
# Build
# ---------------------------------------------------------------------------


def _objective_scale(problem, duration: float) -> float:
    """The natural size of the objective's main terms over a motion of ``duration`` [s].

    Effort and tension ~ (M g)^2 T, acceleration ~ g^2 T, time ~ T, fit ~ (1 m/s)^2 L;
    weighted as the objective weighs them. The tension-rate penalty is left out: it
    is a smoothing term, and a rough starting profile would inflate it by orders of
    magnitude (and with it the scale, and so IPOPT's stopping test).
    """
    weight = problem.body.mass * problem.body.gravity
    duration = max(duration, 1e-3)
    natural = {"effort": weight**2 * duration, "tension": weight**2 * duration,
               "acceleration": problem.body.gravity**2 * duration, "time": duration,
               "fit": max(problem.path.length, 1e-3)}
    total = sum(w * natural[k] for k, w in problem.objective.weights.items() if w > 0)
    return total if total > 0 else 1.0


def _check_clearance(problem, layout: Layout) -> None:
    """Free contacts must stay clear of the path and of each other (else singular)."""
    free = problem.search.contacts
    if not free:
        return
    path_pts = np.asarray(problem.path.evaluate(np.linspace(0.0, problem.path.s_max, 401))[0])

    def region(name: str) -> tuple[np.ndarray, np.ndarray]:
        corners = _contact_corners(problem, name)  # the box around where the contact may be
        return corners.min(axis=0), corners.max(axis=0)

    for stage in layout.stages:
        for name in stage.contacts:
            if name not in free:
                continue
            lo, hi = region(name)
            gap = np.linalg.norm(path_pts - np.clip(path_pts, lo, hi), axis=1).min()
            if gap < MIN_CLEARANCE:
                raise SolverError(
                    f"search.contacts.{name} lets the contact reach the CoM path (closest {gap:.3g} m): "
                    "the dynamics would be singular there; shrink its box"
                )
        if len(stage.contacts) == 2 and any(n in free for n in stage.contacts):
            (lo1, hi1), (lo2, hi2) = (region(n) for n in stage.contacts)
            gap = float(np.linalg.norm(np.maximum(0.0, np.maximum(lo1 - hi2, lo2 - hi1))))
            if gap < MIN_CLEARANCE:
                raise SolverError(
                    f"contacts {stage.contacts[0]} and {stage.contacts[1]} may coincide within their search "
                    f"boxes (closest {gap:.3g} m): the tension would be undefined"
                )


def build_nlp(problem, options: NlpOptions | None = None, *, guide=None) -> BuiltNlp:
    """Build the collocation NLP of a problem (see the module docstring).

    Parameters
    ----------
    problem: a :class:`problems.Problem`.
    options: :class:`NlpOptions` (default: the problem's ``[solver]`` table).
    guide: optional :class:`~optimizer.solution.Solution` (e.g. the recursion baseline)
        that places the stages: which polyline corners each phase crosses and the sign of
        each one-contact angle of attack. Default: the NLP's cold guess.

    Returns
    -------
    :class:`BuiltNlp`.

    Raises
    ------
    SolverError: bad options, a path the NLP cannot move on, singular geometry, or a
        CasADi failure while building.
    """
    started = time.perf_counter()
    if options is None:
        options = NlpOptions.from_problem(problem)
    elif not isinstance(options, NlpOptions):
        raise SolverError(f"options must be NlpOptions, got {type(options).__name__}")
    path = problem.path
    if isinstance(path, Polyline) and path.corners() and path.corner_rule is None:
        raise SolverError(
            "path.corner_rule is required: a polyline with corners needs a corner rule (docs/physics.md, corners); "
            'or use kind = "rounded" with a corner_radius'
        )
    if problem.motion is not None:
        traj = motion_trajectory(problem)
    elif guide is not None:
        traj = trajectory_from_solution(problem, guide)
    else:
        traj = cold_trajectory(problem)
    built = dataclasses.replace(_build_on(problem, options, traj), build_time_s=time.perf_counter() - started)
    logger.info("built NLP of %s: %d variables, %d constraints in %.3f s",
                problem.name, built.n_variables, built.n_constraints, built.build_time_s)
    return built


def _assemble(problem, options: NlpOptions, layout: Layout) -> dict[str, Any]:
    """The fields of a :class:`BuiltNlp` for ``layout`` (all but what it was built from)."""
    mass, gravity = problem.body.mass, problem.body.gravity
    weight = mass * gravity
    hs = options.transcription == "hermite_simpson"
    prescribed = layout.prescribed
    reg = _Registry()
    uses_fit = problem.objective.weights.get("fit", 0.0) > 0
    reference = reference_data = None
    if uses_fit:
        reference, reference_data = _reference_function(problem)
    lo_t, hi_t = (problem.limits.tension if problem.limits.tension is not None else (-math.inf, math.inf))
    s_lo, s_hi = problem.s_start, problem.s_stop

    # -- variables -------------------------------------------------------------
    contact_blocks: dict[str, VariableBlock] = {}
    used = {name for st in layout.stages for name in st.contacts}
    if not prescribed:
        for name, cs in problem.search.contacts.items():
            if name not in used:
                continue
            if cs.position_box is not None:
                (x0, z0), (x1, z1) = cs.position_box
                contact_blocks[name] = reg.var(f"contact.{name}.position", "contact_position", 2,
                                               [x0, z0], [x1, z1], "m", contact=name)
            else:
                contact_blocks[name] = reg.var(f"contact.{name}.along", "contact_along", 1, 0.0, 1.0,
                                               "fraction of the segment", contact=name)
    stage_blocks: list[dict[str, VariableBlock]] = []
    for stage in layout.stages:
        n = stage.nodes
        two = len(stage.contacts) == 2
        phase = problem.phases[stage.phase].name
        meta = {"stage": stage.name, "phase": phase}
        blocks: dict[str, VariableBlock] = {}
        if not prescribed:
            lo_s = max(stage.s_bounds[0], s_lo)
            hi_s = min(stage.s_bounds[1], s_hi)
            blocks["s"] = reg.var(f"{stage.name}.s", "s", n, lo_s, hi_s, "m", **meta)
            blocks["sdot"] = reg.var(f"{stage.name}.sdot", "sdot", n, 0.0, SDOT_MAX, "1/s (ds/dt)", **meta)
            blocks["u"] = reg.var(f"{stage.name}.u", "u", n, -math.inf, math.inf, "1/s^2 (d2s/dt2)", **meta)
            if hs:
                blocks["u_mid"] = reg.var(f"{stage.name}.u_mid", "u", n - 1, -math.inf, math.inf,
                                          "1/s^2 (d2s/dt2)", **meta)
            least = SLIVER_DURATION_MIN if stage.sliver else DURATION_MIN
            blocks["duration"] = reg.var(f"{stage.name}.duration", "duration", 1, least, DURATION_MAX,
                                         "s", **meta)
        if two:
            blocks["tension"] = reg.var(f"{stage.name}.tension", "tension", n, lo_t / weight, hi_t / weight,
                                        "N", weight, **meta)
            if hs:
                blocks["tension_mid"] = reg.var(f"{stage.name}.tension_mid", "tension", n - 1, lo_t / weight,
                                                hi_t / weight, "N", weight, **meta)
        stage_blocks.append(blocks)
    apex_blocks: dict[int, VariableBlock] = {}
    if not prescribed and problem.search.apex_speed is not None:
        a_lo, a_hi = problem.search.apex_speed
        for node in layout.apexes:
            name = problem.phases[node.phase].name
            apex_blocks[node.phase] = reg.var(f"{name}.apex_speed", "apex_speed", 1, a_lo, a_hi, "m/s",
                                              phase=name)
    lbx = np.concatenate(reg.lbx) if reg.lbx else np.zeros(0)
    ubx = np.concatenate(reg.ubx) if reg.ubx else np.zeros(0)

    def fix(block: VariableBlock, i: int, value: float) -> None:
        j = block.offset + (i if i >= 0 else block.size + i)
        if not lbx[j] - 1e-12 <= value <= ubx[j] + 1e-12:
            raise SolverError(
                f"{block.name}[{i}] must be {value:.6g}, outside its range [{lbx[j]:.6g}, {ubx[j]:.6g}]"
            )
        lbx[j] = ubx[j] = value

    def fixed(block: VariableBlock, i: int) -> bool:
        j = block.offset + (i if i >= 0 else block.size + i)
        return lbx[j] == ubx[j]

    # Boundary conditions and fixed places go into the bounds (IPOPT keeps them exactly).
    if not prescribed:
        first, last = stage_blocks[0], stage_blocks[-1]
        fix(first["s"], 0, s_lo)
        fix(last["s"], -1, s_hi)
        for blocks, stage, s_at, speed, i in (
            (first, layout.stages[0], s_lo, problem.start.speed, 0),
            (last, layout.stages[-1], s_hi, problem.end.speed, -1),
        ):
            if speed is not None:
                dp = stage_geometry(problem, stage, np.array([s_at]))[1][0]
                fix(blocks["sdot"], i, float(speed) / float(np.hypot(*dp)))
        if not problem.search.switch_points:
            for j, stage in enumerate(layout.stages[:-1]):
                nxt = layout.stages[j + 1]
                if nxt.phase != stage.phase:
                    s_end = problem.phases[stage.phase].s_end
                    fix(stage_blocks[j]["s"], -1, float(s_end))
                    fix(stage_blocks[j + 1]["s"], 0, float(s_end))
        for j, stage in enumerate(layout.stages[:-1]):
            cut = stage.end_cut
            if cut is not None and cut.fixed:
                fix(stage_blocks[j]["s"], -1, float(cut.s))
                fix(stage_blocks[j + 1]["s"], 0, float(cut.s))
            corner = layout.corners[j]
            if corner is not None and (cut is None or cut.corner is None):
                fix(stage_blocks[j]["s"], -1, float(corner.s))
                fix(stage_blocks[j + 1]["s"], 0, float(corner.s))
        for node in layout.apexes:
            cut_fixed = problem.phases[node.phase].apex.where != "over_contact"
            if node.node == 0 and cut_fixed:
                fix(stage_blocks[node.stage]["s"], 0, float(problem.apex_s(node.phase)))
            elif node.node == -1 and cut_fixed and layout.stages[node.stage].end_cut is None:
                fix(stage_blocks[node.stage]["s"], -1, float(problem.apex_s(node.phase)))

    sym = ca.SX.sym if options.graph == "sx" else ca.MX.sym
    w = sym("w", reg.nx)

    def get(block: VariableBlock) -> Any:
        return w[block.offset: block.offset + block.size]

    positions: dict[str, Any] = {}
    for name, c in problem.contacts.items():
        block = contact_blocks.get(name)
        if block is None:
            positions[name] = ca.DM([float(c.position[0]), float(c.position[1])])
        elif block.kind == "contact_position":
            positions[name] = get(block)
        else:
            a, b = (np.asarray(v, dtype=float) for v in problem.search.contacts[name].along)
            positions[name] = ca.DM(a.tolist()) + get(block) * ca.DM((b - a).tolist())

    # -- stages --------------------------------------------------------------------
    weights = problem.objective.weights
    terms = {k: 0 for k in ("effort", "tension", "acceleration", "time", "fit", "tension_rate")}
    symbols: list[_StageSymbols] = []
    t_start: Any = 0.0
    for si, (stage, blocks) in enumerate(zip(layout.stages, stage_blocks, strict=True)):
        n = stage.nodes
        k = stage.phase
        phase_name = problem.phases[k].name
        two = len(stage.contacts) == 2
        window = layout.windows[si]
        t_guess = max(float(window[1] - window[0]), DURATION_MIN)
        if prescribed:
            t_nodes_num = np.linspace(window[0], window[1], n)
            s_num, v_num, u_num = (np.asarray(a, dtype=float) for a in problem.motion.s_of_t(t_nodes_num))
            s, v, u = ca.DM(s_num), ca.DM(v_num), ca.DM(u_num)
            T: Any = float(window[1] - window[0])
            t_stage0: Any = float(window[0])
        else:
            s, v, u = get(blocks["s"]), get(blocks["sdot"]), get(blocks["u"])
            T = get(blocks["duration"])
            t_stage0 = t_start
        tau = get(blocks["tension"]) if two else ca.DM.zeros(n)
        h = T / (n - 1)
        grid = ca.DM(np.linspace(0.0, 1.0, n))
        t_nodes = t_stage0 + T * grid
        ref_range = ((float(reference_data[0][0]), float(reference_data[0][-1]))
                     if uses_fit else (0.0, 0.0))
        reach = tuple(name for name in stage.contacts if problem.contacts[name].max_reach is not None
                      and not _reach_never_binds(problem, stage, name))
        fn, rows = _node_function(problem, stage, uses_fit, reference, ref_range, options.attack_margin, reach)
        cpos = [positions[name] for name in stage.contacts]
        G, Q = fn.map(n)(s.T, v.T, u.T, tau.T, t_nodes.T, *cpos)
        meta = {"stage": stage.name, "phase": phase_name}
        for r, info in enumerate(rows):
            reg.con(f"{stage.name}.{info.name}", info.kind, G[r, :].T, info.lower, info.upper, info.unit,
                    info.scale, np.arange(n), contact=info.contact, row=info.row, **meta)
        u_mid = tau_mid = None
        if hs:
            tau_mid = get(blocks["tension_mid"]) if two else ca.DM.zeros(n - 1)
            if prescribed:
                tm_num = 0.5 * (t_nodes_num[:-1] + t_nodes_num[1:])
                s_m, v_m, u_mid = (ca.DM(np.asarray(a, dtype=float)) for a in problem.motion.s_of_t(tm_num))
            else:
                u_mid = get(blocks["u_mid"])
                s_m = 0.5 * (s[:-1] + s[1:]) + h / 8.0 * (v[:-1] - v[1:])
                v_m = 0.5 * (v[:-1] + v[1:]) + h / 8.0 * (u[:-1] - u[1:])
            t_mid = t_stage0 + T * ca.DM(0.5 * (np.linspace(0, 1, n)[:-1] + np.linspace(0, 1, n)[1:]))
            Gm, Qm = fn.map(n - 1)(s_m.T, v_m.T, u_mid.T, tau_mid.T, t_mid.T, *cpos)
            for r, info in enumerate(rows):
                reg.con(f"{stage.name}.{info.name}@mid", info.kind, Gm[r, :].T, info.lower, info.upper, info.unit,
                        info.scale, np.arange(n - 1) + 0.5, contact=info.contact, row=info.row, **meta)
        if not prescribed:
            per_step = (n - 1) / t_guess  # defects divided by a typical step: O(1) rows
            if hs:
                ds = s[1:] - s[:-1] - h / 6.0 * (v[:-1] + 4.0 * v_m + v[1:])
                dv = v[1:] - v[:-1] - h / 6.0 * (u[:-1] + 4.0 * u_mid + u[1:])
            else:
                ds = s[1:] - s[:-1] - h / 2.0 * (v[:-1] + v[1:])
                dv = v[1:] - v[:-1] - h / 2.0 * (u[:-1] + u[1:])
            pts = np.arange(n - 1) + 0.5
            reg.con(f"{stage.name}.dynamics.s", "dynamics", ds * per_step, 0.0, 0.0, "m", 1.0 / per_step, pts, **meta)
            reg.con(f"{stage.name}.dynamics.sdot", "dynamics", dv * per_step, 0.0, 0.0, "1/s", 1.0 / per_step, pts,
                    **meta)
        # quadrature of the integrands
        if hs:
            quad = [h / 6.0 * (ca.sum2(Q[r, :-1]) + 4.0 * ca.sum2(Qm[r, :]) + ca.sum2(Q[r, 1:])) for r in range(4)]
        else:
            quad = [h / 2.0 * (ca.sum2(Q[r, :-1]) + ca.sum2(Q[r, 1:])) for r in range(4)]
        terms["effort"] += quad[0]
        terms["tension"] += quad[1]
        terms["acceleration"] += quad[2]
        terms["fit"] += quad[3]
        terms["time"] += T
        if two and problem.objective.tension_rate_weight > 0:
            ft = tau * weight
            if hs:
                ftm = tau_mid * weight
                rate = (ca.sumsqr(ftm - ft[:-1]) + ca.sumsqr(ft[1:] - ftm)) / (h / 2.0)
            else:
                rate = ca.sumsqr(ft[1:] - ft[:-1]) / h
            terms["tension_rate"] += rate
        symbols.append(_StageSymbols(s, v, u, tau, u_mid, tau_mid, T, t_stage0, blocks))
        if not prescribed:
            t_start = t_start + T

    # -- links, corners, apexes ----------------------------------------------------
    if not prescribed:
        names = [ph.name for ph in problem.phases]
        for phase_name, least in options.min_phase_duration.items():
            if phase_name not in names:
                raise SolverError(
                    f"solver option min_phase_duration names phase {phase_name!r}; the phases are {', '.join(names)}"
                )
            k = names.index(phase_name)
            total = sum(sym.duration for sym, st in zip(symbols, layout.stages, strict=True) if st.phase == k)
            reg.con(f"{phase_name}.min_duration", "duration", total, least, math.inf, "s", 1.0, None,
                    phase=phase_name)
        _links(problem, layout, symbols, stage_blocks, positions, reg, fixed, mass)
        _apexes(problem, layout, symbols, stage_blocks, positions, apex_blocks, reg, fixed, get)

    # -- objective -----------------------------------------------------------------
    objective = sum(wt * terms[kind] for kind, wt in weights.items() if wt > 0)
    if problem.objective.tension_rate_weight > 0:
        objective = objective + problem.objective.tension_rate_weight * weight**2 * terms["tension_rate"]
    g_all = ca.vertcat(*reg.g) if reg.g else (ca.SX(0, 1) if options.graph == "sx" else ca.MX(0, 1))
    # The objective is divided by its size at the starting point (a parameter, set per solve).
    inverse_scale = sym("inverse_scale")
    f_raw = objective + 0.0 * ca.sum1(w) if reg.nx else objective
    f_scaled = f_raw * inverse_scale
    lbg = np.concatenate([b.lower for b in reg.cons]) if reg.cons else np.zeros(0)
    term_vec = ca.vertcat(*[terms[k] + 0.0 * ca.sum1(w) if reg.nx else terms[k]
                            for k in ("effort", "tension", "acceleration", "time", "fit", "tension_rate")])
    fields = {
        "variables": reg.vars, "constraints": reg.cons, "n_variables": reg.nx, "n_constraints": reg.ng,
        "lbx": lbx, "ubx": ubx, "lbg": lbg,
        "ubg": np.concatenate([b.upper for b in reg.cons]) if reg.cons else np.zeros(0),
        "objective_scale": _objective_scale(problem, float(layout.windows[-1][1] - layout.windows[0][0])),
        "objective_kind": problem.objective.kind,
        "_objective_fn": ca.Function("objective", [w], [f_raw]),
        "_terms": ca.Function("terms", [w], [term_vec]),
        "_g_fn": ca.Function("g", [w], [g_all]),
        "_stage_blocks": stage_blocks, "_contact_blocks": contact_blocks, "_apex_blocks": apex_blocks,
        "_reference_data": reference_data, "_reference_fn": reference,
        "ipopt": None,
    }
    if reg.nx == 0:
        return fields
    ipopt = {
        "tol": options.tolerance,
        "max_iter": options.max_iterations,
        "max_wall_time": options.max_wall_time,
        "print_level": 5 if options.verbose else 0,
        "sb": "yes",
        "linear_solver": "mumps",
        "hessian_approximation": "exact",
        # measured on the shipped problems: 2x fewer iterations from cold starts (a first
        # attempt adds FAST_IPOPT under a wall cap, see NlpOptions.fast_first)
        "mu_strategy": "adaptive",
        "constr_viol_tol": min(1e-6, 100 * options.tolerance),
        "acceptable_tol": max(1e-6, options.tolerance),
        "acceptable_constr_viol_tol": 1e-6,
    }
    ipopt.update(options.ipopt)
    nlp = {"x": w, "f": f_scaled, "g": g_all, "p": inverse_scale}
    first = dict(ipopt)
    fast_cap = 0.0
    if options.fast_first and not set(FAST_IPOPT) & set(options.ipopt):
        fast_cap = max(FAST_WALL_MIN, FAST_WALL_PER_VARIABLE * reg.nx)
        first.update(FAST_IPOPT)
        first["max_cpu_time"] = min(float(options.ipopt.get("max_cpu_time", math.inf)), fast_cap)
    opts = {"ipopt": first, "print_time": options.verbose, "error_on_fail": False}
    try:
        with captured(enabled=not options.verbose):
            solver = ca.nlpsol("nlp", "ipopt", nlp, opts)
    except RuntimeError as exc:
        raise SolverError(f"IPOPT refused the NLP or its options: {' '.join(str(exc).split())[:300]}") from exc
    fields["ipopt"] = IpoptRun(nlp, ipopt, options, solver, fast_cap, lbx, ubx, lbg)
    return fields


def _links(problem, layout: Layout, symbols, stage_blocks, positions, reg: _Registry, fixed, mass) -> None:
    """Continuity between consecutive stages; corner rules across polyline corners."""
    rule = getattr(problem.path, "corner_rule", None)
    for j, corner in enumerate(layout.corners):
        a, b = layout.stages[j], layout.stages[j + 1]
        sa, sb = symbols[j], symbols[j + 1]
        name = f"link.{a.name}->{b.name}"
        meta = {"stage": b.name, "phase": problem.phases[b.phase].name}
        if not (fixed(stage_blocks[j]["s"], -1) and fixed(stage_blocks[j + 1]["s"], 0)):
            reg.con(f"{name}.s", "link", sb.s[0] - sa.s[-1], 0.0, 0.0, "m", 1.0, [0], **meta)
        if corner is None:
            reg.con(f"{name}.sdot", "link", sb.sdot[0] - sa.sdot[-1], 0.0, 0.0, "1/s", 1.0, [0], **meta)
            continue
        t_in, t_out = corner.t_in, corner.t_out
        # s_dot+ den = s_dot- num (SPEC 10.3), the contact where the search places it
        num, den = corner_terms(rule, corner, positions[a.contacts[0]] if rule == "leg_impulse" else None)
        expr = sb.sdot[0] * den - sa.sdot[-1] * num
        if rule == "leg_impulse":
            # The impulse along the leg must push and lie in the contact's cone (SPEC 10.3).
            contact: Contact = problem.contacts[a.contacts[0]]
            if contact.kind != GRASP:
                impulse = mass * (sb.sdot[0] * ca.DM(t_out.tolist()) - sa.sdot[-1] * ca.DM(t_in.tolist()))
                G, _ = contact.rows()
                for r, row_name in enumerate(contact.row_names):
                    if row_name == "f_max":
                        continue
                    reg.con(f"corner{corner.index}.impulse.{contact.name}.{row_name}", "impulse",
                            float(G[r, 0]) * impulse[0] + float(G[r, 1]) * impulse[1], -math.inf, 0.0,
                            "N s", 1.0, [0], contact=contact.name, row=row_name, **meta)
        # the rule itself is refused here; the impulse rows above hold it in the cone
        corner_ratio(rule, corner, [problem.contacts[n] for n in a.contacts], check_cone=False)
        reg.con(f"{name}.sdot.{rule}", "link", expr, 0.0, 0.0, "1/s", 1.0, [0], **meta)


def _apexes(problem, layout: Layout, symbols, stage_blocks, positions, apex_blocks, reg: _Registry, fixed,
            get) -> None:
    """Apex place (over a contact, where it is free) and apex speed (SPEC section 3)."""
    for node in layout.apexes:
        stage = layout.stages[node.stage]
        sym = symbols[node.stage]
        blocks = stage_blocks[node.stage]
        phase = problem.phases[node.phase]
        apex = phase.apex
        i = 0 if node.node == 0 else -1
        s_node = sym.s[i]
        v_node = sym.sdot[i]
        p, dp, _ = _stage_path(problem, stage)(s_node)
        meta = {"stage": stage.name, "phase": phase.name}
        point = [0 if i == 0 else stage.nodes - 1]
        if apex.where == "over_contact":
            c = positions[phase.contacts[0]]
            if not (fixed(blocks["s"], i) and isinstance(c, ca.DM)):
                reg.con(f"{phase.name}.apex.place", "apex", p[0] - c[0], 0.0, 0.0, "m", 1.0, point, **meta)
        speed = ca.norm_2(dp) * v_node
        block = apex_blocks.get(node.phase)
        if block is not None:
            target = get(block)
            reg.con(f"{phase.name}.apex.speed", "apex", speed - target, 0.0, 0.0, "m/s", 1.0, point, **meta)
        elif not (fixed(blocks["sdot"], i) and fixed(blocks["s"], i)):
            reg.con(f"{phase.name}.apex.speed", "apex", speed, apex.speed, apex.speed, "m/s", 1.0, point, **meta)


# ---------------------------------------------------------------------------
# Reading a decision vector
# ---------------------------------------------------------------------------


def _positions(built: BuiltNlp, x: np.ndarray) -> dict[str, np.ndarray]:
    problem = built.problem
    out = {name: np.array(c.position, dtype=float) for name, c in problem.contacts.items()}
    # IPOPT relaxes bounds by ~1e-8 (bound_relax_factor): clip back into the box.
    for name, block in built._contact_blocks.items():
        lo, hi = built.lbx[block.slice], built.ubx[block.slice]
        value = np.clip(np.array(x[block.slice], dtype=float), lo, hi)
        if block.kind == "contact_position":
            out[name] = value
        else:
            a, b = (np.asarray(v, dtype=float) for v in problem.search.contacts[name].along)
            out[name] = a + float(value[0]) * (b - a)
    return out


def _stage_values(built: BuiltNlp, x: np.ndarray) -> list[StageValues]:
    problem, layout = built.problem, built.layout
    weight = problem.body.mass * problem.body.gravity
    hs = built.options.transcription == "hermite_simpson"
    out = []
    t_start = 0.0
    for si, (stage, blocks) in enumerate(zip(layout.stages, built._stage_blocks, strict=True)):
        n = stage.nodes
        two = len(stage.contacts) == 2
        if layout.prescribed:
            t0, t1 = layout.windows[si]
            t = np.linspace(t0, t1, n)
            s, sdot, u = (np.asarray(a, dtype=float) for a in problem.motion.s_of_t(t))
        else:
            # IPOPT relaxes bounds by about 1e-8 (bound_relax_factor): a sliver's duration, bounded
            # by SLIVER_DURATION_MIN, may come back a few 1e-9 s below zero; time never runs back.
            T = max(float(x[blocks["duration"].slice][0]), 0.0)
            t = t_start + T * np.linspace(0.0, 1.0, n)
            t_start += T
            s, sdot, u = (np.array(x[blocks[k].slice], dtype=float) for k in ("s", "sdot", "u"))
        tension = x[blocks["tension"].slice] * weight if two else np.full(n, np.nan)
        vals = StageValues(stage, t, s, sdot, u, np.array(tension, dtype=float))
        if hs:
            tm = 0.5 * (t[:-1] + t[1:])
            vals.t_mid = tm
            if layout.prescribed:
                vals.s_mid, vals.sdot_mid, vals.u_mid = (np.asarray(a, dtype=float) for a in problem.motion.s_of_t(tm))
            else:
                vals.u_mid = np.array(x[blocks["u_mid"].slice], dtype=float)
                vals.s_mid, vals.sdot_mid = hs_midpoints(s, sdot, u, vals.u_mid, (t[-1] - t[0]) / (n - 1))
            vals.tension_mid = (np.array(x[blocks["tension_mid"].slice], dtype=float) * weight if two
                                else np.full(n - 1, np.nan))
        out.append(vals)
    return out


def _dense_values(built: BuiltNlp, vals: StageValues) -> tuple[np.ndarray, ...]:
    k = built.options.dense_per_interval
    hs = built.options.transcription == "hermite_simpson"
    t, s, sdot, u, tension, interval = dense_states(vals, k, hs)
    if built.layout.prescribed:
        s, sdot, u = (np.asarray(a, dtype=float) for a in built.problem.motion.s_of_t(t))
    return t, s, sdot, u, tension, interval


@dataclass
class _Evaluation:
    values: list[StageValues]
    positions: dict[str, np.ndarray]
    contacts: dict[str, Contact]
    nodes: list[Points]
    dense: list[Points]
    dense_interval: list[np.ndarray]
    dense_worst: float
    dense_items: list[tuple[int, int, str, str, float]]  # (stage, interval, contact, row, shortfall)
    moment_miss: float
    moment_where: str


def _evaluate(built: BuiltNlp, x: np.ndarray) -> _Evaluation:
    problem, layout = built.problem, built.layout
    values = _stage_values(built, x)
    positions = _positions(built, x)
    contacts = moved_contacts(problem, positions)
    nodes, dense, dense_interval, items = [], [], [], []
    worst = 0.0
    moment_miss, moment_where = 0.0, ""
    for si, vals in enumerate(values):
        stage = vals.stage
        pts = evaluate(problem, stage, contacts, *node_points(vals), prescribed=layout.prescribed)
        nodes.append(pts)
        t, s, sdot, u, tension, interval = _dense_values(built, vals)
        dpts = evaluate(problem, stage, contacts, t, s, sdot, u, tension, prescribed=layout.prescribed,
                        project_tension=True)
        dense.append(dpts)
        dense_interval.append(interval)
        shortfall, found = cone_violations(contacts, stage, dpts)
        worst = max(worst, float(shortfall.max(initial=0.0)))
        items.extend((si, int(interval[i]), name, row, short) for i, name, row, short in found)
        if layout.prescribed and len(stage.contacts) == 1:
            given = moment_about_com(problem.moment, pts.s, pts.t, clip=True)
            miss = np.abs(pts.moment - given)
            if miss.size and float(miss.max()) > moment_miss:
                j = int(np.argmax(miss))
                moment_miss = float(miss[j])
                moment_where = (
                    f"the prescribed motion needs m_y = {pts.moment[j]:.4g} N m on {stage.contacts[0]} at "
                    f"t = {pts.t[j]:.4g} s (phase {problem.phases[stage.phase].name}) but the problem gives "
                    f"{given[j]:.4g} N m"
                )
    return _Evaluation(values, positions, contacts, nodes, dense, dense_interval, worst, items,
                       moment_miss, moment_where)


def _backoff(built: BuiltNlp, ubg: np.ndarray, items, weight: float) -> bool:
    """Tighten the rows whose dense re-check failed, at the nodes around each failure.

    Each row entry next to a failing interval is lowered by 1.5 times the worst
    shortfall found there (at most :data:`MAX_BACKOFF_PER_WEIGHT` body weights per
    round); the back-offs accumulate over rounds, so a row still short is tightened
    further. Returns whether anything changed.
    """
    index = {b.name: b for b in built.constraints}
    amounts: dict[int, float] = {}
    for si, interval, contact, row, short in items:
        stage = built.layout.stages[si]
        amount = min(1.5 * short, MAX_BACKOFF_PER_WEIGHT * weight) / weight
        # a row the NLP leaves out (implied by others) is tightened through the rows that imply it
        targets = built.problem.contacts[contact].implied_by(row) or ((row, 1.0),)
        for target, factor in targets:
            for name, entries in ((f"{stage.name}.cone.{contact}.{target}", (interval, interval + 1)),
                                  (f"{stage.name}.cone.{contact}.{target}@mid", (interval,))):
                block = index.get(name)
                if block is None:
                    continue
                for e in entries:
                    if 0 <= e < block.size:
                        j = block.offset + e
                        amounts[j] = max(amounts.get(j, 0.0), factor * amount)
    for j, amount in amounts.items():
        ubg[j] -= amount
    return bool(amounts)


# ---------------------------------------------------------------------------
# Solve
# ---------------------------------------------------------------------------


def _phase_table(built: BuiltNlp, ev: _Evaluation) -> list[dict[str, Any]]:
    problem = built.problem
    table = []
    for k, phase in enumerate(problem.phases):
        ts = [v.t for v in ev.values if v.stage.phase == k]
        table.append({"name": phase.name, "contacts": list(phase.contacts),
                      "t0": float(ts[0][0]), "t1": float(ts[-1][-1])})
    return table


def _transitions(built: BuiltNlp, ev: _Evaluation) -> list[Transition]:
    problem, layout = built.problem, built.layout
    out = []
    for j in range(len(layout.stages) - 1):
        a, b = layout.stages[j], layout.stages[j + 1]
        if a.phase == b.phase:
            continue
        pa, pb = ev.nodes[j], ev.nodes[j + 1]
        out.append(Transition(
            problem.phases[a.phase].name, problem.phases[b.phase].name, s=float(pb.s[0]), t=float(pb.t[0]),
            speed=float(np.hypot(*pa.velocity[-1])), speed_after=float(np.hypot(*pb.velocity[0])), method="nlp",
        ))
    return out


def _corner_impulses(built: BuiltNlp, ev: _Evaluation) -> list[dict[str, Any]]:
    problem = built.problem
    return [
        corner_impulse(corner, problem.path.corner_rule, problem.body.mass, ev.nodes[j].velocity[-1],
                       ev.nodes[j + 1].velocity[0], t=float(ev.nodes[j + 1].t[0]))
        for j, corner in enumerate(built.layout.corners) if corner is not None
    ]


def _start_scale(built: BuiltNlp, traj: Trajectory) -> float:
    """The objective scale for a solve started on ``traj`` (its duration sets the size)."""
    duration = float(traj.t[-1] - traj.t[0]) if len(traj.t) > 1 else 1.0
    return _objective_scale(built.problem, duration)


def _attempt(settings: str, result: dict[str, Any]) -> dict[str, Any]:
    return {"settings": settings, "return_status": result["status"], "iterations": result["iterations"],
            "wall_time_s": result["wall"]}


def _retry_with_defaults(built: BuiltNlp, result: dict[str, Any]) -> bool:
    """Whether a fast first attempt's end calls for a run with IPOPT's defaults: anything
    but an answer, except the user's own iteration budget or wall time."""
    status = result["status"]
    return not (status in _SUCCESS or status in ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded"))


def _ipopt_status(name: str, g: np.ndarray, built: BuiltNlp) -> Status:
    status = _STATUS.get(name)
    if status is not None:
        return status
    if name in ("Restoration_Failed", "Search_Direction_Becomes_Too_Small", "Error_In_Step_Computation"):
        # IPOPT stops there both on an infeasible problem and on a numerical dead end:
        # the size of the remaining violation tells them apart.
        miss = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0) if g.size else np.zeros(1)
        return Status.INFEASIBLE if float(miss.max(initial=0.0)) > 1e-4 else Status.FAILED
    return Status.FAILED


def solve_nlp(built: BuiltNlp, warm_start: Solution | None = None) -> Solution:
    """Solve a built NLP (SPEC section 9) and return its checked :class:`Solution`.

    Parameters
    ----------
    built: from :func:`build_nlp`.
    warm_start: any solver's Solution of the same problem (recursion baseline, QP, an
        earlier NLP answer), or None for the NLP's own starting guess.

    Returns
    -------
    A Solution with solver "nlp": status mapped from IPOPT; on success the samples at
    the nodes (and Hermite-Simpson midpoints), the dense re-check in ``dense`` with its
    worst cone violation in ``metrics.dense_max_cone_violation_N``; on failure a
    message naming the worst constraints of the last iterate by kind, contact, phase and
    node. ``solve`` holds IPOPT's status, iterations, and the build and solve wall times.

    Raises
    ------
    SolverError: a warm start of another problem, or IPOPT could not run at all.
    """
    problem, options, layout = built.problem, built.options, built.layout
    weight = problem.body.mass * problem.body.gravity
    if warm_start is None or layout.prescribed:
        traj = built.guide
    else:
        traj = trajectory_from_solution(problem, warm_start)
    solve_started = time.perf_counter()
    run = built.ipopt
    previous = run.last if (run is not None and run.last is not None and warm_start is run.last[0]) else None
    if previous is None:
        x0 = built.initial_point(traj)
        scale = _start_scale(built, traj)
        if run is not None:
            run.scale = scale
        ubg = built.ubg.copy()
    else:
        x0, ubg = previous[1]["x"], previous[2].copy()
    iterations, rounds, ipopt_wall = 0, 0, 0.0
    attempts: list[dict[str, Any]] = []
    if run is None:
        x = x0
        g = np.asarray(built._g_fn(x), dtype=float).reshape(-1) if built.n_constraints else np.zeros(0)
        ipopt_name = "no free variables (evaluated)"
        miss = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0) if g.size else np.zeros(0)
        status = Status.OPTIMAL if float(miss.max(initial=0.0)) <= 1e-9 else Status.INFEASIBLE
        ev = _evaluate(built, x)
    else:
        if previous is None:
            run.prepare_warm_solver()
            result = run.run(x0, ubg)
            if run.fast_cap > 0.0:
                attempts.append(_attempt("fast", result))
                if _retry_with_defaults(built, result):
                    logger.info("fast IPOPT attempt ended %s after %d iterations; solving again with IPOPT's "
                                "default barrier settings", result["status"], result["iterations"])
                    iterations += result["iterations"]
                    ipopt_wall += result["wall"]
                    result = run.run(x0, ubg, default=True)
                    attempts.append(_attempt("default", result))
        else:
            result = run.run(x0, ubg, previous[1]["lam_x"], previous[1]["lam_g"])
        iterations += result["iterations"]
        ipopt_wall += result["wall"]
        status = _ipopt_status(result["status"], result["g"], built)
        ev = _evaluate(built, result["x"])
        tolerance = DENSE_TOLERANCE_PER_WEIGHT * weight
        while (status in (Status.OPTIMAL, Status.FEASIBLE) and ev.dense_worst > tolerance
               and rounds < options.dense_rounds and _backoff(built, ubg, ev.dense_items, weight)):
            rounds += 1
            again = run.run(result["x"], ubg, result["lam_x"], result["lam_g"])
            iterations += again["iterations"]
            ipopt_wall += again["wall"]
            again_status = _ipopt_status(again["status"], again["g"], built)
            if again_status not in (Status.OPTIMAL, Status.FEASIBLE):
                logger.info("refinement round %d ended %s; keeping the previous answer", rounds, again["status"])
                break
            result, status = again, again_status
            ev = _evaluate(built, result["x"])
        x, g, ipopt_name = result["x"], result["g"], result["status"]
    solve_wall = time.perf_counter() - solve_started

    tol_moment = 1e-6 * weight
    if ev.moment_miss > tol_moment and status in (Status.OPTIMAL, Status.FEASIBLE):
        status = Status.INFEASIBLE
    samples = build_samples(problem, list(zip(layout.stages, ev.nodes, strict=True)), "samples")
    dense = build_samples(problem, list(zip(layout.stages, ev.dense, strict=True)), "dense")
    terms = built.terms(x)
    obj = problem.objective
    value = sum(w * terms[k] for k, w in obj.weights.items() if w > 0)
    if obj.tension_rate_weight > 0:
        value += obj.tension_rate_weight * weight**2 * terms["tension_rate"]
    duration = float(samples.t[-1] - samples.t[0]) if len(samples) else 0.0
    nodes_cone = 0.0
    for stage, pts in zip(layout.stages, ev.nodes, strict=True):
        short, _ = cone_violations(ev.contacts, stage, pts)
        nodes_cone = max(nodes_cone, float(short.max(initial=0.0)))
    balance = _balance_residual(samples, problem)
    scaled_miss = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0) if g.size else np.zeros(0)
    metrics = {
        "max_cone_violation_N": nodes_cone,
        "max_balance_residual_N": balance,
        "duration_s": duration,
        "dense_max_cone_violation_N": ev.dense_worst,
        "max_constraint_violation_scaled": float(scaled_miss.max(initial=0.0)),
        "refinement_rounds": rounds,
        "objective_terms": terms,
    }
    if layout.apexes:
        metrics["apex"] = {}
        for node in layout.apexes:
            pts = ev.nodes[node.stage]
            i = 0 if node.node == 0 else len(ev.values[node.stage].t) - 1
            if built.options.transcription == "hermite_simpson" and i:
                i = len(pts.t) - 1
            metrics["apex"][problem.phases[node.phase].name] = {
                "s": float(pts.s[i]), "x": float(pts.p[i, 0]), "speed": float(np.hypot(*pts.velocity[i])),
            }
    if layout.prescribed:
        metrics["moment_mismatch_Nm"] = ev.moment_miss
    if built._reference_data is not None:
        metrics["fit_rms_speed_error_m_s"] = _fit_rms(built, samples)
    solve = SolveInfo(
        backend="ipopt",
        return_status=ipopt_name,
        iterations=iterations,
        wall_time_s=solve_wall,  # replaced by the whole solve's time once checked
        ipopt_wall_time_s=ipopt_wall,
        build_time_s=built.build_time_s,
        converged=status in (Status.OPTIMAL, Status.FEASIBLE),
        warm_start=traj.source if warm_start is not None or layout.prescribed else f"{traj.source} (built-in)",
        attempts=tuple(attempts) if attempts else None,
        details={"transcription": options.transcription, "nodes_per_phase": options.nodes_per_phase,
                 "graph": options.graph, "n_variables": built.n_variables, "n_constraints": built.n_constraints},
    )
    message = _message(built, status, ipopt_name, iterations, value, duration, ev, g, rounds)
    solution = Solution.for_problem(
        problem, "nlp", status, message, _phase_table(built, ev), samples, contacts=ev.contacts,
        transitions=_transitions(built, ev),
        corner_impulses=_corner_impulses(built, ev),
        objective=Objective(obj.kind, float(value), _objective_unit(problem)),
        metrics=Metrics(**metrics),
        solve=solve,
        dense=dense,
    )
    if run is not None:
        run.last = (solution, result, ubg)
    if solution.is_feasible_status:
        # the one check of this answer: optimizer.solve hands it on rather than checking again
        report = solution.check(dense=dense is not None)
        if not report.passed:
            worst = report.worst.message if report.worst is not None else "an invariant"
            solution.status = Status.FAILED
            solution.message = f"IPOPT reported {ipopt_name}, but the answer fails its own check: {worst}"
            solution.failure = None if report.worst is None else Failure.from_violation(report.worst)
            solution.solve = solution.solve.with_(converged=False)
    solution.solve = solution.solve.with_(wall_time_s=time.perf_counter() - solve_started)
    return solution


def _objective_unit(problem) -> str:
    weights = {k: w for k, w in problem.objective.weights.items() if w > 0}
    if len(weights) == 1 and problem.objective.tension_rate_weight == 0:
        return OBJECTIVE_UNITS[next(iter(weights))]
    return "weighted sum of SI terms"


def _balance_residual(samples: Samples, problem) -> float:
    """[N] the worst force-balance miss over the samples (SPEC section 2)."""
    p = samples.position
    total = np.zeros((len(samples), 2))
    for f in samples.forces.values():
        total += f
    need = problem.body.mass * (samples.acceleration + np.array([0.0, problem.body.gravity]))
    return float(np.linalg.norm(total - need, axis=1).max(initial=0.0)) if len(p) else 0.0


def _fit_rms(built: BuiltNlp, samples: Samples) -> float:
    s_ref, v_ref = built._reference_data
    speed = np.hypot(samples.xd, samples.zd)
    ref = np.interp(samples.s, s_ref, v_ref)
    return float(np.sqrt(np.mean((speed - ref) ** 2)))


def _message(built: BuiltNlp, status: Status, ipopt_name: str, iterations: int, value: float, duration: float,
             ev: _Evaluation, g: np.ndarray, rounds: int) -> str:
    problem = built.problem
    kind = problem.objective.kind
    if status in (Status.OPTIMAL, Status.FEASIBLE):
        text = (f"{status.value}: {kind} {value:.6g} {_objective_unit(problem)}, duration {duration:.4g} s, "
                f"{iterations} IPOPT iterations ({ipopt_name})")
        text += f"; dense re-check: worst cone violation between nodes {ev.dense_worst:.3g} N"
        if rounds:
            text += f" after {rounds} refinement round{'s' if rounds > 1 else ''}"
        if ev.dense_items and ev.dense_worst > DENSE_TOLERANCE_PER_WEIGHT * problem.body.mass * problem.body.gravity:
            si, interval, contact, row, short = max(ev.dense_items, key=lambda it: it[4])
            stage = built.layout.stages[si]
            text += (f" ({row} of {contact} {describe_point(stage, problem.phases[stage.phase].name, interval + 0.5)})")
        return text
    worst = worst_constraints(built.constraints, g)
    lead = f"{status.value}: IPOPT ended {ipopt_name} after {iterations} iterations"
    if ev.moment_miss > 1e-6 * problem.body.mass * problem.body.gravity:
        return f"{lead}; {ev.moment_where}"
    if not worst:
        return f"{lead}; no constraint is violated at the last iterate"
    return f"{lead}; worst at the last iterate: " + "; ".join(text for _, text, _ in worst)


def _pinned_switches(built: BuiltNlp, solution: Solution) -> list[tuple[int, float, str]]:
    """Free phase switches that sit on a break of the path: (phase before, break s, side).

    side "before": the switch is at the end of the earlier phase's piece (the optimum may
    lie past the break, in the later phase's piece); "after": at the start of the later
    phase's piece.
    """
    problem, layout = built.problem, built.layout
    out = []
    if not problem.search.switch_points or layout.prescribed:
        return out
    tol = 1e-7 * max(1.0, problem.path.s_max)
    for j in range(len(layout.stages) - 1):
        a, b = layout.stages[j], layout.stages[j + 1]
        if a.phase == b.phase:
            continue
        t_switch = next(tr for tr in solution.transitions if tr.from_phase == problem.phases[a.phase].name)
        s = float(t_switch.s)
        if a.piece.index != b.piece.index:
            out.append((a.phase, a.piece.end, "both"))
        elif abs(s - a.piece.end) <= tol and a.piece.end < problem.s_stop - tol:
            out.append((a.phase, a.piece.end, "before"))
        elif abs(s - a.piece.start) <= tol and a.piece.start > problem.s_start + tol:
            out.append((a.phase, a.piece.start, "after"))
    return out


def _moved_guide(problem, solution: Solution, k: int, s_break: float, into_later: bool) -> Trajectory:
    """The solution's trajectory with phase k's switch moved across the break at s_break."""
    traj = trajectory_from_solution(problem, solution)
    span = 0.02 * max(problem.path.length, 1e-3)
    if into_later:
        # the break goes to phase k + 1: samples of phase k just before it change phase
        lo = max(s_break - span, traj.s[traj.phase == k].min(initial=s_break) + 0.5 * span)
        move = (traj.phase == k) & (traj.s > lo) & (traj.s <= s_break + 1e-12)
        traj.phase[move] = k + 1
    else:
        hi = min(s_break + span, traj.s[traj.phase == k + 1].max(initial=s_break) - 0.5 * span)
        move = (traj.phase == k + 1) & (traj.s >= s_break - 1e-12) & (traj.s < hi)
        traj.phase[move] = k
    traj.source = f"{solution.solver} with switch {problem.phases[k].name} moved across s = {s_break:.4g}"
    return traj


def _flipped_guide(problem, built: BuiltNlp) -> Trajectory | None:
    """The guide with every switch that has a sliver stage moved to the corner's other side.

    Where two fixed phase curves cross on (or within a sliver of) a corner, the discrete
    curves cross on one side of it, which the guide cannot tell: a sliver before the corner
    is infeasible when they cross just after it. The samples between the switch and the
    corner, and the first one past the corner, change phase; None where there is no sliver.
    """
    layout = built.layout
    traj = built.guide
    phase = traj.phase.copy()
    moved = False
    for j, stage in enumerate(layout.stages):
        if not stage.sliver:
            continue
        if stage.part == 0:  # the later phase starts on the incoming piece: give it to the earlier
            s_corner, k = float(stage.end_cut.s), stage.phase
            idx = np.flatnonzero(traj.phase == k)
            upto = idx[traj.s[idx] <= s_corner + 1e-12]
            past = idx[traj.s[idx] > s_corner + 1e-12]
            if not past.size:
                continue
            phase[np.concatenate([upto, past[:1]])] = k - 1
        else:  # the earlier phase ends on the outgoing piece: give it to the later
            s_corner, k = float(layout.stages[j - 1].end_cut.s), stage.phase
            idx = np.flatnonzero(traj.phase == k)
            after = idx[traj.s[idx] >= s_corner - 1e-12]
            before = idx[traj.s[idx] < s_corner - 1e-12]
            if not before.size:
                continue
            phase[np.concatenate([before[-1:], after])] = k + 1
        moved = True
    if not moved:
        return None
    flipped = dataclasses.replace(traj, phase=phase, source=f"{traj.source} with its switches across the corners")
    return flipped


def _explore(problem, options: NlpOptions, built: BuiltNlp, solution: Solution) -> Solution:
    """Local search over which side of a break each pinned switch lies (see solve_problem).

    Each round tries the pinned switches of the best answer so far, one side at a time, and
    moves to the first that improves it. A move that gains less than :data:`EXPLORE_GAIN`
    (relative) is kept but ends the search, as does the budget of
    :data:`EXPLORE_TRIES_PER_SWITCH` builds per free switch: each try is a build and a solve.
    """
    best, best_built = solution, built
    tried: set[tuple[int, float, bool]] = set()
    budget = EXPLORE_TRIES_PER_SWITCH * max(1, len(problem.phases) - 1)
    tries = 0
    go_on = True
    while go_on and tries < budget:
        go_on = False
        for k, s_break, side in _pinned_switches(best_built, best):
            sides = (True, False) if side == "both" else (side == "after",)
            for into_later in sides:
                key = (k, round(s_break, 9), into_later)
                if key in tried or tries >= budget:
                    continue
                tried.add(key)
                tries += 1
                try:
                    guide = _moved_guide(problem, best, k, s_break, into_later)
                    candidate_built = _build_on(problem, options, guide)
                    candidate = solve_nlp(candidate_built, None)
                except McsynthError as exc:
                    logger.info("moving switch %s across s = %.4g failed: %s", problem.phases[k].name, s_break, exc)
                    continue
                old = best.objective.value
                new = candidate.objective.value if candidate.is_feasible_status else math.inf
                if new < old - 1e-9 * abs(old):
                    logger.info("switch %s moved across s = %.4g: %s %.6g -> %.6g", problem.phases[k].name, s_break,
                                problem.objective.kind, old, new)
                    best, best_built = candidate, candidate_built
                    go_on = old - new >= EXPLORE_GAIN * abs(old)
                    break
            else:
                continue
            break
    if best is not solution:
        best.solve = best.solve.with_(explored_from=solution.objective.value)
    return best


def _build_on(problem, options: NlpOptions, guide: Trajectory) -> BuiltNlp:
    """build_nlp with a ready trajectory as guide (and default starting point)."""
    started = time.perf_counter()
    layout, cuts = make_layout(problem, guide, options.nodes_per_phase)
    _check_clearance(problem, layout)
    try:
        fields = _assemble(problem, options, layout)
    except SolverError:
        raise
    except (RuntimeError, NotImplementedError) as exc:
        raise SolverError(f"building the NLP failed: {' '.join(str(exc).split())[:300]}") from exc
    return BuiltNlp(problem=problem, options=options, layout=layout, cuts=cuts, guide=guide,
                    build_time_s=time.perf_counter() - started, **fields)


def solve_problem(problem, options: NlpOptions | None = None, warm_start: Solution | None = None) -> Solution:
    """Build and solve the NLP of a problem in one call.

    The stages are placed on the warm start (else on the built-in guess). With
    ``options.multistart`` and a warm start, the NLP is also built and solved from the
    built-in guess, and the better of the two feasible answers is kept (its
    ``solve.starts`` lists both). With ``options.explore_breaks`` (default), every
    free phase switch that the answer leaves on a break of the path, where the layout
    pins it, is tried on the other side of the break (stages placed again on the answer,
    with a sliver of it given to the other phase), and any improvement is kept.
    """
    if options is None:
        options = NlpOptions.from_problem(problem)
    built = build_nlp(problem, options, guide=warm_start if problem.motion is None else None)
    solution = solve_nlp(built, warm_start)
    if not solution.is_feasible_status and problem.motion is None:
        flipped = _flipped_guide(problem, built)
        if flipped is not None:
            logger.info("no answer with the switches before the corners they lie on (%s); trying the other side",
                        solution.message)
            try:
                other_built = _build_on(problem, options, flipped)
                other = solve_nlp(other_built, None)
            except McsynthError as exc:
                logger.info("the switches on the other side of the corners failed: %s", exc)
            else:
                if other.is_feasible_status:
                    solution, built = other, other_built
    if options.multistart and warm_start is not None and problem.motion is None:
        other_built = build_nlp(problem, options)
        other = solve_nlp(other_built, None)
        starts = tuple(Start(s.solve.warm_start, s.status.value, objective=s.objective.value)
                       for s in (solution, other))
        if other.is_feasible_status and (
            not solution.is_feasible_status or other.objective.value < solution.objective.value
        ):
            solution, built = other, other_built
        solution.solve = solution.solve.with_(starts=starts)
    if options.explore_breaks and solution.is_feasible_status:
        solution = _explore(problem, options, built, solution)
    return solution
