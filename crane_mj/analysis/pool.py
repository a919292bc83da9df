"""Worker processes for the commands that run many simulations.

``WorkerPool`` runs calls in a ``concurrent.futures.ProcessPoolExecutor`` and
yields their results as they complete. Calls wait in the pool's own queues
and reach the executor only a worker's worth ahead (``jobs`` + AHEAD in
flight), so that a call submitted with priority while others wait (a case's
figure once its runs are done) starts within AHEAD + 1 calls: the executor's
queue is first in, first out. At the first exception, interrupt or
early exit from its ``with`` block it ends the workers: SIGTERM, then SIGKILL
for any still there a second later, then the executor's shutdown with its
pending calls cancelled. The workers are the ``multiprocessing.active_children()``
that appeared with the pool (public API; no executor internals). Each worker
also asks Linux to SIGKILL it when the parent dies (PR_SET_PDEATHSIG), so that
not even a SIGKILL of the parent leaves one running.

Why the executor and not ``multiprocessing.Pool`` (whose ``terminate()`` is the
one thing the executor lacks, and the children list gives it): a Pool whose
worker dies (a crash in the C library, the OOM killer) loses the task, and
``imap_unordered`` waits for it forever; the executor raises BrokenProcessPool.

Two details keep the end prompt and the parent's exit certain:

* Results and exceptions come back as pickle files in a private folder, and
  only their names through the executor's pipe. Killed while it sends a
  megabyte of signals, a worker leaves half a message in the pipe; the
  executor's thread then waits for the rest forever, and the parent cannot
  exit. A name stays under PIPE_BUF: the pipe takes it whole or not at all.
* While the pool runs, SIGINT and SIGTERM are held and become
  KeyboardInterrupt at the pool's next look (every POLL_S): raised by a signal
  handler between two lock acquisitions inside ``concurrent.futures``, the
  interrupt could leave a lock taken that the executor's thread waits for.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import ctypes
import multiprocessing as mp
import os
import pickle
import shutil
import signal
import sys
import tempfile
import threading
import time
import traceback

from ..errors import warnings_as_lines
from ..io import remove_stale, signals_deferred, temp_tag

_PR_SET_PDEATHSIG = 1
GRACE_S = 1.0  # between SIGTERM and SIGKILL for a worker that lingers
POLL_S = 0.05  # how often a wait looks for a held signal
AHEAD = 1  # calls waiting in the executor beyond one per worker: a worker never waits for the parent


def cpu_count() -> int:
    """The cores this process may run on.

    Returns
    -------
    int
        Its affinity mask's size where the system has one, else os.cpu_count().
    """
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def capped_jobs(requested, n_tasks: int) -> tuple[int, str | None]:
    """How many worker processes to start.

    Parameters
    ----------
    requested : int or None
        ``--jobs`` (None: every core).
    n_tasks : int
        The calls to run.

    Returns
    -------
    (int, str or None)
        The processes, capped at the number of tasks and of cores, and a note
        when a request was capped.
    """
    cores = cpu_count()
    jobs = max(1, min(requested or cores, n_tasks, cores))
    note = None
    if requested and requested > jobs:
        note = f"--jobs {requested} capped at {jobs} ({cores} core{'s' * (cores != 1)}, {n_tasks} runs)"
    return jobs, note


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt in the main thread inside, so that it
    unwinds (workers ended, temporary files removed) as Ctrl-C does; the old
    handler is back afterwards. A SIGTERM the process ignores stays ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGTERM)
    if old is None or old is signal.SIG_IGN:
        yield
        return
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


class WorkerTraceback(Exception):
    """The traceback in the worker, as the ``__cause__`` of the exception it raised."""


def _run_call(box, fn, args):
    """In a worker: run ``fn(*args)`` and leave its result, or its exception
    and traceback, pickled in a file in ``box``; return the file's name, all
    that goes back through the executor's pipe (see the module's docstring)."""
    try:
        outcome = (fn(*args), None)
    except BaseException as exc:  # noqa: BLE001 - handed to the parent, which raises it
        outcome = (exc, traceback.format_exc())
    fd, path = tempfile.mkstemp(dir=box, suffix=".pickle")
    with os.fdopen(fd, "wb") as f:
        try:
            pickle.dump(outcome, f, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # a result or exception that does not pickle
            f.seek(0)
            f.truncate()
            name = getattr(fn, "__qualname__", repr(fn))
            value = outcome[0]
            pickle.dump((RuntimeError(f"{name}: {type(value).__name__}: {value} (not picklable: {exc})"),
                         outcome[1] or traceback.format_exc()), f)
    return path


def _wait_ended(processes, timeout: float) -> list:
    """Wait up to ``timeout`` s for ``processes`` to end; those still running."""
    from multiprocessing.connection import wait

    deadline = time.monotonic() + timeout
    running = {p.sentinel: p for p in processes}
    while running and (left := deadline - time.monotonic()) > 0:
        for sentinel in wait(list(running), left):
            running.pop(sentinel)
    return list(running.values())


def _init_worker(parent_pid):
    # Ctrl-C reaches the whole process group: the parent alone handles it and
    # ends the workers. A forked worker inherits the parent's Python handlers:
    # SIGTERM must kill it again.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # A worker's CraneMJWarnings (a slow MPC solve) cannot reach the caller:
    # they go to stderr as the command line's one-line warnings.
    warnings_as_lines().__enter__()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        if parent_pid is not None and os.getppid() != parent_pid:  # the parent died before prctl
            os._exit(1)


class WorkerPool:
    """``with WorkerPool(jobs) as pool: for i, result in pool.run(calls): ...``

    ``calls`` is a list of ``(function, *args)``; ``run`` yields ``(index,
    result)`` in completion order and raises the first call's exception (the
    worker's own, rebuilt by pickle, its traceback as ``__cause__``). Leaving
    the ``with`` block by an exception, or before every call is done, ends
    every worker first. SIGINT and SIGTERM inside the block raise
    KeyboardInterrupt from ``run`` (or at the block's end).

    Calls can also come while others run: ``submit(fn, *args, priority=...)``
    returns the call's index, and ``results()`` yields ``(index, result)``
    until no call is left, those submitted from its loop's body included.
    Priority calls run before every call waiting without it, in the order
    they came.

    Parameters
    ----------
    jobs : int
        Worker processes (at least one).
    mp_context : multiprocessing context or None
        How to start them (None: the platform's default).
    """

    def __init__(self, jobs: int, mp_context=None):
        self.jobs = max(1, int(jobs))
        self._ctx = mp_context or mp.get_context()
        self._executor = None
        self._waiting = collections.deque()  # (index, fn, args) not yet with the executor
        self._urgent = collections.deque()  # the same, submitted with priority
        self._flight: dict = {}  # future -> index: with the executor, running or about to
        self._count = 0
        self._before: set[int] = set()
        self._held = None
        self._box = None

    def __enter__(self):
        self._held = signals_deferred().__enter__()
        try:
            remove_stale(tempfile.gettempdir(), "crane-mj-pool.")  # what a killed parent left
            self._box = tempfile.mkdtemp(prefix=f"crane-mj-pool.{temp_tag()}.")
            self._before = {p.pid for p in mp.active_children()}
            # A forkserver's workers are the server's children, not ours.
            direct = self._ctx.get_start_method() in ("fork", "spawn")
            self._executor = cf.ProcessPoolExecutor(max_workers=self.jobs, mp_context=self._ctx, initializer=_init_worker,
                                                    initargs=(os.getpid() if direct else None,))
        except BaseException:
            self._close()
            raise
        return self

    def _close(self) -> list:
        if self._box is not None:
            shutil.rmtree(self._box, ignore_errors=True)
            self._box = None
        caught = self._held.take()
        self._held.__exit__(None, None, None)
        return caught

    def _check(self) -> None:
        if self._held.take():
            raise KeyboardInterrupt

    def submit(self, fn, *args, priority: bool = False) -> int:
        """Queue a call while others run.

        Parameters
        ----------
        fn : callable
            A picklable function.
        *args
            Its arguments.
        priority : bool
            Go ahead of every call waiting without.

        Returns
        -------
        int
            Its index in :meth:`results`.
        """
        index = self._count
        self._count += 1
        (self._urgent if priority else self._waiting).append((index, fn, args))
        self._feed()
        return index

    def _feed(self) -> None:
        while (self._urgent or self._waiting) and len(self._flight) < self.jobs + AHEAD:
            index, fn, args = (self._urgent or self._waiting).popleft()
            self._flight[self._executor.submit(_run_call, self._box, fn, args)] = index

    def pending(self) -> int:
        """Calls submitted whose results :meth:`results` has not yielded yet.

        Returns
        -------
        int
        """
        return len(self._flight) + len(self._urgent) + len(self._waiting)

    def results(self):
        """Every submitted call's result, in completion order, until none is left.

        Yields
        ------
        (int, object)
            The call's index and its result.

        Raises
        ------
        Exception
            The first call's exception, as :meth:`run` does.
        """
        while self._flight:
            self._check()
            done, _ = cf.wait(list(self._flight), timeout=POLL_S, return_when=cf.FIRST_COMPLETED)
            for fut in sorted(done, key=self._flight.get):
                self._check()
                index = self._flight.pop(fut)
                value = self._result(fut)
                self._feed()  # before the loop's body: the workers stay busy while it runs
                yield index, value

    def run(self, calls):
        """Submit calls and yield their results as they complete.

        Parameters
        ----------
        calls : list of tuple
            ``(function, *args)`` each.

        Yields
        ------
        (int, object)
            The call's position in ``calls`` and its result.
        """
        if self.pending():
            raise RuntimeError("WorkerPool.run needs an idle pool; use submit() and results() to mix calls")
        base = self._count
        for fn, *args in calls:
            self.submit(fn, *args)
        for index, value in self.results():
            yield index - base, value

    def _result(self, fut):
        path = fut.result()
        with open(path, "rb") as f:
            value, failed = pickle.load(f)
        os.unlink(path)
        if failed is not None:
            raise value from WorkerTraceback(failed)
        return value

    def map(self, calls) -> list:
        """Run calls and return their results in order.

        Parameters
        ----------
        calls : list of tuple
            ``(function, *args)`` each.

        Returns
        -------
        list
            The results in the order of ``calls``.
        """
        out = [None] * len(calls)
        for i, result in self.run(calls):
            out[i] = result
        return out

    def _workers(self):
        return [p for p in mp.active_children() if p.pid not in self._before]

    def stop(self) -> None:
        """Cancel what has not started and end the workers now."""
        self._urgent.clear()
        self._waiting.clear()
        if self._executor is None:
            return
        workers = self._workers()
        for p in workers:
            p.terminate()
        if _wait_ended(workers, GRACE_S):
            for p in workers:
                p.kill()  # a no-op for those that ended
            _wait_ended(workers, GRACE_S)
        # The executor's thread sees its workers gone, fails what was pending
        # and reaps them (our own waits only watch their sentinels, so that no
        # two threads wait for the same child).
        self._executor.shutdown(wait=True, cancel_futures=True)
        self._executor = None

    def __exit__(self, exc_type, exc, tb):
        try:
            idle = not (self._urgent or self._waiting) and all(f.done() for f in self._flight)
            if exc_type is None and idle:
                self._executor.shutdown(wait=True)  # idle workers: they exit at once
                self._executor = None
            else:
                self.stop()
        finally:
            caught = self._close()
        if caught and exc_type is None:
            raise KeyboardInterrupt
        return False
