"""Transitions between neighbouring phase curves (docs/physics.md §5, thesis section 3.1).

Two neighbouring phase curves meet where both position and speed agree: the
state at which the contacts change. Two methods are offered and reported side
by side:

- ``exact``: the crossing of the two sampled curves (each is piecewise linear
  in the (s, s_dot) plane and monotone in s, since a phase curve ends where its
  speed reaches zero); sign changes of the difference on the merged grid are
  refined by root bracketing (Brent) on the piecewise-linear difference.
- ``polyfit``: the thesis's method: a degree-5 least-squares polynomial fitted
  to each curve over the overlap, real roots of the difference inside it.

A pair of curves that do not cross is a planning failure; the smallest gap
between them over their overlap, and where, is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.polynomial import polyutils as pu

from models.errors import NoTransitionError

POLYFIT_DEGREE = 5
#: [m of s] samples of the merged grid closer than this are one place: a velocity jump, the
#: two sides of a corner crossed by its rule (optimizer.recursion.assembly.CORNER_NUDGE,
#: 1e-12 m, apart). A forward curve jumps from s = c to c + nudge, a backward one from
#: c - nudge to c, so between those grid points one curve is past its jump and the other not:
#: the curves are compared on either side of the jump only, never inside it.
JUMP_WIDTH = 1e-10


@dataclass(frozen=True)
class Transition:
    """Where two phase curves cross.

    s: path parameter of the crossing; sdot: its path-parameter rate (exact method).
    polyfit_s, polyfit_sdot: the thesis's polynomial estimate (None where it finds no root).
    disagreement: |polyfit - exact| in s, and in s_dot, as a pair (None without polyfit).
    polyfit_poor: True where the polyfit misses the exact crossing by more than the tolerance
        or finds no root in the overlap.
    """

    s: float
    sdot: float
    polyfit_s: float | None
    polyfit_sdot: float | None
    disagreement: tuple[float, float] | None
    polyfit_poor: bool


def _monotone(s: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(s, kind="stable")
    s, v = s[order], v[order]
    keep = np.concatenate(([True], np.diff(s) > 0))
    return s[keep], v[keep]


def exact_crossings(s_a, v_a, s_b, v_b) -> tuple[list[tuple[float, float]], float, float]:
    """All crossings of two sampled curves monotone in s.

    Returns (crossings [(s, v), ...] sorted by s, smallest |gap| over the overlap, s of it).
    Raises NoTransitionError when the curves do not overlap in s.
    """
    s_a, v_a = _monotone(np.asarray(s_a, float), np.asarray(v_a, float))
    s_b, v_b = _monotone(np.asarray(s_b, float), np.asarray(v_b, float))
    lo, hi = max(s_a[0], s_b[0]), min(s_a[-1], s_b[-1])
    if not lo < hi:
        raise NoTransitionError(
            f"the phase curves do not overlap in s: one covers [{s_a[0]:.4g}, {s_a[-1]:.4g}], "
            f"the other [{s_b[0]:.4g}, {s_b[-1]:.4g}]",
            gap=float("inf"), at_s=float(0.5 * (lo + hi)),
        )
    grid = np.union1d(s_a[(s_a >= lo) & (s_a <= hi)], s_b[(s_b >= lo) & (s_b <= hi)])
    grid = np.union1d(grid, [lo, hi])
    close = np.diff(grid) <= JUMP_WIDTH
    inside = np.concatenate(([False], close[:-1] & close[1:], [False]))
    grid = grid[~inside]

    # On every interval of the merged grid both curves are linear (np.interp between their
    # own samples), so their difference is linear there too and a sign change gives the
    # crossing exactly by one linear interpolation.
    d = np.interp(grid, s_a, v_a) - np.interp(grid, s_b, v_b)
    k_gap = int(np.argmin(np.abs(d)))
    crossings: list[tuple[float, float]] = []
    for k in np.nonzero(d == 0.0)[0]:
        crossings.append((float(grid[k]), float(np.interp(grid[k], s_a, v_a))))
    for k in np.nonzero(d[:-1] * d[1:] < 0)[0]:
        x = grid[k] + (grid[k + 1] - grid[k]) * d[k] / (d[k] - d[k + 1])
        crossings.append((float(x), float(np.interp(x, s_a, v_a))))
    crossings.sort()
    return crossings, float(abs(d[k_gap])), float(grid[k_gap])


def polyfit_crossings(s_a, v_a, s_b, v_b, degree: int = POLYFIT_DEGREE) -> list[tuple[float, float]]:
    """The thesis's transition: real roots of the difference of two degree-5 fits inside the overlap.

    Each fit uses the samples of its curve that lie in the overlap (the thesis fits each whole
    phase; restricting to the overlap keeps the fit where it is used, and is what makes the
    method usable on long curves). Returns [(s, v), ...] sorted by s.
    """
    s_a, v_a = np.asarray(s_a, float), np.asarray(v_a, float)
    s_b, v_b = np.asarray(s_b, float), np.asarray(v_b, float)
    lo, hi = max(s_a.min(), s_b.min()), min(s_a.max(), s_b.max())
    if not lo < hi:
        return []
    ia = (s_a >= lo) & (s_a <= hi)
    ib = (s_b >= lo) & (s_b <= hi)
    if ia.sum() <= degree or ib.sum() <= degree:
        return []
    fa = _Fit(s_a[ia], v_a[ia], degree)
    fb = _Fit(s_b[ib], v_b[ib], degree)
    ca, cb = fa.power_series(), fb.power_series()
    difference = np.zeros(max(len(ca), len(cb)))
    difference[:len(ca)] += ca
    difference[:len(cb)] -= cb
    roots = P.polyroots(difference)
    real = [float(r.real) for r in roots if abs(r.imag) <= 1e-9 * max(1.0, abs(r.real))]
    inside = sorted(r for r in real if lo <= r <= hi)
    return [(r, fa(r)) for r in inside]


class _Fit:
    """A least-squares polynomial fit as ``numpy.polynomial.Polynomial.fit`` makes it (the
    samples' range mapped onto [-1, 1]), kept as plain coefficient arrays: the class's own
    arithmetic cost half of a stairs plan."""

    def __init__(self, x: np.ndarray, y: np.ndarray, degree: int) -> None:
        domain = pu.getdomain(x)
        self.offset, self.scale = pu.mapparms(domain, np.array([-1.0, 1.0]))
        self.coef = P.polyfit(self.offset + self.scale * x, y, degree)

    def __call__(self, x: float) -> float:
        return float(P.polyval(self.offset + self.scale * x, self.coef))

    def power_series(self) -> np.ndarray:
        """Coefficients in x itself (lowest first): Horner's rule in ``offset + scale x``."""
        out = np.array([self.coef[-1]])
        for c in self.coef[-2::-1]:
            out = np.convolve(out, [self.offset, self.scale])
            out[0] += c
        return out


def find_transition(
    s_a, v_a, s_b, v_b, *, names: tuple[str, str] = ("a", "b"), prefer: str | float = "first",
    tolerance_s: float = 5e-3, tolerance_v: float = 2e-2,
) -> Transition:
    """The crossing of two neighbouring phase curves, by both methods.

    Parameters
    ----------
    s_a, v_a, s_b, v_b: samples (K,) of the two curves in (s, s_dot).
    names: the phases' names, for messages.
    prefer: which exact crossing to take where there are several: "first" (smallest s),
        "last" (largest s), or a number: the crossing nearest that s.
    tolerance_s, tolerance_v: polyfit-vs-exact disagreement above which the polyfit is flagged
        as poor [m], [1/s].

    Raises
    ------
    NoTransitionError: the curves do not cross (with the smallest gap and where).
    """
    crossings, gap, at_s = exact_crossings(s_a, v_a, s_b, v_b)
    if not crossings:
        raise NoTransitionError(
            f"phase curves of {names[0]} and {names[1]} do not cross: the smallest gap is "
            f"{gap:.4g} (path-parameter rate) at s = {at_s:.4g}",
            gap=gap, at_s=at_s,
        )
    if prefer == "first":
        s_x, v_x = crossings[0]
    elif prefer == "last":
        s_x, v_x = crossings[-1]
    else:
        s_x, v_x = min(crossings, key=lambda c: abs(c[0] - float(prefer)))
    fits = polyfit_crossings(s_a, v_a, s_b, v_b)
    if fits:
        ps, pv = min(fits, key=lambda c: abs(c[0] - s_x))
        dis = (abs(ps - s_x), abs(pv - v_x))
        poor = dis[0] > tolerance_s or dis[1] > tolerance_v
        return Transition(s_x, v_x, ps, pv, dis, poor)
    return Transition(s_x, v_x, None, None, None, True)
