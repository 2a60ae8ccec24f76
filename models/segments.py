"""Planar segment model of a human body: whole-body CoM and the moment about it.

Thesis appendix A computes the moment about the CoM from the body's segments with
Eq. A.1, ``m = sum_i J_i theta''_i``, which keeps only each segment's spin about its
own CoM. The rate of change of angular momentum about the whole-body CoM ``p`` also
has the segments' orbital terms (SPEC section 10.7)::

    m_y = sum_i [ J_i theta''_i + m_i ((r_i - p) x (r''_i - p''))_y ],

with ``r_i`` the segment CoMs and ``(a x b)_y = a_z b_x - a_x b_z`` (SPEC section 2).
This module uses the full form; :meth:`SegmentChain.moment_parts` returns the two
parts apart, so that Eq. A.1 can be compared with it.

Angle convention (SPEC section 2)
---------------------------------
A segment's angle ``theta`` is the direction of its axis, from its start point to
its end point, ``d(theta) = (cos theta, -sin theta)``: measured from +x and growing
clockwise as drawn (x to the right, z up), i.e. positive about +y, which points
into the page. So ``theta'`` is the segment's angular velocity about +y and a
segment spinning clockwise as drawn has a positive angular momentum, the sense of a
positive m_y. A segment hanging straight down has ``theta = pi/2``, one pointing
straight up ``theta = -pi/2``.

Anthropometry
-------------
Segment masses, CoM locations and radii of gyration are fractions of body mass and
segment length from Dempster (1955) as tabulated by D. A. Winter, *Biomechanics and
Motor Control of Human Movement* (Wiley; Table 4.1 in the 4th edition, 2009);
segment lengths are fractions of body height from Drillis and Contini (1966), as
drawn in Winter's Fig. 4.1. The thesis cites Zajac and Winters (1990) for its
inertias, which rest on the same cadaver data. :data:`DEMPSTER_WINTER` holds the
rows used here; each row satisfies the parallel-axis theorem
``k_proximal^2 = k_com^2 + com_proximal^2`` to the table's three digits.

Pose rules (the inverse kinematics of App. A)
---------------------------------------------
A plan gives the CoM path and the contacts, not the limbs; :class:`StanceRule`
(walking, feet below the CoM) and :class:`HangingRule` (brachiation, hands on holds
above it) turn them into segment angles by a simple rule, documented on each class.
Both place the chain so that its whole-body CoM is the planned CoM. The angles are
smooth functions of the path parameter s inside a phase, so their time derivatives
follow from the plan's (s, s_dot, s_ddot) by the chain rule
(``optimizer.moments`` does this).

Numpy only: the segment model is not used inside the CasADi NLP.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.errors import McsynthError, ProblemError

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- anthropometry


@dataclass(frozen=True)
class AnthropometricRow:
    """One segment of Dempster's table (Winter, Table 4.1).

    Attributes
    ----------
    proximal, distal: the landmarks that end the segment.
    mass_fraction: [-] segment mass / body mass.
    com_proximal: [-] distance of the segment CoM from the proximal landmark / segment length.
    gyration_com: [-] radius of gyration about the segment CoM / segment length.
    gyration_proximal: [-] radius of gyration about the proximal landmark / segment length.
    """

    proximal: str
    distal: str
    mass_fraction: float
    com_proximal: float
    gyration_com: float
    gyration_proximal: float


#: Dempster's segment parameters as tabulated by Winter (2009, Table 4.1): the rows
#: this module uses.
DEMPSTER_WINTER: dict[str, AnthropometricRow] = {
    "hand": AnthropometricRow("wrist axis", "knuckle II of the middle finger", 0.006, 0.506, 0.297, 0.587),
    "forearm": AnthropometricRow("elbow axis", "ulnar styloid", 0.016, 0.430, 0.303, 0.526),
    "upper_arm": AnthropometricRow("glenohumeral axis", "elbow axis", 0.028, 0.436, 0.322, 0.542),
    "forearm_and_hand": AnthropometricRow("elbow axis", "ulnar styloid", 0.022, 0.682, 0.468, 0.827),
    "total_arm": AnthropometricRow("glenohumeral joint", "ulnar styloid", 0.050, 0.530, 0.368, 0.645),
    "foot": AnthropometricRow("lateral malleolus", "head of metatarsal II", 0.0145, 0.50, 0.475, 0.690),
    "leg": AnthropometricRow("femoral condyles", "medial malleolus", 0.0465, 0.433, 0.302, 0.528),
    "thigh": AnthropometricRow("greater trochanter", "femoral condyles", 0.100, 0.433, 0.323, 0.540),
    "foot_and_leg": AnthropometricRow("femoral condyles", "medial malleolus", 0.061, 0.606, 0.416, 0.735),
    "trunk_head_neck": AnthropometricRow("greater trochanter", "glenohumeral joint", 0.578, 0.66, 0.503, 0.830),
}

#: Segment lengths and landmark heights as fractions of body height (Drillis and
#: Contini 1966, Winter Fig. 4.1).
LENGTH_FRACTION: dict[str, float] = {
    "upper_arm": 0.186,  # shoulder to elbow
    "forearm": 0.146,  # elbow to wrist
    "hand": 0.108,  # wrist to finger tip
    "thigh": 0.245,  # hip (0.530 H) to knee (0.285 H)
    "leg": 0.246,  # knee to ankle (0.039 H)
    "knee_height": 0.285,  # sole to knee
    "trunk": 0.288,  # hip (0.530 H) to shoulder (0.818 H)
}


# --------------------------------------------------------------------------- angles


def direction(theta: Any) -> np.ndarray:
    """Unit axis ``(cos theta, -sin theta)`` of segments at angle theta [rad], shape (..., 2)."""
    th = np.asarray(theta, dtype=float)
    out = np.empty(th.shape + (2,))
    np.cos(th, out=out[..., 0])
    np.sin(th, out=out[..., 1])
    np.negative(out[..., 1], out=out[..., 1])
    return out


def angle_of(vector: Any) -> np.ndarray:
    """Angle [rad] of planar vectors (..., 2) in the convention of :func:`direction`.

    ``atan2(-v_z, v_x)``, in (-pi, pi]; raises :class:`McsynthError` for a zero vector.
    """
    v = np.asarray(vector, dtype=float)
    norm = np.hypot(v[..., 0], v[..., 1])
    if np.any(norm <= 0.0) or not np.all(np.isfinite(norm)):
        k = int(np.argmax((norm <= 0.0) | ~np.isfinite(norm)))
        raise McsynthError(f"angle_of: zero or non-finite vector at index {k}")
    return np.arctan2(-v[..., 1], v[..., 0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Planar cross product ``(a x b)_y = a_z b_x - a_x b_z`` (SPEC section 2), over the last axis."""
    return a[..., 1] * b[..., 0] - a[..., 0] * b[..., 1]


# --------------------------------------------------------------------------- the chain


@dataclass(frozen=True)
class Segment:
    """A rigid planar segment of a kinematic tree.

    Parameters
    ----------
    name: unique name, e.g. ``"thigh_a"``.
    mass: [kg], >= 0.
    length: [m], >= 0, from the segment's start point to its end point.
    com: [-], where its CoM lies on the axis, as a fraction of ``length`` from the start point.
    inertia: [kg m^2], >= 0, moment of inertia about its own CoM (J_i of Eq. A.1).
    parent: index of the segment it hangs from; -1 for one attached to the chain's root point.
    attach: [-], where its start point sits on the parent, as a fraction of the parent's
        length from the parent's start point (1: the parent's end). Ignored when parent is -1.
    """

    name: str
    mass: float
    length: float
    com: float
    inertia: float
    parent: int = -1
    attach: float = 1.0


@dataclass(frozen=True)
class ChainMotion:
    """Positions, velocities and accelerations of a chain relative to its whole-body CoM.

    Attributes
    ----------
    rel_position: [m], (N, S, 2), segment CoMs minus the whole-body CoM, r_i - p.
    rel_velocity: [m/s], (N, S, 2), r'_i - p'.
    rel_acceleration: [m/s^2], (N, S, 2), r''_i - p''.
    com_offset: [m], (N, 2), whole-body CoM minus the root point.
    com_velocity: [m/s], (N, 2), whole-body CoM velocity relative to the root point.
    com_acceleration: [m/s^2], (N, 2), whole-body CoM acceleration relative to the root point.
    """

    rel_position: np.ndarray
    rel_velocity: np.ndarray
    rel_acceleration: np.ndarray
    com_offset: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray


class SegmentChain:
    """A planar tree of rigid segments hanging from one root point (thesis App. A, SPEC 10.7).

    Segment ``i`` starts at the root (parent -1) or at ``attach`` along its parent, and
    points along ``d(theta_i)`` (module docstring). The CoM of segment i is
    ``root + sum_j A_ij d(theta_j)`` with a constant lever matrix ``A`` [m] built from the
    lengths, so positions, velocities and accelerations are exact closed forms of the
    angles and their derivatives.

    Parameters
    ----------
    segments: in an order where every parent comes before its children.

    Raises
    ------
    ProblemError: an empty chain, a repeated name, a negative mass, length or inertia, a
        parent that does not come first, or a zero total mass.
    """

    def __init__(self, segments: Sequence[Segment]) -> None:
        segs = tuple(segments)
        if not segs:
            raise ProblemError("segments", "must hold at least one segment")
        names = [s.name for s in segs]
        for i, s in enumerate(segs):
            where = f"segments[{i}] ({s.name})"
            if names.count(s.name) > 1:
                raise ProblemError(where, "has a name used twice")
            for label, value in (("mass", s.mass), ("length", s.length), ("inertia", s.inertia)):
                if not (math.isfinite(value) and value >= 0):
                    raise ProblemError(f"{where}.{label}", f"must be finite and >= 0, got {value}")
            if not math.isfinite(s.com) or not math.isfinite(s.attach):
                raise ProblemError(where, "com and attach must be finite")
            if not -1 <= s.parent < i:
                raise ProblemError(f"{where}.parent", f"must be -1 or an earlier segment's index, got {s.parent}")
        self.segments = segs
        self.names = tuple(names)
        self.masses = np.array([s.mass for s in segs])
        self.lengths = np.array([s.length for s in segs])
        self.inertias = np.array([s.inertia for s in segs])
        self.total_mass = float(self.masses.sum())
        if not self.total_mass > 0:
            raise ProblemError("segments", "must have a positive total mass")
        n = len(segs)
        start = np.zeros((n, n))  # start_i = root + sum_j start[i, j] d_j
        for i, s in enumerate(segs):
            if s.parent >= 0:
                start[i] = start[s.parent]
                start[i, s.parent] += s.attach * segs[s.parent].length
        self._start = start
        self._end = start + np.diag(self.lengths)
        self._com = start + np.diag(self.lengths * np.array([s.com for s in segs]))
        # levers of the segment CoMs relative to the whole-body CoM: r_i - p = sum_j K_ij d_j
        mean = self.masses @ self._com / self.total_mass
        self._rel = self._com - mean[None, :]
        self._mean = mean

    def __len__(self) -> int:
        return len(self.segments)

    def index(self, name: str) -> int:
        """Index of the segment called ``name``; ProblemError naming the known ones."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ProblemError("segments", f"has no segment {name!r} (known: {', '.join(self.names)})") from None

    # ----------------------------------------------------------------- inputs

    def _angles(self, theta: Any, label: str = "theta") -> tuple[np.ndarray, bool]:
        th = np.asarray(theta, dtype=float)
        single = th.ndim == 1
        th = np.atleast_2d(th)
        if th.ndim != 2 or th.shape[1] != len(self):
            raise McsynthError(f"SegmentChain: {label} must have shape (S,) or (N, S) with S = {len(self)}, "
                               f"got {np.shape(theta)}")
        bad = ~np.isfinite(th)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise McsynthError(f"SegmentChain: non-finite {label} at sample {k}, segment {self.names[j]}")
        return th, single

    @staticmethod
    def _out(value: np.ndarray, single: bool) -> np.ndarray:
        return value[0] if single else value

    # ----------------------------------------------------------------- positions

    def joint_points(self, theta: Any, root: Any = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """Start and end points [m] of every segment, each (N, S, 2) (or (S, 2) for one pose).

        Parameters
        ----------
        theta: [rad], (S,) or (N, S), segment angles.
        root: [m], (2,) or (N, 2), the chain's root point.
        """
        th, single = self._angles(theta)
        d = direction(th)
        base = np.asarray(root, float).reshape(-1, 1, 2)
        starts = base + np.einsum("ij,njk->nik", self._start, d)
        ends = base + np.einsum("ij,njk->nik", self._end, d)
        return self._out(starts, single), self._out(ends, single)

    def segment_coms(self, theta: Any, root: Any = (0.0, 0.0)) -> np.ndarray:
        """Segment CoMs [m], (N, S, 2) (or (S, 2)), for angles (S,) or (N, S) [rad] and a root [m]."""
        th, single = self._angles(theta)
        base = np.asarray(root, float).reshape(-1, 1, 2)
        return self._out(base + np.einsum("ij,njk->nik", self._com, direction(th)), single)

    def com_offset(self, theta: Any) -> np.ndarray:
        """Whole-body CoM minus the root point [m], (N, 2) (or (2,)), for angles [rad]."""
        th, single = self._angles(theta)
        return self._out(self._com_offset(th), single)

    def _com_offset(self, th: np.ndarray) -> np.ndarray:
        """:meth:`com_offset` of checked angles (N, S): ``sum_j mean_j (cos theta_j, -sin theta_j)``."""
        out = np.empty((len(th), 2))
        np.matmul(np.cos(th), self._mean, out=out[:, 0])
        np.matmul(np.sin(th), -self._mean, out=out[:, 1])
        return out

    def com(self, theta: Any, root: Any = (0.0, 0.0)) -> np.ndarray:
        """Whole-body CoM [m], ``sum m_i r_i / M``, (N, 2) (or (2,))."""
        th, single = self._angles(theta)
        base = np.asarray(root, float).reshape(-1, 2)
        return self._out(base + self.com_offset(th), single)

    # ----------------------------------------------------------------- motion

    def motion(self, theta: Any, theta_dot: Any, theta_ddot: Any) -> ChainMotion:
        """Segment CoM motion relative to the whole-body CoM (exact, from the levers).

        With ``d_j = d(theta_j)``, ``d'_j = (-sin, -cos)``: ``r_i - p = sum_j K_ij d_j``,
        its velocity ``sum_j K_ij d'_j theta'_j`` and acceleration
        ``sum_j K_ij (d'_j theta''_j - d_j theta'_j^2)``.

        Parameters
        ----------
        theta: [rad], (S,) or (N, S); theta_dot: [rad/s], same; theta_ddot: [rad/s^2], same.
        """
        th, _ = self._angles(theta)
        w, _ = self._angles(theta_dot, "theta_dot")
        a, _ = self._angles(theta_ddot, "theta_ddot")
        if not th.shape == w.shape == a.shape:
            raise McsynthError(f"SegmentChain.motion: theta {th.shape}, theta_dot {w.shape} and theta_ddot "
                               f"{a.shape} must have one shape")
        d = direction(th)
        dp = np.stack([-np.sin(th), -np.cos(th)], axis=-1)
        vel = dp * w[..., None]
        acc = dp * a[..., None] - d * (w * w)[..., None]
        return ChainMotion(
            rel_position=np.einsum("ij,njk->nik", self._rel, d),
            rel_velocity=np.einsum("ij,njk->nik", self._rel, vel),
            rel_acceleration=np.einsum("ij,njk->nik", self._rel, acc),
            com_offset=np.einsum("j,njk->nk", self._mean, d),
            com_velocity=np.einsum("j,njk->nk", self._mean, vel),
            com_acceleration=np.einsum("j,njk->nk", self._mean, acc),
        )

    def angular_momentum(self, theta: Any, theta_dot: Any) -> np.ndarray:
        """Angular momentum about the whole-body CoM [kg m^2/s], (N,) (or a float).

        ``H_y = sum_i [ J_i theta'_i + m_i ((r_i - p) x (r'_i - p'))_y ]`` (SPEC 2, 10.7).
        Translation of the whole chain does not change it, so the root's motion is not needed.
        """
        th, single = self._angles(theta)
        w, _ = self._angles(theta_dot, "theta_dot")
        mot = self.motion(th, w, np.zeros_like(w))
        h = w @ self.inertias + np.einsum("i,ni->n", self.masses, _cross(mot.rel_position, mot.rel_velocity))
        return float(h[0]) if single else h

    def moment_parts(self, theta: Any, theta_dot: Any, theta_ddot: Any) -> tuple[np.ndarray, np.ndarray]:
        """The two parts of m_y [N m]: (spin ``sum J_i theta''_i`` = Eq. A.1, orbital), each (N,)."""
        th, single = self._angles(theta)
        w, _ = self._angles(theta_dot, "theta_dot")
        a, _ = self._angles(theta_ddot, "theta_ddot")
        mot = self.motion(th, w, a)
        spin = a @ self.inertias
        orbital = np.einsum("i,ni->n", self.masses, _cross(mot.rel_position, mot.rel_acceleration))
        if single:
            return np.asarray(spin[0]), np.asarray(orbital[0])
        return spin, orbital

    def moment(self, theta: Any, theta_dot: Any, theta_ddot: Any) -> np.ndarray:
        """Rate of change of angular momentum about the whole-body CoM, m_y [N m] (SPEC 10.7).

        ``sum_i [ J_i theta''_i + m_i ((r_i - p) x (r''_i - p''))_y ]``; the sign of SPEC
        section 2 (positive turns the body clockwise as drawn), so it is the m_y that the
        contacts must supply, ``sum_c (c - p) x f_c``.

        Parameters
        ----------
        theta: [rad], (S,) or (N, S); theta_dot: [rad/s]; theta_ddot: [rad/s^2], same shape.

        Returns
        -------
        [N m], (N,) or a float for one pose.
        """
        spin, orbital = self.moment_parts(theta, theta_dot, theta_ddot)
        total = spin + orbital
        return float(total) if np.ndim(total) == 0 else total


# --------------------------------------------------------------------------- human chains


def _check_body(mass: float, height: float) -> None:
    if not (math.isfinite(mass) and mass > 0):
        raise ProblemError("body.mass", f"must be > 0, got {mass}")
    if not (math.isfinite(height) and height > 0):
        raise ProblemError("body.height", f"must be > 0, got {height}")


def _leg_parts(mass: float, height: float, legs: int = 1) -> tuple[dict, dict]:
    """Thigh (hip to knee) and lower leg with the foot (knee to sole) of ``legs`` legs."""
    thigh_row, shank_row = DEMPSTER_WINTER["thigh"], DEMPSTER_WINTER["foot_and_leg"]
    thigh_len = LENGTH_FRACTION["thigh"] * height
    thigh_mass = legs * thigh_row.mass_fraction * mass
    thigh = {"mass": thigh_mass, "length": thigh_len, "com": thigh_row.com_proximal,
             "inertia": thigh_mass * (thigh_row.gyration_com * thigh_len) ** 2}
    # the table's lower leg ends at the ankle; the model's ends at the sole, which carries the contact
    leg_len = LENGTH_FRACTION["leg"] * height
    shank_len = LENGTH_FRACTION["knee_height"] * height
    shank_mass = legs * shank_row.mass_fraction * mass
    shank = {"mass": shank_mass, "length": shank_len, "com": shank_row.com_proximal * leg_len / shank_len,
             "inertia": shank_mass * (shank_row.gyration_com * leg_len) ** 2}
    return thigh, shank


def _trunk(mass: float, height: float) -> dict:
    row = DEMPSTER_WINTER["trunk_head_neck"]
    length = LENGTH_FRACTION["trunk"] * height
    m = row.mass_fraction * mass
    return {"mass": m, "length": length, "com": row.com_proximal, "inertia": m * (row.gyration_com * length) ** 2}


def human_walker(mass: float, height: float) -> SegmentChain:
    """A walker: seven segments rooted at the hip (Dempster/Winter fractions).

    ``trunk`` (trunk, head and neck; hip to shoulder), ``thigh_a``, ``shank_a``,
    ``thigh_b``, ``shank_b`` (hip to knee; knee to sole, the foot's mass included) and
    ``arm_a``, ``arm_b`` (whole arm, shoulder to wrist, hand included). Legs a and b
    alternate as the stance leg.

    Parameters
    ----------
    mass: [kg] body mass. height: [m] body height.
    """
    _check_body(mass, height)
    trunk = _trunk(mass, height)
    thigh, shank = _leg_parts(mass, height)
    arm_row = DEMPSTER_WINTER["total_arm"]
    arm_len = (LENGTH_FRACTION["upper_arm"] + LENGTH_FRACTION["forearm"]) * height
    arm_mass = arm_row.mass_fraction * mass
    arm = {"mass": arm_mass, "length": arm_len, "com": arm_row.com_proximal,
           "inertia": arm_mass * (arm_row.gyration_com * arm_len) ** 2}
    return SegmentChain([
        Segment("trunk", parent=-1, **trunk),
        Segment("thigh_a", parent=-1, **thigh),
        Segment("shank_a", parent=1, attach=1.0, **shank),
        Segment("thigh_b", parent=-1, **thigh),
        Segment("shank_b", parent=3, attach=1.0, **shank),
        Segment("arm_a", parent=0, attach=1.0, **arm),
        Segment("arm_b", parent=0, attach=1.0, **arm),
    ])


def human_hanger(mass: float, height: float) -> SegmentChain:
    """A climber: seven segments rooted at the shoulder (Dempster/Winter fractions).

    ``trunk`` (shoulder to hip: trunk, head and neck), ``thighs`` and ``shanks`` (both legs
    together, knee to sole with the feet), and per arm ``upper_arm_a``/``forearm_a``,
    ``upper_arm_b``/``forearm_b`` (shoulder to elbow; elbow to the grip, taken half-way
    along the hand, the hand's mass included).

    Parameters
    ----------
    mass: [kg] body mass. height: [m] body height.
    """
    _check_body(mass, height)
    trunk = _trunk(mass, height)
    trunk["com"] = 1.0 - trunk["com"]  # the table measures from the hip; this segment starts at the shoulder
    thighs, shanks = _leg_parts(mass, height, legs=2)
    up_row, fore_row = DEMPSTER_WINTER["upper_arm"], DEMPSTER_WINTER["forearm_and_hand"]
    up_len = LENGTH_FRACTION["upper_arm"] * height
    up_mass = up_row.mass_fraction * mass
    upper = {"mass": up_mass, "length": up_len, "com": up_row.com_proximal,
             "inertia": up_mass * (up_row.gyration_com * up_len) ** 2}
    forearm_len = LENGTH_FRACTION["forearm"] * height
    grip_len = forearm_len + 0.5 * LENGTH_FRACTION["hand"] * height
    fore_mass = fore_row.mass_fraction * mass
    fore = {"mass": fore_mass, "length": grip_len, "com": fore_row.com_proximal * forearm_len / grip_len,
            "inertia": fore_mass * (fore_row.gyration_com * forearm_len) ** 2}
    return SegmentChain([
        Segment("trunk", parent=-1, **trunk),
        Segment("thighs", parent=0, attach=1.0, **thighs),
        Segment("shanks", parent=1, attach=1.0, **shanks),
        Segment("upper_arm_a", parent=-1, **upper),
        Segment("forearm_a", parent=3, attach=1.0, **fore),
        Segment("upper_arm_b", parent=-1, **upper),
        Segment("forearm_b", parent=5, attach=1.0, **fore),
    ])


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
    over = np.maximum(r - r1, 0.0)
    span = np.where(r > r1, r1 + (r2 - r1) * np.tanh(over / (r2 - r1)), r)
    return np.maximum(span, 0.02 * length)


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
    b = np.atleast_2d(np.asarray(base, float))
    t = np.atleast_2d(np.asarray(target, float))
    v = t - b
    dist = np.hypot(v[:, 0], v[:, 1])
    if np.any(dist <= 0):
        k = int(np.argmax(dist <= 0))
        raise McsynthError(f"two_link: target on the limb's base at sample {k}")
    span = limb_span(dist, upper + lower)
    span = np.maximum(span, abs(upper - lower) + 1e-6 * (upper + lower))
    psi = np.arctan2(-v[:, 1], v[:, 0])  # angle_of(v): dist > 0 is checked above
    cos_alpha = np.clip((upper * upper + span * span - lower * lower) / (2.0 * upper * span), -1.0, 1.0)
    alpha = np.arccos(cos_alpha)
    th_upper = psi + bend * alpha
    # end - joint, with end = b + span direction(psi) and joint = b + upper direction(th_upper)
    reach = span[:, None] * direction(psi)
    reach -= upper * direction(th_upper)
    th_lower = angle_of(reach)
    return th_upper, th_lower, dist - span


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

    def pose(self, s: Any, k: int, attitude: Any = None) -> Pose:  # pragma: no cover - interface
        raise NotImplementedError

    def _place(self, com: np.ndarray, root0: np.ndarray, limbs) -> Pose:
        """Fixed-point placement: root <- root + (planned CoM - chain CoM)."""
        root = root0.copy()
        for _ in range(self.placement_iterations):
            theta, short = limbs(root)
            root = root + (com - (root + self.chain._com_offset(theta)))
        theta, short = limbs(root)
        err = np.hypot(*(root + self.chain._com_offset(theta) - com).T)
        if not np.all(np.isfinite(theta)):
            k = int(np.argmax(~np.isfinite(theta).all(axis=1)))
            raise McsynthError(f"pose rule: non-finite segment angles at sample {k}")
        return Pose(theta, root, err, short)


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
        c = chain.segments
        self.thigh, self.shank = c[self.idx["thigh_a"]].length, c[self.idx["shank_a"]].length

    def swing_target(self, s: Any, k: int) -> np.ndarray:
        """[m], (N, 2), where the swing foot is at path parameters s [m] in phase k."""
        lay = self._layout(k)
        s_arr = np.atleast_1d(np.asarray(s, float))
        w = smoothstep((s_arr - lay.s_start) / max(lay.s_end - lay.s_start, 1e-12))
        point = lay.previous[None, :] + w[:, None] * (lay.next - lay.previous)[None, :]
        point[:, 1] += self.lift * np.sin(np.pi * w)
        return point

    def pose(self, s: Any, k: int, attitude: Any = None) -> Pose:
        """The walking pose at path parameters s [m] (N,) in phase k (``attitude`` is not used)."""
        lay = self._layout(k)
        s_arr = np.atleast_1d(np.asarray(s, float))
        com = _path_points(self.path, s_arr)
        n = len(s_arr)
        stance = np.broadcast_to(lay.supports[0], (n, 2))
        if len(lay.supports) == 2:
            feet = {"a": stance, "b": np.broadcast_to(lay.supports[1], (n, 2))}
        else:
            swing = self.swing_target(s_arr, k)
            feet = {"a": stance, "b": swing} if lay.limb == 0 else {"a": swing, "b": stance}
        ix = self.idx
        bend = -self.forward  # knee forward for a leg pointing down

        def limbs(hip: np.ndarray):
            theta = np.empty((n, len(self.chain)))
            theta[:, ix["trunk"]] = -0.5 * np.pi
            theta[:, ix["arm_a"]] = theta[:, ix["arm_b"]] = 0.5 * np.pi
            short = {}
            for side in ("a", "b"):
                th_u, th_l, gap = two_link(hip, feet[side], self.thigh, self.shank, bend)
                theta[:, ix[f"thigh_{side}"]], theta[:, ix[f"shank_{side}"]] = th_u, th_l
                short[f"leg_{side}"] = gap
            return theta, short

        standing = np.zeros(len(self.chain))
        standing[[ix["thigh_a"], ix["shank_a"], ix["thigh_b"], ix["shank_b"], ix["arm_a"], ix["arm_b"]]] = 0.5 * np.pi
        standing[ix["trunk"]] = -0.5 * np.pi
        root0 = com - self.chain.com_offset(standing)[None, :]
        return self._place(com, root0, limbs)




def follow_attitude(t: Any, target: Any, omega: float, theta0: float | None = None,
                    rate0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    n = len(tt)
    theta = np.empty(n)
    rate = np.empty(n)
    theta[0] = phi[0] if theta0 is None else float(theta0)
    rate[0] = float(rate0)
    for i in range(n - 1):
        h = dt[i]
        if h <= 0:
            theta[i + 1], rate[i + 1] = theta[i], rate[i]
            continue
        r = (phi[i + 1] - phi[i]) / h
        # particular solution phi0 + r tau - 2 r / omega, plus (a + b tau) exp(-omega tau)
        a = theta[i] - phi[i] + 2.0 * r / omega
        b = rate[i] - r + omega * a
        decay = math.exp(-omega * h)
        theta[i + 1] = phi[i] + r * h - 2.0 * r / omega + (a + b * h) * decay
        rate[i + 1] = r + (b - omega * (a + b * h)) * decay
    accel = omega * omega * (phi - theta) - 2.0 * omega * rate
    return theta, rate, accel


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
        self.upper = c[self.idx["upper_arm_a"]].length
        self.fore = c[self.idx["forearm_a"]].length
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

    def pose(self, s: Any, k: int, attitude: Any = None) -> Pose:
        """The hanging pose at s [m] (N,) in phase k with the body at ``attitude`` [rad] (N,)
        (default: on the hang line)."""
        s_arr = np.atleast_1d(np.asarray(s, float))
        com = _path_points(self.path, s_arr)
        n = len(s_arr)
        body = self.hang_line(s_arr, k) if attitude is None else np.broadcast_to(
            np.asarray(attitude, float).reshape(-1), (n,))
        grip_a, grip_b = self.grips(s_arr, k)
        ix = self.idx

        def limbs(shoulder: np.ndarray):
            theta = np.empty((n, len(self.chain)))
            theta[:, ix["trunk"]] = theta[:, ix["thighs"]] = theta[:, ix["shanks"]] = body
            short = {}
            for side, grip, bend in (("a", grip_a, -1.0), ("b", grip_b, 1.0)):
                th_u, th_l, gap = two_link(shoulder, grip, self.upper, self.fore, bend)
                theta[:, ix[f"upper_arm_{side}"]], theta[:, ix[f"forearm_{side}"]] = th_u, th_l
                short[f"arm_{side}"] = gap
            return theta, short

        # first guess: arms straight up along the body line
        guess = np.empty((n, len(self.chain)))
        guess[:, ix["trunk"]] = guess[:, ix["thighs"]] = guess[:, ix["shanks"]] = body
        for name in ("upper_arm_a", "forearm_a", "upper_arm_b", "forearm_b"):
            guess[:, ix[name]] = body + np.pi
        root0 = com - self.chain.com_offset(guess)
        return self._place(com, root0, limbs)
