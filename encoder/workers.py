"""The ``--jobs`` worker processes (issue 15, item 2): forked, fed task indices over pipes.

The work a worker does is a closure over the model (a segment, a candidate precision, the
vertex order's twin), registered before the fork so that every worker inherits it
(:func:`forked_workers`; never pickled); only the task indices go out and the results come
back pickled.  :func:`ordered_map` and :func:`segments` give the results in order,
:func:`in_fork` runs one task beside the caller's own work,
:mod:`famc.encoder.segment_search` schedules the segments' candidates.  When to use a pool
(:data:`~famc.encoder.parallel.POOL_MIN_WORK`, the jobs of the encode) and when a fork is
safe (none of our threads alive) is :mod:`famc.encoder.parallel`'s.

Ctrl-C reaches the workers too (same process group): they ignore SIGINT and
die on SIGTERM, the parent's :class:`~famc.bitstream.tool.Interrupted`
terminates and joins the pool, so nothing is left behind.  An error in a
worker is raised again in the parent as the same exception, so the command
line prints the same one line.
"""
from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import pickle
import signal
import threading
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Iterator

import numpy as np

from famc.encoder import parallel

#: The tasks of the running pools by token, inherited by their forked workers (never pickled).
_TASKS: dict[int, Callable[[int], Any]] = {}
_TOKENS = itertools.count()


class Forked:
    """What :func:`in_fork` runs: :meth:`result` is its return value, waited for (or,
    serially, computed) when first asked."""

    def __init__(self, task: Callable[[], Any], workers: "_Workers | None") -> None:
        self._task, self._workers, self._done = task, workers, None
        self.closed = False             # the block has ended: a result not asked for is gone

    def result(self) -> Any:
        if self._done is None:
            if self.closed:             # for every number of jobs alike (a worker is gone)
                raise RuntimeError("in_fork's result was asked for after its block ended")
            self._done = (True, self._task()) if self._workers is None else _first_result(self._workers)
        ok, value = self._done
        if not ok:
            raise value
        return value


@contextlib.contextmanager
def in_fork(task: Callable[[], Any], *, work: int) -> Iterator[Forked]:
    """Run ``task()`` in a forked worker process while the ``with`` block runs (``--jobs`` 2
    or more, ``work`` vertex-frames from :data:`~famc.encoder.parallel.POOL_MIN_WORK`);
    serially it runs when the block first asks for the yielded :class:`Forked`'s
    ``result()``, or never.

    For a price the block may need beside one it computes itself (the vertex order's: the
    two layouts' first segments, the second only when the payloads are close).  ``task``
    reaches the worker through fork, its result comes back pickled; its error is raised by
    ``result()``, as serially.  A result not asked for by the end of the block is not
    waited for: the worker is terminated.
    """
    with forked_workers(lambda _: task(), 1 if pool_size(parallel.current_jobs(), 2, work) else 0) as workers:
        if workers is not None:
            workers.submit(0)
        forked = Forked(task, workers)
        try:
            yield forked
        finally:
            forked.closed = True


def _first_result(workers: _Workers) -> tuple[bool, Any]:
    while True:
        done = workers.collect()
        if done:
            return done[0][1]


#: Held back while workers are forked: until a worker has its own handlers it would run the
#: parent's (SIGTERM raises Interrupted), printing a traceback when terminated at start-up.
_STOPS = {signal.SIGINT, signal.SIGTERM}


def _worker_signals() -> None:
    """A worker leaves Ctrl-C to the parent and dies quietly when the parent terminates it;
    the stops held back across the fork (:data:`_STOPS`) are let through only then."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOPS)


def _run(token: int, index: int) -> tuple[bool, Any]:
    """Task ``index`` of pool ``token`` in a worker: ``(True, result)`` or ``(False, the exception)``.

    An exception that would not survive pickling (the parent could not raise
    it) is sent as a RuntimeError naming it.
    """
    try:
        return True, _TASKS[token](index)
    except BaseException as exc:        # noqa: BLE001 — every failure must reach the parent
        try:
            pickle.loads(pickle.dumps(exc))
            return False, exc
        except Exception:               # noqa: BLE001
            return False, RuntimeError(f"{type(exc).__name__}: {exc}")


@contextlib.contextmanager
def forked_workers(task: Callable[[Any], Any], size: int) -> Iterator[_Workers | None]:
    """``size`` worker processes forked now, each running ``task(index)`` for the indices it
    is sent (``task`` reaches them through fork, never pickled; its results come back
    pickled), terminated and joined when the block ends.  None for ``size`` 0, or while
    another thread of ours is alive (the caller then runs serially: the same results;
    :mod:`famc.encoder.parallel`'s docstring)."""
    token = next(_TOKENS)
    _TASKS[token] = task                # before the fork: every worker sees it
    workers = None
    try:
        if size > 0:
            with parallel.FORK_LOCK:
                if not parallel.threads_alive():
                    workers = _Workers(token, size)
        yield workers
    finally:
        del _TASKS[token]
        if workers is not None:
            workers.close()


def pool_size(jobs: int, count: int, work: int) -> int:
    """Worker processes for ``count`` tasks of ``work`` vertex-frames in all (0: stay serial)."""
    if jobs < 2 or count < 2 or work < parallel.POOL_MIN_WORK or multiprocessing.current_process().daemon:
        return 0
    if "fork" not in multiprocessing.get_all_start_methods():
        return 0                        # the model reaches the workers only through fork
    return min(jobs, count)


def _serve(token: int, conn: Connection) -> None:
    """A worker's loop: task indices in, ``_run`` results out, until the parent ends it."""
    _worker_signals()
    while True:
        try:
            index = conn.recv()
        except EOFError:                # the parent is gone (killed): nothing left to do
            return
        conn.send(_run(token, index))


class _Workers:
    """``size`` forked processes, each fed one task index at a time over its own pipe.

    Written out rather than a ``multiprocessing.Pool`` or ``ProcessPoolExecutor``:
    a killed worker hangs the first (its task is lost) and terminating the second
    mid-result leaves its reader thread blocked at exit; here a dead worker is an
    error at once and :meth:`close` terminates and joins every process.
    """

    def __init__(self, token: int, size: int) -> None:
        ctx = multiprocessing.get_context("fork")
        self.processes, self.idle, self.busy = [], [], {}
        self.readers: list[threading.Thread] = []
        self.closing = False
        held = signal.pthread_sigmask(signal.SIG_BLOCK, _STOPS)   # delivered once every worker is up
        try:
            for _ in range(size):
                mine, theirs = ctx.Pipe()
                p = ctx.Process(target=_serve, args=(token, theirs), daemon=True, name="famc-jobs")
                p.start()
                theirs.close()
                self.processes.append(p)
                self.idle.append((mine, p))
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)

    def submit(self, index: Any) -> None:
        conn, p = self.idle.pop()
        self.busy[conn] = (index, p)
        conn.send(index)

    def read_on_threads(self, deliver: Callable[[Any, tuple[bool, Any] | None, BaseException | None], None]
                        ) -> None:
        """From now on each worker's results are read by a thread of its own, as they come:
        ``deliver(pipe, result, None)``, or ``(pipe, None, error)`` when the worker died.
        ``deliver`` must call :meth:`finished` (and may :meth:`submit`) holding the one lock
        that guards every call on this object; :meth:`collect` is then not used."""
        for conn, p in self.idle:
            t = threading.Thread(target=self._read, args=(conn, p, deliver), daemon=True,
                                 name="famc-results")
            with parallel.FORK_LOCK:
                t.start()
            self.readers.append(t)

    def _read(self, conn: Connection, p: Any, deliver: Callable[..., None]) -> None:
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):         # the worker is gone: terminated by close, or died
                if not self.closing:
                    deliver(conn, None, self._died(p))
                return
            deliver(conn, message, None)

    def finished(self, conn: Connection) -> Any:
        """The index of the task whose result came from ``conn``; its worker is idle again."""
        index, p = self.busy.pop(conn)
        self.idle.append((conn, p))
        return index

    def collect(self) -> list[tuple[int, tuple[bool, Any]]]:
        """The results of the tasks that finished (waits for at least one)."""
        ready = set(wait([*self.busy, *(p.sentinel for _, p in self.busy.values())]))
        done = []
        for conn, (index, p) in list(self.busy.items()):
            if conn in ready or (p.sentinel in ready and conn.poll()):
                try:
                    done.append((index, conn.recv()))
                except EOFError:            # its end closed: the worker is gone
                    raise self._died(p) from None
                del self.busy[conn]
                self.idle.append((conn, p))
            elif p.sentinel in ready:
                raise self._died(p)
        return done

    @staticmethod
    def _died(p: Any) -> RuntimeError:
        p.join()
        return RuntimeError(f"a famc-jobs worker process died (exit code {p.exitcode}) while "
                            "coding a segment; --jobs 1 codes them in this process")

    def close(self) -> None:
        self.closing = True
        for p in self.processes:
            p.terminate()
        for p in self.processes:
            p.join()
        for t in self.readers:              # each sees its pipe's end once its worker is gone
            t.join()
        for conn, _ in self.idle:
            conn.close()
        for conn in self.busy:
            conn.close()


def ordered_map(task: Callable[[int], Any], count: int, *, work: int) -> Iterator[Any]:
    """``task(0), task(1), ...`` in this order, computed in forked worker processes.

    ``task`` (a closure over the model) is inherited by the workers through
    fork, not pickled; its results are.  At most two tasks per worker are
    ahead of the one awaited, so finished results do not pile up.  Serial (the
    plain loop) for one job, one task, or less than :data:`~famc.encoder.parallel.POOL_MIN_WORK`
    vertex-frames of ``work``.
    """
    size = pool_size(parallel.current_jobs(), count, work)
    with forked_workers(task, size) as workers:
        if workers is None:
            for index in range(count):
                yield task(index)
            return
        results: dict[int, tuple[bool, Any]] = {}
        submitted = 0
        for want in range(count):
            while want not in results:
                while workers.idle and submitted < min(count, want + 2 * size):
                    workers.submit(submitted)
                    submitted += 1
                results.update(workers.collect())
            ok, value = results.pop(want)
            if not ok:
                raise value
            yield value


def segments(code: Callable[[int], tuple[Any, np.ndarray]], count: int, ctx: Any, *,
             work: int) -> Iterator[tuple[Any, np.ndarray]]:
    """The ``count`` segments ``code(i) -> (payload, reconstruction)`` in order (7.4).

    A payload travels without its decoding context (the sequence header, mesh
    and skinning model, which the parent has): it gets ``ctx`` back here.
    """
    if pool_size(parallel.current_jobs(), count, work) == 0:
        yield from (code(i) for i in range(count))
        return
    for payload, recon in ordered_map(lambda i: _without_ctx(*code(i)), count, work=work):
        payload.ctx = ctx
        yield payload, recon


def _without_ctx(payload: Any, recon: np.ndarray) -> tuple[Any, np.ndarray]:
    """The payload as a worker sends it: its context is the parent's already."""
    payload.ctx = None
    return payload, recon


#: A payload as a worker sends it, for the other workers than these forks (famc-batch's split).
without_ctx = _without_ctx
