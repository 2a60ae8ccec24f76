"""Single-contact dynamics of a point mass on a seeded CoM path (docs/physics.md §4).

The CoM moves on a path ``p(s)`` with state ``(s, sdot)``; ``u = sddot`` and
``b = sdot**2``. One contact at ``c`` carries the whole reaction
``f = M (a_com + g_vec)``, ``g_vec = (0, +g)`` (docs/physics.md §2), and the moment
balance ``(c - p) x f = m_y`` about the CoM fixes ``u`` in closed form.

Backends
--------
The smooth formulas (:func:`path_acceleration`, :func:`attack_denominator`,
:func:`angle_of_attack`, :func:`com_acceleration`, :func:`reaction_force`,
:func:`straight_segment_acceleration`) are written once with ``+ - * /`` and
component access, so they accept

- numpy arrays: points and vectors of shape (2,) or (N, 2), scalars or (N,);
- CasADi ``SX``/``MX`` column vectors 2x1 and scalars (the NLP's symbols).

Singularity checks that raise are done only on numeric inputs: a symbolic
caller must keep the normalised denominators (:func:`attack_denominator`) away
from zero with its own constraints.

Planar cross product (docs/physics.md §2): ``(r x f)_y = r_z f_x - r_x f_z``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from models.contacts import Contact, unit_normal
from models.errors import McsynthError, ProblemError, SingularConfigurationError

logger = logging.getLogger(__name__)

#: Smallest |sin(angle of attack)| accepted by :func:`path_acceleration`. Below it
#: the denominator ``r x p'`` is round-off of a tangent (anti)parallel to the leg:
#: 1e-9 is about 1e6 ulps of a unit-scale cross product, yet a genuine angle of
#: attack of 1e-9 rad would need accelerations ~1e9 g, far outside any stance.
ATTACK_TOL = 1e-9

#: Relative tolerance under which ``n_x + a n_z`` (T5.13's divisor, normalised by
#: ``|(1, a)|``) counts as zero in :func:`board_acceleration_interval`.
BOARD_DIVISOR_TOL = 1e-12

#: Relative tolerance under which the height ``D`` of a straight segment above its
#: contact (T2.14) counts as zero, relative to the size of its terms.
SEGMENT_HEIGHT_TOL = 1e-12


# ---------------------------------------------------------------------------
# Backend helpers (shared with models.multicontact)
# ---------------------------------------------------------------------------


def is_symbolic(*values: Any) -> bool:
    """True when any value is a CasADi ``SX`` or ``MX`` expression."""
    return any(isinstance(v, (ca.SX, ca.MX)) for v in values)


def as_numeric(value: Any) -> np.ndarray:
    """A float numpy array of ``value`` (a CasADi ``DM`` column becomes a 1-D array)."""
    if isinstance(value, ca.DM):
        return np.asarray(value.full(), dtype=float).reshape(-1)
    return np.asarray(value, dtype=float)


def component(v: Any, i: int) -> Any:
    """Component ``i`` of a planar vector: ``v[..., i]`` (numpy) or ``v[i]`` (CasADi)."""
    if is_symbolic(v):
        return v[i]
    return as_numeric(v)[..., i]


def vector2(x: Any, z: Any) -> Any:
    """Assemble a planar vector: CasADi 2x1 if either part is symbolic, else (..., 2)."""
    if is_symbolic(x, z):
        return ca.vertcat(x, z)
    xa, za = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(z, dtype=float))
    return np.stack([xa, za], axis=-1)


def sqrt(x: Any) -> Any:
    """Square root on either backend."""
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def cross_y(ax: Any, az: Any, bx: Any, bz: Any) -> Any:
    """Planar cross product ``(a x b)_y = a_z b_x - a_x b_z`` (docs/physics.md §2)."""
    return az * bx - ax * bz


def contact_position(contact: Any, default_name: str = "contact") -> tuple[Any, str]:
    """Position and name of a :class:`Contact`, or of a raw (2,) / 2x1 position."""
    if isinstance(contact, Contact):
        return contact.position, contact.name
    if is_symbolic(contact):
        return contact, default_name
    c = as_numeric(contact)
    if c.shape[-1:] != (2,):
        raise ProblemError(default_name, f"position must have shape (2,) or (N, 2), got {c.shape}")
    return c, default_name


def where(s: Any, index: int | None, p: np.ndarray | None = None) -> str:
    """Human-readable place of sample ``index`` for error messages (``s = ...``)."""
    if s is not None:
        s_arr = np.atleast_1d(np.asarray(s, dtype=float))
        value = s_arr[0] if s_arr.size == 1 else s_arr[index or 0]
        text = f"s = {value:.6g}"
    elif p is not None:
        pt = np.atleast_2d(p)
        pt = pt[0] if pt.shape[0] == 1 else pt[index or 0]
        text = f"p = ({pt[0]:.6g}, {pt[1]:.6g})"
    else:
        text = "the given configuration"
    if index is not None and (s is None or np.size(s) > 1):
        text += f" (sample {index})"
    return text


def first_index(mask: np.ndarray) -> int | None:
    """Index of the first True entry of a (possibly 0-d) mask, or None."""
    flat = np.atleast_1d(mask).reshape(-1)
    hits = np.flatnonzero(flat)
    return int(hits[0]) if hits.size else None


def check_finite(place: str, s: Any = None, **values: Any) -> None:
    """Raise :class:`McsynthError` naming the first non-finite input."""
    for name, value in values.items():
        arr = np.asarray(value, dtype=float)
        bad = ~np.isfinite(arr)
        if bad.any():
            if arr.ndim == 2:
                k = first_index(bad.any(axis=1))
            elif arr.ndim == 1 and s is not None and np.size(s) == arr.shape[0] > 1:
                k = first_index(bad)
            else:
                k = None
            raise McsynthError(f"{place}: non-finite {name} at {where(s, k)}")


def check_mass(mass: float) -> None:
    """Mass must be a finite positive number [kg]."""
    if not (math.isfinite(float(mass)) and float(mass) > 0):
        raise ProblemError("body.mass", f"must be > 0, got {mass}")


def _result(value: np.ndarray) -> np.ndarray | float:
    return float(value) if np.ndim(value) == 0 else value


# ---------------------------------------------------------------------------
# Path dynamics (docs/physics.md §4)
# ---------------------------------------------------------------------------


def attack_denominator(p: Any, dp: Any, contact: Any) -> Any:
    """Normalised denominator of the path acceleration: ``(r x p') / (|r| |p'|)``.

    It is the sine of the angle of attack (docs/physics.md §4, thesis T5.1), zero when
    the path tangent is parallel or antiparallel to the leg. Symbolic callers bound
    its magnitude away from zero to keep :func:`path_acceleration` regular.

    Parameters
    ----------
    p: [m], (2,) or (N, 2) or CasADi 2x1, CoM position.
    dp: [m/unit s], same shape, path tangent ``p'(s)``.
    contact: a :class:`Contact` or its position [m], (2,) or 2x1.

    Returns
    -------
    [-], scalar or (N,) (or CasADi scalar), in [-1, 1].

    Raises
    ------
    SingularConfigurationError: numeric input with the CoM on the contact or ``p' = 0``.
    """
    c, name = contact_position(contact)
    rx, rz = component(c, 0) - component(p, 0), component(c, 1) - component(p, 1)
    dpx, dpz = component(dp, 0), component(dp, 1)
    scale = sqrt((rx * rx + rz * rz) * (dpx * dpx + dpz * dpz))
    if not is_symbolic(p, dp, c):
        bad = scale <= 0
        if np.any(bad):
            k = first_index(bad)
            raise SingularConfigurationError(
                f"angle of attack undefined at {where(None, k, as_numeric(p))}: "
                f"CoM on contact {name} or zero path tangent"
            )
        return _result(cross_y(rx, rz, dpx, dpz) / scale)
    return cross_y(rx, rz, dpx, dpz) / scale


def angle_of_attack(p: Any, dp: Any, contact: Any) -> Any:
    """Angle of attack [rad]: angle of the path tangent minus angle of ``p - c``.

    Wrapped to (-pi, pi] (docs/physics.md §4, thesis T5.1); computed as
    ``atan2(q x_std p', q . p')`` with ``q = p - c`` so that the same line serves
    both backends, and ``sin`` of it equals :func:`attack_denominator`.

    Parameters
    ----------
    p: [m], (2,) or (N, 2) or CasADi 2x1, CoM position.
    dp: [m/unit s], same shape, path tangent.
    contact: a :class:`Contact` or its position [m].

    Returns
    -------
    [rad], scalar or (N,) (or CasADi scalar).
    """
    c, _ = contact_position(contact)
    qx, qz = component(p, 0) - component(c, 0), component(p, 1) - component(c, 1)
    tx, tz = component(dp, 0), component(dp, 1)
    sine_part = qx * tz - qz * tx
    cosine_part = qx * tx + qz * tz
    if is_symbolic(sine_part, cosine_part):
        return ca.atan2(sine_part, cosine_part)
    angle = np.arctan2(sine_part, cosine_part)
    # arctan2(-0.0, -1) is -pi; the interval is half-open at -pi
    angle = np.where(angle <= -np.pi, np.pi, angle)
    return _result(angle)


def acceleration_terms(p: Any, dp: Any, ddp: Any, contact: Any, mass: float, gravity: float,
                       moment: Any = 0.0) -> tuple[Any, Any, Any]:
    """The parts of the single-contact path acceleration, ``u = (n0 + n1 b) / d`` (docs/physics.md §4).

    ``n0 = m_y/M + r_x g``, ``n1 = r_x p''_z - r_z p''_x``, ``d = r_z p'_x - r_x p'_z = r x p'``,
    ``r = c - p``. Where ``d`` vanishes (angle of attack zero) a finite u needs
    ``n0 + n1 b = 0``: the one speed at which a phase curve can cross that point.
    No checks: :func:`path_acceleration` is the checked entry point.

    Parameters
    ----------
    p, dp, ddp: [m], (2,), (N, 2) or CasADi 2x1: p(s), p'(s), p''(s).
    contact: a :class:`Contact` or its position [m].
    mass: [kg]; gravity: [m/s^2]; moment: [N m], m_y about the CoM.

    Returns
    -------
    n0 [m^2/s^2], n1 [m^2/unit s^2], d [m^2/unit s]: scalars, (N,) or CasADi.
    """
    c, _ = contact_position(contact)
    rx, rz = component(c, 0) - component(p, 0), component(c, 1) - component(p, 1)
    dpx, dpz = component(dp, 0), component(dp, 1)
    ddpx, ddpz = component(ddp, 0), component(ddp, 1)
    n0 = moment / mass + rx * gravity
    n1 = rx * ddpz - rz * ddpx
    return n0, n1, cross_y(rx, rz, dpx, dpz)


def path_acceleration(
    p: Any,
    dp: Any,
    ddp: Any,
    sdot_sq: Any,
    contact: Any,
    mass: float,
    gravity: float,
    moment: Any = 0.0,
    s: Any = None,
) -> Any:
    """Path acceleration ``u = sddot`` of a point mass on one contact (docs/physics.md §4).

    From the moment balance ``(c - p) x M (p' u + p'' b + g_vec) = m_y``::

        u = [ m_y/M - r_z p''_x b + r_x (p''_z b + g) ] / ( r_z p'_x - r_x p'_z ),

    ``r = c - p``, ``b = sdot^2``. With ``s = x`` this is thesis Eqs. 2.10, 2.14 and
    2.16-2.20; the moment sign follows T2.10 (docs/physics.md §10.6).

    Parameters
    ----------
    p: [m], (2,) or (N, 2) or CasADi 2x1, CoM position ``p(s)``.
    dp: [m/unit s], same shape, ``p'(s)``.
    ddp: [m/unit s^2], same shape, ``p''(s)``.
    sdot_sq: [unit s^2/s^2], scalar or (N,), ``b = sdot^2`` (>= 0).
    contact: the :class:`Contact` (its name goes into messages) or its position [m].
    mass: [kg], M > 0.
    gravity: [m/s^2], g.
    moment: [N m], scalar or (N,), m_y, rate of change of angular momentum about the CoM.
    s: [unit s], scalar or (N,), optional, only used to name the place in errors.

    Returns
    -------
    u: [unit s/s^2], float or (N,) (CasADi scalar for symbolic input).

    Raises
    ------
    SingularConfigurationError: numeric input where ``|r x p'| <= ATTACK_TOL |r| |p'|``
        ("angle of attack zero at s = ..."), including the CoM on the contact.
    McsynthError: a non-finite numeric input.
    """
    c, name = contact_position(contact)
    symbolic = is_symbolic(p, dp, ddp, sdot_sq, c, moment)
    if not symbolic:
        p, dp, ddp = as_numeric(p), as_numeric(dp), as_numeric(ddp)
        sdot_sq, moment = as_numeric(sdot_sq), as_numeric(moment)
        check_mass(mass)
        check_finite("path_acceleration", s, p=p, dp=dp, ddp=ddp, sdot_sq=sdot_sq, moment=moment, contact=c)
    rx, rz = component(c, 0) - component(p, 0), component(c, 1) - component(p, 1)
    dpx, dpz = component(dp, 0), component(dp, 1)
    n0, n1, denominator = acceleration_terms(p, dp, ddp, c, mass, gravity, moment)
    numerator = n0 + n1 * sdot_sq
    if symbolic:
        return numerator / denominator
    shape = np.broadcast(numerator, denominator).shape
    leg_length = np.broadcast_to(np.hypot(rx, rz), shape)
    scale = leg_length * np.hypot(dpx, dpz)
    singular = np.broadcast_to(np.abs(denominator) <= ATTACK_TOL * scale, shape)
    if singular.any():
        k = first_index(singular)
        detail = "CoM on the contact" if leg_length.reshape(-1)[k] == 0 else "path tangent along the leg"
        raise SingularConfigurationError(
            f"angle of attack zero at {where(s, k if shape else None, p)} ({name}: {detail})"
        )
    return _result(numerator / denominator)


def com_acceleration(dp: Any, ddp: Any, u: Any, sdot_sq: Any) -> Any:
    """CoM acceleration ``a = p' u + p'' b`` (docs/physics.md §3).

    Parameters
    ----------
    dp: [m/unit s], (2,) or (N, 2) or CasADi 2x1.
    ddp: [m/unit s^2], same shape.
    u: [unit s/s^2], scalar or (N,), path acceleration.
    sdot_sq: [unit s^2/s^2], scalar or (N,), ``b = sdot^2``.

    Returns
    -------
    [m/s^2], (2,) or (N, 2) or CasADi 2x1.
    """
    ax = component(dp, 0) * u + component(ddp, 0) * sdot_sq
    az = component(dp, 1) * u + component(ddp, 1) * sdot_sq
    return vector2(ax, az)


def reaction_force(mass: float, gravity: float, acc: Any) -> Any:
    """Single-contact reaction force on the body ``f = M (a + (0, g))`` (docs/physics.md §4, T4.1).

    Parameters
    ----------
    mass: [kg].
    gravity: [m/s^2].
    acc: [m/s^2], (2,) or (N, 2) or CasADi 2x1, CoM acceleration.

    Returns
    -------
    [N], same shape as ``acc``.
    """
    return vector2(mass * component(acc, 0), mass * (component(acc, 1) + gravity))


def straight_segment_acceleration(
    x: Any,
    contact: Any,
    slope: float,
    intercept: float,
    mass: float,
    gravity: float,
    moment: Any = 0.0,
) -> Any:
    """Horizontal CoM acceleration on a straight segment ``z = a x + b`` (thesis T2.14).

    ``xddot = beta (x - c_x) - m_y / (M D)``, ``D = b + a c_x - c_z`` (the segment's
    height above the contact at ``x = c_x``), ``beta = g / D`` (docs/physics.md §4).

    Parameters
    ----------
    x: [m], scalar or (N,) (or CasADi), CoM abscissa.
    contact: a :class:`Contact` or its position [m], (2,).
    slope: [-], a.
    intercept: [m], b.
    mass: [kg].
    gravity: [m/s^2].
    moment: [N m], scalar or (N,), m_y.

    Returns
    -------
    [m/s^2], float or (N,) (CasADi for symbolic input).

    Raises
    ------
    SingularConfigurationError: numeric input with ``D = 0`` (the segment passes through
        the contact, angle of attack zero everywhere on it).
    """
    c, name = contact_position(contact)
    cx, cz = component(c, 0), component(c, 1)
    height = intercept + slope * cx - cz
    if not is_symbolic(height):
        size = abs(intercept) + abs(slope * cx) + abs(cz)
        if not math.isfinite(float(height)):
            raise McsynthError(f"straight_segment_acceleration: non-finite segment or contact {name}")
        if abs(float(height)) <= SEGMENT_HEIGHT_TOL * size:
            raise SingularConfigurationError(
                f"angle of attack zero on the segment z = {slope:.6g} x + {intercept:.6g}: "
                f"it passes through contact {name} (D = 0)"
            )
        check_mass(mass)
    beta = gravity / height
    result = beta * (x - cx) - moment / (mass * height)
    return result if is_symbolic(result) else _result(np.asarray(result, dtype=float))


# ---------------------------------------------------------------------------
# Feasibility (docs/physics.md §4 and §7)
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactViolation:
    """The first sample where a contact's force set is broken.

    Attributes
    ----------
    contact: the contact's name.
    sample: index of the first violating sample.
    row: name of the most violated row at that sample (``Contact.row_names``).
    margin: [N], that row's margin ``h - G f`` (< 0).
    """

    contact: str
    sample: int
    row: str
    margin: float

    def __str__(self) -> str:
        return f"{self.row} of {self.contact}, sample {self.sample}, short by {-self.margin:.6g} N"


def single_contact_violation(contact: Contact, forces: Any, tol: float = 0.0) -> ContactViolation | None:
    """First violation of a contact's force set over samples (docs/physics.md §4).

    Parameters
    ----------
    contact: the :class:`Contact` (friction cone or grasp box rows).
    forces: [N], (N, 2) or (2,), reaction forces on the body, one per sample.
    tol: [N], margins down to ``-tol`` count as satisfied (round-off of solvers).

    Returns
    -------
    None when every sample is feasible, else the first violating sample with its worst
    row and margin.
    """
    f = np.atleast_2d(as_numeric(forces))
    check_finite(f"single_contact_violation ({contact.name})", None, forces=f)
    margins = contact.margins(f)
    bad = (margins < -tol).any(axis=1)
    k = first_index(bad)
    if k is None:
        return None
    row = int(np.argmin(margins[k]))
    return ContactViolation(contact.name, k, contact.row_names[row], float(margins[k, row]))


@dataclass(frozen=True)
class AccelerationInterval:
    """A closed interval ``lo <= xddot <= hi`` [m/s^2], possibly unbounded or empty.

    An open side is ``-inf`` / ``+inf`` (a bound, not a NaN). The empty set is
    ``lo = +inf, hi = -inf`` with ``empty = True``.
    """

    lo: float
    hi: float
    empty: bool = False

    def contains(self, xddot: Any, tol: float = 0.0) -> Any:
        """True where ``lo - tol <= xddot <= hi + tol``; ``xddot`` [m/s^2], scalar or (N,)."""
        x = np.asarray(xddot, dtype=float)
        if self.empty:
            inside = np.zeros(x.shape, dtype=bool)
        else:
            inside = (x >= self.lo - tol) & (x <= self.hi + tol)
        return bool(inside) if inside.ndim == 0 else inside

    @property
    def bounded_below(self) -> bool:
        return not self.empty and math.isfinite(self.lo)

    @property
    def bounded_above(self) -> bool:
        return not self.empty and math.isfinite(self.hi)


EVERYTHING = AccelerationInterval(-math.inf, math.inf)
NOTHING = AccelerationInterval(math.inf, -math.inf, empty=True)


def board_acceleration_interval(
    normal: Any, slope: float, mass: float, gravity: float, f_min: float = 0.0
) -> AccelerationInterval:
    """Horizontal accelerations that keep a board's normal force >= f_min (docs/physics.md §7).

    On a straight segment of slope ``a`` with one contact, ``f = M (xddot, a xddot + g)``
    and ``f . n >= f_min`` give the undivided form of thesis T5.13::

        M xddot (n_x + a n_z) >= f_min - M g n_z.

    The divisor's sign picks the side (docs/physics.md §10.2): ``n_x + a n_z > 0`` gives a
    lower bound, ``< 0`` an upper bound. When ``n_x + a n_z`` is zero (relative to
    ``|(1, a)|``, tolerance :data:`BOARD_DIVISOR_TOL`) the condition does not depend on
    ``xddot``: the interval is everything if ``f_min <= M g n_z`` and empty otherwise.

    Parameters
    ----------
    normal: (2,), outward normal of the board (normalised here).
    slope: [-], a, slope of the CoM segment ``z = a x + b``.
    mass: [kg].
    gravity: [m/s^2].
    f_min: [N], least normal force.

    Returns
    -------
    :class:`AccelerationInterval` on ``xddot`` [m/s^2].
    """
    n = unit_normal(vector=normal)
    check_mass(mass)
    if not all(math.isfinite(float(v)) for v in (slope, gravity, f_min)):
        raise McsynthError(
            f"board_acceleration_interval: non-finite slope {slope}, gravity {gravity} or f_min {f_min}"
        )
    divisor = float(n[0] + slope * n[1])
    rhs = float(f_min - mass * gravity * n[1])
    if abs(divisor) <= BOARD_DIVISOR_TOL * math.hypot(1.0, slope):
        return EVERYTHING if rhs <= 0.0 else NOTHING
    bound = rhs / (mass * divisor)
    if divisor > 0:
        return AccelerationInterval(bound, math.inf)
    return AccelerationInterval(-math.inf, bound)
