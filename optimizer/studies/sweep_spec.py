"""What a sweep sweeps: its axes, the fields they name, the profile it scales (docs/physics.md §8).

A :class:`SweepSpec` holds the tension axis (or the scale of a tension profile read from a
CSV, :func:`read_profile`) and the swept problem fields, each an :class:`Axis` of values
lo, lo + step, ... hi in the field's unit (:func:`parse_range`, :func:`parse_param` read
the command line's ``LO:HI:STEP`` and ``NAME=LO:HI:STEP``). A field is named as in the
problem file, dotted, with ``[i]`` for an element of a list (``contacts.board.mu``,
``contacts.board.position[0]``, ``phases[1].apex.speed``); :func:`apply_params` gives the
problem with the fields set to one combination's values, validated again as a whole.
"""

from __future__ import annotations

import csv
import math
import os
import pathlib
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import ProblemError


@dataclass(frozen=True)
class Axis:
    """One swept quantity: values lo, lo + step, ... up to hi (inclusive).

    Parameters
    ----------
    name: "tension" or a dotted problem field.
    lo, hi, step: in the field's unit; step > 0, lo <= hi.
    """

    name: str
    lo: float
    hi: float
    step: float

    @property
    def size(self) -> int:
        return int(math.floor((self.hi - self.lo) / self.step * (1 + 1e-12) + 1e-9)) + 1

    @property
    def values(self) -> np.ndarray:
        """Every value (see :meth:`window`)."""
        return self.window(0, self.size)

    def window(self, start: int, stop: int) -> np.ndarray:
        """Values ``start`` to ``stop - 1`` (see :meth:`take`)."""
        return self.take(np.arange(start, min(stop, self.size), dtype=np.int64))

    def take(self, i: np.ndarray) -> np.ndarray:
        """The values of indices ``i``: lo + i step, each the double nearest its decimal
        value where lo and step have at most 12 significant digits (0.1:0.3:0.1 gives 0.1,
        0.2 and 0.3 as typed), so that two sweeps name a value by the same double."""
        i = np.asarray(i, dtype=np.int64)
        for d in range(13):
            scale = 10.0**d
            a, b = round(self.lo * scale), round(self.step * scale)
            exact = abs(a - self.lo * scale) <= 1e-13 * max(1.0, abs(a)) and abs(b - self.step * scale) <= 1e-13 * b
            if b > 0 and exact and abs(a) + b * self.size < 2**53:
                # integers and one correctly rounded division: float("0.3") for 3 / 10
                return (a + i * b) / scale
        raw = self.lo + i * self.step
        mag = max(abs(self.lo), abs(self.hi), 1e-300)
        return np.round(raw, max(0, 11 - int(math.floor(math.log10(mag)))))

    def windows(self, rows: int) -> Iterator[tuple[int, np.ndarray]]:
        """(first index, values) of consecutive windows of at most ``rows`` values."""
        for start in range(0, self.size, rows):
            yield start, self.window(start, start + rows)


def parse_range(text: str, where: str) -> tuple[float, float, float]:
    """``"LO:HI:STEP"`` -> (lo, hi, step); one-line :class:`ProblemError` otherwise."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ProblemError(where, f"must be LO:HI:STEP, got {text!r}")
    try:
        lo, hi, step = (float(p) for p in parts)
    except ValueError:
        raise ProblemError(where, f"must be three numbers LO:HI:STEP, got {text!r}") from None
    if not all(math.isfinite(v) for v in (lo, hi, step)):
        raise ProblemError(where, f"must be finite numbers, got {text!r}")
    if lo > hi:
        raise ProblemError(where, f"LO {lo:g} is above HI {hi:g}")
    if step <= 0:
        raise ProblemError(where, f"STEP must be > 0, got {step:g}")
    if (hi - lo) / step > 1e8:
        raise ProblemError(where, f"has {(hi - lo) / step:.3g} values; keep a sweep below 10^8 cells")
    return lo, hi, step


def parse_param(text: str) -> Axis:
    """``"NAME=LO:HI:STEP"`` -> :class:`Axis`."""
    if "=" not in text:
        raise ProblemError("--param", f"must be NAME=LO:HI:STEP, got {text!r}")
    name, rng = text.split("=", 1)
    name = name.strip()
    if not name:
        raise ProblemError("--param", f"needs a field name before '=', got {text!r}")
    return Axis(name, *parse_range(rng, f"--param {name}"))


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Parameters
    ----------
    tension: the tension axis [N] (or the scale of ``profile`` [-]).
    params: further axes over problem fields.
    profile: (t [s], tension [N]) arrays of a profile to scale, or None for a constant tension.
    samples: samples over a prescribed motion.
    grid_points: grid of the LP for free-motion problems (None: its default).
    switch_s: [m] switch points for free-motion problems that free them.
    """

    tension: Axis
    params: tuple[Axis, ...] = ()
    profile: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    samples: int = 401
    grid_points: int | None = None
    switch_s: tuple[float, ...] | None = None

    def describe(self) -> dict[str, Any]:
        return {
            "tension": [self.tension.lo, self.tension.hi, self.tension.step],
            "params": {a.name: [a.lo, a.hi, a.step] for a in self.params},
            "profile": self.profile, "samples": self.samples, "grid_points": self.grid_points,
            "switch_s": self.switch_s,
        }


def read_profile(path: str | os.PathLike) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A tension profile CSV with columns t [s] and tension [N]."""
    p = pathlib.Path(path)
    try:
        rows = list(csv.DictReader(p.open(newline="")))
    except OSError as exc:
        raise ProblemError("--profile", f"{p} cannot be read: {exc.strerror or exc}") from None
    if not rows or not {"t", "tension"} <= set(rows[0]):
        raise ProblemError("--profile", f"{p} needs columns t and tension")
    try:
        t = tuple(float(r["t"]) for r in rows)
        v = tuple(float(r["tension"]) for r in rows)
    except ValueError as exc:
        raise ProblemError("--profile", f"{p}: {exc}") from None
    if len(t) < 2 or any(b <= a for a, b in zip(t, t[1:], strict=False)):
        raise ProblemError("--profile", f"{p}: t must have at least 2 strictly increasing values")
    if not all(math.isfinite(x) for x in t + v):
        raise ProblemError("--profile", f"{p}: values must be finite")
    return t, v


_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


def _lookup(raw: Any, name: str) -> Any:
    node = raw
    for part in name.split("."):
        m = re.match(r"^([^\[\]]+)((?:\[\d+\])*)$", part)
        if m is None or not isinstance(node, dict) or m.group(1) not in node:
            return None
        node = node[m.group(1)]
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            if not isinstance(node, list) or int(idx) >= len(node):
                return None
            node = node[int(idx)]
    return node


def override_for(raw: dict, name: str, value: float) -> dict[str, Any]:
    """The ``Problem.with_overrides`` mapping that sets field ``name`` to ``value``.

    A trailing index into a list of numbers (``contacts.board.position[0]``,
    a contact coordinate) replaces that entry of the list.
    """
    m = _INDEXED.match(name)
    if m is not None:
        base = _lookup(raw, m.group(1))
        if isinstance(base, list) and base and all(isinstance(v, (int, float)) for v in base):
            k = int(m.group(2))
            if k >= len(base):
                raise ProblemError(name, f"has no entry {k} ({m.group(1)} has {len(base)})")
            new = list(base)
            new[k] = float(value)
            return {m.group(1): new}
    return {name: float(value)}


def apply_params(problem: Any, params: dict[str, float]) -> Any:
    """The problem with swept fields set (validated again from scratch)."""
    if not params:
        return problem
    overrides: dict[str, Any] = {}
    for name, value in params.items():
        overrides.update(override_for(problem.raw, name, value))
    return problem.with_overrides(overrides)
