"""The physics of one node, as CasADi expressions (docs/physics.md §4, §6, §9).

The path piece of a stage, the moment about the CoM along it (a piecewise cubic in s or
t), and :func:`_node_function`: at one node, every row of every active contact's force
set (from the planar Multi-Contact Matrix on two contacts, the closed form of docs/physics.md
§4 as a moment balance on one), reach, the angle-of-attack guard, and the
objective's integrands. Rows of a reach that never binds on a stage are left out
(:func:`_reach_never_binds`); a fit objective's reference speed is a B-spline through its
CSV (:func:`_reference_function`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from models.moment import moment_about_com
from models.multicontact import planar_reaction_forces
from models.single_contact import attack_denominator, com_acceleration, cross_y, reaction_force
from optimizer.nlp.layout import Stage, stage_geometry
from optimizer.nlp.options import REACH_SCREEN_MARGIN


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
