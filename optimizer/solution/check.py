"""The physics check every answer passes (SOLUTION_SCHEMA.md's invariants, docs/physics.md §2-§7).

:func:`check_solution` recomputes, from a solution's samples alone and whatever its solver
claimed, the balance of forces [N] and moments [N m], every force-set row of every active
contact [N], reach [m], the tension f_t = e12 . (f1 - f2) [N] and its limits, the
kinematics (trapezoidal integration between samples, as a fraction of each quantity's
range), the phases (index, time range [s], idle contacts carry no force) and the path
(|p(s) - (x, z)| [m]). It returns a :class:`CheckReport`: the worst residual of each
invariant beside its tolerance, and for each one that fails a :class:`Violation` naming
the contact, sample and phase. The tolerances are the module constants below.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from optimizer.solution.jsonform import format_error
from optimizer.solution.report import CheckReport, Violation
from optimizer.solution.samples import Samples

if TYPE_CHECKING:
    from optimizer.solution.record import Solution

logger = logging.getLogger(__name__)

#: Tolerances of :meth:`Solution.check` (SOLUTION_SCHEMA.md). Forces are
#: relative to the body weight M g; the moment uses M g times a 1 m lever.
FORCE_TOLERANCE_PER_WEIGHT = 1e-6  # [-], times M g [N]
MOMENT_LEVER = 1.0  # [m]
KINEMATICS_FRACTION = 0.02  # [-] of the quantity's range over the motion
PATH_TOLERANCE = 1e-6  # [m]
REACH_TOLERANCE = 1e-6  # [m]
TIME_TOLERANCE = 1e-9  # [s]
PARAMETER_TOLERANCE = 1e-9  # [m] of path parameter, as models.paths clips
PHASE_INDEX_TOLERANCE = 0.5  # [-]: an index is right or off by at least one
# A motion that does not move in x (a static stance) has a zero range; the
# floor keeps the relative kinematic error finite without loosening real checks.
RANGE_FLOOR = 1e-6  # [m] or [m/s]

INVARIANTS = (
    "balance_force",
    "balance_moment",
    "cone",
    "reach",
    "tension",
    "tension_limits",
    "kinematics",
    "phases",
    "path",
)
DENSE_INVARIANTS = ("dense.balance_force", "dense.balance_moment", "dense.cone")
# Invariants an infeasible (or failed) answer is expected to break.
_FEASIBILITY_INVARIANTS = ("cone", "reach", "tension_limits", "dense.cone")



def _fmt(value: float) -> str:
    """A number for a message: three significant digits, no exponent above 100."""
    if not math.isfinite(value):
        return str(value)
    return f"{value:.1f}" if abs(value) >= 100 else f"{value:.3g}"


# ---------------------------------------------------------------------------
# the invariants, one block of samples at a time


class _Worst:
    """Keeps, for one invariant, the check that comes closest to (or furthest past) its tolerance."""

    def __init__(self, invariant: str, tolerance: float, unit: str) -> None:
        self.invariant = invariant
        self.value = 0.0
        self.tolerance = tolerance
        self.unit = unit
        self.ratio = 0.0
        # (sample, contact, message) of the worst item past the tolerance
        self.found: tuple[int, str | None, str] | None = None

    def offer(
        self,
        values: np.ndarray,
        tolerance: float,
        unit: str,
        describe: Callable[[int, float], tuple[int, str | None, str]],
    ) -> None:
        """Consider per-item misses ``values`` (>= 0) against ``tolerance``.

        ``describe(i, value)`` gives (sample, contact, message) for item i; it
        is called only for the item that becomes the worst violation.
        """
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size == 0:
            return
        # A non-finite miss is a failure to report, never a silent pass.
        values = np.where(np.isfinite(values), values, np.inf)
        i = int(np.argmax(values))
        value = float(values[i])
        ratio = value / tolerance
        if ratio <= self.ratio:
            return
        self.value, self.tolerance, self.unit, self.ratio = value, tolerance, unit, ratio
        if value > tolerance:
            self.found = describe(i, value)


class _Checker:
    """Recomputes the invariants on one block of samples."""

    def __init__(self, solution: Solution, samples: Samples, label: str) -> None:
        self.solution = solution
        self.samples = samples
        self.label = label
        self.mass = solution.mass
        self.gravity = solution.gravity
        self.force_tol = FORCE_TOLERANCE_PER_WEIGHT * self.mass * self.gravity
        self.moment_tol = self.force_tol * MOMENT_LEVER
        self.contacts = solution.contact_objects()
        self.phases = solution.phases
        n_phases = len(self.phases)
        phase = samples.phase
        self.valid = (phase >= 0) & (phase < n_phases)
        self.phase_names = [p.name for p in self.phases]
        self.phase_contacts = [list(p.contacts) for p in self.phases]

    def where(self, k: int) -> str:
        j = int(self.samples.phase[k])
        t = float(self.samples.t[k])
        if 0 <= j < len(self.phases):
            return f"{self.label} {k} (phase {self.phase_names[j]}, t = {t:.4g} s)"
        return f"{self.label} {k} (phase index {j}, t = {t:.4g} s)"

    def phase_of(self, k: int) -> str | None:
        j = int(self.samples.phase[k])
        return self.phase_names[j] if 0 <= j < len(self.phases) else None

    def active_mask(self, name: str) -> np.ndarray:
        act = np.array([name in c for c in self.phase_contacts] + [False], dtype=bool)
        idx = np.where(self.valid, self.samples.phase, len(self.phases))
        return act[idx]

    # -- balance (docs/physics.md §2 and §4, T4.1) -------------------------------

    def balance(self, force: _Worst, moment: _Worst) -> None:
        """sum f_i = M (a + (0, g)) [N] and sum (c_i - p) x f_i = m_y [N m] (docs/physics.md §2, T4.1, T2.10)."""
        smp = self.samples
        n = len(smp)
        p = smp.position
        total = np.zeros((n, 2))
        torque = np.zeros(n)
        for name, f in smp.forces.items():
            r = self.contacts[name].position - p
            total += f
            torque += r[:, 1] * f[:, 0] - r[:, 0] * f[:, 1]
        need = self.mass * (smp.acceleration + np.array([0.0, self.gravity]))
        miss = np.linalg.norm(total - need, axis=1)
        force.offer(
            miss,
            self.force_tol,
            "N",
            lambda k, v: (k, None, f"force balance at {self.where(k)} off by {_fmt(v)} N"),
        )
        moment_miss = np.abs(torque - smp.moment)
        moment.offer(
            moment_miss,
            self.moment_tol,
            "N m",
            lambda k, v: (
                k,
                None,
                f"moment balance at {self.where(k)} off by {_fmt(v)} N m "
                f"(forces give {_fmt(float(torque[k]))} N m, moment is {_fmt(float(smp.moment[k]))} N m)",
            ),
        )

    # -- cones and bounds (docs/physics.md §7) -----------------------------------

    def cones(self, cone: _Worst) -> None:
        """Every row G f <= h of every active contact (docs/physics.md §7), shortfall in [N]."""
        for name, f in self.samples.forces.items():
            contact = self.contacts[name]
            idx = np.flatnonzero(self.active_mask(name))
            if idx.size == 0:
                continue
            short = -contact.margins(f[idx])  # (n, R)
            row = np.argmax(short, axis=1)
            worst = np.maximum(short[np.arange(idx.size), row], 0.0)

            def describe(i: int, v: float, idx=idx, row=row, name=name, contact=contact):
                k = int(idx[i])
                row_name = contact.row_names[int(row[i])]
                return k, name, f"{row_name} of {name} at {self.where(k)} short by {_fmt(v)} N"

            cone.offer(worst, self.force_tol, "N", describe)

    def reach(self, reach: _Worst) -> None:
        """|p - c| <= max_reach [m] where the contact is active (docs/physics.md §7)."""
        p = self.samples.position
        for name in self.samples.forces:
            contact = self.contacts[name]
            if contact.max_reach is None:
                continue
            idx = np.flatnonzero(self.active_mask(name))
            if idx.size == 0:
                continue
            excess = np.maximum(-contact.reach_margin(p[idx]), 0.0)

            def describe(i: int, v: float, idx=idx, name=name, contact=contact):
                k = int(idx[i])
                return k, name, (
                    f"reach of {name} at {self.where(k)} exceeded by {_fmt(v)} m "
                    f"(max_reach {_fmt(float(contact.max_reach))} m)"
                )

            reach.offer(excess, REACH_TOLERANCE, "m", describe)

    # -- tension (docs/physics.md §2) -------------------------------------------

    def tension(self, tension: _Worst) -> None:
        """f_t = e12 . (f1 - f2) [N] in two-contact phases, e12 from contact 1 to 2 (docs/physics.md §2)."""
        smp = self.samples
        for j, names in enumerate(self.phase_contacts):
            if len(names) != 2:
                continue
            idx = np.flatnonzero(self.valid & (smp.phase == j))
            if idx.size == 0:
                continue
            c1, c2 = (self.contacts[n] for n in names)
            e12 = (c2.position - c1.position) / np.linalg.norm(c2.position - c1.position)
            zero = np.zeros((len(smp), 2))
            f1 = smp.forces.get(names[0], zero)[idx]
            f2 = smp.forces.get(names[1], zero)[idx]
            expected = (f1 - f2) @ e12
            miss = np.abs(smp.tension[idx] - expected)

            def describe(i: int, v: float, idx=idx, expected=expected, names=names):
                k = int(idx[i])
                return k, f"{names[0]},{names[1]}", (
                    f"tension at {self.where(k)} is {_fmt(float(smp.tension[k]))} N but "
                    f"e12 . (f_{names[0]} - f_{names[1]}) is {_fmt(float(expected[i]))} N, "
                    f"off by {_fmt(v)} N"
                )

            tension.offer(miss, self.force_tol, "N", describe)

    def tension_limits(self, limit: _Worst) -> None:
        """f_t [N] inside the solution's ``limits.tension`` where two contacts are active."""
        bounds = self.solution.tension_limits()
        if bounds is None:
            return
        lo, hi = bounds
        smp = self.samples
        two = np.zeros(len(smp), dtype=bool)
        for j, names in enumerate(self.phase_contacts):
            if len(names) == 2:
                two |= self.valid & (smp.phase == j)
        idx = np.flatnonzero(two & np.isfinite(smp.tension))
        if idx.size == 0:
            return
        f = smp.tension[idx]
        excess = np.maximum(f - hi, lo - f)

        def describe(i: int, v: float) -> tuple[int, str | None, str]:
            k = int(idx[i])
            names = self.phase_contacts[int(smp.phase[k])]
            side = f"above its upper limit {_fmt(hi)}" if f[i] > hi else f"below its lower limit {_fmt(lo)}"
            return k, f"{names[0]},{names[1]}", (
                f"tension at {self.where(k)} is {_fmt(float(f[i]))} N, {side} N (limits.tension) by {_fmt(v)} N"
            )

        limit.offer(np.maximum(excess, 0.0), self.force_tol, "N", describe)

    # -- kinematics ----------------------------------------------------------

    def kinematics(self, kin: _Worst) -> None:
        """Positions, velocities and accelerations agree by trapezoidal integration over t."""
        smp = self.samples
        if len(smp) < 2:
            return
        dt = np.diff(smp.t)
        backwards = np.maximum(-dt, 0.0)
        kin.offer(
            backwards,
            TIME_TOLERANCE,
            "s",
            lambda k, v: (
                k,
                None,
                f"time runs backwards from {self.where(k)} to sample {k + 1} "
                f"(t = {float(smp.t[k + 1]):.6g} s), by {_fmt(v)} s",
            ),
        )
        step = dt > TIME_TOLERANCE
        shared = np.abs(dt) <= TIME_TOLERANCE
        for q_name, rate_name, unit in (
            ("x", "xd", "m"),
            ("z", "zd", "m"),
            ("xd", "xdd", "m/s"),
            ("zd", "zdd", "m/s"),
        ):
            q = getattr(smp, q_name)
            rate = getattr(smp, rate_name)
            span = max(float(np.ptp(q)), RANGE_FLOOR)
            miss = np.where(step, np.diff(q) - 0.5 * (rate[:-1] + rate[1:]) * dt, 0.0) / span

            def describe(k: int, v: float, q_name=q_name, rate_name=rate_name, unit=unit, span=span):
                return k, None, (
                    f"{q_name} and {rate_name} disagree from {self.where(k)} to sample {k + 1}: "
                    f"trapezoidal integration misses by {_fmt(v * span)} {unit}, "
                    f"{_fmt(100 * v)}% of the range of {q_name}"
                )

            kin.offer(np.abs(miss), KINEMATICS_FRACTION, "of range", describe)
            # On a fine grid each step moves q by a small part of its range, so
            # the per-step test alone passes a rate off by a constant factor;
            # the accumulated miss (shared-t jumps excluded) catches it.
            drift = np.abs(np.cumsum(miss))

            def describe_drift(k: int, v: float, q_name=q_name, rate_name=rate_name, unit=unit, span=span):
                return k + 1, None, (
                    f"{q_name} drifts from the integral of {rate_name}: from sample 0 to "
                    f"{self.where(k + 1)} the trapezoidal integral misses by {_fmt(v * span)} {unit}, "
                    f"{_fmt(100 * v)}% of the range of {q_name}"
                )

            kin.offer(drift, KINEMATICS_FRACTION, "of range", describe_drift)
        jump = np.where(shared, np.hypot(np.diff(smp.x), np.diff(smp.z)), 0.0)
        kin.offer(
            jump,
            PATH_TOLERANCE,
            "m",
            lambda k, v: (
                k,
                None,
                f"{self.where(k)} and sample {k + 1} share a time but their positions differ by {_fmt(v)} m",
            ),
        )

    # -- phases --------------------------------------------------------------

    def phase_membership(self, ph: _Worst) -> None:
        """Valid phase indices, t inside [t0, t1] [s], zero force [N] on inactive contacts."""
        smp = self.samples
        n_phases = len(self.phases)
        off = np.where(smp.phase < 0, -smp.phase, np.maximum(smp.phase - (n_phases - 1), 0)).astype(float)
        ph.offer(
            off,
            PHASE_INDEX_TOLERANCE,
            "index",
            lambda k, v: (
                k,
                None,
                f"{self.where(k)} has phase index {int(smp.phase[k])}, outside 0..{n_phases - 1}",
            ),
        )
        if n_phases:
            j = np.where(self.valid, smp.phase, 0)
            t0 = np.array([p.t0 for p in self.phases])[j]
            t1 = np.array([p.t1 for p in self.phases])[j]
            early_or_late = np.maximum.reduce([t0 - smp.t, smp.t - t1, np.zeros(len(smp))])
            outside = np.where(self.valid, early_or_late, 0.0)
            ph.offer(
                outside,
                TIME_TOLERANCE,
                "s",
                lambda k, v: (
                    k,
                    None,
                    f"{self.where(k)} lies {_fmt(v)} s outside its phase's time range "
                    f"[{float(t0[k]):.6g}, {float(t1[k]):.6g}] s",
                ),
            )
        for name, f in smp.forces.items():
            idle = np.flatnonzero(self.valid & ~self.active_mask(name))
            if idle.size == 0:
                continue
            magnitude = np.linalg.norm(f[idle], axis=1)

            def describe(i: int, v: float, idle=idle, name=name):
                k = int(idle[i])
                return k, name, f"{name} is not active at {self.where(k)} but carries {_fmt(v)} N"

            ph.offer(magnitude, self.force_tol, "N", describe)

    # -- path (docs/physics.md §3) -----------------------------------------------

    def path(self, pth: _Worst) -> None:
        """(x, z) = p(s) and (x, z) on the embedded path, within 1e-6 m (docs/physics.md §3)."""
        smp = self.samples
        if len(smp) == 0:
            return
        geometry = self.solution.path_object()
        s_max = float(geometry.s_max)
        outside = np.maximum.reduce([-smp.s, smp.s - s_max, np.zeros(len(smp))])
        pth.offer(
            outside,
            PARAMETER_TOLERANCE,
            "m of s",
            lambda k, v: (
                k,
                None,
                f"s = {float(smp.s[k]):.6g} at {self.where(k)} lies outside the path's range "
                f"[0, {s_max:.6g}]",
            ),
        )
        p = smp.position
        at_s = np.asarray(geometry.evaluate(np.clip(smp.s, 0.0, s_max))[0], dtype=float).reshape(-1, 2)
        gap = np.linalg.norm(at_s - p, axis=1)
        pth.offer(
            gap,
            PATH_TOLERANCE,
            "m",
            lambda k, v: (
                k,
                None,
                f"(x, z) at {self.where(k)} is {_fmt(v)} m from p(s = {float(smp.s[k]):.6g})",
            ),
        )
        _, distance = geometry.closest_s(p)
        pth.offer(
            np.asarray(distance, dtype=float),
            PATH_TOLERANCE,
            "m",
            lambda k, v: (k, None, f"(x, z) at {self.where(k)} lies {_fmt(v)} m off the path"),
        )


# ---------------------------------------------------------------------------
# the check


def check_solution(solution: Solution, dense: bool = False) -> CheckReport:
    """Recompute every invariant of SOLUTION_SCHEMA.md from the samples.

    Tolerances, with W = M g the body weight [N]:

    - ``balance_force``: |sum f_i - M (a + (0, g))| <= 1e-6 W [N];
    - ``balance_moment``: |sum (c_i - p) x f_i - m_y| <= 1e-6 W x 1 m
      [N m] (docs/physics.md §2: (r x f)_y = r_z f_x - r_x f_z);
    - ``cone``: every row of every active contact's force set
      (:meth:`Contact.rows`, friction and unilateral for surfaces, the box
      for grasps, f_max) short by at most 1e-6 W [N];
    - ``reach``: |p - c| - max_reach <= 1e-6 m where active and set;
    - ``tension``: |f_t - e12 . (f1 - f2)| <= 1e-6 W [N] where two
      contacts are active (contact 1 is the phase's first);
    - ``tension_limits``: f_t inside ``limits.tension`` within 1e-6 W [N]
      where two contacts are active and the limits are given;
    - ``kinematics``: for consecutive samples with dt > 0, the trapezoid
      |q_{k+1} - q_k - (qd_k + qd_{k+1}) dt / 2| for (x, xd), (z, zd),
      (xd, xdd), (zd, zdd) is at most 2% of q's range over the motion
      (residual reported as that fraction), and so is its sum from the
      first sample on (the drift: on a fine grid the per-step test alone
      would pass a velocity off by a constant factor); samples sharing a
      t (a corner impulse) are skipped but must share their position
      within 1e-6 m; time never runs backwards (by more than 1e-9 s);
    - ``phases``: each phase index is valid, each sample's t lies in its
      phase's [t0, t1] within 1e-9 s, inactive contacts carry at most
      1e-6 W [N];
    - ``path``: s in [0, s_max] (within 1e-9), |p(s) - (x, z)| <= 1e-6 m,
      and the distance from (x, z) to the path <= 1e-6 m.

    For a status other than optimal/feasible the motion is still meant to
    be physically consistent, but cones and reach are expected to break:
    they are reported and listed in ``not_counted``, and ``passed``
    ignores them.

    Parameters
    ----------
    dense: also check balance and cones on the ``dense`` block (not an
        invariant of the schema, which is why it is off by default);
        reported as ``dense.balance_force``, ``dense.balance_moment`` and
        ``dense.cone`` and counted in ``passed``.
    """
    if dense and solution.dense is None:
        raise format_error("dense", "is absent; check(dense=True) needs a dense block")
    weight = solution.mass * solution.gravity
    force_tol = FORCE_TOLERANCE_PER_WEIGHT * weight
    trackers = {
        "balance_force": _Worst("balance_force", force_tol, "N"),
        "balance_moment": _Worst("balance_moment", force_tol * MOMENT_LEVER, "N m"),
        "cone": _Worst("cone", force_tol, "N"),
        "reach": _Worst("reach", REACH_TOLERANCE, "m"),
        "tension": _Worst("tension", force_tol, "N"),
        "tension_limits": _Worst("tension_limits", force_tol, "N"),
        "kinematics": _Worst("kinematics", KINEMATICS_FRACTION, "of range"),
        "phases": _Worst("phases", TIME_TOLERANCE, "s"),
        "path": _Worst("path", PATH_TOLERANCE, "m"),
    }
    checker = _Checker(solution, solution.samples, "sample")
    checker.balance(trackers["balance_force"], trackers["balance_moment"])
    checker.cones(trackers["cone"])
    checker.reach(trackers["reach"])
    checker.tension(trackers["tension"])
    checker.tension_limits(trackers["tension_limits"])
    checker.kinematics(trackers["kinematics"])
    checker.phase_membership(trackers["phases"])
    checker.path(trackers["path"])
    checkers = [(checker, trackers)]
    if dense:
        dense_trackers = {
            "dense.balance_force": _Worst("dense.balance_force", force_tol, "N"),
            "dense.balance_moment": _Worst("dense.balance_moment", force_tol * MOMENT_LEVER, "N m"),
            "dense.cone": _Worst("dense.cone", force_tol, "N"),
        }
        dense_checker = _Checker(solution, solution.dense, "dense sample")  # type: ignore[arg-type]
        dense_checker.balance(
            dense_trackers["dense.balance_force"], dense_trackers["dense.balance_moment"]
        )
        dense_checker.cones(dense_trackers["dense.cone"])
        checkers.append((dense_checker, dense_trackers))
        trackers = {**trackers, **dense_trackers}

    violations: list[Violation] = []
    for chk, group in checkers:
        for name, tracker in group.items():
            if tracker.found is None:
                continue
            sample, contact, message = tracker.found
            violations.append(
                Violation(
                    invariant=name,
                    contact=contact,
                    sample=int(sample),
                    phase=chk.phase_of(int(sample)),
                    value=tracker.value,
                    tolerance=tracker.tolerance,
                    message=message,
                )
            )
    not_counted = () if solution.is_feasible_status else tuple(
        n for n in _FEASIBILITY_INVARIANTS if n in trackers
    )
    worst = max(violations, key=lambda v: v.ratio, default=None)
    passed = not any(v.invariant not in not_counted for v in violations)
    report = CheckReport(
        residuals={n: t.value for n, t in trackers.items()},
        tolerances={n: t.tolerance for n, t in trackers.items()},
        violations=violations,
        worst=worst,
        passed=passed,
        units={n: t.unit for n, t in trackers.items()},
        not_counted=not_counted,
    )
    if not passed:
        logger.info("check of %s (%s) failed: %s", solution.problem, solution.solver, worst and worst.message)
    return report
