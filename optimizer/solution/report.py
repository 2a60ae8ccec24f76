"""The outcome of a solution's physics check: :class:`CheckReport` and its :class:`Violation` s.

:func:`optimizer.solution.check.check_solution` fills them: for each invariant of
SOLUTION_SCHEMA.md its worst residual beside its tolerance and unit, and for each one that
fails, a :class:`Violation` naming the contact, sample and phase of the worst breach.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Violation:
    """The worst breach of one invariant.

    Parameters
    ----------
    invariant: one of :data:`INVARIANTS` (or :data:`DENSE_INVARIANTS`).
    contact: the contact (or "c1,c2" pair) concerned, None where none is.
    sample: index of the sample (the first of a pair for kinematics).
    phase: name of the sample's phase, None where its index is invalid.
    value: how far the check misses, in the check's unit.
    tolerance: the allowed miss, same unit.
    message: one sentence naming the place, e.g. "friction+ of board at
        sample 17 (phase takeoff, t = 0.31 s) short by 35.2 N".
    """

    invariant: str
    contact: str | None
    sample: int
    phase: str | None
    value: float
    tolerance: float
    message: str

    @property
    def ratio(self) -> float:
        """value / tolerance: above 1 is a failure."""
        return self.value / self.tolerance


@dataclass(frozen=True)
class CheckReport:
    """Residuals of every invariant of a solution (SOLUTION_SCHEMA.md).

    ``residuals[name]`` is the worst miss of the invariant, in
    ``units[name]``, and ``tolerances[name]`` the tolerance of the check that
    produced it (an invariant made of several checks, like "kinematics" or
    "phases", reports whichever comes closest to its tolerance). Invariants in
    ``not_counted`` are reported but do not decide ``passed`` (cones and reach
    of an answer whose status is not optimal/feasible).
    """

    residuals: dict[str, float]
    tolerances: dict[str, float]
    violations: list[Violation]
    worst: Violation | None
    passed: bool
    units: dict[str, str] = field(default_factory=dict)
    not_counted: tuple[str, ...] = ()

    @property
    def failed(self) -> list[str]:
        """Names of the invariants that failed, counted or not."""
        return [v.invariant for v in self.violations]

    def violation(self, invariant: str) -> Violation | None:
        """The worst violation of ``invariant``, or None where it held."""
        return next((v for v in self.violations if v.invariant == invariant), None)

    def summary(self) -> str:
        """A few readable lines: invariant / worst / tolerance / ok, then the verdict."""
        failed = set(self.failed)
        lines = [f"{'invariant':<22}{'worst':>16}  {'tolerance':>16}  ok"]
        for name, value in self.residuals.items():
            unit = self.units.get(name, "")
            ok = "FAIL" if name in failed else "yes"
            if name in self.not_counted:
                ok += " (not counted: status not optimal/feasible)"
            worst = f"{value:.3g} {unit}".rstrip()
            tol = f"{self.tolerances[name]:.3g} {unit}".rstrip()
            lines.append(f"{name:<22}{worst:>16}  {tol:>16}  {ok}")
        counted_failures = [n for n in self.failed if n not in self.not_counted]
        lines.append("passed" if self.passed else f"FAILED: {', '.join(counted_failures)}")
        if self.worst is not None:
            lines.append(f"worst: {self.worst.message}")
        return "\n".join(lines)
