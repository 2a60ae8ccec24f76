"""The one exception hierarchy of mcsynth.

Every error a user can meet derives from :class:`McsynthError` and is defined here. The
CLI prints its message as one line and exits with the class's :attr:`~McsynthError.exit_status`:
2 for bad input (a problem or solution file, an option, a place to write), 1 for a physics
or solver failure on valid input (a plan that cannot be made, an iteration that does not
converge). Backend exceptions (CasADi, qpsolvers, OSQP) are wrapped in :class:`SolverError`
so that no third-party type leaks through the API.

Errors about one field of a document (:class:`ProblemError`, :class:`SolutionFormatError`)
derive from :class:`FieldError`, which carries the dotted ``field`` and the ``rule`` it
breaks and formats the one-line message ``"<field> <rule>"`` from them.
"""

from __future__ import annotations

from collections.abc import Sequence

#: exit status of bad input (the CLI's ``EXIT_BAD_INPUT``)
BAD_INPUT = 2
#: exit status of a physics or solver failure (the CLI's ``EXIT_CHECK_FAILED``)
FAILED = 1


class McsynthError(Exception):
    """Base class of every error raised by mcsynth.

    ``exit_status`` is the command's exit status when the error ends it: 2 (bad input)
    unless the class says otherwise.
    """

    exit_status: int = BAD_INPUT


class FieldError(McsynthError):
    """A field of a document breaks a rule.

    Parameters
    ----------
    field:
        Dotted path of the offending field, e.g. ``"contacts.board.mu"``;
        empty when the whole document is at fault.
    rule:
        What the field must satisfy, e.g. ``"must be > 0, got 0"``.
    lead:
        Whether the message starts with the field (``"<field> <rule>"``, the default).
        False for a message that names the field inside its own words
        (``"unknown key 'mu' in contacts.board"``); ``field`` is recorded all the same.
    """

    def __init__(self, field: str, rule: str, *, lead: bool = True) -> None:
        self.field = field
        self.rule = rule
        self.lead = lead
        super().__init__(f"{field} {rule}" if field and lead else rule)

    def __reduce__(self):  # raised in a worker process, re-raised here whole
        return _rebuild_field_error, (type(self), self.field, self.rule, self.lead)


def _rebuild_field_error(cls: type[FieldError], field: str, rule: str, lead: bool) -> FieldError:
    return cls(field, rule, lead=lead)


class ProblemError(FieldError):
    """A problem file, or a value built from one, breaks a rule of the schema
    (``field`` is the key in the file, e.g. ``"contacts.board.mu"``)."""


class SolutionFormatError(FieldError):
    """A solution.json does not follow SOLUTION_SCHEMA.md (``field`` is the key in it)."""


class PathError(McsynthError):
    """A CoM path is malformed (too few points, zero-length segment, corner
    radius that does not fit), or a query lies outside what the path supports."""


class SolverError(McsynthError):
    """A solver could not run: bad options, a setting it does not take, a missing backend,
    a backend crash (exit status 2: what the user asked for cannot be run as asked)."""


class OutputError(McsynthError):
    """A result cannot be written where asked: the place holds something mcsynth did not
    write (a user's folder, a file), or it cannot be written at all."""


class SingularConfigurationError(McsynthError):
    """The dynamics are singular at a configuration: angle of attack zero
    (docs/physics.md §4), CoM collinear with two contacts in the 3-D Multi-Contact
    Matrix, or coincident contacts (docs/physics.md §6).

    Exit status 2: the planners turn a singular point met along a motion into a failed
    answer (status "failed", exit 1 through the answer); what reaches the command as this
    error is a problem that cannot be set up, such as two contacts of a phase in one place.
    """


class CornerRuleError(SolverError):
    """A polyline corner's rule (docs/physics.md §10.3) cannot carry the motion across it: it
    divides by zero, reverses the motion, needs one active contact where there are two, or
    an impulse outside the contact's force set. The problem asks for what the rule cannot
    do (exit status 2): round the corner or choose another rule."""


class PlanningError(McsynthError):
    """The recursion baseline cannot produce a motion (no transition, a corner rule that
    does not apply, a curve that stops before its horizon)."""

    exit_status = FAILED


class NoTransitionError(McsynthError):
    """Two neighbouring phase curves do not cross: the plan fails there.

    Attributes
    ----------
    gap: [unit of s / s] the smallest |s-dot difference| of the curves over their overlap.
    at_s: [unit of s] where it is.
    """

    exit_status = FAILED

    def __init__(self, message: str, gap: float, at_s: float) -> None:
        super().__init__(message)
        self.gap = gap
        self.at_s = at_s

    def __reduce__(self):
        return type(self), (str(self), self.gap, self.at_s)


class AccelerationUnavailable(McsynthError):
    """Raised by an acceleration callback of the recursion when no admissible u exists at
    a state (e.g. no (u, tension) pair keeps the forces in their cones)."""

    exit_status = FAILED


class MomentConvergenceError(SolverError):
    """The App. A recursion did not converge (or could not go on: a plan failed).

    Attributes
    ----------
    changes: [N m], the largest change of the moment profile at each iteration so far.
    """

    exit_status = FAILED

    def __init__(self, message: str, changes: Sequence[float]) -> None:
        super().__init__(message)
        self.changes = list(changes)

    def __reduce__(self):  # raised in a worker process, re-raised here whole
        return type(self), (str(self), self.changes)


__all__ = [
    "BAD_INPUT", "FAILED", "AccelerationUnavailable", "CornerRuleError", "FieldError", "McsynthError",
    "MomentConvergenceError", "NoTransitionError", "OutputError", "PathError", "PlanningError", "ProblemError",
    "SingularConfigurationError", "SolutionFormatError", "SolverError",
]
