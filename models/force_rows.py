"""Force-set rows of a phase along a fixed path, affine in the motion (docs/physics.md §6, §8).

For a fixed configuration the reaction forces are affine in the path
acceleration u, in b = s_dot^2, in the tension f_t and in the moment m_y
(docs/physics.md §6), so every row of every active contact's force set
(:meth:`models.contacts.Contact.rows`) has a signed margin

    margin = c0 + cu u + cb b + ct f_t + cm m_y      (>= 0 where the row holds)

at each grid point. With one contact u is not free: the moment balance fixes it,
u = ua + ub b + um m_y (docs/physics.md §4), and the rows are written with u
substituted (cu = 0). This table is what the fixed-geometry LP, the feasible band,
the closed-form tension interval (:mod:`optimizer.fixed_geometry.tension`) and the recursion's
two-contact rule all read.
The coefficients are extracted from the one implementation of the physics
(:func:`models.single_contact.path_acceleration`,
:func:`models.multicontact.planar_reaction_forces`) by evaluating it at unit
inputs, which is exact for affine maps up to rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from models.contacts import Contact
from models.multicontact import planar_reaction_forces
from models.single_contact import path_acceleration

TERMS = ("c0", "cu", "cb", "ct", "cm")


@dataclass(frozen=True)
class ForceRows:
    """Rows of one phase's force sets on N grid points.

    Attributes
    ----------
    contacts: the phase's contacts, in phase order.
    names: (R,), "contact:row", e.g. "board:friction+".
    row_contact: (R,), index into ``contacts`` of each row.
    c0, cu, cb, ct, cm: (N, R); margin [N] = c0 + cu u + cb b + ct f_t + cm m_y.
    force: per contact name, per term in TERMS, (N, 2): the force on the body is
        force["c0"] + force["cu"] u + force["cb"] b + force["ct"] f_t + force["cm"] m_y.
    u_single: for one contact, (ua, ub, um) each (N,): u = ua + ub b + um m_y; None for two.
    reach_margin: (N, C) [m], max_reach - |p - c| per contact (+inf where unset).
    """

    contacts: tuple[Contact, ...]
    names: tuple[str, ...]
    row_contact: np.ndarray
    c0: np.ndarray
    cu: np.ndarray
    cb: np.ndarray
    ct: np.ndarray
    cm: np.ndarray
    force: dict[str, dict[str, np.ndarray]]
    u_single: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    reach_margin: np.ndarray

    @property
    def two_contacts(self) -> bool:
        return len(self.contacts) == 2

    def margins(self, u, b, tension=0.0, moment=0.0) -> np.ndarray:
        """(N, R) margins [N] for per-point u, b, tension, moment (scalars or (N,))."""
        col = lambda v: np.asarray(v, float).reshape(-1, 1) if np.ndim(v) else float(v)  # noqa: E731
        return self.c0 + self.cu * col(u) + self.cb * col(b) + self.ct * col(tension) + self.cm * col(moment)

    def forces(self, u, b, tension=0.0, moment=0.0) -> dict[str, np.ndarray]:
        """Reaction force (N, 2) [N] per contact."""
        col = lambda v: np.asarray(v, float).reshape(-1, 1) if np.ndim(v) else float(v)  # noqa: E731
        return {
            name: f["c0"] + f["cu"] * col(u) + f["cb"] * col(b) + f["ct"] * col(tension) + f["cm"] * col(moment)
            for name, f in self.force.items()
        }

    def single_u(self, b, moment=0.0) -> np.ndarray:
        """u (N,) of a one-contact phase for b (and moment)."""
        ua, ub, um = self.u_single
        return ua + ub * np.asarray(b, float) + um * np.asarray(moment, float)


def phase_rows(
    p: np.ndarray,
    dp: np.ndarray,
    ddp: np.ndarray,
    contacts: Sequence[Contact],
    mass: float,
    gravity: float,
    s: np.ndarray | None = None,
) -> ForceRows:
    """Rows of a phase with one or two contacts at N path points.

    Parameters
    ----------
    p, dp, ddp: [m], (N, 2), the path p(s), p'(s), p''(s) at the grid points.
    contacts: one or two :class:`Contact`.
    mass: [kg]; gravity: [m/s^2].
    s: (N,), the grid, only for messages.

    Raises
    ------
    SingularConfigurationError: angle of attack zero (one contact) or coincident contacts.
    """
    p, dp, ddp = (np.atleast_2d(np.asarray(v, float)) for v in (p, dp, ddp))
    n = p.shape[0]
    zeros = np.zeros(n)
    g_vec = np.array([0.0, gravity])
    force: dict[str, dict[str, np.ndarray]] = {}
    u_single = None
    if len(contacts) == 1:
        (c,) = contacts
        ua = np.broadcast_to(path_acceleration(p, dp, ddp, zeros, c, mass, gravity, 0.0, s=s), (n,))
        ub = np.broadcast_to(path_acceleration(p, dp, ddp, zeros + 1.0, c, mass, gravity, 0.0, s=s), (n,)) - ua
        um = np.broadcast_to(path_acceleration(p, dp, ddp, zeros, c, mass, gravity, 1.0, s=s), (n,)) - ua
        # f = M (p' u + p'' b + g) with u = ua + ub b + um m
        force[c.name] = {
            "c0": mass * (dp * ua[:, None] + g_vec),
            "cu": np.zeros((n, 2)),
            "cb": mass * (dp * ub[:, None] + ddp),
            "ct": np.zeros((n, 2)),
            "cm": mass * dp * um[:, None],
        }
        u_single = (np.array(ua), np.array(ub), np.array(um))
    elif len(contacts) == 2:
        c1, c2 = contacts

        def f(u: float, b: float, m: float, t: float):
            acc = dp * u + ddp * b
            f1, f2 = planar_reaction_forces(c1, c2, p, mass, gravity, acc, zeros + m, zeros + t)
            return np.broadcast_to(f1, (n, 2)), np.broadcast_to(f2, (n, 2))

        base = f(0, 0, 0, 0)
        unit = {"cu": f(1, 0, 0, 0), "cb": f(0, 1, 0, 0), "cm": f(0, 0, 1, 0), "ct": f(0, 0, 0, 1)}
        for j, c in enumerate((c1, c2)):
            force[c.name] = {"c0": np.array(base[j])}
            for term, val in unit.items():
                force[c.name][term] = val[j] - base[j]
    else:
        raise ValueError(f"a phase has one or two contacts, got {len(contacts)}")

    names: list[str] = []
    row_contact: list[int] = []
    coeffs = {t: [] for t in TERMS}
    for j, c in enumerate(contacts):
        G, h = c.rows()
        for r, row_name in enumerate(c.row_names):
            names.append(f"{c.name}:{row_name}")
            row_contact.append(j)
            for term in TERMS:
                fr = force[c.name][term] @ G[r]
                coeffs[term].append((h[r] - fr) if term == "c0" else -fr)
    reach = np.column_stack([c.reach_margin(p) for c in contacts])
    return ForceRows(
        contacts=tuple(contacts), names=tuple(names), row_contact=np.array(row_contact),
        **{t: np.column_stack(coeffs[t]) for t in TERMS},
        force=force, u_single=u_single, reach_margin=reach,
    )
