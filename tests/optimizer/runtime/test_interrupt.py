"""Ctrl-C handling (optimizer/runtime/interrupt.py): a swallowed KeyboardInterrupt is raised again."""

from __future__ import annotations

import os
import signal
import sys

import pytest

from optimizer.runtime import interrupt


@pytest.fixture(autouse=True)
def python_handles_ctrl_c():
    """Python's own SIGINT handler for each test, as a terminal gives it: a shell starts a
    background job (`pytest &`) with SIGINT ignored, and Python then installs no handler."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _swallowing_solver(stop: bool) -> str:
    """Like IPOPT under CasADi: catches the KeyboardInterrupt, says so on stderr, returns."""
    try:
        if stop:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6):  # the handler runs between bytecodes
                pass
        return "Solve_Succeeded"
    except KeyboardInterrupt:
        print('WARNING("KeyboardInterruptException")', file=sys.stderr)
        return "NonIpopt_Exception_Thrown"


def test_a_swallowed_ctrl_c_is_raised_when_the_call_returns(capsys):
    with pytest.raises(KeyboardInterrupt), interrupt.raised_after():
        assert _swallowing_solver(stop=True) == "NonIpopt_Exception_Thrown"
    assert capsys.readouterr().err == ""  # the solver's own words about it are dropped
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_without_a_ctrl_c_nothing_changes_and_stderr_is_kept(capsys):
    with interrupt.raised_after():
        assert _swallowing_solver(stop=False) == "Solve_Succeeded"
        print("a solver's warning", file=sys.stderr)
    assert capsys.readouterr().err == "a solver's warning\n"


def test_an_error_made_of_the_ctrl_c_becomes_the_ctrl_c():
    def wrapping_solver():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6):
                pass
        except KeyboardInterrupt:
            raise RuntimeError("Error in Function::call for 'solver' [IpoptInterface]") from None

    with pytest.raises(KeyboardInterrupt), interrupt.raised_after():
        wrapping_solver()


_WINDOW = """
import multiprocessing, os, signal
from concurrent.futures import ProcessPoolExecutor
from optimizer.runtime import interrupt
def blocked():
    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])


if __name__ == "__main__":
    pool = None
    try:
        with interrupt.ignored_by_children():
            pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
            pool.submit(os.getpid).result()  # its process starts in the window
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6):
                pass
        print("lost")
    except KeyboardInterrupt:
        print("delivered")
    print(pool.submit(blocked).result())
    pool.shutdown()
"""


def test_children_started_in_the_window_ignore_ctrl_c_and_the_parent_still_gets_it(tmp_path):
    """A worker spawned in the window starts with SIGINT blocked (a Ctrl-C is its parent's
    to act on), and the parent's own handling is untouched: a Ctrl-C then still reaches it.
    (The parent used to ignore SIGINT while it spawned, and lost a Ctrl-C that came then.)"""
    import subprocess

    from builders import REPO as root

    script = tmp_path / "window.py"
    script.write_text(_WINDOW)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(root)})
    assert done.stdout.split() == ["delivered", "True"], done.stderr


_STOPPED = """
import multiprocessing, sys, time
from optimizer.runtime import interrupt


if __name__ == "__main__":
    with interrupt.ignored_by_children():
        worker = multiprocessing.get_context("spawn").Process(target=time.sleep, args=(60,))
        worker.start()
    print(worker.pid, flush=True)
    interrupt.exit_now()
"""


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] not in (b"Z", b"X")
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads /proc")
def test_an_interrupted_command_leaves_no_worker_running(tmp_path):
    """exit_now kills the workers the command launched, so none of them outlives it (nor,
    still starting, prints a traceback when it finds its parent gone)."""
    import contextlib
    import subprocess
    import time

    from builders import REPO as root

    script = tmp_path / "stopped.py"
    script.write_text(_STOPPED)
    # the worker would inherit the pipes: read the parent's line, then wait for the parent alone
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env={**os.environ, "PYTHONPATH": str(root)})
    pid = int(proc.stdout.readline())
    try:
        assert proc.wait(timeout=120) == interrupt.EXIT_INTERRUPTED
        for _ in range(100):  # SIGKILL is delivered asynchronously
            if not _running(pid):
                break
            time.sleep(0.05)
        assert not _running(pid)
    finally:
        proc.stdout.close()
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("quiet", [False, True])
def test_a_worker_whose_parent_abandoned_the_handshake_says_nothing(quiet):
    """A Ctrl-C between a worker's launch and the parent's write of its instructions closes
    the pipe under it (the case CI once caught: an EOFError traceback after the one line).
    multiprocessing's own command line prints the traceback; ours exits 1 and says nothing."""
    import subprocess
    from multiprocessing import spawn

    from optimizer.runtime.interrupt import quiet_when_abandoned

    read, write = os.pipe()
    os.close(write)  # the parent is gone before it wrote anything
    try:
        tracker_read, tracker_write = os.pipe()
        args = spawn.get_command_line(tracker_fd=tracker_write, pipe_handle=read)
        if quiet:
            args = quiet_when_abandoned(args)
        done = subprocess.run(args, pass_fds=(read, tracker_write), capture_output=True, text=True, timeout=60)
    finally:
        for fd in (read, tracker_read, tracker_write):
            os.close(fd)
    assert done.returncode == 1
    if quiet:
        assert done.stderr == ""
    else:
        assert "EOFError" in done.stderr


def test_other_command_lines_are_left_as_they_are():
    from optimizer.runtime.interrupt import quiet_when_abandoned

    assert quiet_when_abandoned(["python", "-m", "thing", "-c"]) == ["python", "-m", "thing", "-c"]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="forks")
def test_a_fork_in_the_block_starts_deaf_and_the_parent_still_gets_its_ctrl_c():
    """A child forked in ``blocked_for_forks`` has SIGINT blocked from its first instant (its
    parent's handler would raise there); the parent's mask is restored after the block, and
    a Ctrl-C that came during the block is raised (by the end of the block, or at once where
    another thread of the process takes it), not lost."""
    read, write = os.pipe()
    with pytest.raises(KeyboardInterrupt):
        with interrupt.blocked_for_forks():
            pid = os.fork()
            if pid == 0:  # the child: report its mask, then leave without any of pytest's teardown
                os.write(write, b"1" if signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []) else b"0")
                os._exit(0)
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**5):
                pass
    os.waitpid(pid, 0)
    assert os.read(read, 1) == b"1"
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    os.close(read)
    os.close(write)
