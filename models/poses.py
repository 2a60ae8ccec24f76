"""Placing the segment model on a plan's contacts: the pose rules of thesis App. A (inverse kinematics).

A plan gives the CoM path and the contacts, not the limbs. A pose rule turns the planned
CoM position p(s) [m] and the contacts of the phase into the angles theta [rad] of a
:class:`models.body.SegmentChain` (angle convention of :mod:`models.body`, docs/physics.md §2):

- a two-link limb (thigh and shank, upper arm and forearm; lengths u, l [m]) reaches from
  its base b to a target t by the law of cosines: with the span ``r = limb_span(|t - b|)``,
  ``theta_upper = angle(t - b) + bend * acos((u^2 + r^2 - l^2) / (2 u r))`` and the lower
  link from the middle joint to ``b + r d(angle(t - b))`` (:func:`two_link`). The span
  follows the distance up to ``REACH_SOFT (u + l)`` and saturates smoothly (tanh, C2) to
  ``REACH_HARD (u + l)`` beyond, so a target out of reach is pointed at and missed by
  ``|t - b| - r`` [m] (the shortfall), with bounded joint rates;
- the free foot or hand moves between its holds as the quintic :func:`smoothstep` of the
  phase's progress in s, so it is at rest at both ends;
- the root (hip or shoulder) is placed so that the chain's whole-body CoM is the planned
  CoM, by the fixed-point iteration ``root <- root + (p - (root + c(theta(root))))``
  with ``c`` the CoM offset of the chain: ``placement_iterations`` rounds from a guess
  with the limbs straight, then the limbs once more (:meth:`_Rule._place`);
- the hanging body's attitude follows its hang line as a critically damped pendulum
  (:func:`follow_attitude`).

:class:`StanceRule` (walking, feet below the CoM) and :class:`HangingRule` (brachiation,
hands on holds above it) document their rules. Inside a phase the angles are smooth
functions of s (and of the attitude), so their time derivatives follow from the plan's
(s, s_dot, s_ddot) by the chain rule (:mod:`optimizer.studies.moments` does this).

This module places a body at given path parameters of one phase, from a
:class:`PhaseLayout` per phase. :mod:`optimizer.figures.poses` is its caller for whole plans: it
reads a problem or a solved plan (which contacts, which leg or hand, where the free limb
comes from), builds the layouts and the rule, and poses the body at every sample of a
solution for the figures; :mod:`optimizer.studies.moments` differentiates the poses for the
moment about the CoM.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.body import SegmentChain, angle_of
from models.errors import McsynthError, ProblemError

# --------------------------------------------------------------------------- limb kinematics


#: A limb stretches straight up to REACH_SOFT of its length; beyond, its span saturates
#: smoothly towards REACH_HARD (a tanh), so the joint angles stay C2 and bounded in rate
#: where the target is out of reach (the limb then points at it and falls short).
REACH_SOFT = 0.90
REACH_HARD = 0.98


def smoothstep(x: Any) -> np.ndarray:
    """Quintic smoothstep ``10x^3 - 15x^4 + 6x^5`` on [0, 1], clamped outside: C2, zero slope and
    curvature at both ends."""
    u = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def limb_span(distance: Any, length: float) -> np.ndarray:
    """The span [m] a two-link limb of total ``length`` [m] takes towards a target ``distance`` [m] away.

    Equal to the distance up to ``REACH_SOFT * length``, then saturating smoothly (C2) to
    ``REACH_HARD * length``; never below 2 % of the length.
    """
    r = np.asarray(distance, dtype=float)
    r1, r2 = REACH_SOFT * length, REACH_HARD * length
    far = r > r1
    if np.ndim(r) == 0:
        span = r1 + (r2 - r1) * np.tanh((r - r1) / (r2 - r1)) if far else r
    else:
        span = r.copy()
        if far.any():  # the saturation where it applies: the same numbers, a tanh per far target only
            span[far] = r1 + (r2 - r1) * np.tanh((r[far] - r1) / (r2 - r1))
    return np.maximum(span, 0.02 * length)


def _span(dist: np.ndarray, upper: float, lower: float) -> np.ndarray:
    """:func:`limb_span` of distances (N,) for the links ``upper``, ``lower`` [m], held besides
    above ``|upper - lower|`` (the law of cosines needs a triangle): both floors in one pass."""
    length = upper + lower
    r1, r2 = REACH_SOFT * length, REACH_HARD * length
    floor = max(0.02 * length, abs(upper - lower) + 1e-6 * length)
    span = np.maximum(dist, floor)
    far = dist > r1
    if far.any():  # the saturation where it applies: a tanh per far target only
        span[far] = np.maximum(r1 + (r2 - r1) * np.tanh((dist[far] - r1) / (r2 - r1)), floor)
    return span


def two_link(base: Any, target: Any, upper: float, lower: float, bend: float) -> tuple[np.ndarray, np.ndarray,
                                                                                        np.ndarray]:
    """Angles of a two-link limb from ``base`` towards ``target`` (law of cosines).

    Parameters
    ----------
    base, target: [m], (N, 2) or (2,).
    upper, lower: [m], the two link lengths (> 0).
    bend: +1 puts the middle joint clockwise (as drawn) of the line from base to target,
        -1 anticlockwise. For a leg pointing down, -1 bends the knee towards +x.

    Returns
    -------
    theta_upper, theta_lower [rad], (N,) each, and the shortfall [m], (N,): how far the limb's
    end stops short of the target (zero within reach, see :func:`limb_span`).
    """
    th_upper, th_lower, gap, _, _ = _two_link(np.atleast_2d(np.asarray(base, float)),
                                              np.atleast_2d(np.asarray(target, float)), upper, lower, bend)
    return th_upper, th_lower, gap


def _two_link(b: np.ndarray, t: np.ndarray, upper: float, lower: float, bend: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`two_link` of (N, 2) arrays, with ``cos`` and ``sin`` of the upper angle besides
    (the placement's CoM sum reuses them)."""
    v = t - b
    dist = np.hypot(v[:, 0], v[:, 1])
    if np.any(dist <= 0):
        k = int(np.argmax(dist <= 0))
        raise McsynthError(f"two_link: target on the limb's base at sample {k}")
    span = _span(dist, upper, lower)
    psi = np.arctan2(-v[:, 1], v[:, 0])  # angle_of(v): dist > 0 is checked above
    cos_alpha = np.clip((upper * upper + span * span - lower * lower) / (2.0 * upper * span), -1.0, 1.0)
    th_upper = psi + bend * np.arccos(cos_alpha)
    # end - joint, with end = b + span d(psi) and joint = b + upper d(th_upper), d = (cos, -sin)
    cos_u, sin_u = np.cos(th_upper), np.sin(th_upper)
    reach_x = span * np.cos(psi) - upper * cos_u
    reach_z = span * -np.sin(psi) - upper * -sin_u
    bad = ((reach_x == 0.0) & (reach_z == 0.0)) | ~np.isfinite(reach_x) | ~np.isfinite(reach_z)
    if bad.any():
        raise McsynthError(f"two_link: the limb folds onto its base or is not finite at sample {int(np.argmax(bad))}")
    th_lower = np.arctan2(-reach_z, reach_x)  # angle_of(reach)
    return th_upper, th_lower, dist - span, cos_u, sin_u


def _two_link_directions(b: np.ndarray, t: np.ndarray, upper: float, lower: float, bend: float
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The cosines and sines of the two angles of :func:`two_link`, (N,) each, without the angles.

    The same limb by algebra instead of angles: the direction to the target is
    ``(cos psi, -sin psi) = (t - b) / |t - b|``; with ``cos alpha`` from the law of cosines and
    ``sin alpha = sqrt(1 - cos^2 alpha)`` (alpha in [0, pi]), the upper link's angle
    ``psi + bend alpha`` has ``cos = cos psi cos alpha - bend sin psi sin alpha`` and
    ``sin = sin psi cos alpha + bend cos psi sin alpha``; the lower link's direction is that of
    ``end - joint``, normalised. Three square roots a point instead of eight transcendental
    functions; equal to the cosines and sines of :func:`_two_link`'s angles up to rounding.
    Returns (cos upper, sin upper, cos lower, sin lower).
    """
    vx, vz = t[:, 0] - b[:, 0], t[:, 1] - b[:, 1]
    dist = np.hypot(vx, vz)
    if np.any(dist <= 0):
        k = int(np.argmax(dist <= 0))
        raise McsynthError(f"two_link: target on the limb's base at sample {k}")
    span = _span(dist, upper, lower)
    cos_psi, sin_psi = vx / dist, -vz / dist
    cos_alpha = np.clip((upper * upper + span * span - lower * lower) / (2.0 * upper * span), -1.0, 1.0)
    sin_bend = bend * np.sqrt((1.0 - cos_alpha) * (1.0 + cos_alpha))  # sin(bend alpha)
    cos_u = cos_psi * cos_alpha - sin_psi * sin_bend
    sin_u = sin_psi * cos_alpha + cos_psi * sin_bend
    # end - joint, with end = b + span d(psi) and joint = b + upper d(th_upper), d = (cos, -sin)
    reach_x = span * cos_psi - upper * cos_u
    reach_z = upper * sin_u - span * sin_psi
    length = np.hypot(reach_x, reach_z)
    bad = ~(length > 0) | ~np.isfinite(length)
    if bad.any():
        raise McsynthError(f"two_link: the limb folds onto its base or is not finite at sample {int(np.argmax(bad))}")
    return cos_u, sin_u, reach_x / length, -reach_z / length


# --------------------------------------------------------------------------- the placement's loops, point by point
#
# The same arithmetic as :func:`_two_link_directions` and :func:`_two_link`, one point at a time,
# for the limbs of a placement at once (L limbs: ``targets`` (L, N, 2), ``lengths`` (L, 2) of
# upper and lower links, ``bends`` (L,), ``columns`` (L, 2) of their segments). Written for numba
# (:mod:`optimizer.studies.segment_moments` compiles them once a process has placed enough
# points and hands them to :meth:`_Rule.pose` as ``loops``); every operation is the one the
# array code does, in its order, so the two give the same bits: ``math.hypot``, ``sqrt``,
# ``atan2``, ``acos``, ``cos`` and ``sin`` are the C library's, as numpy's are here. Only the
# saturated span's ``tanh`` stays with numpy (its vectorised tanh rounds some arguments
# differently from the C library's): :func:`_limb_reach` gathers its arguments for the caller.


def _limb_reach(root: np.ndarray, targets: np.ndarray, lengths: np.ndarray, dist: np.ndarray, span: np.ndarray,
                far: np.ndarray) -> np.ndarray:
    """``dist = |target - root|`` and ``span = max(dist, floor)`` (the floor of :func:`_span`) of
    every limb and point, and the saturation's arguments ``(dist - r1) / (r2 - r1)`` of the points
    beyond ``r1 = REACH_SOFT`` of the limb's length, in order, at the front of ``far`` (L, N).
    Returns (L, 2): the first point whose target is on the root (-1 if none) and how many
    points lie beyond r1 (whose tanh the caller takes, then :func:`_limb_saturate`)."""
    count = targets.shape[0]
    found = np.empty((count, 2), np.int64)
    for j in range(count):
        upper, lower = lengths[j, 0], lengths[j, 1]
        length = upper + lower
        r1, r2 = REACH_SOFT * length, REACH_HARD * length
        floor = max(0.02 * length, abs(upper - lower) + 1e-6 * length)
        first, m = -1, 0
        for i in range(root.shape[0]):
            d = math.hypot(targets[j, i, 0] - root[i, 0], targets[j, i, 1] - root[i, 1])
            dist[j, i] = d
            span[j, i] = d if (d >= floor or d != d) else floor  # np.maximum: NaN stays NaN
            if d <= 0.0 and first < 0:
                first = i
            if d > r1:
                far[j, m] = (d - r1) / (r2 - r1)
                m += 1
        found[j, 0], found[j, 1] = first, m
    return found


def _limb_saturate(dist: np.ndarray, lengths: np.ndarray, far: np.ndarray, span: np.ndarray) -> None:
    """The saturated span ``max(r1 + (r2 - r1) tanh, floor)`` of the points beyond r1, from the
    tanh of :func:`_limb_reach`'s arguments in ``far`` (the same points in the same order)."""
    for j in range(dist.shape[0]):
        upper, lower = lengths[j, 0], lengths[j, 1]
        length = upper + lower
        r1, r2 = REACH_SOFT * length, REACH_HARD * length
        floor = max(0.02 * length, abs(upper - lower) + 1e-6 * length)
        m = 0
        for i in range(dist.shape[1]):
            if dist[j, i] > r1:
                value = r1 + (r2 - r1) * far[j, m]
                span[j, i] = value if (value >= floor or value != value) else floor
                m += 1


def _limb_directions(root: np.ndarray, targets: np.ndarray, lengths: np.ndarray, bends: np.ndarray,
                     dist: np.ndarray, span: np.ndarray, columns: np.ndarray, cos_t: np.ndarray,
                     sin_t: np.ndarray) -> np.ndarray:
    """:func:`_two_link_directions` of every limb into its columns of ``cos_t``, ``sin_t`` (N, S);
    returns (L,): the first point where the limb folds onto its base or is not finite (-1 if none)."""
    count = targets.shape[0]
    folded = np.empty(count, np.int64)
    for j in range(count):
        upper, lower, bend = lengths[j, 0], lengths[j, 1], bends[j]
        uu, ll, twice = upper * upper, lower * lower, 2.0 * upper
        cu, cl = columns[j, 0], columns[j, 1]
        first = -1
        for i in range(root.shape[0]):
            d, sp = dist[j, i], span[j, i]
            cos_psi = (targets[j, i, 0] - root[i, 0]) / d
            sin_psi = -(targets[j, i, 1] - root[i, 1]) / d
            cos_alpha = (uu + sp * sp - ll) / (twice * sp)
            cos_alpha = -1.0 if cos_alpha < -1.0 else (1.0 if cos_alpha > 1.0 else cos_alpha)  # np.clip
            sin_bend = bend * math.sqrt((1.0 - cos_alpha) * (1.0 + cos_alpha))
            cos_u = cos_psi * cos_alpha - sin_psi * sin_bend
            sin_u = sin_psi * cos_alpha + cos_psi * sin_bend
            reach_x = sp * cos_psi - upper * cos_u
            reach_z = upper * sin_u - sp * sin_psi
            norm = math.hypot(reach_x, reach_z)
            if not (norm > 0.0 and norm < math.inf) and first < 0:
                first = i
            cos_t[i, cu], sin_t[i, cu] = cos_u, sin_u
            cos_t[i, cl], sin_t[i, cl] = reach_x / norm, -reach_z / norm
        folded[j] = first
    return folded


def _limb_angles(root: np.ndarray, targets: np.ndarray, lengths: np.ndarray, bends: np.ndarray,
                 dist: np.ndarray, span: np.ndarray, columns: np.ndarray, theta: np.ndarray, cos_t: np.ndarray,
                 sin_t: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """:func:`_two_link` of every limb: its angles into ``theta`` (N, S), their cosines and sines
    into ``cos_t``, ``sin_t``, the shortfall into ``gap`` (L, N); returns (L,): the first point
    where the limb folds onto its base or is not finite (-1 if none)."""
    count = targets.shape[0]
    folded = np.empty(count, np.int64)
    for j in range(count):
        upper, lower, bend = lengths[j, 0], lengths[j, 1], bends[j]
        uu, ll, twice = upper * upper, lower * lower, 2.0 * upper
        cu, cl = columns[j, 0], columns[j, 1]
        first = -1
        for i in range(root.shape[0]):
            d, sp = dist[j, i], span[j, i]
            psi = math.atan2(-(targets[j, i, 1] - root[i, 1]), targets[j, i, 0] - root[i, 0])
            cos_alpha = (uu + sp * sp - ll) / (twice * sp)
            cos_alpha = -1.0 if cos_alpha < -1.0 else (1.0 if cos_alpha > 1.0 else cos_alpha)  # np.clip
            th_upper = psi + bend * math.acos(cos_alpha)
            cos_u, sin_u = math.cos(th_upper), math.sin(th_upper)
            reach_x = sp * math.cos(psi) - upper * cos_u
            reach_z = sp * -math.sin(psi) - upper * -sin_u
            if (((reach_x == 0.0 and reach_z == 0.0) or not (abs(reach_x) < math.inf)
                 or not (abs(reach_z) < math.inf)) and first < 0):
                first = i
            th_lower = math.atan2(-reach_z, reach_x)
            theta[i, cu], theta[i, cl] = th_upper, th_lower
            cos_t[i, cu], sin_t[i, cu] = cos_u, sin_u
            cos_t[i, cl], sin_t[i, cl] = math.cos(th_lower), math.sin(th_lower)
            gap[j, i] = d - sp
        folded[j] = first
    return folded


def _attitude_steps(steps: np.ndarray, start: np.ndarray, slope: np.ndarray, lag: np.ndarray, end: np.ndarray,
                    decays: np.ndarray, omega: float, theta: np.ndarray, rate: np.ndarray) -> None:
    """The steps of :func:`follow_attitude` from ``theta[0]``, ``rate[0]``: the same operations as its loop."""
    th, w = theta[0], rate[0]
    for i in range(steps.shape[0]):
        h = steps[i]
        if h > 0:
            a = th - start[i] + lag[i]
            b = w - slope[i] + omega * a
            ab = a + b * h
            th = end[i] + ab * decays[i]
            w = slope[i] + (b - omega * ab) * decays[i]
        theta[i + 1], rate[i + 1] = th, w


#: The loops above, callees before callers, for a compiler (:class:`optimizer.runtime.tiered.TieredKernels`).
COMPILED_LOOPS = ("_limb_reach", "_limb_saturate", "_limb_directions", "_limb_angles", "_attitude_steps")


@dataclass(frozen=True)
class Limb:
    """A two-link limb of a pose rule: its segments, its target and the way its middle joint bends.

    Attributes
    ----------
    name: the limb's name in ``Pose.shortfall`` (``"leg_a"``, ``"arm_b"``, ...).
    upper, lower: the indices of its two segments in the chain.
    target: [m], (N, 2), where its end goes at each sample.
    bend: as in :func:`two_link`.
    """

    name: str
    upper: int
    lower: int
    target: np.ndarray
    bend: float


@dataclass(frozen=True)
class Pose:
    """Segment angles of a chain placed so that its CoM is the planned CoM.

    Attributes
    ----------
    theta: [rad], (N, S), segment angles.
    root: [m], (N, 2), the chain's root point (hip or shoulder).
    com_error: [m], (N,), |chain CoM - planned CoM| after placement.
    shortfall: limb name -> [m], (N,), how far each limb's end misses its target.
    """

    theta: np.ndarray
    root: np.ndarray
    com_error: np.ndarray
    shortfall: dict[str, np.ndarray] = field(default_factory=dict)


# --------------------------------------------------------------------------- pose rules


@dataclass(frozen=True)
class PhaseLayout:
    """What a pose rule needs to know about one phase of a plan.

    Attributes
    ----------
    s_start, s_end: [m], the phase's span along the path.
    supports: [m], (K, 2), K = 1 or 2, the contact positions the body rests on or hangs from.
    previous: [m], (2,), where the free foot or hand comes from (one support only).
    next: [m], (2,), where it goes (one support only).
    limb: 0 where limbs "a" support (a leg, or arm a on the first support), 1 for limbs "b".
    apex_s: [m] or None, the phase's apex (kept for reference; the rules do not need it).
    """

    s_start: float
    s_end: float
    supports: np.ndarray
    previous: np.ndarray | None = None
    next: np.ndarray | None = None
    limb: int = 0
    apex_s: float | None = None


def _path_points(path: Any, s: Any) -> np.ndarray:
    s_arr = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, path.s_max)
    p, _, _ = path.evaluate(s_arr)
    return np.asarray(p, float).reshape(-1, 2)


class _Rule:
    """Shared placement loop: angles from a root guess, then the root moved by the CoM miss."""

    needed: tuple[str, ...] = ()
    placement_iterations = 10

    def __init__(self, chain: SegmentChain, path: Any, layouts: Sequence[PhaseLayout]) -> None:
        for name in self.needed:
            chain.index(name)
        if not layouts:
            raise ProblemError("layouts", "must describe at least one phase")
        self.chain = chain
        self.path = path
        self.layouts = tuple(layouts)
        self.idx = {name: chain.index(name) for name in self.needed}

    def _layout(self, k: int) -> PhaseLayout:
        if not 0 <= k < len(self.layouts):
            raise ProblemError("phase", f"index {k} outside the {len(self.layouts)} phases of the layout")
        return self.layouts[k]

    #: True where the pose takes a body attitude [rad] as an input besides s (see HangingRule)
    uses_attitude = False

    def angles(self, s: Any, k: int, attitude: Any = None) -> np.ndarray:
        """Segment angles [rad], (N, S), at path parameters s [m] (N,) in phase k."""
        return self.pose(s, k, attitude).theta

    def pose(self, s: Any, k: int, attitude: Any = None, loops: Mapping[str, Callable[..., Any]] | None = None,
             com: np.ndarray | None = None) -> Pose:  # pragma: no cover - interface
        """The pose at path parameters s [m] (N,) in phase k. ``loops``: as in :meth:`_place`;
        ``com``: [m], (N, 2), the planned CoM at s where the caller has it already (the path at
        s, as :func:`_path_points` gives it), else found here."""
        raise NotImplementedError

    def _place(self, com: np.ndarray, root0: np.ndarray, fixed: dict[int, Any], limbs: Sequence[Limb],
               loops: Mapping[str, Callable[..., Any]] | None = None) -> Pose:
        """Fixed-point placement: root <- root + (planned CoM - chain CoM), ``placement_iterations`` times.

        ``fixed``: segment index -> its angle [rad] (a number, or (N,)) that does not depend on
        the root; ``limbs``: the two-link limbs from the root to their targets. The chain CoM
        is ``root + sum_j mean_j (cos theta_j, -sin theta_j)``. The rounds need only the
        cosines and sines: those of the fixed segments are taken once, a limb's from
        :func:`_two_link_directions` (square roots, no angle); the angles themselves come
        from :func:`_two_link` once, at the placed root. The same mathematics as taking every
        angle afresh each round; the numbers agree to rounding (a few 1e-16 rad).

        ``loops``: the point-by-point loops of :data:`COMPILED_LOOPS`, compiled, to run the
        limbs' arithmetic with (:meth:`_place_compiled`); None runs it as array operations.
        Both give the same numbers.
        """
        chain = self.chain
        n = len(com)
        theta = np.empty((n, len(chain)))
        cos_t = np.empty_like(theta)
        sin_t = np.empty_like(theta)
        taken: dict[int, int] = {}  # id of a fixed angle -> the first column holding it
        for j, value in fixed.items():
            theta[:, j] = value
            if id(value) in taken:  # the hanging body's three segments: one angle, its cosine taken once
                cos_t[:, j], sin_t[:, j] = cos_t[:, taken[id(value)]], sin_t[:, taken[id(value)]]
                continue
            taken[id(value)] = j
            cos_t[:, j] = np.cos(theta[:, j])
            sin_t[:, j] = np.sin(theta[:, j])
        if loops is not None:
            return self._place_compiled(com, root0, limbs, loops, theta, cos_t, sin_t)
        lengths = chain.lengths
        root = root0.copy()
        offset = np.empty((n, 2))
        for _ in range(self.placement_iterations):
            for limb in limbs:
                (cos_t[:, limb.upper], sin_t[:, limb.upper], cos_t[:, limb.lower],
                 sin_t[:, limb.lower]) = _two_link_directions(root, limb.target, lengths[limb.upper],
                                                              lengths[limb.lower], limb.bend)
            np.matmul(cos_t, chain._mean, out=offset[:, 0])  # SegmentChain._com_offset, term by term
            np.matmul(sin_t, -chain._mean, out=offset[:, 1])
            root = root + (com - (root + offset))
        short = {}
        for limb in limbs:
            th_u, th_l, gap, cos_u, sin_u = _two_link(root, limb.target, lengths[limb.upper], lengths[limb.lower],
                                                      limb.bend)
            theta[:, limb.upper], theta[:, limb.lower] = th_u, th_l
            cos_t[:, limb.upper], sin_t[:, limb.upper] = cos_u, sin_u
            cos_t[:, limb.lower], sin_t[:, limb.lower] = np.cos(th_l), np.sin(th_l)
            short[limb.name] = gap
        np.matmul(cos_t, chain._mean, out=offset[:, 0])
        np.matmul(sin_t, -chain._mean, out=offset[:, 1])
        err = np.hypot(*(root + offset - com).T)
        if not np.all(np.isfinite(theta)):
            k = int(np.argmax(~np.isfinite(theta).all(axis=1)))
            raise McsynthError(f"pose rule: non-finite segment angles at sample {k}")
        return Pose(theta, root, err, short)

    def _place_compiled(self, com: np.ndarray, root0: np.ndarray, limbs: Sequence[Limb],
                        loops: Mapping[str, Callable[..., Any]], theta: np.ndarray, cos_t: np.ndarray,
                        sin_t: np.ndarray) -> Pose:
        """:meth:`_place` with the limbs' arithmetic in the compiled loops (the fixed segments'
        columns filled): the same operations in the same order, so the same numbers. The CoM
        sums stay ``np.matmul`` (the same BLAS call as the array code) and the saturated
        spans numpy's ``tanh``."""
        chain = self.chain
        n = len(com)
        lengths = chain.lengths
        targets = np.empty((len(limbs), n, 2))
        for j, limb in enumerate(limbs):
            targets[j] = limb.target
        links = np.array([[lengths[limb.upper], lengths[limb.lower]] for limb in limbs])
        bends = np.array([float(limb.bend) for limb in limbs])
        columns = np.array([[limb.upper, limb.lower] for limb in limbs], np.int64)
        dist = np.empty((len(limbs), n))
        span = np.empty_like(dist)

        far = np.empty_like(dist)

        def spans(root: np.ndarray) -> np.ndarray:
            found = loops["_limb_reach"](root, targets, links, dist, span, far)
            if found[:, 1].any():  # the saturation: numpy's tanh, as :func:`_span` takes it
                for j, m in enumerate(found[:, 1]):
                    np.tanh(far[j, :m], out=far[j, :m])
                loops["_limb_saturate"](dist, links, far, span)
            return found[:, 0]

        def check(on_base: np.ndarray, folded: np.ndarray) -> None:  # in the array code's order
            for j in range(len(limbs)):
                if on_base[j] >= 0:
                    raise McsynthError(f"two_link: target on the limb's base at sample {int(on_base[j])}")
                if folded[j] >= 0:
                    raise McsynthError(f"two_link: the limb folds onto its base or is not finite at sample "
                                       f"{int(folded[j])}")

        root = np.ascontiguousarray(root0, dtype=float).copy()
        offset = np.empty((n, 2))
        for _ in range(self.placement_iterations):
            on_base = spans(root)
            check(on_base, loops["_limb_directions"](root, targets, links, bends, dist, span, columns, cos_t, sin_t))
            np.matmul(cos_t, chain._mean, out=offset[:, 0])  # SegmentChain._com_offset, term by term
            np.matmul(sin_t, -chain._mean, out=offset[:, 1])
            root = root + (com - (root + offset))
        gap = np.empty((len(limbs), n))
        on_base = spans(root)
        check(on_base, loops["_limb_angles"](root, targets, links, bends, dist, span, columns, theta, cos_t, sin_t,
                                             gap))
        np.matmul(cos_t, chain._mean, out=offset[:, 0])
        np.matmul(sin_t, -chain._mean, out=offset[:, 1])
        err = np.hypot(*(root + offset - com).T)
        if not np.all(np.isfinite(theta)):
            k = int(np.argmax(~np.isfinite(theta).all(axis=1)))
            raise McsynthError(f"pose rule: non-finite segment angles at sample {k}")
        return Pose(theta, root, err, {limb.name: gap[j] for j, limb in enumerate(limbs)})


class StanceRule(_Rule):
    """Walking pose rule (App. A, for :func:`human_walker`), one foot contact per phase, or two.

    - The trunk is upright and the arms hang still (the thesis's walking subject moved
      them little, App. A).
    - The stance leg (``a`` in even phases, ``b`` in odd ones, as ``PhaseLayout.limb``
      says) runs from the hip to its foothold, the swing leg from the hip to a swing-foot
      point that moves from the previous foothold to the next one as
      ``smoothstep((s - s_start)/(s_end - s_start))``, lifted by ``lift`` [m] times
      ``sin(pi w)``. Knees bend forward (towards the direction of travel). So each foot is
      at rest at both ends of its swing and the angles are C2 across a step change.
    - A phase with two supports (a wedge between a ladder and a board) plants leg ``a`` on
      the first and leg ``b`` on the second.
    - The hip is placed so that the chain's CoM is the planned CoM (:class:`Pose`); a leg
      that cannot reach (the point-foot plan's long legs at step changes) points at its
      foothold and falls short by ``Pose.shortfall``.

    Parameters
    ----------
    chain: a :func:`human_walker` chain (needs its segment names).
    path: the CoM path (``evaluate(s)``).
    layouts: one :class:`PhaseLayout` per phase.
    forward: +1 where travel is towards +x, -1 towards -x.
    lift: [m], swing-foot clearance at mid-swing.
    """

    needed = ("trunk", "thigh_a", "shank_a", "thigh_b", "shank_b", "arm_a", "arm_b")

    def __init__(self, chain: SegmentChain, path: Any, layouts: Sequence[PhaseLayout], forward: float = 1.0,
                 lift: float = 0.05) -> None:
        super().__init__(chain, path, layouts)
        for k, lay in enumerate(self.layouts):
            if len(lay.supports) == 2:
                continue
            if len(lay.supports) != 1 or lay.previous is None or lay.next is None:
                raise ProblemError(f"layouts[{k}]", "a stance phase needs one support and previous/next footholds, "
                                                    "or two supports")
        self.forward = 1.0 if forward >= 0 else -1.0
        self.lift = float(lift)

    def swing_target(self, s: Any, k: int) -> np.ndarray:
        """[m], (N, 2), where the swing foot is at path parameters s [m] in phase k."""
        lay = self._layout(k)
        s_arr = np.atleast_1d(np.asarray(s, float))
        w = smoothstep((s_arr - lay.s_start) / max(lay.s_end - lay.s_start, 1e-12))
        point = lay.previous[None, :] + w[:, None] * (lay.next - lay.previous)[None, :]
        point[:, 1] += self.lift * np.sin(np.pi * w)
        return point

    def pose(self, s: Any, k: int, attitude: Any = None, loops: Mapping[str, Callable[..., Any]] | None = None,
             com: np.ndarray | None = None) -> Pose:
        """The walking pose at path parameters s [m] (N,) in phase k (``attitude`` is not used;
        ``loops`` and ``com`` as in :meth:`_Rule.pose`)."""
        lay = self._layout(k)
        s_arr = np.atleast_1d(np.asarray(s, float))
        com = _path_points(self.path, s_arr) if com is None else com
        n = len(s_arr)
        stance = np.broadcast_to(lay.supports[0], (n, 2))
        if len(lay.supports) == 2:
            feet = {"a": stance, "b": np.broadcast_to(lay.supports[1], (n, 2))}
        else:
            swing = self.swing_target(s_arr, k)
            feet = {"a": stance, "b": swing} if lay.limb == 0 else {"a": swing, "b": stance}
        ix = self.idx
        bend = -self.forward  # knee forward for a leg pointing down
        fixed = {ix["trunk"]: -0.5 * np.pi, ix["arm_a"]: 0.5 * np.pi, ix["arm_b"]: 0.5 * np.pi}
        limbs = [Limb(f"leg_{side}", ix[f"thigh_{side}"], ix[f"shank_{side}"], feet[side], bend) for side in "ab"]
        standing = np.zeros(len(self.chain))
        standing[[ix["thigh_a"], ix["shank_a"], ix["thigh_b"], ix["shank_b"], ix["arm_a"], ix["arm_b"]]] = 0.5 * np.pi
        standing[ix["trunk"]] = -0.5 * np.pi
        root0 = com - self.chain.com_offset(standing)[None, :]
        return self._place(com, root0, fixed, limbs, loops)




def follow_attitude(t: Any, target: Any, omega: float, theta0: float | None = None, rate0: float = 0.0,
                    loops: Mapping[str, Callable[..., Any]] | None = None) -> tuple[np.ndarray, np.ndarray,
                                                                                    np.ndarray]:
    """A critically damped follower of a target angle: ``theta'' = omega^2 (target - theta) - 2 omega theta'``.

    Integrated exactly on the sample times with the target linear between samples. Two
    samples at one time (a hand switch) let the target jump: the angle and its rate stay
    continuous and only the acceleration jumps.

    Parameters
    ----------
    t: [s], (N,), non-decreasing sample times.
    target: [rad], (N,), the angle to follow.
    omega: [rad/s], > 0, natural frequency.
    theta0: [rad], start angle (default the first target); rate0: [rad/s], start rate.
    loops: the compiled loops of :data:`COMPILED_LOOPS` to step with (:func:`_attitude_steps`,
        the same operations), or None for a Python loop.

    Returns
    -------
    theta [rad], theta_dot [rad/s], theta_ddot [rad/s^2], each (N,).
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    phi = np.asarray(target, dtype=float).reshape(-1)
    if tt.shape != phi.shape or len(tt) == 0:
        raise McsynthError("follow_attitude: t and target must be two arrays (N,) of one length N >= 1")
    if not (math.isfinite(omega) and omega > 0):
        raise McsynthError(f"follow_attitude: omega must be a finite number > 0 [rad/s], got {omega}")
    dt = np.diff(tt)
    if np.any(dt < 0) or not np.all(np.isfinite(tt)) or not np.all(np.isfinite(phi)):
        k = int(np.argmax(np.concatenate([[False], dt < 0]) | ~np.isfinite(tt) | ~np.isfinite(phi)))
        raise McsynthError(f"follow_attitude: times must be finite and non-decreasing, targets finite (sample {k})")
    th = float(phi[0]) if theta0 is None else float(theta0)
    w = float(rate0)
    theta, rate = [th], [w]
    # a step of length h > 0 with the target's slope r over it: the particular solution
    # phi0 + r tau - 2 r / omega, plus (a + b tau) exp(-omega tau) matching the start; what
    # does not depend on the step's start is taken for all steps at once (the same operations)
    slope = np.where(dt > 0, np.diff(phi) / np.where(dt > 0, dt, 1.0), 0.0)
    lag = 2.0 * slope / omega
    particular = phi[:-1] + slope * dt - lag  # at the step's end
    decays = np.exp(-omega * dt)
    if loops is not None:
        theta_arr, rate_arr = np.empty(len(tt)), np.empty(len(tt))
        theta_arr[0], rate_arr[0] = th, w
        loops["_attitude_steps"](dt, phi[:-1], slope, lag, particular, decays, float(omega), theta_arr,
                                 rate_arr)
        accel = omega * omega * (phi - theta_arr) - 2.0 * omega * rate_arr
        return theta_arr, rate_arr, accel
    for h, p0, r, r_lag, end, decay in zip(dt.tolist(), phi[:-1].tolist(), slope.tolist(), lag.tolist(),
                                           particular.tolist(), decays.tolist(), strict=True):
        if h > 0:
            a = th - p0 + r_lag
            b = w - r + omega * a
            ab = a + b * h
            th = end + ab * decay
            w = r + (b - omega * ab) * decay
        theta.append(th)
        rate.append(w)
    theta_arr, rate_arr = np.array(theta), np.array(rate)
    accel = omega * omega * (phi - theta_arr) - 2.0 * omega * rate_arr
    return theta_arr, rate_arr, accel


class HangingRule(_Rule):
    """Brachiation pose rule (App. B-C, for :func:`human_hanger`): hands on holds above the CoM.

    - The body below the shoulders (trunk, thighs, shanks) is straight, at the *attitude*
      angle, an input of :meth:`pose`. Its passive hang line (:meth:`hang_line`) is the
      line from the hold to the CoM with one hand (App. B), from the holds' midpoint with
      two (App. C). A body pinned at a hand lies on that line; but at a hand switch the
      line jumps to the new hold, and a body cannot turn instantly. So the attitude
      follows the hang line as a critically damped pendulum at the natural frequency of
      the body below the shoulders swinging about the shoulder
      (:attr:`attitude_frequency`, :func:`follow_attitude`): passive hanging, with
      the muscles damping the body's own oscillation.
    - The holding arm runs from the shoulder to its hold, the free arm to a point that
      moves from the previous hold to the next as ``smoothstep`` of the phase's progress
      in s, arriving at rest on the hold it takes over at the switch; both hands start
      and end on the first and last hold. With two holds each arm keeps its own (arm
      ``a`` the phase's first contact). Arm ``a`` bends its elbow anticlockwise of the
      shoulder-to-hand line, arm ``b`` clockwise. An arm that cannot reach points at its
      hold and falls short (``Pose.shortfall``).
    - The shoulder is placed so that the chain's CoM is the planned CoM.

    Parameters
    ----------
    chain: a :func:`human_hanger` chain.
    path: the CoM path.
    layouts: one :class:`PhaseLayout` per phase.
    gravity: [m/s^2], for the attitude's natural frequency.
    """

    needed = ("trunk", "thighs", "shanks", "upper_arm_a", "forearm_a", "upper_arm_b", "forearm_b")
    uses_attitude = True

    def __init__(self, chain: SegmentChain, path: Any, layouts: Sequence[PhaseLayout],
                 gravity: float = 9.81) -> None:
        super().__init__(chain, path, layouts)
        for k, lay in enumerate(self.layouts):
            if len(lay.supports) not in (1, 2):
                raise ProblemError(f"layouts[{k}]", "a hanging phase needs one or two holds")
        c = chain.segments
        # the straight body below the shoulders as a pendulum about the shoulder
        lever = 0.0
        moment_of_inertia = 0.0
        mass = 0.0
        offset = 0.0
        for name in ("trunk", "thighs", "shanks"):
            seg = c[self.idx[name]]
            d = offset + seg.com * seg.length
            mass += seg.mass
            lever += seg.mass * d
            moment_of_inertia += seg.inertia + seg.mass * d * d
            offset += seg.length
        if not (moment_of_inertia > 0 and lever > 0):
            raise ProblemError("segments", "the body below the shoulders needs mass to hang")
        self.attitude_frequency = math.sqrt(gravity * lever / moment_of_inertia)

    def hang_line(self, s: Any, k: int) -> np.ndarray:
        """Angle [rad], (N,), of the passive hang line at s [m] in phase k (hold or holds' midpoint to CoM)."""
        lay = self._layout(k)
        pivot = lay.supports.mean(axis=0)
        s_arr = np.atleast_1d(np.asarray(s, float))
        return angle_of(_path_points(self.path, s_arr) - pivot[None, :])

    def grips(self, s: Any, k: int) -> tuple[np.ndarray, np.ndarray]:
        """[m], (N, 2) each: where hands a and b are at s [m] in phase k."""
        lay = self._layout(k)
        s_arr = np.atleast_1d(np.asarray(s, float))
        n = len(s_arr)
        if len(lay.supports) == 2:
            return np.broadcast_to(lay.supports[0], (n, 2)), np.broadcast_to(lay.supports[1], (n, 2))
        hold = lay.supports[0]
        start = hold if lay.previous is None else lay.previous
        end = hold if lay.next is None else lay.next
        w = smoothstep((s_arr - lay.s_start) / max(lay.s_end - lay.s_start, 1e-12))
        free = start[None, :] + w[:, None] * (end - start)[None, :]
        held = np.broadcast_to(hold, (n, 2))
        return (held, free) if lay.limb == 0 else (free, held)

    def pose(self, s: Any, k: int, attitude: Any = None, loops: Mapping[str, Callable[..., Any]] | None = None,
             com: np.ndarray | None = None) -> Pose:
        """The hanging pose at s [m] (N,) in phase k with the body at ``attitude`` [rad] (N,)
        (default: on the hang line; ``loops`` and ``com`` as in :meth:`_Rule.pose`)."""
        s_arr = np.atleast_1d(np.asarray(s, float))
        com = _path_points(self.path, s_arr) if com is None else com
        n = len(s_arr)
        body = self.hang_line(s_arr, k) if attitude is None else np.broadcast_to(
            np.asarray(attitude, float).reshape(-1), (n,))
        grip_a, grip_b = self.grips(s_arr, k)
        ix = self.idx
        fixed = {ix["trunk"]: body, ix["thighs"]: body, ix["shanks"]: body}
        limbs = [Limb("arm_a", ix["upper_arm_a"], ix["forearm_a"], grip_a, -1.0),
                 Limb("arm_b", ix["upper_arm_b"], ix["forearm_b"], grip_b, 1.0)]

        # first guess: arms straight up along the body line
        guess = np.empty((n, len(self.chain)))
        guess[:, ix["trunk"]] = guess[:, ix["thighs"]] = guess[:, ix["shanks"]] = body
        for name in ("upper_arm_a", "forearm_a", "upper_arm_b", "forearm_b"):
            guess[:, ix[name]] = body + np.pi
        if np.all(np.isfinite(guess[:, ix["trunk"]])) and np.all(np.isfinite(guess[:, ix["upper_arm_a"]])):
            # SegmentChain.com_offset(guess) with the cosines and sines of its two angles taken once
            cos_g, sin_g = np.empty_like(guess), np.empty_like(guess)
            for j in (ix["trunk"], ix["upper_arm_a"]):
                cos_g[:, j], sin_g[:, j] = np.cos(guess[:, j]), np.sin(guess[:, j])
            for j in (ix["thighs"], ix["shanks"]):
                cos_g[:, j], sin_g[:, j] = cos_g[:, ix["trunk"]], sin_g[:, ix["trunk"]]
            for name in ("forearm_a", "upper_arm_b", "forearm_b"):
                cos_g[:, ix[name]], sin_g[:, ix[name]] = cos_g[:, ix["upper_arm_a"]], sin_g[:, ix["upper_arm_a"]]
            offset = np.empty((n, 2))
            np.matmul(cos_g, self.chain._mean, out=offset[:, 0])
            np.matmul(sin_g, -self.chain._mean, out=offset[:, 1])
        else:
            offset = self.chain.com_offset(guess)  # names the sample that is not finite
        root0 = com - offset
        return self._place(com, root0, fixed, limbs, loops)
