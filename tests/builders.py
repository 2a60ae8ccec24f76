"""Problems the tests build in code, and the repository root the tests read shipped files from.

The test modules import this as ``builders`` wherever they sit in the tree: pyproject.toml's
``pythonpath = ["tests"]`` puts this folder on the path (the test folders have no ``__init__.py``,
so each test file is imported by its basename, and basenames are unique across the tree).

The wedge: a body between a sloped board and a ladder rung on an arc below the two, the
two-contact stance of the swing and of the leap's takeoff, small enough to solve in
milliseconds.
"""

from __future__ import annotations

import copy
import pathlib

from problems import problem_from_dict

REPO = pathlib.Path(__file__).resolve().parents[1]

WEDGE_STANCE = {
    "name": "wedge",
    "description": "wedged between a board and a rung, rising on an arc from rest",
    "body": {"mass": 70.0},
    "path": {"kind": "arc", "center": [0.45, 1.60], "radius": 0.55, "angles_deg": [-120.0, -60.0]},
    "contacts": {
        "board": {"position": [0.0, 0.45], "normal_angle_deg": 30.0, "mu": 0.7},
        "rung": {"position": [0.85, 0.30], "normal": [0.0, 1.0], "mu": 0.8},
    },
    "phases": [{"name": "wedged", "contacts": ["board", "rung"]}],
    "limits": {"tension": [-1500.0, 1500.0]},
}


def wedge_dict(**tables) -> dict:
    """The wedge stance plus the given top-level tables (start, end, motion, phases, name ...)."""
    d = copy.deepcopy(WEDGE_STANCE)
    d.update(copy.deepcopy(tables))
    return d


def wedge_problem(source: str | None = None, **tables):
    """The wedge as a Problem."""
    return problem_from_dict(wedge_dict(**tables), pathlib.Path(source) if source else None)
