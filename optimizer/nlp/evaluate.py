"""Reading a decision vector of the NLP: positions, stage values, dense states, back-offs.

From a vector ``x`` (IPOPT's answer or a start) to the physical values of every stage
(:func:`_stage_values`), the dense re-check between nodes (:func:`_evaluate`:
:mod:`optimizer.nlp.result` recomputes every sample's forces), and the back-off of a row
found short between nodes, tightened at its neighbouring nodes for the next round
(:func:`_backoff`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.contacts import Contact
from models.moment import moment_about_com
from optimizer.nlp.layout import hs_midpoints
from optimizer.nlp.options import MAX_BACKOFF_PER_WEIGHT
from optimizer.nlp.program import BuiltNlp
from optimizer.nlp.result import Points, StageValues, cone_violations, dense_states, evaluate, node_points
from optimizer.nlp.trajectory import moved_contacts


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


def _evaluate(built: BuiltNlp, x: np.ndarray, nodes: bool = True) -> _Evaluation:
    """The physics of ``x`` at the nodes and densely between them, with the dense re-check.

    ``nodes`` False leaves ``nodes`` empty (a round's answer that the dense re-check may yet
    send to another round needs only the dense points; :func:`_with_nodes` adds them once it
    is the answer). A prescribed motion's moment check reads the nodes: always made there.
    """
    problem, layout = built.problem, built.layout
    nodes = nodes or layout.prescribed
    values = _stage_values(built, x)
    positions = _positions(built, x)
    contacts = moved_contacts(problem, positions)
    points, dense, dense_interval, items = [], [], [], []
    worst = 0.0
    moment_miss, moment_where = 0.0, ""
    for si, vals in enumerate(values):
        stage = vals.stage
        if nodes:
            pts = evaluate(problem, stage, contacts, *node_points(vals), prescribed=layout.prescribed)
            points.append(pts)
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
    return _Evaluation(values, positions, contacts, points, dense, dense_interval, worst, items,
                       moment_miss, moment_where)


def _with_nodes(built: BuiltNlp, ev: _Evaluation) -> _Evaluation:
    """``ev`` with its node points (made by :func:`_evaluate` with ``nodes`` False)."""
    if not ev.nodes:
        ev.nodes = [evaluate(built.problem, vals.stage, ev.contacts, *node_points(vals),
                             prescribed=built.layout.prescribed) for vals in ev.values]
    return ev


def _backoff(built: BuiltNlp, ubg: np.ndarray, items, weight: float) -> bool:
    """Tighten the rows whose dense re-check failed, at the nodes around each failure.

    Each row entry next to a failing interval is lowered by 1.5 times the worst
    shortfall found there (at most :data:`MAX_BACKOFF_PER_WEIGHT` body weights per
    round); the back-offs accumulate over rounds, so a row still short is tightened
    further. Returns whether anything changed.
    """
    index = {b.name: b for b in built.constraints}
    amounts: dict[int, float] = {}
    # (stage, contact, row) -> [(block, entries-after-interval, factor)]: the many dense items
    # of one row share them
    places: dict[tuple[int, str, str], list] = {}
    for si, interval, contact, row, short in items:
        key = (si, contact, row)
        if key not in places:
            stage = built.layout.stages[si]
            # a row the NLP leaves out (implied by others) is tightened through the rows that imply it
            targets = built.problem.contacts[contact].implied_by(row) or ((row, 1.0),)
            places[key] = [(block, offsets, factor) for target, factor in targets
                           for name, offsets in ((f"{stage.name}.cone.{contact}.{target}", (0, 1)),
                                                 (f"{stage.name}.cone.{contact}.{target}@mid", (0,)))
                           if (block := index.get(name)) is not None]
        amount = min(1.5 * short, MAX_BACKOFF_PER_WEIGHT * weight) / weight
        for block, offsets, factor in places[key]:
            for e in offsets:
                e += interval
                if 0 <= e < block.size:
                    j = block.offset + e
                    amounts[j] = max(amounts.get(j, 0.0), factor * amount)
    for j, amount in amounts.items():
        ubg[j] -= amount
    return bool(amounts)
