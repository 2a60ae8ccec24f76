"""Running many independent tasks: in this process, on a local process pool, or on Dask.

:func:`run_tasks` takes the tasks as an iterable (read lazily: a sweep of 10^7
cells never lists its tasks), sends them to the workers with a bounded number
in flight, and hands each result to ``on_result(task, result)`` in the driver
process as it arrives (a sweep commits it to its store there). The guarantees
a caller can build on:

* every task's result reaches ``on_result`` exactly once, or the call raises;
* a local worker that dies (killed, out of memory) loses no task: the pool is
  rebuilt and the tasks it held are run again, up to :data:`MAX_POOL_RESTARTS`
  times;
* on Dask, a task whose worker dies is retried (``retries``); a cluster with no
  worker for ``timeout`` seconds ends the call with a one-line
  :class:`~models.errors.SolverError`, as does a scheduler that cannot be
  reached (:func:`connect`);
* Ctrl-C (KeyboardInterrupt) or an error stops the call promptly: a local pool finishes only
  the tasks its workers have begun (keep tasks short), tasks queued on Dask are cancelled.

Dask is imported only when a scheduler is given (the optional "dist" extra).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Hashable, Iterable
from typing import Any

from models.errors import McsynthError, ProblemError, SolverError
from optimizer.runtime.interrupt import ignore_in_this_process

logger = logging.getLogger(__name__)

#: Times a broken process pool is rebuilt before the call gives up.
MAX_POOL_RESTARTS = 5
#: Tasks in flight per local worker (enough to keep a worker busy while the driver stores).
IN_FLIGHT_PER_WORKER = 4
_END = object()


def connect(scheduler: Any, timeout: float = 30.0) -> tuple[Any, bool]:
    """A ``distributed.Client`` for a scheduler address (or the client given).

    Returns
    -------
    (client, whether this call made it: close it when done).

    Raises
    ------
    ProblemError: the address is malformed (``--scheduler``).
    SolverError: Dask is not installed, or no scheduler answers within ``timeout`` [s].
    """
    try:  # Dask (the optional "dist" extra) is loaded only to reach a scheduler
        from distributed import Client
    except ImportError:
        raise SolverError("--scheduler needs Dask: pip install 'mcsynth[dist]'") from None
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout=timeout), True
    except ValueError as exc:
        raise ProblemError("--scheduler", f"is not a scheduler address ({str(exc).splitlines()[0]})") from None
    except (OSError, TimeoutError) as exc:
        raise SolverError(f"cannot reach the Dask scheduler at {scheduler}: {str(exc).splitlines()[0]}") from None


def run_tasks(
    tasks: Iterable[Any],
    evaluate: Callable[[Any], Any],
    on_result: Callable[[Any, Any], None],
    *,
    workers: int = 1,
    client: Any = None,
    timeout: float = 60.0,
    key: Callable[[Any], Hashable] | None = None,
    retries: int = 3,
) -> None:
    """Evaluate every task and hand each result to ``on_result`` (see the module docstring).

    Parameters
    ----------
    tasks: picklable tasks (for a pool or a cluster), read lazily.
    evaluate: a picklable function of one task.
    on_result: called in this process with (task, result).
    workers: local processes; 1 runs every task in this process.
    client: a ``distributed.Client`` (from :func:`connect`): run on its cluster instead.
    timeout: [s] on Dask, how long the cluster may have no worker before the call fails.
    key: on Dask, a unique, deterministic name of a task (default: Dask's own).
    retries: on Dask, runs of a task whose worker died.
    """
    if client is not None:
        _run_dask(tasks, evaluate, on_result, client, timeout, key, retries)
    elif workers > 1:
        _run_pool(tasks, evaluate, on_result, workers)
    else:
        for task in tasks:
            on_result(task, evaluate(task))


class Background:
    """One call run in a forked process while this one goes on (a figure-free overlap of
    two independent pieces of work on two cores); :meth:`result` waits for its answer.

    The call and its arguments are not pickled (the child is a fork of this process), its
    return value is. An exception in the child comes back and is raised by :meth:`result`;
    a child that dies, or a system without fork, gives the call run here instead. Ctrl-C is
    the parent's: the child ignores SIGINT and :meth:`cancel` (or leaving a ``with`` block
    on an error) ends it at once.

    ``deferred``: the fork waits for :meth:`start` (or the first :meth:`result`), so that
    the child starts only once the core it would share is free (the leap's recursion
    baseline: after the search, whose cells take both cores, while the NLP takes one).
    ``nice``: the child's scheduling priority lowered by this much (Linux), so that it takes
    only what this process leaves of the cores; :meth:`hurry` gives it this process's
    priority back where the system permits (see :func:`restore_priority`).
    """

    def __init__(self, fn: Callable[..., Any], *args: Any, deferred: bool = False, nice: int = 0) -> None:
        self._fn, self._args = fn, args
        self._nice = nice
        self._proc = self._conn = None
        self._done: tuple[bool, Any] | None = None
        self._started = False
        if not deferred:
            self.start()

    def start(self) -> None:
        """Fork the child now (once; a no-op where it runs already or has answered)."""
        if self._started:
            return
        self._started = True
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_background_child, args=(child, self._fn, self._args, self._nice),
                                 daemon=True)
        self._proc.start()
        child.close()

    def result(self) -> Any:
        """The call's return value (waited for once, then kept)."""
        if self._done is None:
            self._started = True  # never started: the call runs here, no fork to wait for
            if self._proc is None:
                self._done = (True, self._fn(*self._args))
            else:
                try:
                    self._done = self._conn.recv()
                except (EOFError, OSError):  # the child died: do the work here
                    logger.info("the background worker died; running %s here",
                                getattr(self._fn, "__name__", self._fn))
                    self._stop()
                    self._done = (True, self._fn(*self._args))
                finally:
                    self._stop()
        ok, value = self._done
        if not ok:
            raise value
        return value

    def ready(self, timeout: float = 0.0) -> bool:
        """Whether the answer is in (:meth:`result` returns at once), waiting up to ``timeout`` s
        for a running child. False for a call no child runs (deferred and not started, or no
        fork here): :meth:`result` would run it in this process."""
        if self._done is not None:
            return True
        if self._proc is None:
            return False
        return bool(self._conn.poll(max(timeout, 0.0)))

    def hurry(self) -> None:
        """The answer is wanted now: a child started at a lowered priority gets this
        process's back, where the system permits."""
        if self._proc is not None and self._nice:
            restore_priority(self._proc.pid)

    def cancel(self) -> None:
        self._started = True  # a deferred call cancelled before it started never starts
        if self._proc is not None:
            self._stop()

    def _stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.is_alive():
            proc.terminate()
        proc.join()
        self._conn.close()

    def __enter__(self) -> Background:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.cancel()


class Helper:
    """A forked process that runs ``fn(*args, job)`` for one job at a time, sent to it while
    this process does its own share (the search's second core over several stages: one
    fork for all of them, about 25 ms each saved, and no stage too small to split).

    As :class:`Background`: the arguments are the fork's own (not pickled), each job and
    its answer are; an exception in the child is raised by :meth:`result`; a child that
    dies, or a system without fork, gives the job run here. The child ignores SIGINT and
    ends when this process closes its end of the pipe (:meth:`close`, leaving a ``with``
    block, or this process's exit).
    """

    def __init__(self, fn: Callable[..., Any], *args: Any) -> None:
        self._fn, self._args = fn, args
        self._proc = self._conn = None
        self._job: Any = None
        self._pending = False
        if "fork" in multiprocessing.get_all_start_methods():
            ctx = multiprocessing.get_context("fork")
            self._conn, child = ctx.Pipe(duplex=True)
            self._proc = ctx.Process(target=_helper_child, args=(child, self._conn, fn, args), daemon=True)
            self._proc.start()
            child.close()

    def submit(self, job: Any) -> None:
        """Send one job (the previous one's answer must have been read)."""
        if self._pending:
            raise RuntimeError("Helper.submit before the previous job's result was read")
        self._job, self._pending = job, True
        if self._conn is not None:
            try:
                self._conn.send(job)
            except (OSError, ValueError):  # the child is gone: result() runs the job here
                self._stop()

    def ready(self) -> bool:
        """Whether the answer to the job submitted last is waiting to be read (:meth:`result`
        returns at once); True where there is no child (:meth:`result` runs the job here)."""
        if not self._pending:
            return False
        if self._conn is None:
            return True
        try:
            return self._conn.poll()
        except (OSError, ValueError):  # the child is gone: result() runs the job here
            return True

    def result(self) -> Any:
        """The answer to the job submitted last (raised where it raised)."""
        if not self._pending:
            raise RuntimeError("Helper.result without a job")
        self._pending = False
        job, self._job = self._job, None
        if self._conn is None:
            return self._fn(*self._args, job)
        try:
            ok, value = self._conn.recv()
        except (EOFError, OSError):  # the child died: do the work here
            logger.info("the helper process died; running %s here", getattr(self._fn, "__name__", self._fn))
            self._stop()
            return self._fn(*self._args, job)
        if not ok:
            raise value
        return value

    def close(self) -> None:
        """End the child (at once: a job it is running is dropped)."""
        self._pending = False
        self._stop()

    def _stop(self) -> None:
        proc, self._proc = self._proc, None
        conn, self._conn = self._conn, None
        if conn is not None:
            conn.close()
        if proc is not None:
            if proc.is_alive():
                proc.terminate()
            proc.join()

    def __enter__(self) -> Helper:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _helper_child(conn: Any, parents_end: Any, fn: Callable[..., Any], args: tuple) -> None:
    ignore_in_this_process()
    parents_end.close()  # so that this process sees the end of the pipe when the parent closes its own
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            break
        try:
            out = (True, fn(*args, job))
        except BaseException as exc:  # noqa: BLE001 - handed to the parent, raised there
            out = (False, exc)
        try:
            conn.send(out)
        except Exception as exc:  # an answer that does not pickle: the parent sees the child end
            logger.info("the helper's answer could not be sent: %s", exc)
            break
    conn.close()


def _background_child(conn: Any, fn: Callable[..., Any], args: tuple, nice: int = 0) -> None:
    ignore_in_this_process()
    if nice and hasattr(os, "nice"):
        with contextlib.suppress(OSError):
            os.nice(nice)
    try:
        out = (True, fn(*args))
    except BaseException as exc:  # noqa: BLE001 - handed to the parent, raised there
        out = (False, exc)
    try:
        conn.send(out)
    except Exception as exc:  # an answer that does not pickle: the parent runs the call itself
        logger.info("the background answer could not be sent: %s", exc)
    finally:
        conn.close()


def at_low_priority(fn: Callable[..., Any], *args: Any, nice: int = 10) -> Any:
    """``fn(*args)`` in a thread of this process whose scheduling priority is lowered by
    ``nice`` (Linux: a thread's own; elsewhere the call runs as it is), waited for here.

    For work that may as well use a core no one else wants (a figure worker importing the
    plotting stack while the solver computes): the thread gives way to every process of
    normal priority, and the rest of this process keeps its own priority (a thread's nice
    value cannot be raised back without privileges, so the work gets a thread of its own).
    An exception in the call is raised here.
    """
    if not sys.platform.startswith("linux") or not hasattr(os, "setpriority"):
        return fn(*args)
    out: list[Any] = []

    def run() -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), min(19, os.getpriority(
                os.PRIO_PROCESS, 0) + nice))
        except OSError as exc:  # not permitted here: the work runs at the normal priority
            logger.info("no lower priority for %s: %s", getattr(fn, "__name__", fn), exc)
        try:
            out.append((True, fn(*args)))
        except BaseException as exc:  # noqa: BLE001 - raised in the calling thread
            out.append((False, exc))

    thread = threading.Thread(target=run, name="low-priority", daemon=True)
    thread.start()
    thread.join()
    ok, value = out[0]
    if not ok:
        raise value
    return value


def restore_priority(pid: int) -> None:
    """Give each thread of process ``pid`` that :func:`at_low_priority` lowered this
    thread's priority back (Linux), once its work is wanted now (a figure worker still
    importing when the figures are asked for). Raising a priority needs a privilege or
    an allowance (``RLIMIT_NICE``) most systems do not give: there the threads keep theirs."""
    if not sys.platform.startswith("linux"):
        return
    own = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except (OSError, ValueError):  # gone already, or no /proc here
        return
    for tid in tids:
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) > own:
                os.setpriority(os.PRIO_PROCESS, tid, own)
        except OSError:  # ended meanwhile, or not permitted: it keeps its priority
            pass


def _pool(workers: int) -> cf.ProcessPoolExecutor:
    methods = multiprocessing.get_all_start_methods()
    # fork starts a worker in milliseconds with every module already imported.
    ctx = multiprocessing.get_context("fork" if "fork" in methods else None)
    # Ctrl-C reaches every process of the terminal's group: the driver stops the pool, so a
    # worker neither stops half-way on its own nor prints a traceback
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=ignore_in_this_process)


def _run_pool(tasks: Iterable[Any], evaluate, on_result, workers: int) -> None:
    source = iter(tasks)
    pending: deque = deque()  # tasks taken back from a broken pool, run first
    restarts = 0
    while True:
        pool = _pool(workers)
        inflight: dict[cf.Future, Any] = {}
        broken = stopping = False
        try:
            while True:
                while len(inflight) < IN_FLIGHT_PER_WORKER * workers:
                    task = pending.popleft() if pending else next(source, _END)
                    if task is _END:
                        break
                    try:
                        inflight[pool.submit(evaluate, task)] = task
                    except cf.process.BrokenProcessPool:  # a worker died since the last wait
                        pending.appendleft(task)
                        broken = True
                        break
                if broken or not inflight:
                    break
                done, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    task = inflight.pop(fut)
                    try:
                        result = fut.result()
                    except cf.process.BrokenProcessPool:
                        pending.appendleft(task)
                        broken = True
                        continue
                    on_result(task, result)
                if broken:
                    break
        except BaseException:
            stopping = True  # Ctrl-C or an error: the tasks still running are not wanted
            raise
        finally:
            if broken:
                pending.extendleft(inflight.values())
                inflight.clear()
            # Stopping, the tasks a worker has begun (at most two a worker) are let finish:
            # ending a worker half-way through sending its result would hang the pool's reader.
            pool.shutdown(wait=stopping or not broken, cancel_futures=True)
        if not broken:
            return
        restarts += 1
        logger.warning("a worker died; %d tasks go to a new pool (restart %d)", len(pending), restarts)
        if restarts > MAX_POOL_RESTARTS:
            raise SolverError(f"workers died {restarts} times; the tasks not finished were not run "
                              "(every finished result was kept: rerun to resume)")


def _workers_of(client: Any) -> dict:
    try:
        return client.scheduler_info().get("workers", {})
    except Exception:  # the scheduler went away: as good as no worker
        return {}


def _run_dask(tasks: Iterable[Any], evaluate, on_result, client: Any, timeout: float, key, retries: int) -> None:
    def no_worker_for(since: float) -> SolverError:
        return SolverError(f"the Dask cluster at {client.scheduler.address} has had no worker for {since:.0f} s; "
                           "every finished result is kept: start workers and rerun to resume")

    start = time.monotonic()
    while not _workers_of(client):
        if time.monotonic() - start >= timeout:
            raise no_worker_for(timeout)
        time.sleep(min(0.2, timeout))
    threads = sum(int(w.get("nthreads", 1)) for w in _workers_of(client).values()) or 1
    limit = max(8, IN_FLIGHT_PER_WORKER * threads)
    inflight: dict[Any, tuple[Any, Any]] = {}
    try:
        _dask_loop(iter(tasks), evaluate, on_result, client, timeout, key, retries, limit, inflight, no_worker_for)
    finally:  # stopped (Ctrl-C, an error): what is still queued on the cluster is not wanted
        if inflight:
            with contextlib.suppress(Exception):  # a scheduler gone away has nothing left to cancel
                client.cancel([f for f, _ in inflight.values()])


def _dask_loop(source, evaluate, on_result, client, timeout, key, retries, limit, inflight, no_worker_for) -> None:
    from distributed import wait  # the optional "dist" extra; connect() has loaded it

    idle_since: float | None = None
    poll = min(1.0, max(0.05, timeout / 10))
    while True:
        while len(inflight) < limit:
            task = next(source, _END)
            if task is _END:
                break
            kw = {} if key is None else {"key": key(task)}
            fut = client.submit(evaluate, task, retries=retries, pure=False, **kw)
            inflight[fut.key] = (fut, task)
        if not inflight:
            return
        try:
            done, _ = wait([f for f, _ in inflight.values()], timeout=poll, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        if not done:
            if _workers_of(client):
                idle_since = None
            else:
                idle_since = idle_since or time.monotonic()
                if time.monotonic() - idle_since >= timeout:
                    raise no_worker_for(time.monotonic() - idle_since)
            continue
        idle_since = None
        for fut in done:
            _, task = inflight.pop(fut.key)
            try:
                result = fut.result()
            except McsynthError:
                raise
            except Exception as exc:  # a task that failed on every retry, or was cancelled
                first = str(exc).splitlines()[0] if str(exc) else ""
                raise SolverError(f"a Dask task failed: {type(exc).__name__}: {first} (every finished result is "
                                  "kept: rerun to resume)") from None
            on_result(task, result)
            fut.release()
