"""One call beside the main work (optimizer/runtime/executor.py): Background and at_low_priority."""

from __future__ import annotations

import os
import sys
import threading
import time

import pytest

from optimizer.runtime.executor import Background, at_low_priority


def _pid_and_sum(values):
    return os.getpid(), sum(values)


def _fails():
    raise ValueError("bad cell")


def test_a_background_call_runs_in_another_process_and_answers_here():
    with Background(_pid_and_sum, [1, 2, 3]) as later:
        pid, total = later.result()
    assert total == 6
    assert pid != os.getpid() or "fork" not in __import__("multiprocessing").get_all_start_methods()
    assert later.result() == (pid, 6)  # kept, not asked again


def test_a_deferred_call_forks_only_when_started():
    later = Background(_pid_and_sum, [4, 5], deferred=True)
    assert later._proc is None  # nothing runs yet
    later.start()
    later.start()  # once
    pid, total = later.result()
    assert total == 9 and pid != os.getpid()


def test_a_deferred_call_never_started_runs_here_when_asked():
    later = Background(_pid_and_sum, [7], deferred=True)
    assert later.result() == (os.getpid(), 7)
    later.start()  # answered already: no fork
    assert later._proc is None


def test_a_cancelled_deferred_call_never_starts():
    later = Background(_pid_and_sum, [1], deferred=True)
    later.cancel()
    later.start()
    assert later._proc is None


def test_an_error_in_the_background_is_raised_by_result():
    with Background(_fails) as later, pytest.raises(ValueError, match="bad cell"):
        later.result()


def _sleep_pid(seconds):
    time.sleep(seconds)
    return os.getpid()


@pytest.mark.skipif("fork" not in __import__("multiprocessing").get_all_start_methods(), reason="no fork")
def test_ready_waits_for_a_running_child_and_not_for_a_call_never_forked():
    with Background(_sleep_pid, 0.3) as later:
        assert not later.ready()  # still sleeping
        assert later.ready(timeout=20.0)
        assert later.result() != os.getpid()
        assert later.ready()  # kept
    deferred = Background(_sleep_pid, 0.0, deferred=True)
    assert not deferred.ready(timeout=0.1)  # no child: result() would run it here
    deferred.cancel()


@pytest.mark.skipif("fork" not in __import__("multiprocessing").get_all_start_methods(), reason="no fork")
def test_cancel_stops_a_call_still_running():
    later = Background(_sleep_pid, 60.0)
    proc = later._proc
    started = time.perf_counter()
    later.cancel()
    assert time.perf_counter() - started < 30.0 and not proc.is_alive()


def _nice_and_thread():
    return os.getpriority(os.PRIO_PROCESS, 0), threading.get_native_id()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a thread's own priority is Linux's")
def test_low_priority_work_runs_in_a_thread_of_its_own_at_a_higher_nice_value():
    before = os.getpriority(os.PRIO_PROCESS, 0)
    nice, tid = at_low_priority(_nice_and_thread, nice=5)
    assert tid != threading.get_native_id()
    assert nice == min(19, before + 5)
    assert os.getpriority(os.PRIO_PROCESS, 0) == before  # this thread keeps its own


def test_an_error_in_low_priority_work_is_raised_here():
    with pytest.raises(ValueError, match="bad cell"):
        at_low_priority(_fails)


def _lowered_then_wait(ready, release):
    ready.set()
    release.wait(10)
    return os.getpriority(os.PRIO_PROCESS, 0)


@pytest.mark.skipif(not sys.platform.startswith("linux") or os.geteuid() != 0,
                    reason="raising a priority back needs a privilege (here: root)")
def test_a_lowered_thread_gets_its_priority_back_where_permitted():
    from optimizer.runtime.executor import restore_priority

    ready, release = threading.Event(), threading.Event()
    out = []
    thread = threading.Thread(target=lambda: out.append(at_low_priority(_lowered_then_wait, ready, release, nice=7)))
    thread.start()
    ready.wait(10)
    restore_priority(os.getpid())
    release.set()
    thread.join(10)
    assert out == [os.getpriority(os.PRIO_PROCESS, 0)]


def test_restoring_the_priority_of_a_process_that_is_gone_does_nothing():
    from optimizer.runtime.executor import restore_priority

    restore_priority(2**22 + 12345)  # no such process


# -- Helper: one forked process for many jobs ------------------------------------------------


def _pid_and_scaled(factor, values):
    if values == "fail":
        raise ValueError("bad cell")
    return os.getpid(), [factor * v for v in values]


def _sleep_then_scaled(seconds, values):
    if os.getpid() != _PARENT:
        time.sleep(seconds)
    return os.getpid(), values


_PARENT = os.getpid()


forks = pytest.mark.skipif("fork" not in __import__("multiprocessing").get_all_start_methods(), reason="no fork")


@forks
def test_a_helper_answers_many_jobs_from_one_process_of_its_own():
    from optimizer.runtime.executor import Helper

    with Helper(_pid_and_scaled, 3) as helper:
        pids = set()
        for job in ([1, 2], [], [5]):
            helper.submit(job)
            pid, out = helper.result()
            pids.add(pid)
            assert out == [3 * v for v in job]
        proc = helper._proc
    assert pids != {os.getpid()} and len(pids) == 1  # one fork, kept
    assert not proc.is_alive()  # leaving the block ends it


@forks
def test_an_error_in_a_helper_job_is_raised_here_and_the_helper_goes_on():
    from optimizer.runtime.executor import Helper

    with Helper(_pid_and_scaled, 2) as helper:
        helper.submit("fail")
        with pytest.raises(ValueError, match="bad cell"):
            helper.result()
        helper.submit([4])
        assert helper.result()[1] == [8]


@forks
def test_a_helper_that_dies_gives_its_job_to_this_process():
    from optimizer.runtime.executor import Helper

    with Helper(_pid_and_scaled, 1) as helper:
        helper.submit([1])
        assert helper.result()[0] != os.getpid()
        helper._proc.terminate()  # killed between two jobs
        helper._proc.join()
        helper.submit([1, 2])
        assert helper.result() == (os.getpid(), [1, 2])  # the child is gone: run here
        helper.submit([3])
        assert helper.result() == (os.getpid(), [3])  # and from then on


@forks
def test_a_helper_killed_during_a_job_gives_it_to_this_process():
    from optimizer.runtime.executor import Helper

    with Helper(_sleep_then_scaled, 0.5) as helper:
        helper.submit([2])
        helper._proc.terminate()
        assert helper.result() == (os.getpid(), [2])


@forks
def test_a_helper_says_when_its_answer_is_waiting():
    from optimizer.runtime.executor import Helper

    with Helper(_sleep_then_scaled, 0.3) as helper:
        assert not helper.ready()  # no job
        helper.submit([5])
        assert not helper.ready()  # asleep in the child
        for _ in range(200):
            if helper.ready():
                break
            time.sleep(0.01)
        assert helper.ready()
        pid, out = helper.result()
        assert pid != os.getpid() and out == [5] and not helper.ready()
        helper._proc.terminate()
        helper._proc.join()
        helper.submit([6])
        assert helper.ready()  # the child is gone: result() answers here, at once
        assert helper.result() == (os.getpid(), [6])


def test_a_helper_job_asked_for_twice_or_never_sent_is_an_error():
    from optimizer.runtime.executor import Helper

    with Helper(_pid_and_scaled, 1) as helper:
        with pytest.raises(RuntimeError):
            helper.result()
        helper.submit([1])
        with pytest.raises(RuntimeError):
            helper.submit([2])
        assert helper.result()[1] == [1]


def _own_nice():
    return os.getpriority(os.PRIO_PROCESS, 0)


def _nice_after(ready_path, release_path):
    import pathlib

    pathlib.Path(ready_path).write_text(str(os.getpriority(os.PRIO_PROCESS, 0)))
    for _ in range(1000):
        if pathlib.Path(release_path).exists():
            break
        time.sleep(0.01)
    return os.getpriority(os.PRIO_PROCESS, 0)


@forks
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux priorities")
def test_a_background_call_at_a_lower_priority_and_hurried(tmp_path):
    before = os.getpriority(os.PRIO_PROCESS, 0)
    with Background(_own_nice, nice=4) as later:
        assert later.result() == min(19, before + 4)
    assert os.getpriority(os.PRIO_PROCESS, 0) == before  # this process keeps its own
    if os.geteuid() != 0:
        return  # raising a priority back needs a privilege (here: root)
    ready, release = tmp_path / "ready", tmp_path / "release"
    with Background(_nice_after, str(ready), str(release), nice=6) as later:
        for _ in range(1000):
            if ready.exists() and ready.read_text():
                break
            time.sleep(0.01)
        assert int(ready.read_text()) == min(19, before + 6)
        later.hurry()
        release.write_text("go")
        assert later.result() == before
