"""Permissions of the files and folders written atomically.

A result is staged under a temporary name (``tempfile.mkstemp``/``mkdtemp``) and renamed
into place; those create files 0600 and folders 0700, private to their owner, where a
result should read like any file the user writes (0644 and 0755 under the usual umask).
"""

from __future__ import annotations

import os


def plain_mode(base: int) -> int:
    """``base`` without the bits of the process's umask: what ``open()`` (base 0o666) or
    ``mkdir()`` (base 0o777) would give."""
    mask = os.umask(0)
    os.umask(mask)
    return base & ~mask


def make_plain(path: str | os.PathLike, folder: bool = False) -> None:
    """Give a staged file (or folder) the mode a plain ``open()`` (``mkdir()``) would."""
    os.chmod(path, plain_mode(0o777 if folder else 0o666))
