"""Ctrl-C handling (optimizer/interrupt.py): a swallowed KeyboardInterrupt is raised again."""

from __future__ import annotations

import os
import signal
import sys

import pytest

from optimizer import interrupt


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
import os, signal, subprocess, sys
from optimizer import interrupt
code = "import signal; print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN)"
try:
    with interrupt.ignored_by_children():
        child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        os.kill(os.getpid(), signal.SIGINT)
    for _ in range(10**6):
        pass
    print("lost")
except KeyboardInterrupt:
    print("delivered")
print(child.communicate(timeout=60)[0].strip())
"""


def test_children_started_in_the_window_ignore_ctrl_c_and_the_parent_still_gets_it():
    """In a process whose only thread is the main one (the command as its figure workers
    start; in a process with other threads a Ctrl-C in the window may be lost to them)."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", _WINDOW], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(root)})
    assert done.stdout.split() == ["delivered", "True"], done.stderr
