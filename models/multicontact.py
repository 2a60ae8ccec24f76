"""The Multi-Contact Matrix: reaction forces of a two-contact stance (docs/physics.md §6,
thesis chapter 4).

Two point contacts ``p1``, ``p2`` hold a body whose CoM is at ``p_c``. Force and
moment balance give five independent equations for the six force components;
the internal tension between the contacts (docs/physics.md §2)::

    f_t = e12 . (f1 - f2),    e12 = (p2 - p1) / |p2 - p1|,

closes the system. ``f_t > 0`` when the body is wedged (legs pushing the two
surfaces apart), ``f_t < 0`` when the hands pull the holds towards each other.

Two forms are provided:

- the 3-D form of the thesis (T4.2-T4.15), vectors in R^3 with ``y`` lateral; a
  planar point ``(x, z)`` embeds as ``(x, 0, z)`` (:func:`embed_planar`). Numpy only.
  Singular when the CoM is collinear with the contacts;
- the planar 4x4 reduction (rows: x force, z force, y moment, tension) that every
  solver uses, solved in closed form, on numpy (vectorised over samples) and on
  CasADi symbols. Regular whenever ``p1 != p2``, the CoM on their line included.

Derivation of the planar closed form: write ``f1 = F/2 + q``, ``f2 = F/2 - q`` with
``F = M (a + g_vec)``. The force rows hold for any ``q``; the tension row gives
``e12 . q = f_t / 2``; with ``d = p2 - p1 = L e12`` and ``n = (e_z, -e_x)`` (so that
``e12 x n = 1`` in the y-cross of docs/physics.md §2) the moment row gives
``r_mid x F - L (n . q) = m_y``, ``r_mid = (p1 + p2)/2 - p_c``. Hence::

    f1 = F/2 + (f_t/2) e12 + beta n,   f2 = F - f1,   beta = (r_mid x F - m_y) / L.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import McsynthError, SingularConfigurationError
from models.single_contact import (
    as_numeric,
    check_finite,
    check_mass,
    component,
    contact_position,
    cross_y,
    first_index,
    is_symbolic,
    sqrt,
    vector2,
)

logger = logging.getLogger(__name__)

#: Smallest distance [m] between two contacts: below a nanometre two contacts are
#: the same point for any body, while coordinates of a few metres still resolve it.
MIN_CONTACT_SEPARATION = 1e-9

#: Smallest ``|(r1 x r2)_y| / (|r1| |r2|)`` (sine of the angle at the CoM between the
#: contacts) accepted by the 3-D Multi-Contact Matrix; below it C_6x6 is numerically
#: singular (its lateral block has determinant ``(r1 x r2)_y``).
COLLINEAR_TOL = 1e-9

#: S_VL (T4.10), 6x7: keeps the x and z force rows, the three moment rows and the
#: tension row of C_7x6, dropping the lateral force row.
S_VL = np.delete(np.eye(7), 1, axis=0)

#: S_xz (T4.15), 2x3: the x and z components of a 3-vector.
S_XZ = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

DEFAULT_NAMES = ("contact 1", "contact 2")


# ---------------------------------------------------------------------------
# 3-D form (thesis T4.2-T4.15)
# ---------------------------------------------------------------------------


def embed_planar(point: Any) -> np.ndarray:
    """A planar point or vector ``(x, z)`` [any unit], (2,) or (N, 2), as ``(x, 0, z)``."""
    v = as_numeric(point)
    return np.stack([v[..., 0], np.zeros_like(v[..., 0]), v[..., 1]], axis=-1)


def _vec3(name: str, value: Any) -> np.ndarray:
    v = as_numeric(value).reshape(-1)
    if v.shape != (3,):
        raise McsynthError(f"{name} must be a 3-vector, got shape {np.shape(value)}")
    check_finite("multicontact", None, **{name: v})
    return v


def cross_matrix(v: Any) -> np.ndarray:
    """The cross-product matrix ``V`` of ``v`` (3,), such that ``V w = v x w`` (thesis P-hat).

    Returns
    -------
    (3, 3), skew-symmetric, in the unit of ``v``.
    """
    x, y, z = _vec3("v", v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _separation_check(p1: np.ndarray, p2: np.ndarray, names: tuple[str, str]) -> float:
    distance = float(np.linalg.norm(p2 - p1))
    if not distance > MIN_CONTACT_SEPARATION:
        raise SingularConfigurationError(
            f"contacts {names[0]} and {names[1]} coincide (|p2 - p1| = {distance:.3g} m): "
            "the tension direction is undefined"
        )
    return distance


def w_com(p1: Any, p2: Any, pc: Any) -> np.ndarray:
    """Wrench matrix ``W_com = [[I, I], [P1 - Pc, P2 - Pc]]`` (6x6) (docs/physics.md §6, T4.6).

    ``W_com @ [f1; f2]`` is the total force (3) and the moment about the CoM (3) of the
    two reaction forces.

    Parameters
    ----------
    p1, p2: [m], (3,), contact points.
    pc: [m], (3,), CoM.

    Returns
    -------
    (6, 6); the lower blocks in [m].
    """
    p1, p2, pc = _vec3("p1", p1), _vec3("p2", p2), _vec3("pc", pc)
    eye = np.eye(3)
    return np.block([[eye, eye], [cross_matrix(p1 - pc), cross_matrix(p2 - pc)]])


def virtual_linkage_rotation(p1: Any, p2: Any, names: tuple[str, str] = DEFAULT_NAMES) -> np.ndarray:
    """Rotation ``R`` from the world into the virtual-linkage frame (thesis T4.5).

    Rows are the frame's axes ``x_VL, y_VL, z_VL``; ``x_VL = (p1 - p2)/|p1 - p2| = -e12``
    so that ``S_t R Delta_t [f1; f2] = e12 . (f1 - f2)`` (docs/physics.md §6). ``y_VL`` is the
    world's lateral axis made orthogonal to ``x_VL`` (the world's z axis when the contacts
    lie along y), ``z_VL = x_VL x y_VL``.

    Parameters
    ----------
    p1, p2: [m], (3,), contact points.

    Returns
    -------
    (3, 3), orthonormal, determinant +1.
    """
    p1, p2 = _vec3("p1", p1), _vec3("p2", p2)
    distance = _separation_check(p1, p2, names)
    x_axis = (p1 - p2) / distance
    seed = np.array([0.0, 1.0, 0.0])
    if abs(x_axis @ seed) > 0.9:
        seed = np.array([0.0, 0.0, 1.0])
    y_axis = seed - (seed @ x_axis) * x_axis
    y_axis /= np.linalg.norm(y_axis)
    return np.array([x_axis, y_axis, np.cross(x_axis, y_axis)])


def w_int(p1: Any, p2: Any, names: tuple[str, str] = DEFAULT_NAMES) -> np.ndarray:
    """Tension row ``W_int = S_t R Delta_t`` (1x6) (docs/physics.md §6, T4.4, T4.5, T4.7).

    ``Delta_t = [-I, I]`` gives ``f2 - f1``; ``S_t`` keeps the virtual-linkage x axis,
    which points from contact 2 to contact 1, so ``W_int @ [f1; f2] = e12 . (f1 - f2)``.

    Parameters
    ----------
    p1, p2: [m], (3,), contact points.
    names: contact names for messages.

    Returns
    -------
    (1, 6), dimensionless.

    Raises
    ------
    SingularConfigurationError: coincident contacts.
    """
    selector = np.array([[1.0, 0.0, 0.0]])
    delta = np.hstack([-np.eye(3), np.eye(3)])
    return selector @ virtual_linkage_rotation(p1, p2, names) @ delta


def c7x6(p1: Any, p2: Any, pc: Any, names: tuple[str, str] = DEFAULT_NAMES) -> np.ndarray:
    """``C_7x6 = [W_com; W_int]`` (T4.9): ``[f_com + M g; m_com; f_t] = C_7x6 [f1; f2]``.

    Parameters
    ----------
    p1, p2: [m], (3,), contact points.
    pc: [m], (3,), CoM.
    names: contact names for messages.

    Returns
    -------
    (7, 6).
    """
    return np.vstack([w_com(p1, p2, pc), w_int(p1, p2, names)])


def collinearity_measure(p1: Any, p2: Any, pc: Any) -> float:
    """``|(r1 x r2)_y| / (|r1| |r2|)``, ``r_i = p_i - p_c`` [-] (docs/physics.md §6).

    The lateral-force block of C_6x6 has determinant ``(r1 x r2)_y``, so this is the
    dimensionless distance of the 3-D Multi-Contact Matrix from singularity. For points
    in the sagittal plane it equals ``|r1 x r2| / (|r1| |r2|)``, the sine of the angle at
    the CoM between the two contacts. Returns 0 when the CoM is on a contact.
    """
    p1, p2, pc = _vec3("p1", p1), _vec3("p2", p2), _vec3("pc", pc)
    r1, r2 = p1 - pc, p2 - pc
    n1, n2 = float(np.linalg.norm(r1)), float(np.linalg.norm(r2))
    # a CoM on (or within round-off of) a contact is collinear with both, whatever the angle says
    if min(n1, n2) <= 1e-9 * max(float(np.linalg.norm(p2 - p1)), n1, n2, 1e-300):
        return 0.0
    return abs(float(np.cross(r1, r2)[1])) / (n1 * n2)


def c6x6(p1: Any, p2: Any, pc: Any, names: tuple[str, str] = DEFAULT_NAMES, check: bool = True) -> np.ndarray:
    """The square Multi-Contact Matrix ``C_6x6 = S_VL C_7x6`` (docs/physics.md §6, T4.11).

    Parameters
    ----------
    p1, p2: [m], (3,), contact points.
    pc: [m], (3,), CoM.
    names: contact names for messages.
    check: raise when the matrix is singular (CoM collinear with the contacts).

    Returns
    -------
    (6, 6).

    Raises
    ------
    SingularConfigurationError: coincident contacts, or (``check``) the CoM collinear with
        them: :func:`collinearity_measure` below :data:`COLLINEAR_TOL`.
    """
    C = S_VL @ c7x6(p1, p2, pc, names)
    if check:
        measure = collinearity_measure(p1, p2, pc)
        if measure < COLLINEAR_TOL:
            raise SingularConfigurationError(
                f"CoM collinear with contacts {names[0]} and {names[1]} "
                f"(|r1 x r2|/(|r1||r2|) = {measure:.3g} < {COLLINEAR_TOL:g}): the 3-D Multi-Contact "
                "Matrix is singular; use the planar form"
            )
    return C


def split_inverse(C6: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``C_6x6^-1 = [C_f | C_m | C_t]`` (T4.13).

    Parameters
    ----------
    C6: (6, 6), from :func:`c6x6`.

    Returns
    -------
    C_f: (6, 2), on the x and z components of ``f_com + M g`` [N].
    C_m: (6, 3) [1/m], on the moment about the CoM [N m].
    C_t: (6, 1), on the tension [N].

    Raises
    ------
    SingularConfigurationError: the matrix cannot be inverted to finite numbers.
    """
    C = as_numeric(C6)
    if C.shape != (6, 6):
        raise McsynthError(f"split_inverse needs a 6x6 matrix, got shape {C.shape}")
    try:
        inverse = np.linalg.inv(C)
    except np.linalg.LinAlgError as exc:
        raise SingularConfigurationError(f"Multi-Contact Matrix is singular: {exc}") from exc
    if not np.all(np.isfinite(inverse)):
        raise SingularConfigurationError("Multi-Contact Matrix inverse is not finite")
    return inverse[:, 0:2], inverse[:, 2:5], inverse[:, 5:6]


def reaction_forces_3d(
    p1: Any,
    p2: Any,
    pc: Any,
    mass: float,
    gravity: float,
    acc3: Any,
    moment3: Any,
    tension: float,
    names: tuple[str, str] = DEFAULT_NAMES,
) -> tuple[np.ndarray, np.ndarray]:
    """Reaction forces from the 3-D Multi-Contact Matrix (docs/physics.md §6, T4.14).

    ``[f1; f2] = C_f S_xz (f_com + M g_vec) + C_m m_com + C_t f_t``, with
    ``f_com = M a`` and ``g_vec = (0, 0, +g)``. The lateral component of the force
    balance is not imposed (S_VL drops it, T4.10); for a planar stance the lateral
    forces come out zero.

    Parameters
    ----------
    p1, p2: [m], (3,), contact points.
    pc: [m], (3,), CoM.
    mass: [kg].
    gravity: [m/s^2].
    acc3: [m/s^2], (3,), CoM acceleration.
    moment3: [N m], (3,), rate of change of angular momentum about the CoM.
    tension: [N], f_t = e12 . (f1 - f2).
    names: contact names for messages.

    Returns
    -------
    f1, f2: [N], (3,) each, forces on the body at contacts 1 and 2.

    Raises
    ------
    SingularConfigurationError: coincident contacts or CoM collinear with them.
    """
    check_mass(mass)
    acc3, moment3 = _vec3("acc3", acc3), _vec3("moment3", moment3)
    check_finite("reaction_forces_3d", None, tension=tension, gravity=gravity)
    C_f, C_m, C_t = split_inverse(c6x6(p1, p2, pc, names))
    inertial = mass * acc3 + mass * np.array([0.0, 0.0, gravity])
    forces = C_f @ (S_XZ @ inertial) + C_m @ moment3 + C_t[:, 0] * float(tension)
    return forces[:3], forces[3:]


# ---------------------------------------------------------------------------
# Planar form (what every solver uses)
# ---------------------------------------------------------------------------


def _positions(c1: Any, c2: Any, names: tuple[str, str] | None) -> tuple[Any, Any, tuple[str, str]]:
    pos1, name1 = contact_position(c1, DEFAULT_NAMES[0])
    pos2, name2 = contact_position(c2, DEFAULT_NAMES[1])
    return pos1, pos2, names or (name1, name2)


def contact_separation(c1: Any, c2: Any) -> Any:
    """Distance ``|c2 - c1|`` [m] between the contacts, on either backend.

    It is the denominator of the planar closed form; a symbolic caller with free contact
    positions keeps it above a bound of its own.

    Parameters
    ----------
    c1, c2: :class:`Contact`, or positions [m], (2,), (N, 2) or CasADi 2x1.
    """
    pos1, pos2, _ = _positions(c1, c2, None)
    dx = component(pos2, 0) - component(pos1, 0)
    dz = component(pos2, 1) - component(pos1, 1)
    return sqrt(dx * dx + dz * dz)


def _unit_e12(pos1: Any, pos2: Any, names: tuple[str, str]) -> tuple[Any, Any, Any]:
    """``e12`` components and ``L = |c2 - c1|``, raising on coincident numeric contacts."""
    dx = component(pos2, 0) - component(pos1, 0)
    dz = component(pos2, 1) - component(pos1, 1)
    length = sqrt(dx * dx + dz * dz)
    if not is_symbolic(length):
        too_close = ~(np.asarray(length) > MIN_CONTACT_SEPARATION)
        if np.any(too_close):
            k = first_index(too_close)
            at = f" at sample {k}" if np.ndim(length) else ""
            raise SingularConfigurationError(
                f"contacts {names[0]} and {names[1]} coincide{at} "
                f"(|c2 - c1| <= {MIN_CONTACT_SEPARATION:g} m): the tension direction is undefined"
            )
    return dx / length, dz / length, length


def planar_matrix(c1: Any, c2: Any, com: Any, names: tuple[str, str] | None = None) -> np.ndarray:
    """Planar Multi-Contact Matrix (4x4) (docs/physics.md §6).

    ``planar_matrix @ [f1x, f1z, f2x, f2z] = [F_x, F_z, m_y, f_t]``: rows are the x and z
    force balance (``F = M (a + g_vec)``), the y moment about the CoM
    (``(c_i - p) x f_i``, docs/physics.md §2) and the tension ``e12 . (f1 - f2)``.

    Parameters
    ----------
    c1, c2: :class:`Contact` or positions [m], (2,) or (N, 2).
    com: [m], (2,) or (N, 2).
    names: contact names for messages (default: the contacts' names).

    Returns
    -------
    (4, 4) or (N, 4, 4).

    Raises
    ------
    SingularConfigurationError: coincident contacts.
    """
    pos1, pos2, names = _positions(c1, c2, names)
    com = as_numeric(com)
    check_finite("planar_matrix", None, c1=pos1, c2=pos2, com=com)
    ex, ez, _ = _unit_e12(pos1, pos2, names)
    r1x, r1z = component(pos1, 0) - com[..., 0], component(pos1, 1) - com[..., 1]
    r2x, r2z = component(pos2, 0) - com[..., 0], component(pos2, 1) - com[..., 1]
    one, zero = 1.0, 0.0
    entries = [
        [one, zero, one, zero],
        [zero, one, zero, one],
        [r1z, -r1x, r2z, -r2x],
        [ex, ez, -ex, -ez],
    ]
    shape = np.broadcast(r1x, r2x, ex).shape

    def full(e: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(e, dtype=float), shape)

    rows = [np.stack([full(e) for e in row], axis=-1) for row in entries]
    return np.stack(rows, axis=-2)


def planar_reaction_forces(
    c1: Any,
    c2: Any,
    com: Any,
    mass: float,
    gravity: float,
    acc: Any,
    moment: Any = 0.0,
    tension: Any = 0.0,
    names: tuple[str, str] | None = None,
) -> tuple[Any, Any]:
    """Reaction forces of a planar two-contact stance, in closed form (docs/physics.md §6).

    Solves the planar 4x4 system (:func:`planar_matrix`) without a linear solve::

        f1 = F/2 + (f_t/2) e12 + beta n,   f2 = F - f1,
        beta = (r_mid x F - m_y) / |c2 - c1|,   n = (e12_z, -e12_x),

    ``F = M (a + (0, g))``, ``r_mid = (c1 + c2)/2 - p``. Regular whenever ``c1 != c2``,
    also with the CoM on the line of the contacts (a body wedged between two walls).

    Parameters
    ----------
    c1, c2: :class:`Contact` or positions [m], (2,), (N, 2) or CasADi 2x1.
    com: [m], (2,), (N, 2) or CasADi 2x1, CoM position.
    mass: [kg].
    gravity: [m/s^2].
    acc: [m/s^2], (2,), (N, 2) or CasADi 2x1, CoM acceleration.
    moment: [N m], scalar or (N,) or CasADi, m_y about the CoM.
    tension: [N], scalar or (N,) or CasADi, f_t = e12 . (f1 - f2).
    names: contact names for messages (default: the contacts' names).

    Returns
    -------
    f1, f2: [N], forces on the body, shape of the broadcast inputs: (2,), (N, 2), or
    CasADi 2x1 when any input is symbolic.

    Raises
    ------
    SingularConfigurationError: numeric contacts that coincide (checked also when only the
        CoM, acceleration, moment or tension are symbolic).
    McsynthError: a non-finite numeric input.
    """
    pos1, pos2, names = _positions(c1, c2, names)
    if not is_symbolic(pos1, pos2, com, acc, moment, tension):
        com, acc = as_numeric(com), as_numeric(acc)
        moment, tension = as_numeric(moment), as_numeric(tension)
        check_mass(mass)
        check_finite(
            "planar_reaction_forces", None, c1=pos1, c2=pos2, com=com, acc=acc, moment=moment, tension=tension
        )
    ex, ez, length = _unit_e12(pos1, pos2, names)
    force_x = mass * component(acc, 0)
    force_z = mass * (component(acc, 1) + gravity)
    mid_x = 0.5 * (component(pos1, 0) + component(pos2, 0)) - component(com, 0)
    mid_z = 0.5 * (component(pos1, 1) + component(pos2, 1)) - component(com, 1)
    beta = (cross_y(mid_x, mid_z, force_x, force_z) - moment) / length
    f1x = 0.5 * force_x + 0.5 * tension * ex + beta * ez
    f1z = 0.5 * force_z + 0.5 * tension * ez - beta * ex
    return vector2(f1x, f1z), vector2(force_x - f1x, force_z - f1z)


def tension_of(f1: Any, f2: Any, c1: Any, c2: Any) -> Any:
    """Internal tension ``f_t = e12 . (f1 - f2)`` [N] (docs/physics.md §2).

    Parameters
    ----------
    f1, f2: [N], (2,), (N, 2) or CasADi 2x1, forces on the body at contacts 1 and 2.
    c1, c2: :class:`Contact` or positions [m].

    Returns
    -------
    [N], scalar, (N,) or CasADi scalar.

    Raises
    ------
    SingularConfigurationError: coincident numeric contacts.
    """
    pos1, pos2, names = _positions(c1, c2, None)
    ex, ez, _ = _unit_e12(pos1, pos2, names)
    result = ex * (component(f1, 0) - component(f2, 0)) + ez * (component(f1, 1) - component(f2, 1))
    if is_symbolic(result):
        return result
    return float(result) if np.ndim(result) == 0 else np.asarray(result)


@dataclass(frozen=True)
class PlanarForceMap:
    """The constant affine map from stance loads to reaction forces (docs/physics.md §6, §8).

    For a fixed configuration (contacts and CoM)::

        [f1x, f1z, f2x, f2z] = K @ [M a_x, M (a_z + g), m_y, f_t]
                             = A @ [a_x, a_z, m_y, f_t] + offset.

    Attributes
    ----------
    K: (4, 4), inverse of :func:`planar_matrix`; columns in [-], [-], [1/m], [-].
    A: (4, 4), ``K @ diag(M, M, 1, 1)``; first two columns in [kg].
    offset: [N], (4,), the forces of the static stance at zero tension and moment.
    """

    K: np.ndarray
    A: np.ndarray
    offset: np.ndarray

    def on_path(self, dp: Any, ddp: Any) -> tuple[np.ndarray, np.ndarray]:
        """The map in path terms: ``[f1; f2] = B @ [u, b, m_y, f_t] + offset``.

        With ``a = p' u + p'' b`` (docs/physics.md §3).

        Parameters
        ----------
        dp: [m/unit s], (2,), ``p'(s)`` at the configuration's CoM.
        ddp: [m/unit s^2], (2,), ``p''(s)``.

        Returns
        -------
        B: (4, 4); offset: [N], (4,).
        """
        jac = np.column_stack([as_numeric(dp).reshape(2), as_numeric(ddp).reshape(2)])
        return np.hstack([self.A[:, :2] @ jac, self.A[:, 2:]]), self.offset


def planar_affine_map(
    c1: Any, c2: Any, com: Any, mass: float, gravity: float, names: tuple[str, str] | None = None
) -> PlanarForceMap:
    """The constant matrices of the planar closed form for one configuration (docs/physics.md §6).

    Used by the fixed-geometry LP/QP (docs/physics.md §8), where forces are affine in
    (u, b, f_t, m_y).

    Parameters
    ----------
    c1, c2: :class:`Contact` or positions [m], (2,).
    com: [m], (2,).
    mass: [kg].
    gravity: [m/s^2].
    names: contact names for messages.

    Returns
    -------
    :class:`PlanarForceMap`.

    Raises
    ------
    SingularConfigurationError: coincident contacts.
    """
    pos1, pos2, names = _positions(c1, c2, names)
    pos1, pos2, com = as_numeric(pos1).reshape(2), as_numeric(pos2).reshape(2), as_numeric(com).reshape(2)
    check_mass(mass)
    check_finite("planar_affine_map", None, c1=pos1, c2=pos2, com=com, gravity=gravity)
    ex, ez, length = _unit_e12(pos1, pos2, names)
    mid_x, mid_z = 0.5 * (pos1 + pos2) - com
    # beta = [mid_z, -mid_x, -1, 0] . loads / L ; f1 = loads_F/2 + (f_t/2) e + beta n
    beta_row = np.array([mid_z, -mid_x, -1.0, 0.0]) / length
    f1x = np.array([0.5, 0.0, 0.0, 0.5 * ex]) + ez * beta_row
    f1z = np.array([0.0, 0.5, 0.0, 0.5 * ez]) - ex * beta_row
    K = np.vstack([f1x, f1z, np.array([1.0, 0.0, 0.0, 0.0]) - f1x, np.array([0.0, 1.0, 0.0, 0.0]) - f1z])
    A = K @ np.diag([mass, mass, 1.0, 1.0])
    offset = K @ np.array([0.0, mass * gravity, 0.0, 0.0])
    return PlanarForceMap(K=K, A=A, offset=offset)
