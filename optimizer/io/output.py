"""Result folders: written whole or not at all, and never over anything mcsynth did not write.

A verb writes its folder (``solution.json`` and the figures of a solve, the tables of a
comparison, the studies of ``moments``) into a temporary sibling folder; only when
everything is written is the staging folder renamed into place. A failure or a Ctrl-C
half-way leaves the previous result, if any, untouched and no partial folder behind.

Whose folder it is. Every folder mcsynth writes holds a marker file, :data:`MARKER`; a
folder is replaced (or, for a sweep, written into) only when it does not exist, is
empty, or is one of ours: it holds the marker, or, written before there was one, our
``solution.json`` (``"schema": "mcsynth.solution/..."``), a sweep's ``cells.sqlite`` or a
comparison's ``comparison/comparison.json``. Anything else (a user's folder, a file, the
current folder or one above it, a place that cannot be written) is refused by
:func:`check_out` with one line, before any solving starts, and checked again under the
lock just before the swap.

Concurrent writers. The swap runs under an exclusive ``flock`` on the parent folder, so
several processes writing the same result folder replace it one after the other: the
last one wins and the folder is always one whole result.

Staging folders are named ``.<name>.tmp-<pid>-<random>`` (the old result, while it is
swapped out, ``.<name>.old-<pid>-<random>``) and hold the marker from the start, with the
writing process's id and host. A process killed hard (SIGKILL, a power cut) leaves one
behind; the next write into the same parent removes such leftovers of ours whose process
is gone (same host) or that are older than :data:`STALE_AFTER_S`.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import shutil
import socket
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from models.errors import OutputError
from optimizer.io.files import make_plain
from optimizer.runtime import interrupt

if TYPE_CHECKING:
    from optimizer.solution import Solution

try:  # POSIX; elsewhere concurrent writers are not serialised
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

FigureWriter = Callable[[Path], object]

#: The file every folder written by mcsynth holds (JSON: which verb, which process).
MARKER = ".mcsynth-result"
#: [s] age after which a staging folder of ours is removed even if its process id is alive
#: (ids are reused) or it was made on another host.
STALE_AFTER_S = 3600.0
_STAGING = re.compile(r"^\.(?P<name>.+)\.(?:tmp|old)-(?P<pid>\d+)-[^/]+$")
_SOLUTION_HEAD = '"schema": "mcsynth.solution/'


# --------------------------------------------------------------------------- whose folder


def mark(folder: str | os.PathLike, verb: str) -> Path:
    """Write the marker into ``folder`` (which exists): this folder is mcsynth's."""
    path = Path(folder) / MARKER
    if not path.exists():
        path.write_text(json.dumps({"written_by": "mcsynth", "verb": verb, "pid": os.getpid(),
                                    "host": socket.gethostname()}) + "\n")
    return path


def is_ours(folder: str | os.PathLike) -> bool:
    """Whether ``folder`` (an existing folder) was written by mcsynth."""
    folder = Path(folder)
    if (folder / MARKER).is_file():
        return True
    if (folder / "cells.sqlite").is_file() or (folder / "comparison" / "comparison.json").is_file():
        return True
    try:
        with open(folder / "solution.json", encoding="utf-8", errors="replace") as fh:
            return _SOLUTION_HEAD in fh.read(4096)
    except OSError:
        return False


def _shown(path: str | os.PathLike) -> str:
    return str(path) or "''"


def check_out(directory: str | os.PathLike, option: str = "--out") -> Path:
    """Refuse a result folder that mcsynth must not write; call before any solving.

    Returns the folder's absolute path. Raises :class:`OutputError` (one line naming
    ``option``) when ``directory`` is empty, the current folder or one above it, a file,
    under a file, a symbolic link, a folder holding anything mcsynth did not write, or in a
    place this process cannot write. Writes nothing (a probe folder made to test
    writability is removed at once).
    """
    text = os.fspath(directory)
    if not text.strip():
        raise OutputError(f"{option} must name a folder, got {text!r}")
    target = Path(os.path.abspath(text))
    here = Path.cwd().resolve()
    resolved = target.resolve()
    if resolved == here or resolved in here.parents:
        raise OutputError(f"{option} {text} is the current folder or holds it; give a result folder of its own, "
                          "e.g. results/<name>")
    existing = target
    while not os.path.lexists(existing):
        existing = existing.parent
    if existing != target and not existing.is_dir():
        raise OutputError(f"{option} {text}: {existing} is a file, not a folder")
    if existing == target:
        if target.is_symlink():
            raise OutputError(f"{option} {text} is a symbolic link; mcsynth replaces only result folders it wrote")
        if not target.is_dir():
            raise OutputError(f"{option} {text} is a file; mcsynth writes a folder and never replaces a file")
        if not is_ours(target) and any(target.iterdir()):
            raise OutputError(f"{option} {text} holds files mcsynth did not write (no {MARKER} or "
                              "solution.json); give a new or empty folder")
    _check_writable(target.parent if os.path.lexists(target.parent) else existing, option, text)
    if existing == target:
        _check_writable(target, option, text)
    return target


def _check_writable(folder: Path, option: str, text: str) -> None:
    problem = None
    if not os.access(folder, os.W_OK | os.X_OK):
        problem = "permission denied"
    else:  # root passes access(); a read-only file system or a pseudo file system does not
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".mcsynth-probe-", dir=folder))
        except OSError as exc:
            problem = exc.strerror or str(exc)
    if problem:
        raise OutputError(f"{option} {text}: cannot write in {folder} ({problem.lower()})")


def _refuse_if_foreign(target: Path) -> None:
    """The last check, under the lock: the folder may have changed since :func:`check_out`."""
    if os.path.lexists(target) and (target.is_symlink() or not target.is_dir()
                                    or not (is_ours(target) or not any(target.iterdir()))):
        raise OutputError(f"{target} is no longer a folder mcsynth wrote; the result was not written there")


# --------------------------------------------------------------------------- staging


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` (its own descriptor: no lock file is left behind)."""
    if fcntl is None:  # pragma: no cover
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _process_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # exists, another user's
        return False
    return False


def clean_stale(parent: str | os.PathLike, name: str | None = None) -> list[Path]:
    """Remove the staging folders of ours in ``parent`` (for result ``name``, or any) that a
    hard-killed process left: our name pattern, our marker inside (or nothing at all), and
    its process gone on this host or older than :data:`STALE_AFTER_S`. Returns what went."""
    removed = []
    host = socket.gethostname()
    try:
        entries = list(Path(parent).iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = _STAGING.match(entry.name)
        if not m or (name is not None and m["name"] != name) or entry.is_symlink() or not entry.is_dir():
            continue
        try:
            age = time.time() - entry.stat().st_mtime
            marker = entry / MARKER
            if marker.is_file():
                info = json.loads(marker.read_text())
                if info.get("written_by") != "mcsynth":
                    continue
                gone = info.get("host") == host and _process_gone(int(info.get("pid", m["pid"])))
            elif not any(entry.iterdir()):
                gone = _process_gone(int(m["pid"]))
            else:
                continue  # not recognisably ours
        except (OSError, ValueError):
            continue
        if gone or age > STALE_AFTER_S:
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
            log.info("removed %s, left by an interrupted write", entry)
    return removed


@contextlib.contextmanager
def staged(directory: str | os.PathLike, verb: str) -> Iterator[Path]:
    """A staging folder for ``directory``, swapped into place when the block ends normally.

    The staging folder holds the marker from the start. On any exception (Ctrl-C included)
    it is removed and ``directory`` is left as it was.
    """
    target = Path(os.path.abspath(directory))
    made = [p for p in (target.parent, *target.parent.parents) if not os.path.lexists(p)]
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-{os.getpid()}-", dir=target.parent))
    except OSError as exc:
        _remove_empty(made)
        raise OutputError(f"cannot write {directory}: {(exc.strerror or str(exc)).lower()}") from None
    def remove() -> None:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_empty(made)

    forget = interrupt.at_forced_exit(remove)  # a Ctrl-C the main thread is too busy to see
    try:
        make_plain(staging, folder=True)
        mark(staging, verb)
        yield staging
        with _locked(target.parent):
            clean_stale(target.parent, target.name)
            _refuse_if_foreign(target)
            with interrupt.deferred():  # never half-swapped
                _swap_into_place(staging, target)
    except BaseException:
        remove()
        raise
    finally:
        forget()


def _remove_empty(folders: list[Path]) -> None:
    """Remove the parent folders a failed write created (deepest first), if still empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def fill_result(
    folder: Path,
    solution: Solution,
    figures: dict[str, FigureWriter] | None = None,
    extra_files: dict[str, str] | None = None,
) -> None:
    """Write ``solution.json``, the figures and the extra files into ``folder`` (existing).

    Figure writers may return a pending figure (anything with ``result()``, as
    :class:`optimizer.figures.drawing.FigurePool` writers do); every one is waited for before this
    returns, also when something fails, so that no worker writes into a folder being removed.
    """
    pending: list = []
    try:
        # figures first: drawn by workers, they go on while the rest is written here
        for name, write in (figures or {}).items():
            pending.append(write(folder / name))
        solution.write(folder / "solution.json")
        for name, text in (extra_files or {}).items():
            (folder / name).write_text(text)
        for item in pending:
            if hasattr(item, "result"):
                item.result()
    except BaseException:
        for item in pending:
            try:
                if hasattr(item, "result"):
                    item.result()
            except BaseException:  # noqa: BLE001 - the first failure is the one raised
                pass
        raise


def write_result(
    directory: str | os.PathLike,
    solution: Solution,
    figures: dict[str, FigureWriter] | None = None,
    extra_files: dict[str, str] | None = None,
    verb: str = "solve",
) -> Path:
    """Write a solve's result folder atomically (see :func:`fill_result` for the arguments).

    Returns the folder's path.
    """
    with staged(directory, verb) as staging:
        fill_result(staging, solution, figures, extra_files)
    return Path(directory)


def write_folder(directory: str | os.PathLike, writers: dict[str, Callable[[Path], object]],
                 verb: str = "solve") -> Path:
    """Write a folder of files atomically: file name -> callable writing it."""
    with staged(directory, verb) as staging:
        pending: list = []
        try:
            for name, write in writers.items():
                pending.append(write(staging / name))
        except BaseException:  # a writer may hand its file to a worker: wait for each (see fill_result)
            _wait_for(pending, quiet=True)
            raise
        _wait_for(pending)
    return Path(directory)


def _wait_for(pending: list, quiet: bool = False) -> None:
    """Wait for every pending item (``result()``); the first failure is raised once all are
    done, unless ``quiet`` (another failure is being raised)."""
    error: BaseException | None = None
    for item in pending:
        try:
            if hasattr(item, "result"):
                item.result()
        except BaseException as exc:  # noqa: BLE001 - the first failure is the one raised
            error = error or exc
    if error is not None and not quiet:
        raise error


def _swap_into_place(staging: Path, target: Path) -> None:
    if os.path.lexists(target):
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-{os.getpid()}-", dir=target.parent))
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
