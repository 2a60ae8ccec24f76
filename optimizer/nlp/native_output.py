"""What CasADi and IPOPT print, caught below Python and handed to our logger.

CasADi's C++ warnings ("NLP is overconstrained ...") and IPOPT's C output go straight
to the process's file descriptors 1 and 2, past ``sys.stdout`` and ``sys.stderr``. While
any thread is inside :func:`captured`, both descriptors point at one temporary file; when
the last one leaves, they are restored and every captured line is logged at INFO (shown
by ``mcsynth -v``), so nothing of theirs reaches the terminal except as our own message.
Windows nest (the descriptors stay redirected until the outermost one has left); they
belong on the thread that prints next, since anything written to the two descriptors in a
window, our own output too, ends in the log.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import sys
import tempfile
import threading
from collections.abc import Iterator

logger = logging.getLogger("optimizer.native")

_lock = threading.Lock()
_depth = 0
_saved: tuple[int, int] | None = None
_file = None


def _flush_all() -> None:
    """Python's buffers, then C's (``fflush(NULL)``), so that nothing crosses a switch."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


def _enter() -> bool:
    global _depth, _saved, _file
    with _lock:
        if _depth == 0:
            try:
                _flush_all()
                handle = tempfile.TemporaryFile()
                saved = (os.dup(1), os.dup(2))
                os.dup2(handle.fileno(), 1)
                os.dup2(handle.fileno(), 2)
            except OSError as exc:  # no descriptors to redirect (a daemon): let the output go
                logger.debug("native output not captured: %s", exc)
                return False
            _saved, _file = saved, handle
        _depth += 1
        return True


def _leave() -> str:
    global _depth, _saved, _file
    with _lock:
        _depth -= 1
        if _depth > 0 or _saved is None or _file is None:
            return ""
        _flush_all()
        out, err = _saved
        os.dup2(out, 1)
        os.dup2(err, 2)
        os.close(out)
        os.close(err)
        handle, _saved, _file = _file, None, None
    handle.seek(0)
    text = handle.read().decode("utf-8", "replace")
    handle.close()
    return text


@contextlib.contextmanager
def captured(source: str = "casadi", enabled: bool = True) -> Iterator[None]:
    """Catch what native code prints inside the block; log it (INFO, prefixed ``source``) after.

    ``enabled=False`` lets it through (``--ipopt-log`` asks for IPOPT's own log).
    """
    if not enabled or not _enter():
        yield
        return
    try:
        yield
    finally:
        text = _leave()
        for line in text.splitlines():
            if line.strip():
                logger.info("%s: %s", source, line.rstrip())
