"""Problem files: the document, its validation, the frozen problem, and the shipped scenarios.

``load("leap")`` (also ``load_problem``) reads a shipped scenario (or a path to any TOML
file), validates it against the format of PROBLEM_FORMAT.md and returns a
frozen :class:`Problem`; every rule it breaks is a one-line
:class:`~models.errors.ProblemError`.

- ``problems.document``: pydantic models of the file as written (types, ranges, keys, the rules
  inside a table); ``json_schema()`` is the JSON Schema of problem files;
- ``problems.messages``: pydantic's errors -> today's one-line messages; dotted field names;
- ``problems.build``: the rules between tables and of the path's geometry, and the builder;
- ``problems.model``: the frozen :class:`Problem` and its parts, what the planners read;
- ``problems.loader``: finding and reading the files.
"""

from problems.build import check_node_budget, problem_from_dict
from problems.document import MAX_NODES, MAX_PHASE_DURATION_S, json_schema
from problems.loader import SHIPPED_DIR, find_problem, list_problems, load_problem
from problems.model import (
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
)


def load(name_or_path) -> Problem:
    """The validated problem of a shipped name (``"leap"``, see ``mcsynth list``) or a TOML
    path; every rule the file breaks is a one-line :class:`~models.errors.ProblemError`."""
    return load_problem(name_or_path)


__all__ = [
    "MAX_NODES",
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
    "json_schema",
    "list_problems",
    "load",
    "load_problem",
    "problem_from_dict",
]
