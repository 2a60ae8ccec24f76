"""The standard figures of a solve, drawn in worker processes beside the solver.

Matplotlib costs about half a second to import and a tenth of a second or more per
figure to draw; on a solve that itself takes two seconds, that is a third of the wall
time. A :class:`FigurePool` started before the solve imports matplotlib and
:mod:`optimizer.figures.plots` in its workers while the main process plans and solves, then
draws the figures in parallel once the Solution exists. The figures are the same as
:func:`optimizer.figures.plots.standard_figures` draws in the calling process.

The workers are spawned (a fresh interpreter each, never a fork of a process that may
hold solver threads), unless the caller asks for forks (``mcsynth moments``, whose worker
runs recursions before it draws, forks once its problem is read). A pool that cannot start,
or a worker that dies, leaves the figures to the calling process: drawing in parallel is a
saving, never a condition of the result.
"""

from __future__ import annotations

import collections
import contextlib
import gc
import logging
import math
import multiprocessing
import os
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING

from optimizer.figures.names import figure_names
from optimizer.runtime.executor import at_low_priority, restore_priority
from optimizer.runtime.interrupt import (
    at_forced_exit,
    blocked_for_forks,
    ignore_in_this_process,
    ignored_by_children,
)

if TYPE_CHECKING:  # the pool starts before the solver's modules are imported
    from optimizer.solution import Solution

log = logging.getLogger(__name__)

#: Workers of a pool by default: the standard figures are five, of similar cost, and the
#: machines this runs on have two cores or more.
DEFAULT_WORKERS = 2

#: [s] CPU time to draw each standard figure of the leap (one process, load 6; a name not
#: here, such as the MP4 animation, counts as the longest): :meth:`FigurePool.figures` asks
#: for the longest first, so that the last figure to start is a short one (on two workers
#: the leap's eight figures end 0.8 s after they are asked for instead of 0.9 s).
DRAW_COST = {"animation.gif": 0.37, "search.png": 0.31, "trajectories.png": 0.27, "forces.png": 0.26,
             "phase_portrait.png": 0.14, "path.png": 0.13, "tension.png": 0.10, "report.html": 0.05}


def _warm() -> int:
    """Import the plotting stack (run once in each worker, while the solver works), at a
    low priority: on two cores the solver's processes come first, the import takes what
    they leave (the figures themselves are drawn at the normal priority, once asked for).
    The garbage collector is off meanwhile and what the import made is frozen after it
    (``gc.freeze``): the modules live as long as the worker, and collecting while they are
    made cost 0.06-0.1 s of the import's 0.6 s of CPU."""
    gc.disable()
    try:
        at_low_priority(_import_plotting)
    finally:
        gc.freeze()
        gc.enable()
    return os.getpid()


def _import_plotting() -> None:
    # matplotlib and the solution's modules: what this module keeps out of the parent's start
    import optimizer.figures.animation  # noqa: F401
    import optimizer.figures.page  # noqa: F401
    import optimizer.figures.plots  # noqa: F401
    import optimizer.figures.poses  # noqa: F401  (the stick figure's pose rules)


def _forked_worker() -> None:
    """A forked worker's initializer: Ctrl-C is the parent's, and the log lines are the
    parent's to write (a spawned worker has no handlers either: it writes warnings only)."""
    ignore_in_this_process()
    logging.getLogger().handlers.clear()


def _draw(name: str, path: str, solution: Solution, baseline: Solution | None,
          tension_limits: tuple[float, float] | None, curves: Sequence[dict] | None,
          animation_speed: float = 1.0, check: dict | None = None) -> str:
    from optimizer.figures.plots import standard_figures  # matplotlib: loaded by the worker, not the parent

    standard_figures(solution, baseline=baseline, tension_limits=tension_limits, curves=curves,
                     animation_speed=animation_speed, check=check)[name](Path(path))
    return name


def spawn_is_safe() -> bool:
    """True where this process's ``__main__`` is the ``mcsynth`` command itself.

    A spawned worker imports the parent's main module before it runs anything; a script
    that calls :func:`optimizer.cli.main.main` without an ``if __name__ == "__main__"`` guard
    would run again in it. The command (the ``mcsynth`` script, ``python -m optimizer.cli``)
    is guarded, so only there are figures drawn by workers by default.
    """
    main = sys.modules.get("__main__")
    if main is None:
        return False
    if getattr(getattr(main, "__spec__", None), "name", None) in ("optimizer.cli.__main__", "optimizer.cli.main"):
        return True
    return Path(getattr(main, "__file__", "") or "").stem in ("mcsynth", "mcsynth-script")


class FigurePool:
    """Worker processes that draw a solve's standard figures.

    Use as a context manager around the solve::

        with FigurePool() as pool:
            solution = solve(...)
            write_result(out, solution, pool.figures(solution, baseline=...))

    :meth:`figures` returns writers for :func:`optimizer.io.output.write_result`; each one
    queues its figure and returns a :class:`PendingFigure`, which ``write_result`` waits
    for before it moves the folder into place.
    """

    def __init__(self, workers: int = DEFAULT_WORKERS, warm: bool = True, start: str = "spawn") -> None:
        """``workers = 0``: no workers, every figure is drawn in the calling process.

        ``start``: how the workers start, ``"spawn"`` (a fresh interpreter) or ``"fork"`` (a
        copy of this process, its modules loaded: for a caller that holds no solver's threads
        and whose work needs its own modules, not the plotting stack's first).

        ``warm``: the workers import the standard figures' plotting stack at once, at a low
        priority (:func:`_warm`); without, a worker takes the work it is given (:meth:`run`)
        from the start, in the order given, and imports what that work needs itself.
        """
        self._workers: list[ProcessPoolExecutor] = []  # one process each, in start order
        self._lock = threading.Lock()
        self._closed = False
        self._jobs: list[Future] = []
        self._queue: collections.deque = collections.deque()  # (draw arguments, Future) not yet given out
        self._busy: set = set()  # workers holding a figure
        self._forget: Callable[[], None] = lambda: None
        self._started: list[ProcessPoolExecutor] = []
        self._pids: list[Future] = []
        if workers < 1:
            return
        # The processes start here, in the calling (main) thread, with SIGINT ignored: a
        # Ctrl-C is this process's to act on (it stops them), not theirs to print about.
        started: list[ProcessPoolExecutor] = []
        with ignored_by_children(), blocked_for_forks() if start == "fork" else contextlib.nullcontext():
            for _ in range(workers):
                try:
                    initializer = _forked_worker if start == "fork" else ignore_in_this_process
                    worker = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context(start),
                                                 initializer=initializer)
                    # starts its process now; it does nothing else (its number: see _hurry)
                    self._pids.append(worker.submit(os.getpid))
                except (OSError, RuntimeError) as exc:  # no processes here: the others (or this process) draw
                    log.info("no further figure worker: %s", exc)
                    break
                started.append(worker)
        self._workers = started
        self._started = list(started)  # for _kill, whatever close() has taken out already
        self._forget = at_forced_exit(self._kill) if started else (lambda: None)
        if not warm and started:
            log.info("%d worker process%s started", len(started), "" if len(started) == 1 else "es")
        elif warm and self._warm_next(started):
            log.info("figures drawn by %d worker process%s", len(started), "" if len(started) == 1 else "es")

    def _warm_next(self, waiting: list[ProcessPoolExecutor]) -> bool:
        """Let the first waiting worker import the plotting stack; when it is done, the next.

        The workers import one after the other, so that on two cores the solver keeps one
        core to itself (two workers importing at once slowed a leap's solve by a third).
        Returns whether this one started.
        """
        with self._lock:
            if self._closed or not waiting:
                return False
            worker = waiting[0]
            try:
                warm = worker.submit(_warm)
            except (BrokenProcessPool, RuntimeError) as exc:
                log.info("no further figure worker: %s", exc)
                if worker in self._workers:
                    self._workers.remove(worker)
                return False

        def warmed(done: Future) -> None:
            if not done.cancelled() and done.exception() is None:  # cancelled: the pool closed
                self._dispatch(worker)  # figures may be waiting already
                self._warm_next(waiting[1:])

        warm.add_done_callback(warmed)
        return True

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.close(abandon=kind is not None and issubclass(kind, KeyboardInterrupt))

    def close(self, abandon: bool = False) -> None:
        """Wait for the figures asked for (not when ``abandon``: after a Ctrl-C), then stop
        the workers at once.

        Nothing else runs in a worker, so one that is idle (or still importing, after a
        solve that ended early) loses nothing; stopping it instead of letting it unwind its
        interpreter saves a tenth of a second, and a bad input is reported without waiting
        for matplotlib to finish importing.
        """
        with self._lock:
            self._closed = True
            workers, self._workers = self._workers, []
            # no worker takes work still queued now: whoever waits for it makes the call
            stranded = [f for *_, f in self._queue]
            self._queue.clear()
        for future in stranded:
            future.set_exception(BrokenProcessPool("the pool closed before a worker took this work"))
        if abandon:
            self._kill()
        for job in [] if abandon else self._jobs:
            try:
                job.result()
            except BaseException:  # noqa: BLE001 - reported by whoever waited for the figure
                pass
        for worker in workers:
            terminate = getattr(worker, "terminate_workers", None)  # Python >= 3.14
            if terminate is not None:
                terminate()
                continue
            for process in list(getattr(worker, "_processes", {}).values()):
                process.terminate()
            worker.shutdown(wait=True, cancel_futures=True)
        self._forget()

    def _kill(self) -> None:
        """Stop every worker at once (the process is being stopped by a Ctrl-C); the figures
        they held fail (BrokenProcessPool) and are not drawn again."""
        for worker in self._started:
            for process in list((getattr(worker, "_processes", None) or {}).values()):
                with contextlib.suppress(OSError, ValueError, AttributeError):
                    process.kill()

    def _submit(self, *args) -> Future | None:
        """Queue a standard figure (the arguments of ``_draw``); see :meth:`_submit_call`."""
        return self._submit_call(_draw, args)

    def _submit_call(self, fn: Callable, args: tuple) -> Future | None:
        """Queue ``fn(*args)`` for the first worker free; None where there is no worker.

        Each worker holds one figure at a time and takes the next from the queue when it
        is done, so the figures spread over the workers by how long they take to draw.
        """
        with self._lock:
            if not self._workers:
                return None
            future: Future = Future()
            self._queue.append((fn, args, future))
            self._jobs.append(future)
            idle = [w for w in self._workers if w not in self._busy]
        for worker in idle:
            self._dispatch(worker)
        return future

    def _dispatch(self, worker: ProcessPoolExecutor) -> None:
        """Give ``worker`` the next queued figure, if it is free and one is waiting."""
        with self._lock:
            if worker in self._busy or not self._queue or worker not in self._workers:
                return
            fn, args, future = self._queue.popleft()
            self._busy.add(worker)
        try:
            inner = worker.submit(fn, *args)
        except (BrokenProcessPool, RuntimeError) as exc:
            # this worker is gone: its figure, and any left when no worker remains, are
            # drawn by whoever waits for them (PendingFigure.result)
            with self._lock:
                self._busy.discard(worker)
                if worker in self._workers:
                    self._workers.remove(worker)
                stranded = [future] + ([f for *_, f in self._queue] if not self._workers else [])
                if not self._workers:
                    self._queue.clear()
                idle = [w for w in self._workers if w not in self._busy]
            for f in stranded:
                f.set_exception(BrokenProcessPool(f"a figure worker failed: {exc}"))
            for other in idle:
                self._dispatch(other)
            return

        def done(finished: Future) -> None:
            with self._lock:
                self._busy.discard(worker)
            # a worker stopped before it began the call cancels it: whoever waits makes it
            error = BrokenProcessPool("the pool closed before a worker began this work") \
                if finished.cancelled() else finished.exception()
            if error is None:
                future.set_result(finished.result())
            else:
                future.set_exception(error)
            self._dispatch(worker)

        inner.add_done_callback(done)

    def figures(self, solution: Solution, baseline: Solution | None = None,
                tension_limits: tuple[float, float] | None = None,
                curves: Sequence[dict] | None = None, animation_speed: float = 1.0,
                check: dict | None = None) -> dict:
        """Writers of the standard figures of ``solution`` (the names and content of
        :func:`optimizer.figures.plots.standard_figures`), drawn by the pool's workers: in
        the order of :data:`DRAW_COST`, the longest first (the order they are asked for)."""
        job = (solution, baseline, tension_limits, [dict(c) for c in curves] if curves else None, animation_speed,
               check)
        self._hurry()

        def writer(name: str):
            def write(path: Path) -> PendingFigure:
                future = self._submit(name, str(path), *job)
                pending = PendingFigure(name, _draw, (name, str(path), *job), future)
                if future is None:
                    log.info("figure %s drawn in this process: no worker", name)
                    pending.result()
                return pending

            return write

        names = sorted(figure_names(solution), key=lambda name: -DRAW_COST.get(name, math.inf))
        return {name: writer(name) for name in names}

    def _hurry(self) -> None:
        """The figures are wanted: a worker still importing the plotting stack at a low
        priority (:func:`_warm`) gets the normal one back, where the system permits."""
        for pid in self._pids:
            if pid.done() and not pid.cancelled() and pid.exception() is None:
                restore_priority(pid.result())

    def run(self, name: str, fn: Callable, *args) -> PendingFigure:
        """``fn(*args)`` in the next free worker (``fn`` and the arguments picklable, ``fn``
        importable by name), queued behind the work asked for before; ``name`` labels it in
        the log. The call is made in this process when :meth:`PendingFigure.result` is asked
        for and no worker could take it."""
        self._hurry()
        return PendingFigure(name, fn, args, self._submit_call(fn, args))

    def take_back(self, pending: PendingFigure) -> bool:
        """Take work asked of :meth:`run` back from the queue if no worker holds it yet: True
        where it was still waiting, and ``pending.result()`` then makes the call in this
        process (which has nothing better to do than take its share)."""
        with self._lock:
            for item in self._queue:
                if item[2] is pending._future:
                    self._queue.remove(item)
                    self._jobs.remove(item[2])
                    pending._future = None
                    return True
        return False


class PendingFigure:
    """Work given to a worker (a figure, or any call of :meth:`FigurePool.run`); :meth:`result`
    waits for it, and makes the call in this process if the worker died or there was none."""

    def __init__(self, name: str, fn: Callable, args: tuple, future: Future | None) -> None:
        self.name, self._fn, self._args, self._future = name, fn, args, future
        self._done = False
        self._value: object = None

    def result(self) -> object:
        """The call's return value (a figure's name for the standard figures)."""
        if not self._done:
            if self._future is not None:
                try:
                    self._value = self._future.result()
                except BrokenProcessPool as exc:
                    log.info("%s done in this process: its worker died (%s)", self.name, exc)
                    self._value = self._fn(*self._args)
            else:
                self._value = self._fn(*self._args)
            self._done = True
        return self._value


