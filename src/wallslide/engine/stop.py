"""Stopping a run that never ends: a flag the compiled kernels read, and kernels on worker threads.

Every call of the engine has a stop flag (an int64 array of one entry, ``SolverSettings.stop``,
made by :func:`new_flag`) that its kernels read with :func:`wallslide._jit.read_flag` at the start
of each run and then every ``STOP_CHECK_INTERVAL`` (:mod:`wallslide.layout`) integrator steps
(continuous mode) or controller samples (digital mode, flights): a few milliseconds of work. A flag
that is not 0 ends the run at the time it has reached, with status ``interrupted`` (1) or
``wall_time_exceeded`` (2); its later output samples stay NaN, as after any stop.

Who sets it:

- the wall-clock budget ``engine.max_wall_seconds``: the calling thread waits for the kernels with
  that timeout (counted once the kernel is compiled or loaded from its cache) and then sets the
  flag; the runs end with status ``wall_time_exceeded`` and the result is returned as usual;
- SIGINT and SIGTERM (or anything that raises in the waiting thread, such as the command line's
  SIGTERM handler): the kernels run on worker threads (they release the GIL) while the calling
  thread waits interruptibly, so the signal's ``KeyboardInterrupt`` reaches it at once. It sets the
  flag of every call in progress, waits up to :data:`GRACE_SECONDS` for the kernels to return, and
  re-raises the exception: Ctrl-C stops a script, and every clean-up (output locks, temporaries) runs;
- :func:`request_stop`, from any thread: every run in progress ends with status ``interrupted``.

A part that loops forever inside one call (a plug-in law that never returns) cannot read the flag,
so its kernel never returns. The waiting thread then gives up on it after :data:`GRACE_SECONDS`: a
signal's exception goes on (the worker, a daemon thread, is left running and
:func:`stuck_kernels` names it; the command line ends the process with ``os._exit`` once its
clean-up is done), and an expired budget raises :class:`KernelStuck`.
"""

from __future__ import annotations

import atexit
import contextvars
import itertools
import os
import queue
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import KernelStuck
from ..layout import STOP_INTERRUPTED, STOP_NONE, STOP_WALL_TIME

__all__ = ["GRACE_SECONDS", "KernelStuck", "new_flag", "request_stop", "run_supervised", "stuck_kernels"]

#: how long the waiting thread waits, after setting the flag, for the kernels to return (s)
GRACE_SECONDS = 0.5

_LOCK = threading.Lock()
_ACTIVE: dict[int, NDArray[np.int64]] = {}  # the flags of the calls in progress
_STUCK: dict[int, str] = {}  # kernels that did not return after a stop request and still run, by call
_CALLS = itertools.count()  # numbers the calls of run_supervised (the keys of _STUCK)




def new_flag() -> NDArray[np.int64]:
    """A fresh stop flag (0: go on)."""
    return np.zeros(1, dtype=np.int64)


def request_stop(code: int = STOP_INTERRUPTED) -> None:
    """Stop every run in progress in this process (status ``interrupted``; ``code`` 2: ``wall_time_exceeded``)."""
    with _LOCK:
        flags = list(_ACTIVE.values())
    for flag in flags:
        if flag[0] == STOP_NONE:
            flag[0] = code


def stuck_kernels() -> tuple[str, ...]:
    """The kernels left running after a stop request (they loop inside one call of a part); a kernel that
    returns at last (its part's call ended) is no longer named."""
    with _LOCK:
        return tuple(_STUCK.values())


class _Pool:
    """Worker threads kept from call to call (daemon threads, started when none is idle): handing a kernel
    call to a thread that already waits costs one wake-up, where a new thread per call costs its start-up
    and two more (a single warm run of ``piecewise`` is about 10 ms, and the hand-off was a good part of its
    spread on a loaded machine). A worker whose call never returns (a part that loops) is simply never idle
    again; the next call starts another. A worker counts itself idle before it runs the task's ``then``
    (which tells the caller the task is done), so a caller's next call always finds it idle."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._tasks: queue.SimpleQueue[tuple[Callable[[], None], Callable[[], None]] | None] = queue.SimpleQueue()
        self._idle = 0
        self._started = 0

    def close(self) -> None:
        """At the interpreter's exit: every idle worker returns (a worker stuck in a part's call stays, as a
        daemon), so that no idle thread is left waiting while the interpreter finalises."""
        with self._lock:
            n = self._started
        for _ in range(n):
            self._tasks.put(None)

    def submit(self, task: Callable[[], None], then: Callable[[], None]) -> None:
        """Run ``task``, then ``then`` (neither may raise), on an idle worker, or on a new one."""
        with self._lock:
            if self._idle:
                self._idle -= 1
                start = False
            else:
                start = True
                self._started += 1
        self._tasks.put((task, then))
        if start:
            threading.Thread(target=self._work, daemon=True, name="wallslide-kernel").start()

    def _work(self) -> None:
        while True:
            item = self._tasks.get()
            if item is None:
                return
            task, then = item
            try:
                task()
            finally:
                with self._lock:
                    self._idle += 1
                then()


_POOL = _Pool()


def _new_pool() -> None:  # a forked child has none of its parent's threads (multiprocessing, Dask's fork)
    global _POOL
    _POOL = _Pool()


os.register_at_fork(after_in_child=_new_pool)
atexit.register(lambda: _POOL.close())


def _run_tasks(tasks: Sequence[Callable[[], None]], workers: int, failures: list[BaseException],
               context: contextvars.Context) -> None:
    """``tasks`` on up to ``workers`` threads (this one and pooled workers; inline for one), until they are
    done or one failed, each in a copy of the caller's ``context`` (numpy's error state lives there:
    plain-Python kernels keep it)."""
    lock = threading.Lock()
    pending = iter(tasks)

    def work() -> None:
        while True:
            with lock:
                task = None if failures else next(pending, None)
            if task is None:
                return
            try:
                context.copy().run(task)
            except BaseException as err:  # noqa: BLE001 - handed to the waiting thread
                with lock:
                    failures.append(err)

    helpers = min(workers, len(tasks)) - 1
    if helpers <= 0:
        work()
        return
    finished = threading.Semaphore(0)
    for _ in range(helpers):
        _POOL.submit(work, then=finished.release)
    work()
    for _ in range(helpers):
        finished.acquire()


def _left_stuck(key: int, done: threading.Event, label: str) -> bool:
    """Name the call ``key`` stuck if it has still not finished (False: it just has)."""
    with _LOCK:
        if done.is_set():
            return False
        _STUCK[key] = label
        return True


def run_supervised(stages: Sequence[Sequence[Callable[[], None]]], workers: int, flag: NDArray[np.int64],
                   max_wall_seconds: float, label: str, compiling: Callable[[], bool] = lambda: False) -> None:
    """Run ``stages`` (each a list of kernel calls, run on up to ``workers`` threads; a stage starts when
    the one before has finished) on daemon worker threads while this thread waits, with the budget
    ``max_wall_seconds`` (s) and the stop flag ``flag`` (see the module's docstring); the threads are kept
    from call to call (:class:`_Pool`). ``label`` names the
    kernels in messages. An exception of a kernel call is raised here. The budget counts from the
    moment ``compiling()`` turns False (numba compiling the kernel, or loading it from its cache: that
    cannot be stopped, and is no loop of a part)."""
    failures: list[BaseException] = []
    done = threading.Event()
    context = contextvars.copy_context()
    key = next(_CALLS)

    def drive() -> None:
        for stage in stages:
            _run_tasks(stage, workers, failures, context)
            if failures:
                return

    def finish() -> None:  # under the lock, so a call is named stuck only while it has not finished
        with _LOCK:
            _STUCK.pop(key, None)
            done.set()

    with _LOCK:
        _ACTIVE[key] = flag
    try:
        _POOL.submit(drive, then=finish)
        try:
            while compiling() and not done.wait(0.05):
                pass
            deadline = time.monotonic() + max_wall_seconds
            while not done.wait(timeout=min(max(0.0, deadline - time.monotonic()), 1e6)):
                if time.monotonic() >= deadline:
                    if flag[0] == STOP_NONE:
                        flag[0] = STOP_WALL_TIME
                    if not done.wait(GRACE_SECONDS) and _left_stuck(key, done, label):
                        raise KernelStuck(
                            f"{label}: the run did not stop within {GRACE_SECONDS:g} s of its wall-clock budget "
                            f"engine.max_wall_seconds = {max_wall_seconds:g} s: a part loops inside one call (its "
                            "thread is left running)")
                    break
        except KernelStuck:
            raise
        except BaseException:  # a signal's KeyboardInterrupt (or the CLI's SIGTERM): stop, then let it go on
            request_stop(STOP_INTERRUPTED)
            try:
                finished = done.wait(GRACE_SECONDS)
            except BaseException:  # noqa: BLE001 - a second Ctrl-C: give up waiting
                finished = False
            if not finished:
                _left_stuck(key, done, label)
            raise
    finally:
        with _LOCK:
            _ACTIVE.pop(key, None)
    if failures:
        raise failures[0]

