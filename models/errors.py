"""The one exception hierarchy of mcsynth.

Every error a user can meet derives from :class:`McsynthError`; the CLI prints
its message as one line and exits with status 2 (bad input) or 1 (a physics
check that failed). Backend exceptions (CasADi, qpsolvers, OSQP) are wrapped in
:class:`SolverError` so that no third-party type leaks through the API.
"""

from __future__ import annotations


class McsynthError(Exception):
    """Base class of every error raised by mcsynth."""


class ProblemError(McsynthError):
    """A problem file, or a value built from one, breaks a rule of the schema.

    Parameters
    ----------
    field:
        Dotted path of the offending field, e.g. ``"contacts.board.mu"``;
        empty when the whole file is at fault.
    rule:
        What the field must satisfy, e.g. ``"must be > 0, got 0"``.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"{field} {rule}" if field else rule)


class PathError(McsynthError):
    """A CoM path is malformed (too few points, zero-length segment, corner
    radius that does not fit), or a query lies outside what the path supports."""


class SingularConfigurationError(McsynthError):
    """The dynamics are singular at a configuration: angle of attack zero
    (SPEC section 4), CoM collinear with two contacts in the 3-D Multi-Contact
    Matrix, or coincident contacts (SPEC section 6)."""


class SolverError(McsynthError):
    """A solver could not run (bad options, missing backend, backend crash)."""


class SolutionFormatError(McsynthError):
    """A solution.json does not follow SOLUTION_SCHEMA.md."""


class OutputError(McsynthError):
    """A result cannot be written where asked: the place holds something mcsynth did not
    write (a user's folder, a file), or it cannot be written at all."""
