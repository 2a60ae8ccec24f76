"""From an NLP decision vector to a Solution: samples, dense re-check, messages
(docs/physics.md §9, SOLUTION_SCHEMA.md).

Everything here is numeric. The physics of every sample is recomputed from the
state with the models (closed-form u in one-contact stages, the planar
Multi-Contact Matrix in two-contact ones), so the samples balance exactly;
what the collocation leaves approximate shows up in the kinematics check and,
between nodes, in the dense block.

Dense re-check: each collocation interval is sampled ``K`` times with the
transcription's own interpolation (trapezoidal: linear controls, quadratic
states; Hermite-Simpson: quadratic controls, cubic states). The tension is an
internal force that does not move the body, so between nodes it is not bound
to the interpolated profile: the dense re-check uses the interpolated tension
clipped into the interval of tensions that keep every cone at that instant
(docs/physics.md §8), and reports a violation only where no tension would do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.contacts import Contact
from models.moment import moment_about_com
from models.multicontact import planar_reaction_forces
from models.single_contact import com_acceleration, cross_y, reaction_force
from optimizer.nlp.layout import Stage, closed_form_u, stage_geometry
from optimizer.nlp.trajectory import best_tension, tension_bounds
from optimizer.solution import Failure, Samples


@dataclass
class StageValues:
    """Solved values of one stage, physical units.

    t, s, sdot, u, tension: (n,) at the nodes (tension NaN with one contact);
    the ``*_mid`` arrays (n - 1,) at Hermite-Simpson midpoints, else None.
    """

    stage: Stage
    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    u: np.ndarray
    tension: np.ndarray
    t_mid: np.ndarray | None = None
    s_mid: np.ndarray | None = None
    sdot_mid: np.ndarray | None = None
    u_mid: np.ndarray | None = None
    tension_mid: np.ndarray | None = None


@dataclass
class Points:
    """Physics at evaluation points of one stage (nodes, midpoints or dense samples)."""

    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    u: np.ndarray
    p: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    tension: np.ndarray
    moment: np.ndarray
    forces: dict[str, np.ndarray]


def evaluate(problem, stage: Stage, contacts: dict[str, Contact], t, s, sdot, u, tension, *,
             prescribed: bool, project_tension: bool = False) -> Points:
    """The physics of a stage at points (docs/physics.md §3, §4, §6).

    One contact: u is the closed form at (s, sdot) for a free motion (the given u
    where it is singular); for a prescribed motion the given u stays and the moment
    is the one the motion needs, ``(c - p) x f``. Two contacts: the forces of the
    planar Multi-Contact Matrix at the given tension, or at the given tension clipped
    into the feasible interval when ``project_tension``.
    """
    mass, gravity = problem.body.mass, problem.body.gravity
    t, s, sdot, u = (np.asarray(a, dtype=float).reshape(-1) for a in (t, s, sdot, u))
    tension = np.asarray(tension, dtype=float).reshape(-1)
    p, dp, ddp = stage_geometry(problem, stage, s)
    moment = moment_about_com(problem.moment, s, t, clip=True)
    cs = [contacts[name] for name in stage.contacts]
    if len(cs) == 1 and not prescribed:
        u = closed_form_u(problem, stage, s, sdot, t, contacts, mass, gravity, u)
    b = sdot**2
    acc = np.asarray(com_acceleration(dp, ddp, u, b), dtype=float).reshape(-1, 2)
    forces: dict[str, np.ndarray] = {}
    if len(cs) == 1:
        f = np.asarray(reaction_force(mass, gravity, acc), dtype=float).reshape(-1, 2)
        forces[cs[0].name] = f
        if prescribed:
            r = cs[0].position - p
            moment = cross_y(r[:, 0], r[:, 1], f[:, 0], f[:, 1])
        tension = np.full(len(s), np.nan)
    else:
        if project_tension:
            # the forces, so every row's margin, are affine in the tension (docs/physics.md §6):
            # their values at f_t = 0 and at one body weight (one evaluation of both) give
            # margin = alpha + beta f_t, and the forces at the projected tension
            weight, n = mass * gravity, len(s)
            both = planar_reaction_forces(cs[0], cs[1], np.vstack([p, p]), mass, gravity, np.vstack([acc, acc]),
                                          np.tile(np.broadcast_to(moment, (n,)), 2),
                                          np.concatenate([np.zeros(n), np.full(n, weight)]))
            at_zero, at_weight = ([np.asarray(f, dtype=float).reshape(-1, 2)[part] for f in both]
                                  for part in (slice(None, n), slice(n, None)))
            alpha = np.hstack([c.margins(f) for c, f in zip(cs, at_zero, strict=True)])
            beta = (np.hstack([c.margins(f) for c, f in zip(cs, at_weight, strict=True)]) - alpha) / weight
            lo, hi = tension_bounds(problem)
            tension, _ = best_tension(alpha, beta, lo, hi, preferred=tension)
            share = (tension / weight)[:, None]
            f1, f2 = (f0 + share * (fw - f0) for f0, fw in zip(at_zero, at_weight, strict=True))
        else:
            f1, f2 = planar_reaction_forces(cs[0], cs[1], p, mass, gravity, acc, moment, tension)
        forces[cs[0].name] = np.asarray(f1, dtype=float).reshape(-1, 2)
        forces[cs[1].name] = np.asarray(f2, dtype=float).reshape(-1, 2)
    return Points(t, s, sdot, u, p, dp * sdot[:, None], acc, tension, np.asarray(moment, float).reshape(-1),
                  forces)


def _quadratic(y0, ym, y1, frac):
    """Quadratic through (0, y0), (1/2, ym), (1, y1) at fractions ``frac`` (Lagrange)."""
    return (2 * (frac - 0.5) * (frac - 1.0)) * y0 + (-4 * frac * (frac - 1.0)) * ym + (2 * frac * (frac - 0.5)) * y1


def dense_states(vals: StageValues, per_interval: int, hermite_simpson: bool):
    """Interpolated (t, s, sdot, u, tension, interval index) inside a stage's intervals.

    Trapezoidal (Betts): u and tension linear, ``sdot(tau) = sdot_i + u_i tau +
    (u_{i+1} - u_i) tau^2/(2h)`` and the same for s from sdot. Hermite-Simpson: controls
    quadratic through node, midpoint, node; states cubic with that quadratic derivative.
    Every node is included, the last one once.
    """
    n = len(vals.t)
    k = per_interval
    frac = np.arange(k) / k  # (K,)
    h = np.diff(vals.t)[:, None]  # (n - 1, 1)
    tau = frac[None, :] * h
    safe_h = np.where(h > 0, h, 1.0)

    def first(a):
        return np.asarray(a, dtype=float)[:-1, None]

    def second(a):
        return np.asarray(a, dtype=float)[1:, None]

    if hermite_simpson:
        def integral(x0, f0, fm, f1):
            return (x0 + f0 * tau + (-3 * f0 + 4 * fm - f1) * tau**2 / (2 * safe_h)
                    + (2 * f0 - 4 * fm + 2 * f1) * tau**3 / (3 * safe_h**2))

        v0, vm, v1 = first(vals.sdot), vals.sdot_mid[:, None], second(vals.sdot)
        u0, um, u1 = first(vals.u), vals.u_mid[:, None], second(vals.u)
        s = integral(first(vals.s), v0, vm, v1)
        v = integral(v0, u0, um, u1)
        u = _quadratic(u0, um, u1, frac[None, :])
        f = _quadratic(first(vals.tension), vals.tension_mid[:, None], second(vals.tension), frac[None, :])
    else:
        v0, v1, u0, u1 = first(vals.sdot), second(vals.sdot), first(vals.u), second(vals.u)
        s = first(vals.s) + v0 * tau + (v1 - v0) * tau**2 / (2 * safe_h)
        v = v0 + u0 * tau + (u1 - u0) * tau**2 / (2 * safe_h)
        u = u0 + (u1 - u0) * frac[None, :]
        f = first(vals.tension) + (second(vals.tension) - first(vals.tension)) * frac[None, :]
    t = first(vals.t) + tau
    interval = np.repeat(np.arange(n - 1), k).reshape(n - 1, k)
    last = max(n - 2, 0)
    return (
        np.concatenate([t.ravel(), vals.t[-1:]]),
        np.concatenate([s.ravel(), vals.s[-1:]]),
        np.concatenate([v.ravel(), vals.sdot[-1:]]),
        np.concatenate([u.ravel(), vals.u[-1:]]),
        np.concatenate([f.ravel(), vals.tension[-1:]]),
        np.concatenate([interval.ravel(), [last]]),
    )


def node_points(vals: StageValues) -> tuple[np.ndarray, ...]:
    """(t, s, sdot, u, tension) at the nodes and, interleaved, the Hermite-Simpson midpoints."""
    if vals.t_mid is None:
        return vals.t, vals.s, vals.sdot, vals.u, vals.tension
    n = len(vals.t)
    order = np.argsort(np.concatenate([np.arange(n), np.arange(n - 1) + 0.5]), kind="stable")

    def mix(a, b):
        return np.concatenate([a, b])[order]

    return (mix(vals.t, vals.t_mid), mix(vals.s, vals.s_mid), mix(vals.sdot, vals.sdot_mid),
            mix(vals.u, vals.u_mid), mix(vals.tension, vals.tension_mid))


def build_samples(problem, blocks: list[tuple[Stage, Points]], where: str) -> Samples:
    """Samples of a whole motion from per-stage points (SOLUTION_SCHEMA.md).

    Consecutive stages meet at a node that both hold: the two samples share a t (the
    acceleration may jump there, at a break of the path or a phase switch, and the
    velocity at a polyline corner), which the schema allows.
    """
    names = list(problem.contacts)
    keys = ("t", "s", "x", "z", "xd", "zd", "xdd", "zdd", "phase", "moment", "tension")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    forces: dict[str, list[np.ndarray]] = {n: [] for n in names}
    for stage, pts in blocks:
        n = len(pts.t)
        parts["t"].append(pts.t)
        parts["s"].append(pts.s)
        parts["x"].append(pts.p[:, 0])
        parts["z"].append(pts.p[:, 1])
        parts["xd"].append(pts.velocity[:, 0])
        parts["zd"].append(pts.velocity[:, 1])
        parts["xdd"].append(pts.acceleration[:, 0])
        parts["zdd"].append(pts.acceleration[:, 1])
        parts["phase"].append(np.full(n, stage.phase))
        parts["moment"].append(pts.moment)
        parts["tension"].append(pts.tension)
        for name in names:
            forces[name].append(pts.forces[name] if name in pts.forces else np.zeros((n, 2)))
    arrays = {k: np.concatenate(v) for k, v in parts.items()}
    return Samples(**arrays, forces={k: np.concatenate(v) for k, v in forces.items()}, where=where)


def cone_violations(contacts: dict[str, Contact], stage: Stage, pts: Points) -> tuple[np.ndarray, list]:
    """Worst cone shortfall [N] (>= 0) per point, and (point, contact, row, shortfall) past zero."""
    worst = np.zeros(len(pts.t))
    items = []
    for name in stage.contacts:
        c = contacts[name]
        short = -c.margins(pts.forces[name])
        worst = np.maximum(worst, np.max(short, axis=1))
        for i, r in zip(*np.nonzero(short > 0), strict=True):
            items.append((int(i), name, c.row_names[int(r)], float(short[i, r])))
    return np.maximum(worst, 0.0), items


def describe_point(stage: Stage, phase_name: str, point: float) -> str:
    """'node 17 of phase takeoff' (or 'between nodes 3 and 4 of stage step1:1 (phase step1)')."""
    return _point_text(stage.name, phase_name, point)


def _point_text(stage_name: str | None, phase_name: str, point: float) -> str:
    """A (possibly fractional) node index of a stage, in words; point < 0: the stage itself."""
    if stage_name is None or stage_name == phase_name:
        where = f"phase {phase_name}"
    else:
        where = f"stage {stage_name} (phase {phase_name})"
    if point < 0:
        return where
    if abs(point - round(point)) < 1e-9:
        return f"node {int(round(point))} of {where}"
    lo = int(math.floor(point))
    return f"between nodes {lo} and {lo + 1} of {where}"


#: Constraint kinds that name the contact whose force set breaks, in the order a message
#: puts them among equal misses.
FORCE_KINDS = {"cone": 0, "reach": 1, "attack": 2, "impulse": 3}


def _block_misses(constraints, g: np.ndarray):
    """(scaled miss, block, entry) of the worst violated entry of every violated block."""
    for block in constraints:
        vals = g[block.slice]
        miss = np.maximum(np.maximum(block.lower - vals, vals - block.upper), 0.0)
        if miss.size == 0 or not np.any(miss > 0):
            continue
        i = int(np.argmax(miss))
        yield float(miss[i]), block, i


def worst_constraints(constraints, g: np.ndarray, limit: int = 4) -> list[tuple[float, str, str | None]]:
    """The worst violated constraint of each kind: (miss relative to its scale, text, contact).

    ``constraints``: the NLP's ConstraintBlocks; ``g``: the constraint values (scaled).
    Sorted from the worst; force-set kinds (cone, reach, attack) first among equals.
    """
    per_kind: dict[str, tuple[float, str, str | None]] = {}
    for scaled, block, i in _block_misses(constraints, g):
        physical = scaled * block.scale
        place = describe_point_block(block, i)
        if block.kind == "cone":
            text = f"{block.row} of {block.contact} short by {physical:.4g} N at {place}"
        elif block.kind == "reach":
            text = f"reach of {block.contact} exceeded ({100 * physical:.3g}% of max_reach^2) at {place}"
        elif block.kind == "attack":
            text = f"angle of attack of {block.contact} too close to zero (short by {physical:.3g}) at {place}"
        elif block.kind == "moment_balance":
            text = f"moment balance on {block.contact} off by {physical:.4g} N m at {place}"
        else:
            text = f"{block.name} off by {physical:.4g} {block.unit} at {place}"
        if block.kind not in per_kind or scaled > per_kind[block.kind][0]:
            per_kind[block.kind] = (scaled, text, block.contact)
    ordered = sorted(per_kind.items(), key=lambda kv: (-kv[1][0], FORCE_KINDS.get(kv[0], 9)))
    force_kinds = [kv for kv in ordered if kv[0] in FORCE_KINDS]
    others = [kv for kv in ordered if kv[0] not in FORCE_KINDS]
    # The force sets name the contact that breaks: report them first whenever they break at all.
    return [v for _, v in (force_kinds + others)[:limit]]


def worst_failure(constraints, g: np.ndarray, stages: list[Stage], points_per_stage: list[int],
                  hs: bool) -> Failure | None:
    """The :class:`~optimizer.solution.Failure` of the worst violated constraint, as
    :func:`worst_constraints` puts it first (a force set where one breaks): its row ("friction+",
    "f_max", ...; the kind for other rows: "reach", "attack", "dynamics", "link", ...), contact,
    phase, the index of its node among the samples (``points_per_stage``: the samples each stage
    gives, nodes and, with ``hs``, the Hermite-Simpson midpoints between them) and the miss in the
    row's unit. None where nothing is violated."""
    worst = None
    for scaled, block, i in _block_misses(constraints, g):
        key = (block.kind in FORCE_KINDS, scaled)
        if worst is None or key > worst[0]:
            worst = (key, block, i)
    if worst is None:
        return None
    _, block, i = worst
    sample = None
    point = float(block.points[i]) if block.points is not None else -1.0
    names = [st.name for st in stages]
    if point >= 0 and block.stage in names:
        k = names.index(block.stage)
        sample = int(sum(points_per_stage[:k]) + (round(2 * point) if hs else math.floor(point)))
    constraint = block.row if block.kind == "cone" and block.row else block.kind
    return Failure(constraint, block.contact, sample, block.phase, float(worst[0][1] * block.scale))


def describe_point_block(block, i: int) -> str:
    """Where entry i of a constraint block lies: 'node 3 of phase takeoff', ..."""
    point = float(block.points[i]) if block.points is not None else -1.0
    if block.phase is None:
        return block.name
    return _point_text(block.stage, block.phase, point)
