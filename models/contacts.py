"""Contacts and their force sets (docs/physics.md §7).

A contact is a point where the environment pushes (a foot or a back on a
surface: friction cone) or where a hand holds (a grasp: a force box in the
contact's own frame, able to pull). Every force set is written as linear rows
``G f <= h`` on the planar reaction force ``f = (f_x, f_z)`` acting on the
body, so that the same rows serve the checkers, the LP/QP and the NLP. The
signed margin of a row is ``h - G f``: non-negative where the row holds.

Frame: the outward unit normal ``n`` and the tangent ``t = n`` rotated by +90
degrees (from +x towards +z), ``t = (-n_z, n_x)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.errors import ProblemError

SURFACE = "surface"
GRASP = "grasp"
CONTACT_KINDS = (SURFACE, GRASP)


def unit_normal(angle_deg: float | None = None, vector: Any = None) -> np.ndarray:
    """Outward unit normal from an angle [deg] (from +x towards +z) or a vector.

    Raises :class:`ProblemError` for a zero or non-finite vector.
    """
    if (angle_deg is None) == (vector is None):
        raise ProblemError("normal", "give exactly one of normal_angle_deg and normal")
    if angle_deg is not None:
        a = math.radians(float(angle_deg))
        return np.array([math.cos(a), math.sin(a)])
    v = np.asarray(vector, dtype=float).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ProblemError("normal", f"must be two finite numbers [nx, nz], got {list(v)}")
    norm = float(np.hypot(v[0], v[1]))
    if norm < 1e-12:
        raise ProblemError("normal", "must not be the zero vector")
    return v / norm


@dataclass(frozen=True)
class Contact:
    """A point contact with its force set.

    Parameters
    ----------
    name: the contact's key in the problem file.
    position: [m], (2,), contact point (x, z).
    normal: (2,), outward unit normal of the surface (or the grasp's frame).
    mu: friction coefficient (surfaces; optional for grasps).
    kind: ``"surface"`` (pushes only, friction cone) or ``"grasp"`` (force box).
    f_min: [N], least normal force of a surface (>= 0).
    f_max: [N] or None, largest normal force of a surface.
    max_reach: [m] or None, largest CoM-to-contact distance (leg or arm length).
    normal_force: [N], (lo, hi), grasp only: bounds on ``f . n``; lo may be < 0.
    tangential_force: [N], (lo, hi), grasp only: bounds on ``f . t``.
    """

    name: str
    position: np.ndarray
    normal: np.ndarray
    mu: float | None = None
    kind: str = SURFACE
    f_min: float = 0.0
    f_max: float | None = None
    max_reach: float | None = None
    normal_force: tuple[float, float] | None = None
    tangential_force: tuple[float, float] | None = None
    _rows: tuple = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self) -> None:
        position = np.asarray(self.position, dtype=float).reshape(2)
        normal = np.asarray(self.normal, dtype=float).reshape(2)
        norm = float(np.hypot(*normal))
        if norm < 1e-12:
            raise ProblemError(f"contacts.{self.name}.normal", "must not be the zero vector")
        normal = normal / norm
        position.setflags(write=False)
        normal.setflags(write=False)
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "normal", normal)
        if self.kind not in CONTACT_KINDS:
            raise ProblemError(f"contacts.{self.name}.kind", f"must be one of {CONTACT_KINDS}, got {self.kind!r}")
        if self.kind == SURFACE and (self.mu is None or not self.mu > 0):
            raise ProblemError(f"contacts.{self.name}.mu", f"must be > 0, got {self.mu}")
        if self.kind == GRASP and (self.normal_force is None or self.tangential_force is None):
            raise ProblemError(
                f"contacts.{self.name}", "a grasp needs normal_force = [lo, hi] and tangential_force = [lo, hi]"
            )
        object.__setattr__(self, "_rows", self._build_rows())

    @property
    def tangent(self) -> np.ndarray:
        """(2,), the normal rotated by +90 degrees: ``(-n_z, n_x)``."""
        return np.array([-self.normal[1], self.normal[0]])

    @property
    def can_pull(self) -> bool:
        """True where the contact can hold a negative normal force (a grasp)."""
        return self.kind == GRASP and self.normal_force is not None and self.normal_force[0] < 0

    def _build_rows(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        n, t = self.normal, self.tangent
        names: list[str] = []
        G: list[np.ndarray] = []
        h: list[float] = []

        def row(name: str, g: np.ndarray, bound: float) -> None:
            names.append(name)
            G.append(g)
            h.append(bound)

        if self.kind == SURFACE:
            mu = float(self.mu)
            row("unilateral", -n, -self.f_min)  # f.n >= f_min
            row("friction+", t - mu * n, 0.0)  # f.t <= mu f.n
            row("friction-", -t - mu * n, 0.0)  # -f.t <= mu f.n
            if self.f_max is not None:
                row("f_max", n, float(self.f_max))
        else:
            (n_lo, n_hi), (t_lo, t_hi) = self.normal_force, self.tangential_force
            row("normal_lo", -n, -float(n_lo))
            row("normal_hi", n, float(n_hi))
            row("tangential_lo", -t, -float(t_lo))
            row("tangential_hi", t, float(t_hi))
        return tuple(names), np.array(G), np.array(h)

    @property
    def row_names(self) -> tuple[str, ...]:
        """Names of the rows of :meth:`rows`, e.g. ``("unilateral", "friction+", ...)``."""
        return self._rows[0]

    @property
    def essential_rows(self) -> tuple[int, ...]:
        """Indices of the rows that the others do not imply.

        On a surface with ``f_min = 0`` the two friction rows add up to ``-2 mu f.n <= 0``:
        together they hold the force on the normal's side, and the unilateral row is
        redundant. An optimizer given only these rows sees the same force set with fewer,
        less degenerate constraints (at ``f.n = 0`` two rows are active instead of three).
        """
        names = self.row_names
        if self.kind == SURFACE and self.f_min == 0.0:
            return tuple(k for k, name in enumerate(names) if name != "unilateral")
        return tuple(range(len(names)))

    def implied_by(self, row: str) -> tuple[tuple[str, float], ...]:
        """For a row that :attr:`essential_rows` leaves out, the rows that imply it and how
        much to tighten each per newton the left-out row should gain.

        Tightening both friction rows by ``mu * d`` (margins of at least ``mu d``) holds
        ``f.n >= d``: the unilateral row gains ``d``. Empty for an essential row.
        """
        names = self.row_names
        if row not in names or names.index(row) in self.essential_rows:
            return ()
        mu = float(self.mu)
        return (("friction+", mu), ("friction-", mu))

    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The force set as ``G f <= h``: ``G`` (R, 2) [-], ``h`` (R,) [N]."""
        return self._rows[1], self._rows[2]

    def margins(self, force: Any) -> np.ndarray:
        """Signed margins [N] of every row, ``h - G f``; ``force`` (2,) or (N, 2).

        Returns (R,) or (N, R); negative entries are violations.
        """
        G, h = self.rows()
        f = np.asarray(force, dtype=float)
        return h - f @ G.T

    def worst_margin(self, force: Any) -> tuple[float, str]:
        """The smallest margin [N] over the rows for one force (2,), with the row's name."""
        m = self.margins(force)
        k = int(np.argmin(m))
        return float(m[k]), self.row_names[k]

    def reach_margin(self, com: Any) -> np.ndarray:
        """``max_reach - |p - c|`` [m] for CoM positions (2,) or (N, 2); +inf when unset."""
        p = np.asarray(com, dtype=float)
        if self.max_reach is None:
            return np.full(p.shape[:-1], np.inf)
        return self.max_reach - np.linalg.norm(p - self.position, axis=-1)

    def with_position(self, position: Any) -> Contact:
        """A copy of this contact moved to ``position`` [m] (2,)."""
        return Contact(
            self.name, np.asarray(position, float), self.normal, self.mu, self.kind,
            self.f_min, self.f_max, self.max_reach, self.normal_force, self.tangential_force,
        )

    def to_dict(self) -> dict[str, Any]:
        """The contact as embedded in solution.json (SOLUTION_SCHEMA.md)."""
        d: dict[str, Any] = {
            "position": [float(v) for v in self.position],
            "normal": [float(v) for v in self.normal],
            "mu": None if self.mu is None else float(self.mu),
            "kind": self.kind,
            "f_min": float(self.f_min),
            "f_max": None if self.f_max is None else float(self.f_max),
            "max_reach": None if self.max_reach is None else float(self.max_reach),
        }
        if self.kind == GRASP:
            d["normal_force"] = [float(v) for v in self.normal_force]
            d["tangential_force"] = [float(v) for v in self.tangential_force]
        return d

    @classmethod
    def from_dict(cls, name: str, d: dict[str, Any]) -> Contact:
        """Inverse of :meth:`to_dict`."""
        nf = d.get("normal_force")
        tf = d.get("tangential_force")
        return cls(
            name=name,
            position=np.asarray(d["position"], float),
            normal=np.asarray(d["normal"], float),
            mu=d.get("mu"),
            kind=d.get("kind", SURFACE),
            f_min=float(d.get("f_min") or 0.0),
            f_max=d.get("f_max"),
            max_reach=d.get("max_reach"),
            normal_force=None if nf is None else (float(nf[0]), float(nf[1])),
            tangential_force=None if tf is None else (float(tf[0]), float(tf[1])),
        )
