"""Finding and reading problem files (PROBLEM_FORMAT.md): the loader's job is the file, the
document's rules are ``problems.document`` and ``problems.build``.

A problem is named either by a shipped name (``"leap"``: the file
``problems/leap.toml``, or a shipped file whose ``name`` key says so) or by a
path to a TOML file. Reading errors (missing file, empty file, TOML syntax)
are :class:`~models.errors.ProblemError` with a one-line message, like every
schema error, so the CLI prints them the same way.
"""

from __future__ import annotations

import difflib
import os
import pathlib
import tomllib
from typing import Any

from models.errors import ProblemError
from problems.build import problem_from_dict
from problems.messages import named_error
from problems.model import Problem

__all__ = ["SHIPPED_DIR", "find_problem", "list_problems", "load_problem", "read_toml"]

SHIPPED_DIR = pathlib.Path(__file__).resolve().parent


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """The parsed document of a TOML file; one-line ProblemError on any failure."""
    p = pathlib.Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ProblemError(str(p), "does not exist") from None
    except IsADirectoryError:
        raise ProblemError(str(p), "is a folder, not a TOML file") from None
    except UnicodeDecodeError as exc:
        raise ProblemError(str(p), f"is not UTF-8 text (byte {exc.start})") from None
    if not text.strip():
        raise ProblemError(str(p), "is empty")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        # tomllib's message already carries "(at line L, column C)".
        message = " ".join(str(exc).split())
        raise ProblemError(str(p), f"is not valid TOML: {message}") from None
    if not doc:
        raise ProblemError(str(p), "is empty (only comments)")
    return doc


def _looks_like_path(name: str) -> bool:
    return name.endswith(".toml") or os.sep in name or (os.altsep is not None and os.altsep in name)


def list_problems() -> list[tuple[str, str, pathlib.Path]]:
    """The shipped problems as (name, description, path), sorted by file name."""
    rows = []
    for path in sorted(SHIPPED_DIR.glob("*.toml")):
        doc = read_toml(path)
        name = doc.get("name", path.stem)
        rows.append((str(name), str(doc.get("description", "")), path))
    return rows


def find_problem(name: str | os.PathLike) -> pathlib.Path:
    """The file of a problem given by shipped name or by path.

    Raises
    ------
    ProblemError: no such file, or no shipped problem of that name (with the
        closest shipped name and the list).
    """
    text = os.fspath(name)
    p = pathlib.Path(text)
    if p.is_file():
        return p
    if _looks_like_path(text) or isinstance(name, os.PathLike):
        if p.is_dir():
            raise ProblemError(text, "is a folder, not a TOML file")
        raise ProblemError(text, "is not a regular file" if p.exists() else "does not exist")
    candidate = SHIPPED_DIR / f"{text}.toml"
    if candidate.is_file():
        return candidate
    shipped = list_problems()
    for shipped_name, _, path in shipped:
        if shipped_name == text:
            return path
    names = [n for n, _, _ in shipped]
    close = difflib.get_close_matches(text, names, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]}? " if close else ""
    raise named_error(
        text, f"unknown problem {text!r} ({hint}shipped: {', '.join(names)}; or give a path to a .toml file)"
    )


def load_problem(name_or_path: str | os.PathLike) -> Problem:
    """Read, validate and build a problem (a shipped name such as ``"leap"`` or a path)."""
    path = find_problem(name_or_path)
    return problem_from_dict(read_toml(path), source=path)
