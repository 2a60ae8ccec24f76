"""Crossing a sharp polyline corner (docs/physics.md §3 and §10.3).

At a vertex of a polyline the path's unit tangent jumps from ``t_in`` to ``t_out``; the
CoM velocity ``v = p' s_dot`` cannot follow without an impulse, and the path alone does
not say how the speed carries over. A corner rule does (``path.corner_rule``):

- ``keep_xdot``: the horizontal velocity is continuous, ``s_dot+ t_out,x = s_dot- t_in,x``;
- ``keep_zdot``: the vertical velocity is continuous, ``s_dot+ t_out,z = s_dot- t_in,z``;
- ``leg_impulse``: the impulse acts along the leg ``r = p - c`` of the one active contact
  ``c``, so the angular momentum about ``c`` is kept: ``s_dot+ (r x t_out) = s_dot- (r x t_in)``,
  with ``a x b = a_x b_z - a_z b_x``. It is physical only where the impulse
  ``M (s_dot+ t_out - s_dot- t_in)`` [N s] pushes and lies in the contact's cone.

Each rule is ``s_dot+ den = s_dot- num`` (:func:`corner_terms`, for numbers and CasADi
symbols alike), the speed ratio ``s_dot+ / s_dot- = num / den`` [-] (:func:`corner_ratio`).
A rule is refused where it divides by zero, stops or reverses the motion (docs/physics.md §10.3: "reject
the rule where it would"). The impulse and the speeds either side are what every solver
reports at the corner (:func:`corner_impulse`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from models.contacts import SURFACE, Contact
from models.errors import CornerRuleError
from models.paths import CORNER_RULES, Corner

#: Below this |den| (|r| times it for leg_impulse) a rule divides by zero; below |num| it stops the motion.
_SINGULAR = 1e-9


def _where(corner: Corner) -> str:
    return f"vertex {corner.index} (s = {corner.s:.6g} m)"


def corner_terms(rule: str, corner: Corner, contact_position: Any = None) -> tuple[Any, Any]:
    """``(num, den)`` of the rule ``s_dot+ den = s_dot- num`` at ``corner`` (module docstring).

    Parameters
    ----------
    rule: one of :data:`models.paths.CORNER_RULES`.
    corner: the polyline corner (its unit tangents ``t_in``, ``t_out``, its vertex [m]).
    contact_position: [m], (2,), the active contact for ``leg_impulse`` (numbers or CasADi
        symbols, where the optimizer places the contact); unused by the other rules.

    Returns
    -------
    num, den: [-] for keep_xdot / keep_zdot, [m] for leg_impulse; floats, or CasADi
        expressions where ``contact_position`` is symbolic.

    Raises
    ------
    CornerRuleError: an unknown rule, or leg_impulse without a contact.
    """
    t_in, t_out = corner.t_in, corner.t_out
    if rule == "keep_xdot":
        return float(t_in[0]), float(t_out[0])
    if rule == "keep_zdot":
        return float(t_in[1]), float(t_out[1])
    if rule == "leg_impulse":
        if contact_position is None:
            raise CornerRuleError(f"path.corner_rule leg_impulse at {_where(corner)} needs one active contact")
        rx = float(corner.vertex[0]) - contact_position[0]
        rz = float(corner.vertex[1]) - contact_position[1]
        num = rx * float(t_in[1]) - rz * float(t_in[0])
        den = rx * float(t_out[1]) - rz * float(t_out[0])
        return num, den
    raise CornerRuleError(
        f"the polyline corner at {_where(corner)} needs a corner rule (path.corner_rule: one of "
        f"{', '.join(CORNER_RULES)}), got {rule!r}"
    )


def corner_ratio(rule: str, corner: Corner, contacts: Sequence[Contact] = (), *, check_cone: bool = True) -> float:
    """``s_dot+ / s_dot-`` [-] across a polyline corner under ``rule`` (module docstring).

    Parameters
    ----------
    rule: one of :data:`models.paths.CORNER_RULES`.
    corner: the polyline corner.
    contacts: the contacts active where the corner is crossed (leg_impulse needs exactly one).
    check_cone: for leg_impulse, also refuse an impulse that pulls or leaves the contact's
        cone (:func:`check_leg_impulse`); False where an optimizer holds it in the cone itself.

    Raises
    ------
    CornerRuleError: the rule needs one contact and has another count, divides by zero
        (keep_xdot onto a vertical segment, keep_zdot onto a horizontal one, leg_impulse onto
        a segment along the leg), would stop or reverse the motion, or (``check_cone``) needs
        an impulse outside the cone.
    """
    if rule == "leg_impulse" and len(contacts) != 1:
        raise CornerRuleError(
            f"path.corner_rule leg_impulse at {_where(corner)} needs one active contact, got {len(contacts)}"
        )
    position = contacts[0].position if rule == "leg_impulse" else None
    num, den = corner_terms(rule, corner, position)
    scale = 1.0 if position is None else float(np.linalg.norm(np.asarray(corner.vertex) - position))
    if abs(den) <= _SINGULAR * scale:
        what = {"keep_xdot": "the outgoing segment is vertical", "keep_zdot": "the outgoing segment is horizontal",
                "leg_impulse": "the outgoing segment runs along the leg"}[rule]
        raise CornerRuleError(f"path.corner_rule {rule} at {_where(corner)} divides by zero: {what}")
    ratio = float(num / den)
    if not ratio > 0:
        raise CornerRuleError(
            f"path.corner_rule {rule} at {_where(corner)} would reverse the motion "
            f"(sdot after / before = {ratio:.3g}); use kind = \"rounded\" or another rule"
        )
    if abs(num) <= _SINGULAR * scale:
        raise CornerRuleError(
            f"path.corner_rule {rule} at {_where(corner)} would stop the motion (sdot after / before = {ratio:.3g}); "
            "use kind = \"rounded\" or another rule"
        )
    if rule == "leg_impulse" and check_cone:
        check_leg_impulse(corner, ratio, contacts[0])
    return ratio


def check_leg_impulse(corner: Corner, ratio: float, contact: Contact) -> None:
    """Refuse a leg_impulse crossing whose impulse pulls or leaves the contact's cone.

    The impulse per unit of ``M s_dot-`` is ``ratio t_out - t_in``. A cone is scale-free, so
    only its direction is tested, against the unilateral and friction rows of a surface
    (``f_min`` and ``f_max`` bound forces, not an impulse; a grasp's box bounds none).

    Raises
    ------
    CornerRuleError: naming the contact and the row the impulse breaks.
    """
    if contact.kind != SURFACE:
        return
    impulse = ratio * np.asarray(corner.t_out, float) - np.asarray(corner.t_in, float)
    G, _ = contact.rows()
    margins = -(G @ impulse)
    for k, name in enumerate(contact.row_names):
        if name.startswith(("unilateral", "friction")) and margins[k] < -1e-12:
            raise CornerRuleError(
                f"path.corner_rule leg_impulse at {_where(corner)} needs an impulse outside the cone of "
                f"{contact.name} ({name})"
            )


def corner_impulse(corner: Corner, rule: str, mass: float, velocity_before: Any, velocity_after: Any,
                   t: float | None = None) -> dict[str, Any]:
    """What a solver reports at a crossed corner (SOLUTION_SCHEMA.md, ``corner_impulses``).

    Parameters
    ----------
    corner, rule: the corner and the rule it was crossed by.
    mass: [kg].
    velocity_before, velocity_after: [m/s], (2,), the CoM velocity either side.
    t: [s], when it is crossed, where known.

    Returns
    -------
    ``{"s", "t" (where given), "vertex", "rule", "speed_before", "speed_after", "impulse"}``:
    speeds [m/s] and the impulse ``M (v+ - v-)`` [N s] the contacts must give.
    """
    v0 = np.asarray(velocity_before, float)
    v1 = np.asarray(velocity_after, float)
    out: dict[str, Any] = {"s": float(corner.s)}
    if t is not None:
        out["t"] = float(t)
    out.update({
        "vertex": int(corner.index),
        "rule": rule,
        "speed_before": float(np.hypot(*v0)),
        "speed_after": float(np.hypot(*v1)),
        "impulse": [float(v) for v in mass * (v1 - v0)],
    })
    return out


__all__ = ["check_leg_impulse", "corner_impulse", "corner_ratio", "corner_terms"]
