"""The samples of a motion: the time-ordered nodes where a solver enforced its constraints.

:class:`Samples` holds, for N samples, t [s], the path parameter s [m], the CoM position
(x, z) [m], velocity [m/s] and acceleration [m/s^2], the phase index, the moment m_y
[N m], the tension f_t [N] (NaN where fewer than two contacts are active) and each
contact's reaction force [N]. :meth:`Samples.from_path_motion` builds them from s(t) and
its derivatives along a path (docs/physics.md §3). The same type is a solution's ``samples``
and its optional ``dense`` block (SOLUTION_SCHEMA.md).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np

from models.paths import Path as ComPath
from optimizer.solution.jsonform import as_mapping, float_array, force_array, format_error, jsonable, require

_FLOAT_FIELDS = ("t", "s", "x", "z", "xd", "zd", "xdd", "zdd")
_SAMPLE_KEYS = (*_FLOAT_FIELDS, "phase", "moment", "tension", "forces")


@dataclass(eq=False)
class Samples:
    """Time-ordered samples of a motion, each array of length N.

    Parameters
    ----------
    t: [s], (N,), time; two samples may share a t at a corner impulse.
    s: [m], (N,), path parameter.
    x, z: [m], (N,), CoM position.
    xd, zd: [m/s], (N,), CoM velocity.
    xdd, zdd: [m/s^2], (N,), CoM acceleration.
    phase: (N,) int, index into the solution's phases.
    moment: [N m], (N,), m_y about the CoM (zeros for a point mass).
    tension: [N], (N,), f_t = e12 . (f1 - f2) where two contacts are active,
        NaN where fewer are (null in JSON).
    forces: contact name -> [N], (N, 2), reaction force on the body; zeros
        where the contact is not active.
    extra: further per-sample fields, kept as given on a round trip.
    where: label used in error messages ("samples" or "dense").

    Every array but ``tension`` must be finite; ``tension`` may hold NaN but
    never infinity. Violations raise :class:`SolutionFormatError` naming the
    field and the index.
    """

    t: np.ndarray
    s: np.ndarray
    x: np.ndarray
    z: np.ndarray
    xd: np.ndarray
    zd: np.ndarray
    xdd: np.ndarray
    zdd: np.ndarray
    phase: np.ndarray
    moment: np.ndarray
    tension: np.ndarray
    forces: dict[str, np.ndarray]
    extra: dict[str, Any] = field(default_factory=dict)
    where: InitVar[str] = "samples"

    def __post_init__(self, where: str) -> None:
        n = np.asarray(self.t).reshape(-1).shape[0]
        for name in (*_FLOAT_FIELDS, "moment", "tension"):
            arr = np.array(getattr(self, name), dtype=float).reshape(-1)
            if arr.shape[0] != n:
                raise format_error(f"{where}.{name}", f"has {arr.shape[0]} values, expected {n} (as t)")
            bad = ~np.isfinite(arr) if name != "tension" else np.isinf(arr)
            if bad.any():
                k = int(np.argmax(bad))
                raise format_error(f"{where}.{name}[{k}]", f"must be finite, got {arr[k]}")
            setattr(self, name, arr)
        phase = np.asarray(self.phase).reshape(-1)
        if phase.shape[0] != n:
            raise format_error(f"{where}.phase", f"has {phase.shape[0]} values, expected {n} (as t)")
        phase_f = np.asarray(phase, dtype=float)
        not_int = ~np.isfinite(phase_f) | (phase_f != np.round(phase_f))
        if not_int.any():
            k = int(np.argmax(not_int))
            raise format_error(f"{where}.phase[{k}]", f"must be an integer, got {phase[k]}")
        self.phase = phase_f.astype(int)
        if not isinstance(self.forces, Mapping):
            raise format_error(f"{where}.forces", "must map contact names to (N, 2) force arrays")
        forces: dict[str, np.ndarray] = {}
        for name, value in self.forces.items():
            f = np.array(value, dtype=float)
            if f.size == 0 and n == 0:
                f = f.reshape(0, 2)
            if f.shape != (n, 2):
                raise format_error(f"{where}.forces.{name}", f"must have shape ({n}, 2), got {f.shape}")
            bad = ~np.isfinite(f).all(axis=1)
            if bad.any():
                k = int(np.argmax(bad))
                raise format_error(f"{where}.forces.{name}[{k}]", f"must be finite, got {list(f[k])}")
            forces[name] = f
        self.forces = forces
        self.extra = dict(self.extra)
        clash = sorted(set(self.extra) & set(_SAMPLE_KEYS))
        if clash:
            raise format_error(f"{where}.extra", f"must not redefine the schema's fields {clash}")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Samples):
            return NotImplemented
        if set(self.forces) != set(other.forces):
            return False
        arrays_equal = all(
            np.array_equal(getattr(self, k), getattr(other, k), equal_nan=True)
            for k in (*_FLOAT_FIELDS, "phase", "moment", "tension")
        ) and all(np.array_equal(self.forces[k], other.forces[k]) for k in self.forces)
        return arrays_equal and jsonable(self.extra, "", False) == jsonable(other.extra, "", False)

    __hash__ = None  # type: ignore[assignment]

    @property
    def position(self) -> np.ndarray:
        """[m], (N, 2), CoM positions (x, z)."""
        return np.column_stack([self.x, self.z])

    @property
    def velocity(self) -> np.ndarray:
        """[m/s], (N, 2), CoM velocities."""
        return np.column_stack([self.xd, self.zd])

    @property
    def acceleration(self) -> np.ndarray:
        """[m/s^2], (N, 2), CoM accelerations."""
        return np.column_stack([self.xdd, self.zdd])

    @classmethod
    def from_path_motion(
        cls,
        path: ComPath,
        t: Any,
        s: Any,
        sdot: Any,
        sddot: Any,
        phase: Any,
        forces: Mapping[str, Any],
        tension: Any = None,
        moment: Any = None,
    ) -> Samples:
        """Samples of a motion along a path, from s(t) and its derivatives (docs/physics.md §3).

        ``p = p(s)``, ``v = p'(s) sdot``, ``a = p'(s) sddot + p''(s) sdot^2``.

        Parameters
        ----------
        path: the CoM path.
        t: [s], (N,).
        s: [m], (N,), path parameter.
        sdot: [m/s] (per unit of s), (N,), ds/dt (not the CoM speed |v|).
        sddot: [m/s^2] (per unit of s), (N,), d2s/dt2.
        phase: (N,) int, phase index per sample.
        forces: contact name -> [N], (N, 2).
        tension: [N], (N,), or None for all NaN (no two-contact phase).
        moment: [N m], (N,), or None for a point mass (zeros).
        """
        s_arr = np.asarray(s, dtype=float).reshape(-1)
        n = s_arr.shape[0]
        sdot_arr = np.asarray(sdot, dtype=float).reshape(-1)
        sddot_arr = np.asarray(sddot, dtype=float).reshape(-1)
        for name, arr in (("sdot", sdot_arr), ("sddot", sddot_arr)):
            if arr.shape[0] != n:
                raise format_error(f"samples.{name}", f"has {arr.shape[0]} values, expected {n} (as s)")
        p, dp, ddp = (np.asarray(v, dtype=float).reshape(n, 2) for v in path.evaluate(s_arr))
        velocity = dp * sdot_arr[:, None]
        acceleration = dp * sddot_arr[:, None] + ddp * (sdot_arr**2)[:, None]
        return cls(
            t=np.asarray(t, dtype=float),
            s=s_arr,
            x=p[:, 0],
            z=p[:, 1],
            xd=velocity[:, 0],
            zd=velocity[:, 1],
            xdd=acceleration[:, 0],
            zdd=acceleration[:, 1],
            phase=np.asarray(phase),
            moment=np.zeros(n) if moment is None else np.asarray(moment, dtype=float),
            tension=np.full(n, np.nan) if tension is None else np.asarray(tension, dtype=float),
            forces=dict(forces),
        )

    def to_dict(self) -> dict[str, Any]:
        """The samples block of solution.json; NaN tension becomes None."""
        d: dict[str, Any] = {k: getattr(self, k) for k in _FLOAT_FIELDS}
        d["phase"] = [int(v) for v in self.phase]
        d["moment"] = self.moment
        d["tension"] = self.tension
        d["forces"] = dict(self.forces)
        d.update(self.extra)
        return jsonable(d, "samples")

    @classmethod
    def from_dict(cls, d: Any, field_name: str = "samples") -> Samples:
        """Inverse of :meth:`to_dict`; errors name ``field_name.<key>[index]``."""
        d = as_mapping(d, field_name)
        arrays = {k: float_array(require(d, k, field_name), f"{field_name}.{k}") for k in _FLOAT_FIELDS}
        for k in ("moment", "tension"):
            arrays[k] = float_array(require(d, k, field_name), f"{field_name}.{k}")
        phase = float_array(require(d, "phase", field_name), f"{field_name}.phase")
        raw_forces = as_mapping(require(d, "forces", field_name), f"{field_name}.forces")
        forces = {
            name: force_array(value, f"{field_name}.forces.{name}") for name, value in raw_forces.items()
        }
        extra = {k: copy.deepcopy(v) for k, v in d.items() if k not in _SAMPLE_KEYS}
        return cls(**arrays, phase=phase, forces=forces, extra=extra, where=field_name)
