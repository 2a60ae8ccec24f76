"""Problem schema, loader and the shipped TOML scenarios.

``load("leap")`` (also ``load_problem``) reads a shipped scenario (or a path to any TOML
file), validates it against the schema of PROBLEM_FORMAT.md and returns a
frozen :class:`Problem`; every rule it breaks is a one-line
:class:`~models.errors.ProblemError`.
"""

from problems.loader import SHIPPED_DIR, find_problem, list_problems, load_problem
from problems.schema import (
    MAX_PHASE_DURATION_S,
    Apex,
    BaselineOptions,
    Body,
    Boundary,
    ContactSearch,
    Limits,
    Moment,
    Motion,
    Objective,
    Phase,
    Problem,
    Search,
    SolverOptions,
    check_node_budget,
    problem_from_dict,
)


def load(name_or_path) -> Problem:
    """The validated problem of a shipped name (``"leap"``, see ``mcsynth list``) or a TOML
    path; every rule the file breaks is a one-line :class:`~models.errors.ProblemError`."""
    return load_problem(name_or_path)


__all__ = [
    "MAX_PHASE_DURATION_S",
    "SHIPPED_DIR",
    "Apex",
    "BaselineOptions",
    "Body",
    "Boundary",
    "ContactSearch",
    "Limits",
    "Moment",
    "Motion",
    "Objective",
    "Phase",
    "Problem",
    "Search",
    "SolverOptions",
    "check_node_budget",
    "find_problem",
    "list_problems",
    "load",
    "load_problem",
    "problem_from_dict",
]
