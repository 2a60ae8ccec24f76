"""The planar segment model of a human body: segments, masses, lengths, whole-body CoM, the moment about it.

Thesis appendix A computes the moment about the CoM from the body's segments with
Eq. A.1, ``m = sum_i J_i theta''_i``, which keeps only each segment's spin about its
own CoM. The rate of change of angular momentum about the whole-body CoM ``p`` also
has the segments' orbital terms (docs/physics.md §10.7)::

    m_y = sum_i [ J_i theta''_i + m_i ((r_i - p) x (r''_i - p''))_y ],

with ``r_i`` the segment CoMs and ``(a x b)_y = a_z b_x - a_x b_z`` (docs/physics.md §2).
This module uses the full form; :meth:`SegmentChain.moment_parts` returns the two
parts apart, so that Eq. A.1 can be compared with it. Units: lengths [m], masses [kg],
inertias [kg m^2], angles [rad], their rates [rad/s] and [rad/s^2], moments [N m].

Angle convention (docs/physics.md §2)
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

This module knows a body, not a plan: given segment angles (and a root point) it gives
positions, the CoM, the angular momentum and the moment, in closed form.
:mod:`models.poses` finds the angles that put such a body on a plan's contacts (the
pose rules of App. A). Numpy only: the segment model is not used inside the CasADi NLP.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import McsynthError, ProblemError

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
    """Planar cross product ``(a x b)_y = a_z b_x - a_x b_z`` (docs/physics.md §2), over the last axis."""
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
    """A planar tree of rigid segments hanging from one root point (thesis App. A, docs/physics.md §10.7).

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
        _, _, _, d, vel, acc = self._checked_axes("motion", theta, theta_dot, theta_ddot)
        return ChainMotion(
            rel_position=np.einsum("ij,njk->nik", self._rel, d),
            rel_velocity=np.einsum("ij,njk->nik", self._rel, vel),
            rel_acceleration=np.einsum("ij,njk->nik", self._rel, acc),
            com_offset=np.einsum("j,njk->nk", self._mean, d),
            com_velocity=np.einsum("j,njk->nk", self._mean, vel),
            com_acceleration=np.einsum("j,njk->nk", self._mean, acc),
        )

    def _checked_axes(self, caller: str, theta: Any, theta_dot: Any, theta_ddot: Any) -> tuple[np.ndarray, ...]:
        """Checked angles, rates and accelerations (N, S) of one shape, then :meth:`_axes` of them."""
        th, _ = self._angles(theta)
        w, _ = self._angles(theta_dot, "theta_dot")
        a, _ = self._angles(theta_ddot, "theta_ddot")
        if not th.shape == w.shape == a.shape:
            raise McsynthError(f"SegmentChain.{caller}: theta {th.shape}, theta_dot {w.shape} and theta_ddot "
                               f"{a.shape} must have one shape")
        return (th, w, a, *self._axes(th, w, a))

    @staticmethod
    def _axes(th: np.ndarray, w: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The segment axes d_j (N, S, 2) and their first and second time derivatives."""
        d = direction(th)
        dp = np.stack([-np.sin(th), -np.cos(th)], axis=-1)
        vel = dp * w[..., None]
        acc = dp * a[..., None] - d * (w * w)[..., None]
        return d, vel, acc

    def angular_momentum(self, theta: Any, theta_dot: Any) -> np.ndarray:
        """Angular momentum about the whole-body CoM [kg m^2/s], (N,) (or a float).

        ``H_y = sum_i [ J_i theta'_i + m_i ((r_i - p) x (r'_i - p'))_y ]`` (docs/physics.md §2, §10.7).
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

    def moment_terms(self, theta: Any, theta_dot: Any, theta_ddot: Any,
                     loops: Mapping[str, Callable[..., Any]] | None = None) -> tuple[np.ndarray, np.ndarray,
                                                                                    np.ndarray]:
        """(spin part, orbital part) of m_y [N m] and the angular momentum H_y [kg m^2/s], (N,) each,
        for angles (N, S) [rad] with their rates and accelerations.

        The numbers of :meth:`moment_parts` and :meth:`angular_momentum`, from one pass over the
        segments' relative motion. ``loops``: :data:`COMPILED_LOOPS` compiled, to take the
        segments' relative motion and its cross products with (:func:`_relative_crosses`, the
        same operations in the same order: the same numbers), or None for array operations.
        """
        th, w, a = (self._angles(v, label)[0] for v, label in
                    ((theta, "theta"), (theta_dot, "theta_dot"), (theta_ddot, "theta_ddot")))
        if not th.shape == w.shape == a.shape:
            raise McsynthError(f"SegmentChain.moment_terms: theta {th.shape}, theta_dot {w.shape} and theta_ddot "
                               f"{a.shape} must have one shape")
        if loops is not None:
            across_a, across_v = np.empty(th.shape), np.empty(th.shape)
            loops["_relative_crosses"](np.ascontiguousarray(th), np.ascontiguousarray(w), np.ascontiguousarray(a),
                                       self._rel, across_a, across_v)
        else:
            d, vel, acc = self._axes(th, w, a)
            position = np.einsum("ij,njk->nik", self._rel, d)
            across_a = _cross(position, np.einsum("ij,njk->nik", self._rel, acc))
            across_v = _cross(position, np.einsum("ij,njk->nik", self._rel, vel))
        spin = a @ self.inertias
        orbital = np.einsum("i,ni->n", self.masses, across_a)
        momentum = w @ self.inertias + np.einsum("i,ni->n", self.masses, across_v)
        return spin, orbital, momentum

    def moment(self, theta: Any, theta_dot: Any, theta_ddot: Any) -> np.ndarray:
        """Rate of change of angular momentum about the whole-body CoM, m_y [N m] (docs/physics.md §10.7).

        ``sum_i [ J_i theta''_i + m_i ((r_i - p) x (r''_i - p''))_y ]``; the sign of docs/physics.md
        §2 (positive turns the body clockwise as drawn), so it is the m_y that the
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


# --------------------------------------------------------------------------- the moment's loop, sample by sample


def _relative_crosses(theta: np.ndarray, rate: np.ndarray, accel: np.ndarray, rel: np.ndarray,
                      across_a: np.ndarray, across_v: np.ndarray) -> None:
    """``(r_i - p) x (r''_i - p'')`` and ``(r_i - p) x (r'_i - p')`` (N, S) of every segment and sample,
    from the angles, rates and accelerations (N, S) and the levers ``rel`` (S, S) of
    :meth:`SegmentChain.motion`: the operations of :meth:`SegmentChain.moment_terms`'s array code
    in its order (``einsum`` sums the levers' terms one segment after the other from zero), one
    sample at a time. Written for numba; ``cos`` and ``sin`` are the C library's, as numpy's are."""
    count = theta.shape[1]
    axes = np.empty((count, 6))  # d, d' theta', d' theta'' - d theta'^2: x and z of each
    for n in range(theta.shape[0]):
        for j in range(count):
            c, s = math.cos(theta[n, j]), math.sin(theta[n, j])
            w, a = rate[n, j], accel[n, j]
            ww = w * w
            axes[j, 0], axes[j, 1] = c, -s
            axes[j, 2], axes[j, 3] = -s * w, -c * w
            axes[j, 4], axes[j, 5] = -s * a - c * ww, -c * a - -s * ww
        for i in range(count):
            px = pz = vx = vz = ax = az = 0.0
            for j in range(count):
                lever = rel[i, j]
                px += lever * axes[j, 0]
                pz += lever * axes[j, 1]
                vx += lever * axes[j, 2]
                vz += lever * axes[j, 3]
                ax += lever * axes[j, 4]
                az += lever * axes[j, 5]
            across_a[n, i] = pz * ax - px * az
            across_v[n, i] = pz * vx - px * vz


#: The loop above, for a compiler (:class:`optimizer.runtime.tiered.TieredKernels`).
COMPILED_LOOPS = ("_relative_crosses",)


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
