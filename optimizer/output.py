"""Result folders, written whole or not at all (SPEC section 12).

A solve writes ``solution.json`` and its figures into a temporary sibling folder;
only when everything is written is the folder renamed into place (replacing an
older result). A failure half-way leaves the previous result, if any, untouched
and no partial folder behind.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from optimizer.files import make_plain
from optimizer.solution import Solution

log = logging.getLogger(__name__)

FigureWriter = Callable[[Path], None]


def write_result(
    directory: str | os.PathLike,
    solution: Solution,
    figures: dict[str, FigureWriter] | None = None,
    extra_files: dict[str, str] | None = None,
) -> Path:
    """Write a result folder atomically.

    Parameters
    ----------
    directory: the folder to create or replace, e.g. ``results/leap/nlp``.
    solution: written as ``solution.json``.
    figures: file name -> callable writing that figure to the path it is given; a callable
        may return a pending figure (anything with ``result()``, as
        :class:`optimizer.drawing.FigurePool` writers do), which is waited for before the
        folder moves into place.
    extra_files: file name -> text content (tables, reports).

    Returns
    -------
    The folder's path.
    """
    target = Path(directory)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    make_plain(staging, folder=True)
    pending: list = []
    try:
        # figures first: drawn by workers, they go on while the rest is written here
        for name, write in (figures or {}).items():
            pending.append(write(staging / name))
        solution.write(staging / "solution.json")
        for name, text in (extra_files or {}).items():
            (staging / name).write_text(text)
        for item in pending:
            if hasattr(item, "result"):
                item.result()
        _swap_into_place(staging, target)
    except BaseException:
        for item in pending:  # let no worker write into the folder while it is removed
            try:
                if hasattr(item, "result"):
                    item.result()
            except BaseException:  # noqa: BLE001 - the first failure is the one raised
                pass
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def write_folder(directory: str | os.PathLike, writers: dict[str, Callable[[Path], None]]) -> Path:
    """Write a folder of files atomically: file name -> callable writing it."""
    target = Path(directory)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    make_plain(staging, folder=True)
    try:
        for name, write in writers.items():
            write(staging / name)
        _swap_into_place(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def _swap_into_place(staging: Path, target: Path) -> None:
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rmdir(old)
        os.replace(target, old)
        try:
            os.replace(staging, target)
        except BaseException:
            os.replace(old, target)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staging, target)
