"""Building the collocation NLP of a problem (docs/physics.md §9; the mathematics: :mod:`optimizer.nlp.problem`).

:func:`build_nlp` places the stages on a guide trajectory (:mod:`optimizer.nlp.layout`),
refuses geometry the dynamics cannot move on (:func:`_check_clearance`), and
:func:`_assemble` writes the program: variables per stage and contact, the nodes' rows
(:mod:`optimizer.nlp.expressions`), the dynamics of the transcription, the links and
corner jumps between stages, apexes, durations and the objective, then makes the first
IPOPT instance. On an SX graph with the trapezoidal rule the program is first written on
symbols of the nodes' outputs, from which the Lagrangian's Hessian is assembled node by
node (:func:`_separable_hessian`), then the outputs are substituted in. ``_assemble``
stays one function of some 300 lines: it threads one registry and one set of symbols
through the program's blocks in their order, and the blocks' offsets are that order.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Any

import casadi as ca
import numpy as np

from models.contacts import GRASP, Contact
from models.corners import corner_ratio, corner_terms
from models.errors import SolverError
from models.paths import Polyline
from optimizer.nlp.blocks import VariableBlock, _Registry
from optimizer.nlp.expressions import (
    _contact_corners,
    _node_function,
    _reach_never_binds,
    _reference_function,
    _stage_path,
)
from optimizer.nlp.layout import Layout, make_layout, stage_geometry
from optimizer.nlp.native_output import captured
from optimizer.nlp.options import (
    DURATION_MAX,
    DURATION_MIN,
    FAST_WALL_MIN,
    FAST_WALL_PER_VARIABLE,
    MIN_CLEARANCE,
    NO_LAGRANGIAN_GRADIENT,
    SDOT_MAX,
    TENSION_COMPLEMENTARITY,
    NlpOptions,
    fast_ipopt,
)
from optimizer.nlp.program import BuiltNlp, IpoptRun, _StageSymbols
from optimizer.nlp.trajectory import Trajectory, cold_trajectory, motion_trajectory, trajectory_from_solution

logger = logging.getLogger(__name__)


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
            "path.corner_rule is required: a polyline with corners needs a corner rule (docs/physics.md §3.1); "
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
            blocks["duration"] = reg.var(f"{stage.name}.duration", "duration", 1, stage.least_duration, DURATION_MAX,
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
    separable = options.graph == "sx" and not hs
    node_parts: list[_NodePart] = []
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
        if separable:
            # the integrands come weighted by the step, and the graph is written on symbols of the
            # node outputs (substituted below): the node-separable Hessian (_separable_hessian)
            fn = _weighted(fn)
            inputs = [s.T, v.T, u.T, tau.T, t_nodes.T, *cpos, h]
            G_nodes, Q_nodes = fn.map(n)(*inputs)
            G = ca.SX.sym(f"{stage.name}.g", G_nodes.shape)
            Q = ca.SX.sym(f"{stage.name}.q", Q_nodes.shape)
            node_parts.append(_NodePart(fn, inputs, n, G, Q, G_nodes, Q_nodes))
        else:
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
            step = 1.0 if separable else h  # separable: Q is the integrands times h
            quad = [step / 2.0 * (ca.sum2(Q[r, :-1]) + ca.sum2(Q[r, 1:])) for r in range(4)]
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
    lifted = None
    if node_parts:
        lifted = (f_scaled, g_all, node_parts)
        y = ca.vertcat(*[part.symbols for part in node_parts])
        values = ca.vertcat(*[part.values for part in node_parts])
        f_raw, f_scaled, g_all, term_vec = ca.substitute([f_raw, f_scaled, g_all, term_vec], [y], [values])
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
    if problem.objective.weights.get("tension", 0.0) > 0:
        ipopt["compl_inf_tol"] = TENSION_COMPLEMENTARITY  # its limit may bind where its slope is 0
    ipopt.update(options.ipopt)
    nlp = {"x": w, "f": f_scaled, "g": g_all, "p": inverse_scale}
    first = dict(ipopt)
    fast_cap = 0.0
    fast = fast_ipopt(prescribed)
    if options.fast_first and not set(fast) & set(options.ipopt):
        fast_cap = max(FAST_WALL_MIN, FAST_WALL_PER_VARIABLE * reg.nx)
        first.update(fast)
        first["max_cpu_time"] = min(float(options.ipopt.get("max_cpu_time", math.inf)), fast_cap)
    opts = {"ipopt": first, "print_time": options.verbose, "error_on_fail": False, **NO_LAGRANGIAN_GRADIENT}
    try:
        if options.graph == "sx" and ipopt["hessian_approximation"] == "exact":
            opts.update(_derivatives(nlp, lifted))
        with captured(enabled=not options.verbose):
            solver = ca.nlpsol("nlp", "ipopt", nlp, opts)
    except RuntimeError as exc:
        raise SolverError(f"IPOPT refused the NLP or its options: {' '.join(str(exc).split())[:300]}") from exc
    fields["ipopt"] = IpoptRun(nlp, ipopt, options, solver, fast_cap, lbx, ubx, lbg)
    return fields


@dataclasses.dataclass(frozen=True)
class _NodePart:
    """One stage's node function as the graph uses it: ``fn`` mapped over the ``nodes`` at
    ``inputs`` gives ``g_values`` (constraint entries, rows x nodes) and ``q_values`` (the
    integrands times the step); the graph is first written on the symbols ``g`` and ``q``."""

    fn: ca.Function
    inputs: list
    nodes: int
    g: Any
    q: Any
    g_values: Any
    q_values: Any

    @property
    def symbols(self) -> Any:
        return ca.vertcat(ca.vec(self.g), ca.vec(self.q))

    @property
    def values(self) -> Any:
        return ca.vertcat(ca.vec(self.g_values), ca.vec(self.q_values))


def _weighted(fn: ca.Function) -> ca.Function:
    """A node function with the collocation step h as a last input and its integrands times h:
    the objective is then linear in the node outputs with weights free of the variables."""
    args = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    step = ca.SX.sym("h")
    g, q = fn(*args)
    return ca.Function(fn.name(), [*args, step], [g, step * q])


def _derivatives(nlp: dict[str, Any], lifted=None) -> dict[str, ca.Function]:
    """IPOPT's derivative functions of the NLP (``nlpsol``'s ``hess_lag``, ``jac_g`` and
    ``grad_f`` options).

    The gradient and the constraints' Jacobian are made as ``nlpsol`` makes them (the same
    factory calls on the same graph). The Lagrangian's Hessian, where the graph was written
    on node symbols (``lifted``: the objective and constraints on them, and the stages'
    :class:`_NodePart`), is assembled node by node (:func:`_separable_hessian`); else
    (Hermite-Simpson's midpoints are not affine in the variables, an MX graph) it is CasADi's
    factory on the whole graph.

    All three in this thread, one after the other. CasADi's symbolic expressions share their
    nodes and count their references without locks: the Hessian made on a second thread
    while this one ran the Jacobian's factory (which lets go of Python's lock) crashed the
    process now and then (a segmentation fault in ``_node_hessian`` beside ``factory``, one
    full test run in four), for some 0.14 s of wall time saved on the leap.
    """
    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
    hess_lag = None
    if lifted is not None:
        try:
            hess_lag = _separable_hessian(nlp["x"], nlp["p"], *lifted)
        except ValueError as exc:
            logger.info("the Hessian node by node does not apply (%s): CasADi's factory", exc)
    if hess_lag is None:
        hess_lag = oracle.factory("nlp_hess_l", ["x", "p", "lam:f", "lam:g"], ["triu:hess:gamma:x:x"],
                                  {"gamma": ["f", "g"]})
    jac_g = oracle.factory("nlp_jac_g", ["x", "p"], ["g", "jac:g:x"])
    grad_f = oracle.factory("nlp_grad_f", ["x", "p"], ["f", "grad:f:x"])
    return {"hess_lag": hess_lag, "jac_g": jac_g, "grad_f": grad_f}


def _separable_hessian(w: Any, inverse_scale: Any, f: Any, g: Any, parts: list[_NodePart]) -> ca.Function:
    """The upper triangle of the Lagrangian's Hessian, ``sigma f + lam' g``, node by node.

    ``f`` and ``g`` are written on the node outputs y (the parts' symbols), in which they are
    linear with weights free of the variables w (:func:`_weighted`): the Lagrangian is
    ``L0(w) + mu' y(w)``, ``mu`` the multipliers and the quadrature weights. Its Hessian is
    then L0's (the dynamics, links, apexes: a small graph) plus, for every node, ``A' H A``:
    H the Hessian of ``mu_k' y_k`` in the node's own inputs z_k (one small function per stage,
    differentiated once and mapped over its nodes) and A the constant Jacobian of
    ``z_k = A w + b``. CasADi's factory on the whole graph differentiates every inlined copy
    of the node expressions instead: 0.2 s of CPU on the leap against 0.1 s here, for the
    same sparsity and values to rounding (benchmarks/README.md). The result is an MX function
    of three steps: an SX function for L0's Hessian, the node inputs and their weights; each
    stage's node Hessians, mapped; an SX function that adds them up in the Hessian's
    sparsity (the mapped calls cost 0.24-0.4 ms more an evaluation than the factory's one SX
    function on the leap, about 5 ms a warm solve of 13 iterations). Raises ValueError where a premise
    fails (:func:`_derivatives` then falls back to the factory).
    """
    sigma = ca.SX.sym("lam_f")
    lam = ca.SX.sym("lam_g", g.numel())
    y = ca.vertcat(*[part.symbols for part in parts])
    lagrangian = sigma * f + ca.dot(lam, g)
    mu = ca.gradient(lagrangian, y)
    if ca.depends_on(mu, ca.vertcat(w, y)):
        raise ValueError("the Lagrangian is not linear in the node outputs with constant weights")
    rest = ca.triu(ca.hessian(lagrangian, w)[0])
    total = ca.SX.sym("rest", rest.sparsity())
    prepared, blocks, mapped = [rest], [total], []
    at = 0
    for part in parts:
        rows, count = part.g.shape[0], part.nodes
        weights = ca.vertcat(ca.reshape(mu[at: at + rows * count], rows, count),
                             ca.reshape(mu[at + rows * count: at + (rows + 4) * count], 4, count))
        at += (rows + 4) * count
        used = sorted(set(weights.sparsity().row()))  # an integrand the objective does not weigh is left out
        local, columns, jacobian, moving = _node_hessian(part, w, used)
        a = jacobian[moving, :]
        block = ca.SX.sym(f"{part.fn.name()}.hessian", ca.repmat(local.sparsity_out(0), 1, count))
        square = ca.triu2symm(ca.diagcat(*ca.horzsplit(block, local.size_out(0)[1])))
        total = total + ca.mtimes(a.T, ca.mtimes(square, a))
        prepared += [columns, weights[used, :]]
        blocks.append(block)
        mapped.append(local.map(count))
    prepare = ca.Function("nlp_hess_parts", [w, inverse_scale, sigma, lam], prepared)
    assemble = ca.Function("nlp_hess_sum", blocks, [ca.triu(total)])
    x, p, lam_f, lam_g = (ca.MX.sym(name, prepare.sparsity_in(i))
                          for i, name in enumerate(("x", "p", "lam_f", "lam_g")))
    got = prepare(x, p, lam_f, lam_g)
    hessian = assemble(got[0], *[fn(got[1 + 2 * i], got[2 + 2 * i]) for i, fn in enumerate(mapped)])
    return ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hessian], ["x", "p", "lam_f", "lam_g"],
                       ["triu_hess_gamma_x_x"])


def _node_hessian(part: _NodePart, w: Any, used: list[int]) -> tuple[ca.Function, Any, ca.DM, list[int]]:
    """A stage's node Hessian: the function ``(z, m) -> d2(m' y_used(z))/dz2`` in the node
    inputs that move with the variables; the node inputs z as columns, node by node (SX in
    w); their constant Jacobian in w (rows node by node) and its rows of the moving inputs.
    An input that is one constant at every node (a fixed contact's position) is written into
    the function."""
    fn, n = part.fn, part.nodes
    args, inputs = [], []
    for i, given in enumerate(part.inputs):
        given = ca.SX(given)
        if given.shape[1] != n and given.is_constant():
            args.append(ca.evalf(given))
        else:
            args.append(ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)))
            inputs.append((args[-1], given if given.shape[1] == n else ca.repmat(given, 1, n)))
    z = ca.vertcat(*[arg for arg, _ in inputs])
    columns = ca.vertcat(*[given for _, given in inputs])
    jacobian = ca.jacobian(ca.vec(columns), w)
    if ca.depends_on(jacobian, w):
        raise ValueError("a node input is not affine in the variables")
    a = ca.evalf(jacobian)
    width = z.numel()
    moving = sorted({r % width for r in a.sparsity().row()})
    out = ca.vertcat(*fn(*args))[used]
    m = ca.SX.sym("m", out.numel())
    local = ca.Function(f"{fn.name()}_hessian", [z, m], [ca.triu(ca.hessian(ca.dot(m, out), z[moving])[0])])
    return local, columns, a, [k * width + i for k in range(n) for i in moving]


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
        # s_dot+ den = s_dot- num (docs/physics.md §10.3), the contact where the search places it
        num, den = corner_terms(rule, corner, positions[a.contacts[0]] if rule == "leg_impulse" else None)
        expr = sb.sdot[0] * den - sa.sdot[-1] * num
        if rule == "leg_impulse":
            # The impulse along the leg must push and lie in the contact's cone (docs/physics.md §10.3).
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
    """Apex place (over a contact, where it is free) and apex speed (docs/physics.md §3)."""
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
