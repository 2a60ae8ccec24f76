"""Ctrl-C: stop promptly, whatever is running.

Python turns SIGINT into :class:`KeyboardInterrupt` in the main thread. Two places would
lose it:

* a compiled solver that calls back into Python catches the exception and returns as if
  it had failed: IPOPT under CasADi ends ``NonIpopt_Exception_Thrown``, and a caller that
  reads only the status would carry on (solve again with other settings, write a result).
  :func:`raised_after` around such a call counts the SIGINTs that came during it and
  raises :class:`KeyboardInterrupt` when it returns if there was one;
* worker processes of the same terminal get the SIGINT too and print their own
  tracebacks. :func:`ignored_by_children` starts them with SIGINT blocked (a signal
  mask is kept across ``exec``): the parent alone decides, and stops them.

And one place would not see it for long: Python runs its handler only between bytecodes
of the main thread, and a long compiled call (building the NLP's derivatives in CasADi,
one IPOPT iteration of a large problem) may take tens of seconds. The command line
therefore runs a watchdog (:func:`start_watchdog`): a thread woken by the signal itself
(``signal.set_wakeup_fd``) that gives the main thread :data:`GRACE_S` to stop, and then
stops the process itself: it runs the callbacks registered with :func:`at_forced_exit`
(stop the figure workers, remove the staging folders), prints the one line and exits
with status 130. A second Ctrl-C stops at once.
"""

from __future__ import annotations

import contextlib
import io
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator

#: [s] time the main thread has to stop after a Ctrl-C before the watchdog stops the process
GRACE_S = 1.0
#: Exit status after a Ctrl-C: 128 + SIGINT, as a shell reports a command it stopped.
EXIT_INTERRUPTED = 130
MESSAGE = "mcsynth: interrupted"

_count = 0
_callbacks: list[Callable[[], object]] = []
_said = threading.Lock()
_announced = False
_real_stderr = None  # sys.stderr while raised_after() holds back what is written there
_stderr_fd: int | None = None  # a copy of descriptor 2 as the command started
_spawned: set[int] = set()  # the processes ignored_by_children launched (stopped by exit_now)


def _on_sigint(signum, frame) -> None:
    global _count
    _count += 1
    raise KeyboardInterrupt


def install() -> object:
    """Count every SIGINT (and raise :class:`KeyboardInterrupt`, as Python does); returns
    the handler it replaced. Main thread only (the command line's ``main``)."""
    return signal.signal(signal.SIGINT, _on_sigint)


def count() -> int:
    """SIGINTs counted so far (by :func:`install` or inside :func:`raised_after`)."""
    return _count


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def raised_after() -> Iterator[None]:
    """Raise :class:`KeyboardInterrupt` at the end of the block if a SIGINT came during it,
    even where the code inside swallowed the exception.

    What the code inside writes to ``sys.stderr`` (CasADi's warning about the exception it
    caught) is held back: dropped after a Ctrl-C, written out as it was otherwise.
    """
    global _real_stderr
    previous = None
    if _main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, _on_sigint)
    before = _count
    held = io.StringIO()
    outer, _real_stderr = _real_stderr, _real_stderr or sys.stderr
    try:
        with contextlib.redirect_stderr(held):
            yield
    except Exception:  # what the interrupted code made of the KeyboardInterrupt
        if _count != before:
            raise KeyboardInterrupt from None
        raise
    finally:
        _real_stderr = outer
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        if _count == before and held.getvalue():
            sys.stderr.write(held.getvalue())
    if _count != before:
        raise KeyboardInterrupt


@contextlib.contextmanager
def ignored_by_children() -> Iterator[None]:
    """Processes that ``multiprocessing`` spawns in this block start with SIGINT blocked, so
    a Ctrl-C is the parent's alone to act on (it stops them); their initializer
    (:func:`ignore_in_this_process`) then ignores it, which also drops one that came while
    they were starting. Main thread only; elsewhere a no-op.

    The parent's own handling is left alone. (Setting the parent's disposition to "ignore"
    while it spawns, so that the children inherit it across ``exec``, lost a Ctrl-C about one
    time in ten: a disposition belongs to the whole process, and a Ctrl-C that comes while it
    is "ignore" is discarded whichever thread takes it.) Each launch is a ``posix_spawn``
    with the child's signal mask given explicitly, passing the file descriptors
    ``multiprocessing`` names, as its own launcher does.
    """
    if not _main_thread() or not hasattr(os, "posix_spawn"):
        yield
        return
    import multiprocessing.util as mp_util  # multiprocessing is loaded only by the verbs that spawn

    launch = mp_util.spawnv_passfds

    def launch_deaf(path, args, passfds):
        inheritable = {fd: os.get_inheritable(fd) for fd in passfds}
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, []) | {signal.SIGINT}
        try:
            for fd in inheritable:
                os.set_inheritable(fd, True)
            pid = os.posix_spawn(path, quiet_when_abandoned(args), os.environ, setsigmask=mask)
            _spawned.add(pid)
            return pid
        finally:
            for fd, was in inheritable.items():
                os.set_inheritable(fd, was)

    mp_util.spawnv_passfds = launch_deaf
    try:
        yield
    finally:
        mp_util.spawnv_passfds = launch


@contextlib.contextmanager
def _sigint_blocked(here: bool = True) -> Iterator[None]:
    """SIGINT blocked in this thread for the block, where ``here`` and POSIX allow."""
    if not here or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def blocked_for_forks() -> contextlib.AbstractContextManager[None]:
    """SIGINT blocked in this thread for the block: a process forked in it starts with SIGINT
    blocked (a fork keeps its parent's handler, which would raise in the child until its
    initializer, :func:`ignore_in_this_process`, ignores it). A Ctrl-C that comes meanwhile
    is taken by another thread or waits for the block's end: this process still gets it.
    Keep the block short (the forks); elsewhere than POSIX a no-op."""
    return _sigint_blocked()


def quiet_when_abandoned(args) -> list:
    """The command line of a spawned worker, with its start-up handshake made quiet.

    A worker reads its instructions from a pipe the parent writes just after launching
    it. A Ctrl-C that comes between the launch and that write unwinds the parent, which
    closes the pipe: the worker then reads end-of-file and, left alone, prints an
    ``EOFError`` traceback after the parent's one line. Nothing but a vanished parent ends
    the handshake so, and the worker then has nothing to do: it exits with status 1 and
    says nothing. ``args`` is ``multiprocessing``'s ``[python, ..., "-c", code, ...]``;
    any other command line is returned as it is.
    """
    args = list(args)
    if "-c" not in args[:-1]:
        return args
    at = args.index("-c") + 1
    args[at] = f"try:\n    {args[at]}\nexcept EOFError:\n    raise SystemExit(1)\n"
    return args


def deferred() -> contextlib.AbstractContextManager[None]:
    """Hold a Ctrl-C back until the block ends (a few renames that must not be torn apart);
    main thread only, elsewhere a no-op."""
    return _sigint_blocked(_main_thread())


def announce() -> bool:
    """Print the one line of an interrupted run, once per process; False if already said."""
    global _announced
    with _said:
        if _announced:
            return False
        _announced = True
    if _stderr_fd is not None:  # the terminal, even while native output is being captured
        with contextlib.suppress(Exception):
            (_real_stderr or sys.stderr).flush()
        with contextlib.suppress(OSError):
            os.write(_stderr_fd, (MESSAGE + "\n").encode())
            return True
    print(MESSAGE, file=_real_stderr or sys.stderr, flush=True)
    return True


def at_forced_exit(callback: Callable[[], object]) -> Callable[[], None]:
    """Run ``callback`` (from the watchdog's thread) if the watchdog stops the process;
    returns the function that takes it back. Callbacks run in the order registered."""
    _callbacks.append(callback)

    def remove() -> None:
        with contextlib.suppress(ValueError):
            _callbacks.remove(callback)

    return remove


def start_watchdog(grace: float = GRACE_S) -> bool:
    """Start the watchdog (main thread, once; the command line's ``main``). Returns whether
    it runs."""
    if not _main_thread() or not hasattr(signal, "set_wakeup_fd"):
        return False
    global _stderr_fd
    with contextlib.suppress(OSError):
        _stderr_fd = os.dup(2)  # descriptor 2 may point elsewhere when the watchdog speaks
    read, write = os.pipe()
    os.set_blocking(write, False)
    try:
        signal.set_wakeup_fd(write, warn_on_full_buffer=False)
    except ValueError:
        os.close(read)
        os.close(write)
        return False
    threading.Thread(target=_watch, args=(read, grace), name="mcsynth-interrupt", daemon=True).start()
    return True


def _watch(fd: int, grace: float) -> None:
    # the signal itself goes to the main thread (its handler writes the wakeup byte even
    # while that thread is in compiled code); taken here, it would be lost in the moments
    # when the process ignores SIGINT (ignored_by_children)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    deadline = None
    while True:
        timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready, _, _ = select.select([fd], [], [], timeout)
        if not ready:
            _force()
        if int(signal.SIGINT) in os.read(fd, 256):
            if deadline is not None:  # a second Ctrl-C: now
                _force()
            deadline = time.monotonic() + grace


def _force() -> None:
    for callback in list(_callbacks):
        try:
            callback()
        except BaseException:  # noqa: BLE001 - stopping regardless
            pass
    announce()
    exit_now()


def exit_now() -> None:
    """End an interrupted command at once, without the interpreter's teardown (which may
    crash in a solver left mid-call: CasADi aborts with "pure virtual method called")."""
    try:  # what the teardown would have done that matters: release the worker queues' named
        # semaphores, which multiprocessing's resource tracker would otherwise report as leaked
        import multiprocessing.util

        multiprocessing.util._run_finalizers(0)
    except BaseException:  # noqa: BLE001
        pass
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(BaseException):
            stream.flush()
    _stop_children()
    os._exit(EXIT_INTERRUPTED)


def _stop_children() -> None:
    """Kill the workers this process launched that still run: one still starting would
    otherwise find its parent gone in the middle of the start-up handshake and print a
    traceback of its own (EOFError) after the one line. Only a process whose parent is this
    one is killed, so a number the system has since given to another process is left alone."""
    me = os.getpid()
    for pid in list(_spawned):
        try:
            with open(f"/proc/{pid}/stat", "rb") as f:
                parent = int(f.read().rsplit(b")", 1)[1].split()[1])
            if parent == me:
                os.kill(pid, signal.SIGKILL)
        except (OSError, ValueError, IndexError):  # gone already, or no /proc here
            pass


def ignore_in_this_process() -> None:
    """A worker's initializer: Ctrl-C is for the parent to act on."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
