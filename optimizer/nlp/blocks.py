"""Named blocks of the NLP's decision and constraint vectors.

Every variable and every constraint of the program belongs to a block with a name
(``takeoff.tension``, ``flight.cone.board.friction+``), a kind, a unit and a scale, so that
bounds, starting values, multipliers and violations are read by name
(:meth:`optimizer.nlp.program.BuiltNlp.describe`). :class:`_Registry` hands out the
offsets while the program is assembled.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class VariableBlock:
    """A named block of the decision vector.

    ``physical value = scaled value * scale``, in ``unit``. ``stage``/``phase``/
    ``contact`` say what it belongs to (None where nothing).
    """

    name: str
    kind: str
    offset: int
    size: int
    unit: str
    scale: float = 1.0
    stage: str | None = None
    phase: str | None = None
    contact: str | None = None

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


@dataclass(frozen=True)
class ConstraintBlock:
    """A named block of constraints ``lower <= g <= upper`` (bounds in scaled units).

    ``physical miss = scaled miss * scale``, in ``unit``; ``points[i]`` is the node of
    entry i inside its stage (``i + 0.5`` for a Hermite-Simpson midpoint; -1 where the
    block is not per node).
    """

    name: str
    kind: str
    offset: int
    size: int
    unit: str
    scale: float
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)
    stage: str | None = None
    phase: str | None = None
    contact: str | None = None
    row: str | None = None

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


class _Registry:
    """Collects variable blocks (bounds, scales) and then constraint blocks."""

    def __init__(self) -> None:
        self.vars: list[VariableBlock] = []
        self.lbx: list[np.ndarray] = []
        self.ubx: list[np.ndarray] = []
        self.nx = 0
        self.cons: list[ConstraintBlock] = []
        self.g: list[Any] = []
        self.ng = 0

    def var(self, name: str, kind: str, size: int, lb: Any, ub: Any, unit: str, scale: float = 1.0,
            **meta: Any) -> VariableBlock:
        block = VariableBlock(name, kind, self.nx, size, unit, scale, **meta)
        self.vars.append(block)
        self.lbx.append(np.broadcast_to(np.asarray(lb, dtype=float), (size,)).copy())
        self.ubx.append(np.broadcast_to(np.asarray(ub, dtype=float), (size,)).copy())
        self.nx += size
        return block

    def con(self, name: str, kind: str, expr: Any, lower: Any, upper: Any, unit: str, scale: float = 1.0,
            points: Any = None, **meta: Any) -> None:
        size = int(expr.numel())
        if size == 0:
            return
        pts = np.full(size, -1.0) if points is None else np.asarray(points, dtype=float).reshape(size)
        block = ConstraintBlock(
            name, kind, self.ng, size, unit, scale,
            np.broadcast_to(np.asarray(lower, dtype=float), (size,)).copy(),
            np.broadcast_to(np.asarray(upper, dtype=float), (size,)).copy(),
            pts, **meta,
        )
        self.cons.append(block)
        self.g.append(ca.vec(expr))
        self.ng += size
