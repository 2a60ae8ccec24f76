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
import re

from problems import problem_from_dict

REPO = pathlib.Path(__file__).resolve().parents[1]

#: what runs of the project before the command's first line (optimizer/cli/__main__.py sets
#: its Ctrl-C handler there): the packages' faces, imported first by ``python -m optimizer.cli``
_BEFORE_THE_COMMAND = {REPO / "optimizer" / "__init__.py", REPO / "optimizer" / "_faces.py",
                       REPO / "optimizer" / "cli" / "__init__.py"}


def interrupted_before_the_command(stderr: str) -> bool:
    """Whether ``stderr`` is a KeyboardInterrupt traceback from the interpreter's own start-up
    (site, runpy, the parent packages' ``__init__``), before the command's first line ran: on
    a loaded machine a Ctrl-C 0.15 s in can end there, and no program catches a Ctrl-C
    before its first line."""
    frames = [pathlib.Path(f) for f in re.findall(r'File "([^"]+)"', stderr)]
    ours = [f for f in frames if f not in _BEFORE_THE_COMMAND
            and any(f.is_relative_to(REPO / package) for package in ("models", "problems", "optimizer"))]
    return stderr.rstrip().endswith("KeyboardInterrupt") and not ours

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
