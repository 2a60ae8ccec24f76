"""The built NLP: a frozen record of its blocks, bounds and functions, and its IPOPT run state.

:class:`BuiltNlp` is what :func:`optimizer.nlp.build.build_nlp` made: read by name
(:meth:`BuiltNlp.variable`, :meth:`BuiltNlp.constraint`, :meth:`BuiltNlp.describe`),
started at any trajectory (:meth:`BuiltNlp.initial_point`). :class:`IpoptRun` is what
changes from solve to solve: the IPOPT instances (the first, a warm-restart one made on a
thread beside the first solve, one with IPOPT's default settings after a failed fast
attempt), the objective's scale and the last answer to restart from.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from models.errors import SolverError
from optimizer.nlp.blocks import ConstraintBlock, VariableBlock
from optimizer.nlp.layout import Layout, Stage, StageStart, closed_form_u, hs_midpoints, stage_geometry, stage_starts
from optimizer.nlp.native_output import captured
from optimizer.nlp.options import (
    NO_LAGRANGIAN_GRADIENT,
    OBJECTIVE_UNITS,
    NlpOptions,
)
from optimizer.nlp.trajectory import Trajectory, moved_contacts
from optimizer.runtime.interrupt import raised_after
from optimizer.solution import Solution

logger = logging.getLogger(__name__)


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
            x[blocks["duration"].slice] = max(start.t[-1] - start.t[0], stage.least_duration)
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
        return ca.nlpsol(name, "ipopt", self._nlp, {"ipopt": ipopt, "print_time": self._options.verbose,
                                                    "error_on_fail": False, **NO_LAGRANGIAN_GRADIENT, **shared})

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
