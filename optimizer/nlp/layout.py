"""Stage layout and starting points of the collocation NLP (docs/physics.md §9).

The NLP of :mod:`optimizer.nlp.problem` cuts the motion into *stages*: time intervals
with a fixed contact set and one smooth piece of path, each with its own free
duration and its own collocation grid. A phase of the problem is one stage, or
several where it holds a cut:

- an apex (docs/physics.md §3): the apex node is a stage end, so its place and
  speed are plain node constraints;
- a break of a piecewise path: every stage lies on one analytic *piece* (a
  straight line or a circular blend of a rounded polyline, a segment of a
  polyline, a knot interval of a spline, or the whole of an arc or sinusoid),
  because p'' jumps where a rounded polyline's blend begins or ends (the path is
  only C1) and a constraint that jumps stalls IPOPT; on a spline (C2) the cut only
  keeps each stage's expressions one polynomial. The stage ends at the break with
  its s fixed there;
- a corner of a polyline with a declared corner rule (docs/physics.md §10.3): a
  break where the link between the stages applies the rule's velocity jump.

Where a cut falls relative to the (free) phase switches is read from a guide
trajectory, the warm start or a cold guess; the NLP keeps that order (and
:func:`optimizer.nlp.problem.solve_problem` tries the other side of any break where the
answer leaves a switch pinned).

This module holds the path pieces (also as CasADi expressions), the layout, and the
per-stage starting values that :mod:`optimizer.nlp.problem` turns into IPOPT's initial
point; the guide trajectories (a motion sampled in time, the warm starts, the cold guess)
are :mod:`optimizer.nlp.trajectory`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from models.corners import corner_ratio
from models.errors import McsynthError, SolverError
from models.moment import moment_about_com
from models.paths import Corner, CubicSpline, Polyline, RoundedPolyline
from models.single_contact import attack_denominator, path_acceleration
from optimizer.nlp.options import DURATION_MIN, SDOT_MAX, SLIVER_DURATION_MIN
from optimizer.nlp.trajectory import Trajectory

logger = logging.getLogger(__name__)

#: Cuts and switch points closer than this fraction of a phase's s-range to
#: the phase's ends are treated as lying on the end.
END_FRACTION = 1e-6


# ---------------------------------------------------------------------------
# Path pieces
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Piece:
    """One analytic piece of the path, ``s in [start, end]`` (docs/physics.md §3).

    kind "line": ``p = origin + tangent (s - start)``; "arc": ``p = center + r e(phi)``,
    ``phi = phi0 + sense (s - start) / r``; "cubic": ``p = sum_j coeffs[j] (s - start)^j``
    (a knot interval of a spline); "smooth": the path's own expressions (arc, sinusoid).
    """

    index: int
    start: float
    end: float
    kind: str
    origin: np.ndarray | None = None
    tangent: np.ndarray | None = None
    center: np.ndarray | None = None
    radius: float = 0.0
    phi0: float = 0.0
    sense: float = 1.0
    coeffs: np.ndarray | None = None

    def numeric(self, path, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p, p', p'' (N, 2) on this piece (extended beyond its ends, as its formula goes)."""
        s = np.asarray(s, dtype=float).reshape(-1)
        if self.kind == "smooth":
            p, dp, ddp = path.evaluate(np.clip(s, 0.0, path.s_max))
            return np.atleast_2d(p), np.atleast_2d(dp), np.atleast_2d(ddp)
        if self.kind == "line":
            n = len(s)
            return self.origin + np.outer(s - self.start, self.tangent), np.tile(self.tangent, (n, 1)), np.zeros((n, 2))
        if self.kind == "cubic":
            d = (s - self.start)[:, None]
            c0, c1, c2, c3 = self.coeffs
            return ((c3 * d + c2) * d + c1) * d + c0, (3 * c3 * d + 2 * c2) * d + c1, 6 * c3 * d + 2 * c2
        phi = self.phi0 + self.sense * (s - self.start) / self.radius
        e = np.column_stack([np.cos(phi), np.sin(phi)])
        return self.center + self.radius * e, self.sense * np.column_stack([-e[:, 1], e[:, 0]]), -e / self.radius

    def symbolic(self, path, s):
        """CasADi 2x1 p, p', p'' of a scalar s on this piece."""
        if self.kind == "smooth":
            return path.symbolic(s)
        if self.kind == "line":
            (ox, oz), (tx, tz) = (float(v) for v in self.origin), (float(v) for v in self.tangent)
            d = s - self.start
            return ca.vertcat(ox + tx * d, oz + tz * d), ca.DM([tx, tz]), ca.DM.zeros(2)
        if self.kind == "cubic":
            d = s - self.start
            c0, c1, c2, c3 = (ca.DM(c.tolist()) for c in self.coeffs)
            return ((c3 * d + c2) * d + c1) * d + c0, (3 * c3 * d + 2 * c2) * d + c1, 6 * c3 * d + 2 * c2
        phi = self.phi0 + self.sense * (s - self.start) / self.radius
        c, sn = ca.cos(phi), ca.sin(phi)
        cx, cz = (float(v) for v in self.center)
        r = self.radius
        return ca.vertcat(cx + r * c, cz + r * sn), self.sense * ca.vertcat(-sn, c), -ca.vertcat(c, sn) / r


def path_pieces(path) -> list[Piece]:
    """The analytic pieces of a path, in order along s (one piece for a smooth kind)."""
    if isinstance(path, Polyline):
        out = []
        for j in range(len(path.points) - 1):
            a, b = path.points[j], path.points[j + 1]
            t = (b - a) / np.linalg.norm(b - a)
            out.append(Piece(j, float(path.vertices_s[j]), float(path.vertices_s[j + 1]), "line", a.copy(), t))
        return out
    if isinstance(path, RoundedPolyline):
        blends = {round(b.s_start, 12): b for b in path.blends()}
        edges = sorted({0.0, float(path.s_max)} | {b.s_start for b in path.blends()} | {b.s_end for b in path.blends()})
        out = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            if b - a <= 1e-12:
                continue
            blend = blends.get(round(a, 12))
            p, dp, _ = (np.asarray(v, dtype=float) for v in path.evaluate(0.5 * (a + b)))
            if blend is not None:
                center = np.asarray(blend.center, dtype=float)
                radius = float(path.corner_radius)
                p_a = np.asarray(path.evaluate(a)[0], dtype=float)
                sense = 1.0 if blend.turn_deg > 0 else -1.0
                phi0 = math.atan2(p_a[1] - center[1], p_a[0] - center[0])
                out.append(Piece(len(out), a, b, "arc", center=center, radius=radius, phi0=phi0, sense=sense))
            else:
                p_a, t_a = (np.asarray(v, dtype=float) for v in path.evaluate(a)[:2])
                out.append(Piece(len(out), a, b, "line", p_a, t_a / np.linalg.norm(t_a)))
        return out
    if isinstance(path, CubicSpline):
        # Each knot interval is one cubic: p, p' and p'' at its start, and the constant
        # third derivative from the change of p'' across it, give its coefficients.
        knots = np.asarray(path.knots, dtype=float)
        p, dp, ddp = (np.atleast_2d(v) for v in path.evaluate(knots))
        out = []
        for j in range(len(knots) - 1):
            h = knots[j + 1] - knots[j]
            coeffs = np.array([p[j], dp[j], 0.5 * ddp[j], (ddp[j + 1] - ddp[j]) / (6.0 * h)])
            out.append(Piece(j, float(knots[j]), float(knots[j + 1]), "cubic", coeffs=coeffs))
        return out
    return [Piece(0, 0.0, float(path.s_max), "smooth")]


def piece_at(pieces: list[Piece], s: float) -> Piece:
    """The piece holding s (the later one at a break)."""
    for piece in pieces:
        if s < piece.end:
            return piece
    return pieces[-1]

# ---------------------------------------------------------------------------
# Layout
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Cut:
    """A stage boundary inside a phase (or on a phase boundary, for corners).

    Attributes
    ----------
    kind: "break" (between two pieces of path), "corner" (a polyline corner, a
        break with a velocity jump), "apex", or "apex+break" / "apex+corner".
    s: [m], where it lies: fixed for breaks and constant apex places, the guide's
        guess for an apex ``over_contact`` whose contact is free.
    corner: the polyline corner, or None.
    fixed: True where s is known (the NLP fixes the node's s by bounds).
    """

    kind: str
    s: float
    corner: Corner | None = None
    fixed: bool = True


@dataclass(frozen=True)
class Stage:
    """One collocation interval of the NLP.

    Attributes
    ----------
    name: "<phase>" or "<phase>:<part>" when a phase has several stages.
    phase: index into ``problem.phases``.
    part: index of the stage inside its phase.
    contacts: the phase's active contact names.
    nodes: collocation nodes (>= 2).
    piece: the piece of path the stage lies on (:func:`path_pieces`).
    s_bounds: [m], (lo, hi) bounds of the stage's s (the piece's ends).
    attack_sign: +1 or -1, the sign kept for the angle-of-attack denominator of a
        one-contact stage (docs/physics.md §4); 0 for two contacts.
    end_cut: the cut at the stage's end, None where the stage ends its phase.
    sliver: the stage lies between a free phase switch and a polyline corner; its
        duration may shrink much further than other stages' (the switch may fall on the
        corner itself).
    least_duration: [s] the lower bound of the stage's duration: DURATION_MIN, or
        SLIVER_DURATION_MIN for a sliver and for a stage between a switch that fixed phase
        curves place and a fixed cut (the switch may fall just past a break); for a stage whose two ends are fixed
        cuts (a break and an apex placed by x or s, say) its length over SDOT_MAX where
        that is less, since such a stage cannot collapse and may be as short as its length
        (an apex a few micrometres from a spline's knot takes some 1e-5 s at walking speed).
    """

    name: str
    phase: int
    part: int
    contacts: tuple[str, ...]
    nodes: int
    piece: Piece
    s_bounds: tuple[float, float]
    attack_sign: float
    end_cut: Cut | None
    sliver: bool = False
    least_duration: float = DURATION_MIN


@dataclass(frozen=True)
class ApexNode:
    """Where a phase's apex condition applies: node ``node`` (0 or -1) of stage ``stage``."""

    phase: int
    stage: int
    node: int


@dataclass(frozen=True)
class Layout:
    """Stages in time order, the corner between consecutive stages (if any), the apexes.

    Attributes
    ----------
    stages: every stage, in time order.
    corners: (len(stages) - 1,), the corner crossed between stage i and i + 1, or None.
    apexes: the apex node of every phase with an apex.
    prescribed: True for a ``[motion]`` problem (stages have fixed time windows).
    windows: [s], (len(stages), 2), time windows of the stages in the guide
        (the fixed windows of a prescribed motion).
    """

    stages: tuple[Stage, ...]
    corners: tuple[Corner | None, ...]
    apexes: tuple[ApexNode, ...]
    prescribed: bool
    windows: np.ndarray = field(repr=False)
    pieces: tuple[Piece, ...] = ()


def apex_guess_s(problem, k: int, positions: dict[str, np.ndarray], lo: float, hi: float) -> float | None:
    """[m] the apex place of phase ``k`` with the contacts at ``positions``, searched in [lo, hi]."""
    apex = problem.phases[k].apex
    if apex is None:
        return None
    if apex.where != "over_contact":
        return float(problem.apex_s(k))
    cx = float(positions[problem.phases[k].contacts[0]][0])
    grid = np.linspace(0.0, problem.path.s_max, 2001)
    x = np.asarray(problem.path.evaluate(grid)[0])[:, 0] - cx
    roots = []
    for j in np.flatnonzero(x[:-1] * x[1:] <= 0.0):
        a, b = x[j], x[j + 1]
        w = 0.0 if a == b else a / (a - b)
        roots.append(grid[j] + w * (grid[j + 1] - grid[j]))
    if not roots:
        return float(grid[int(np.argmin(np.abs(x)))])
    middle = 0.5 * (lo + hi)
    return float(min(roots, key=lambda r: (not lo <= r <= hi, abs(r - middle))))


def _breaks(problem, pieces: list[Piece]) -> list[Cut]:
    """Every break between pieces, as a cut (a corner where a polyline turns)."""
    corners = {round(c.s, 12): c for c in problem.path.corners()} if isinstance(problem.path, Polyline) else {}
    out = []
    for piece in pieces[1:]:
        corner = corners.get(round(piece.start, 12))
        out.append(Cut("corner" if corner is not None else "break", piece.start, corner, True))
    return out


def _phase_cuts(problem, traj: Trajectory, k: int, sa: float, sb: float,
                breaks: list[Cut]) -> tuple[list[Cut], str | None]:
    """Cuts strictly inside phase k (sorted by s), and where the apex is if on an end."""
    span = max(sb - sa, 1e-12)
    tol = END_FRACTION * span
    cuts = [c for c in breaks if sa + tol < c.s < sb - tol]
    if problem.search.switch_points:
        # A corner at a free switch stays a cut of one of the two phases (the later one where
        # the guide switches on the corner itself): the stage between switch and corner, a
        # sliver that may shrink to almost nothing, keeps the switch free on its side. Pinned
        # on the corner, a switch between two fixed phase curves (fixed apex speeds) would
        # over-determine them.
        n_phases = len(problem.phases)
        cuts += [c for c in breaks if c.corner is not None and (
            (k > 0 and sa <= c.s <= sa + tol) or (k < n_phases - 1 and sb - tol <= c.s < sb))]
    apex_end = None
    apex = problem.phases[k].apex
    if apex is not None:
        s_apex = apex_guess_s(problem, k, traj.positions, sa, sb)
        fixed = apex.where != "over_contact" or not _contact_is_free(problem, problem.phases[k].contacts[0])
        if s_apex is None:
            s_apex = 0.5 * (sa + sb)
        merged = [c for c in cuts if abs(c.s - s_apex) <= max(tol, 1e-9)] if fixed else []
        if merged:
            i = cuts.index(merged[0])
            cuts[i] = Cut(f"apex+{merged[0].kind}", merged[0].s, merged[0].corner, True)
        elif k == 0 and abs(s_apex - problem.s_start) <= max(tol, 1e-9):
            apex_end = "start"
        elif k == len(problem.phases) - 1 and abs(s_apex - problem.s_stop) <= max(tol, 1e-9):
            apex_end = "end"
        else:
            # A guess outside the phase still needs an ordered place among the cuts; a
            # free apex must not sit on a break, where its stage would have no room.
            placed = min(max(s_apex, sa + 0.1 * span), sb - 0.1 * span)
            if not fixed:
                for c in cuts:
                    if abs(c.s - placed) <= 1e-6 * span:
                        placed = c.s + 1e-3 * span
            cuts.append(Cut("apex", s_apex if fixed else placed, None, fixed))
    cuts.sort(key=lambda c: c.s)
    return cuts, apex_end


def _contact_is_free(problem, name: str) -> bool:
    return name in problem.search.contacts


def _time_at(traj: Trajectory, k: int, s_target: float) -> float:
    idx = traj.phase_samples(k)
    s, t = traj.s[idx], traj.t[idx]
    order = np.argsort(s, kind="stable")
    return float(np.interp(s_target, s[order], t[order]))


def stage_windows(problem, layout_cuts: list[list[Cut]], traj: Trajectory) -> list[tuple[float, float]]:
    """[s] the time window of every stage in ``traj`` (phase ranges, then cuts by s)."""
    windows = []
    for k, cuts in enumerate(layout_cuts):
        idx = traj.phase_samples(k)
        if idx.size == 0:
            raise SolverError(f"the starting trajectory ({traj.source}) skips phase {problem.phases[k].name}")
        ta, tb = float(traj.t[idx[0]]), float(traj.t[idx[-1]])
        times = [ta]
        for cut in cuts:
            times.append(_time_at(traj, k, cut.s))
        times.append(tb)
        # Keep every window open: a cut the trajectory does not reach gets a share of time.
        n = len(times) - 1
        span = max(tb - ta, 1e-6)
        for j in range(1, n):
            times[j] = min(max(times[j], times[j - 1] + 0.02 * span), tb - 0.02 * span * (n - j))
        windows.extend((times[j], times[j + 1]) for j in range(n))
    return windows


def _attack_sign(problem, traj: Trajectory, k: int, t0: float, t1: float, contact: str) -> float:
    t = np.linspace(t0, t1, 21)
    s = traj.interpolate(k, t, "s")
    p, dp, _ = problem.path.evaluate(np.clip(s, 0.0, problem.path.s_max))
    try:
        d = np.asarray(attack_denominator(p, dp, traj.positions[contact]), dtype=float)
    except McsynthError:
        return 1.0
    total = float(np.sum(d))
    if np.any(np.sign(d) != np.sign(total)):
        logger.info(
            "phase %s: the angle of attack changes sign along the starting trajectory; keeping the sign %+d",
            problem.phases[k].name, 1 if total >= 0 else -1,
        )
    return 1.0 if total >= 0 else -1.0


def make_layout(problem, traj: Trajectory, nodes_per_phase: int) -> tuple[Layout, list[list[Cut]]]:
    """Cut the phases into stages along the guide ``traj`` (see the module docstring).

    Nodes are shared among a phase's stages in proportion to their guessed
    durations, each stage keeping at least max(3, nodes_per_phase / 10); so a phase
    has about ``nodes_per_phase`` nodes in all (more where it has many short stages).

    Returns
    -------
    The layout, and the cuts of each phase (to place stages in other trajectories).

    Raises
    ------
    SolverError: a corner rule that cannot be applied where the path needs it.
    """
    path = problem.path
    pieces = path_pieces(path)
    breaks = _breaks(problem, pieces)
    prescribed = problem.motion is not None
    n_phases = len(problem.phases)
    all_cuts: list[list[Cut]] = []
    apex_ends: list[str | None] = []
    switch_s: list[float] = []
    for k in range(n_phases):
        idx = traj.phase_samples(k)
        if idx.size == 0:
            raise SolverError(f"the starting trajectory ({traj.source}) skips phase {problem.phases[k].name}")
        sa, sb = float(traj.s[idx[0]]), float(traj.s[idx[-1]])
        switch_s.append(sa)
        if prescribed:
            all_cuts.append([])
            apex_ends.append(None)
            continue
        cuts, apex_end = _phase_cuts(problem, traj, k, sa, sb, breaks)
        all_cuts.append(cuts)
        apex_ends.append(apex_end)
    windows = stage_windows(problem, all_cuts, traj)

    stages: list[Stage] = []
    corners: list[Corner | None] = []
    apexes: list[ApexNode] = []
    w = 0
    for k, phase in enumerate(problem.phases):
        cuts = all_cuts[k]
        parts = len(cuts) + 1
        phase_windows = windows[w : w + parts]
        total = max(phase_windows[-1][1] - phase_windows[0][0], 1e-9)
        edges = [None] + [c.s for c in cuts] + [None]
        for j in range(parts):
            t0, t1 = phase_windows[j]
            if parts == 1:
                nodes = nodes_per_phase
            else:
                # A short stage on a tight blend still needs room: forces change fast there.
                least = min(nodes_per_phase, max(3, round(0.1 * nodes_per_phase)))
                nodes = max(least, int(round((nodes_per_phase - 1) * (t1 - t0) / total)) + 1)
            if prescribed:
                piece = pieces[0] if len(pieces) == 1 else Piece(0, 0.0, float(path.s_max), "smooth")
            elif edges[j + 1] is not None and _on_break(cuts[j]):
                piece = next(p for p in pieces if abs(p.end - edges[j + 1]) <= 1e-12)  # ends at its break
            elif edges[j] is not None and _on_break(cuts[j - 1]):
                piece = piece_at(pieces, edges[j])  # starts at its break
            else:
                lo = edges[j] if edges[j] is not None else float(traj.interpolate(k, np.array([t0]), "s")[0])
                hi = edges[j + 1] if edges[j + 1] is not None else float(traj.interpolate(k, np.array([t1]), "s")[0])
                piece = piece_at(pieces, 0.5 * (lo + hi))
            sign = 0.0
            if len(phase.contacts) == 1 and not prescribed:
                sign = _attack_sign(problem, traj, k, t0, t1, phase.contacts[0])
            name = phase.name if parts == 1 else f"{phase.name}:{j}"
            end_cut = cuts[j] if j < len(cuts) else None
            if stages:
                corners.append(_link_corner(stages[-1], piece, breaks))
            sliver = _is_sliver(problem, k, j, cuts)
            stages.append(Stage(name, k, j, tuple(phase.contacts), nodes, piece, (piece.start, piece.end), sign,
                                end_cut, sliver=sliver, least_duration=_least_duration(problem, k, j, cuts, sliver)))
            if end_cut is not None and end_cut.kind.startswith("apex"):
                apexes.append(ApexNode(k, len(stages) - 1, -1))
        if apex_ends[k] == "start":
            apexes.append(ApexNode(k, len(stages) - parts, 0))
        elif apex_ends[k] == "end":
            apexes.append(ApexNode(k, len(stages) - 1, -1))
        w += parts
    layout = Layout(tuple(stages), tuple(corners), tuple(apexes), prescribed, np.array(windows, dtype=float),
                    tuple(pieces))
    _check_corner_rules(problem, layout)
    return layout, all_cuts


def _on_break(cut: Cut) -> bool:
    """Whether a cut lies on a break of the path (its s fixed there)."""
    return cut.kind in ("corner", "break") or cut.kind.startswith("apex+")


def _least_duration(problem, k: int, j: int, cuts: list[Cut], sliver: bool) -> float:
    """[s] the lower bound of the duration of stage j of phase k, cut at ``cuts`` (see Stage)."""
    if sliver:
        return SLIVER_DURATION_MIN
    if 0 < j < len(cuts) and cuts[j - 1].fixed and cuts[j].fixed:
        # the s bounds pin both ends: sdot <= SDOT_MAX already keeps the duration above this
        return max(min(DURATION_MIN, (cuts[j].s - cuts[j - 1].s) / SDOT_MAX), SLIVER_DURATION_MIN)
    if cuts and problem.search.switch_points and _curves_fixed(problem) and (
            (j == 0 and k > 0 and cuts[0].fixed)
            or (j == len(cuts) and k < len(problem.phases) - 1 and cuts[-1].fixed)):
        # between a switch and a fixed cut, where the switch is where two fixed phase curves
        # cross: the stage lasts what the crossing leaves it (0.6 ms at 0.9 m/s for 0.5 mm past
        # a break). Where the curves are free the floor stays: a stage let shrink to nothing
        # there would carry any tension at no cost (the leap's takeoff, from its cold guess).
        return SLIVER_DURATION_MIN
    return DURATION_MIN


def _curves_fixed(problem) -> bool:
    """Whether every phase is on one contact with its apex speed given (and not searched):
    each phase curve is then one curve and a switch is where neighbours cross (as
    optimizer.search tells the walks whose switch points it has nothing to add to)."""
    return problem.search.apex_speed is None and all(
        len(ph.contacts) == 1 and ph.apex is not None for ph in problem.phases)


def _is_sliver(problem, k: int, j: int, cuts: list[Cut]) -> bool:
    """Whether stage j of phase k lies between a free phase switch and a corner (see _phase_cuts)."""
    if not cuts or not problem.search.switch_points:
        return False
    if j == 0 and k > 0:
        return cuts[0].corner is not None
    return j == len(cuts) and k < len(problem.phases) - 1 and cuts[-1].corner is not None


def _link_corner(before: Stage, piece: Piece, breaks: list[Cut]) -> Corner | None:
    """The polyline corner crossed between the previous stage and one on ``piece``, if any."""
    if before.piece.index == piece.index:
        return None
    for cut in breaks:
        if cut.corner is not None and abs(cut.s - piece.start) <= 1e-12 and before.piece.index == piece.index - 1:
            return cut.corner
    return None


def _check_corner_rules(problem, layout: Layout) -> None:
    path = problem.path
    if not isinstance(path, Polyline):
        return
    for i, corner in enumerate(layout.corners):
        if corner is None:
            continue
        stage = layout.stages[i]
        corner_ratio(path.corner_rule, corner, [problem.contacts[name] for name in stage.contacts], check_cone=False)


@dataclass
class StageStart:
    """Starting values of one stage (physical units), from a trajectory.

    t: [s], (n,) node times; s, sdot, u, tension: (n,); for Hermite-Simpson the
    midpoint controls u_mid, tension_mid: (n - 1,) (None otherwise).
    """

    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    u: np.ndarray
    tension: np.ndarray
    u_mid: np.ndarray | None
    tension_mid: np.ndarray | None


def stage_starts(problem, layout: Layout, cuts: list[list[Cut]], traj: Trajectory, midpoints: bool) -> list[StageStart]:
    """Starting values for every stage, interpolated from ``traj`` inside its window."""
    windows = layout.windows if layout.prescribed else np.array(stage_windows(problem, cuts, traj))
    out = []
    for stage, (t0, t1) in zip(layout.stages, windows, strict=True):
        t = np.linspace(t0, t1, stage.nodes)
        k = stage.phase
        s = traj.interpolate(k, t, "s")
        sdot = traj.interpolate(k, t, "sdot")
        u = traj.interpolate(k, t, "u")
        two = len(stage.contacts) == 2
        tension = traj.interpolate(k, t, "tension") if two else np.full(t.shape, np.nan)
        u_mid = tension_mid = None
        if midpoints:
            tm = 0.5 * (t[:-1] + t[1:])
            u_mid = traj.interpolate(k, tm, "u")
            tension_mid = traj.interpolate(k, tm, "tension") if two else np.full(tm.shape, np.nan)
        if two:
            # A warm start from a one-contact plan of this phase has no tension: guess it.
            for arr in (tension, tension_mid):
                if arr is not None:
                    arr[~np.isfinite(arr)] = 0.0
        out.append(StageStart(t, s, sdot, u, tension, u_mid, tension_mid))
    return out


def stage_geometry(problem, stage: Stage, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Numeric p, p', p'' (N, 2) on the stage's piece of path (its own side of a break)."""
    return stage.piece.numeric(problem.path, s)


def hs_midpoints(s, v, u, u_mid, h) -> tuple[np.ndarray, np.ndarray]:
    """Hermite-Simpson midpoint states from node states and controls."""
    s_m = 0.5 * (s[:-1] + s[1:]) + h / 8.0 * (v[:-1] - v[1:])
    v_m = 0.5 * (v[:-1] + v[1:]) + h / 8.0 * (u[:-1] - u[1:])
    return s_m, v_m


def closed_form_u(problem, stage, s, sdot, t, contacts, mass, gravity, fallback) -> np.ndarray:
    """u of a one-contact stage from the closed form (docs/physics.md §4), else ``fallback``."""
    p, dp, ddp = stage_geometry(problem, stage, s)
    c = contacts[stage.contacts[0]]
    m_y = moment_about_com(problem.moment, s, t, clip=True)
    try:
        u = path_acceleration(p, dp, ddp, np.asarray(sdot) ** 2, c, mass, gravity, m_y, s=s)
    except McsynthError:
        return fallback
    return np.broadcast_to(np.asarray(u, dtype=float), np.shape(fallback)).copy()
