"""``--jobs N``: the encoder's independent work on several cores (issue 15, item 2).

Two kinds of work are independent and take most of an encode (measured with
cProfile on chicken and dance at qp 30, docs in benchmarks/parallel.py):

* **the segments** (20-25 % of the time): each ANIMATION_SEGMENT restarts its
  CABAC contexts from ``SEGMENT_PRE_CTX_STATE`` and predicts its transforms
  from the identity (7.4), so once the model (mesh, skinning, transforms) is
  built, segment *i* is a function of the model and *i* alone.
  :func:`searched_segments` codes each candidate transform precision of each
  segment as a task of its own in forked worker processes (so that 4 uneven
  segments still keep both workers busy), :func:`segments` whole segments;
  the model reaches the workers through fork (a module global set before the
  workers start), never pickled; each worker sends back the payload and the
  reconstruction, and the parent makes the serial choice among the candidates.
* **the part removal's error rows** (40 % of the time, ``error_rows_direct``):
  each vertex's column depends on that vertex alone, so
  ``segmentation.merging.few_error_rows`` computes ranges of vertices in
  threads (:func:`vertex_blocks`, :func:`block_runner`; the kernel releases the GIL).
* **the skinning fit** (``skinning_fit.normal_equations``, the per-vertex
  elimination of ``skinning.sparsify``: 10-15 % of the time): every vertex
  has its own normal equations, so :func:`vertex_blocks` splits the
  vertices and :func:`block_runner` runs the blocks on threads (numpy's
  loops, BLAS and LAPACK release the GIL); the frame chunks stay those of
  the whole V, so each vertex's sums are added in the serial order.

* **the part statistics** (``group_sums_at`` in the part removal's refits and
  gains): ranges of parts on threads (``segmentation.merging.part_stats``),
  never splitting a part, so each part's sums keep their serial order.

Smaller overlaps: the skinning fit reads its next frame chunk while the
threads sum the current one (:func:`read_ahead`), the reach check and the
faces' coding order (an asset's: the polygons' form and face orders) run
beside the segmentation (:func:`alongside`), and the
vertex order's twin is priced in a forked worker beside the traversal
(:func:`in_fork`).  The segment candidates are scheduled on the threads
that read the workers' results (:class:`_Schedule`), so a worker gets its
next candidate the moment it sends one, also while the parent serialises
the segment it handed over.  ``experiments/par18_timeline.py`` draws where
the wall time goes, per process and thread.

Every worker computes exactly what the serial loop computes, with the same
code on the same numbers, and the parent puts the results back in order:
the stream is byte-identical for every N.  N = 1 is the plain serial loop.

Costs that small inputs must not pay: forking two workers (0.02 s of CPU
with dance loaded, 0.1 s wall on the loaded machine) and each worker's first
segment (0.05 s more than the next: numba's dispatchers) — while the segment
loop costs about 2 µs per vertex-frame (chicken: 2.5 s for 3030 × 400).  So
the pool is used only from :data:`POOL_MIN_WORK` vertex-frames (about 0.4 s
of segments) and two segments on; threads only from :data:`THREAD_MIN_WORK`
multiply-adds (a few ms of kernel).

A process forks only while none of its famc threads is alive (the result
readers of a pool, :func:`read_ahead`'s, :func:`alongside`'s, a block
runner's): a lock such a thread held at the fork (numba's compiler lock, a
pool's queue, a buffered file) would stay held in the child for good.  Forks
and thread starts take one lock (:data:`_FORK_LOCK`), and a pool that would
fork beside a live thread (two encodes in two threads of one application)
runs serially instead: the same results.  Other libraries' threads (a
progress bar's monitor) are not ours to stop; the workers touch none of
their state.

Ctrl-C reaches the workers too (same process group): they ignore SIGINT and
die on SIGTERM, the parent's :class:`~famc.bitstream.tool.Interrupted`
terminates and joins the pool, so nothing is left behind.  An error in a
worker is raised again in the parent as the same exception, so the command
line prints the same one line.
"""
from __future__ import annotations

import contextlib
import heapq
import itertools
import multiprocessing
import os
import pickle
import signal
import threading
from concurrent.futures import ThreadPoolExecutor
from contextvars import ContextVar
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Generator, Iterable, Iterator, Sequence

import numpy as np

#: Fewest vertex-frames (V · F) of an animation for which segments go to worker processes.
POOL_MIN_WORK = 200_000
#: Fewest multiply-adds (e.g. K · V · F of the error rows) split across threads.
THREAD_MIN_WORK = 2_000_000
#: Fewest vertices of a block :func:`vertex_blocks` hands a thread.
MIN_BLOCK_VERTICES = 64

_JOBS: ContextVar[int] = ContextVar("famc_encoder_jobs", default=1)
#: The tasks of the running pools by token, inherited by their forked workers (never pickled).
_TASKS: dict[int, Callable[[int], Any]] = {}
_TOKENS = itertools.count()
#: Held while worker processes are forked and while one of our threads starts, so that no
#: thread of ours is alive or starting at a fork (module docstring).  Reentrant: a worker
#: inherits it held by its one thread.
_FORK_LOCK = threading.RLock()
#: The names of our threads start so (ThreadPoolExecutor appends ``_N``).
THREAD_PREFIX = "famc-"


def threads_alive() -> list[str]:
    """The names of this process's famc threads alive besides the calling one."""
    me = threading.current_thread()
    return [t.name for t in threading.enumerate()
            if t is not me and t.name.startswith(THREAD_PREFIX) and t.is_alive()]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, not the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:              # no sched_getaffinity (macOS)
        return max(1, os.cpu_count() or 1)


def resolve_jobs(jobs: int | None) -> int:
    """``jobs`` or, for ``None``, the cores available — 1 inside a daemonic worker process
    (a Dask or multiprocessing worker: its pool already runs one task per core, and a
    daemonic process may not start children)."""
    if jobs is not None:
        return jobs
    return 1 if multiprocessing.current_process().daemon else available_cores()


@contextlib.contextmanager
def using(jobs: int) -> Iterator[None]:
    """Run the enclosed encoder code with ``jobs`` workers (a context variable, so that
    encodes in several threads of one application do not see each other's setting)."""
    token = _JOBS.set(jobs)
    try:
        yield
    finally:
        _JOBS.reset(token)


def current_jobs() -> int:
    """The worker count of the encode running in this context (1 outside one)."""
    return _JOBS.get()


def vertex_blocks(V: int, work: int) -> list[slice]:
    """The ranges of ``V`` vertices the current jobs' threads take, one per job.

    One range (stay in this thread) for one job, ``work`` (multiply-adds)
    below :data:`THREAD_MIN_WORK`, or fewer than :data:`MIN_BLOCK_VERTICES`
    vertices a block.
    """
    n = current_jobs()
    if n < 2 or work < THREAD_MIN_WORK or V < n * MIN_BLOCK_VERTICES:
        return [slice(0, V)]
    edges = np.linspace(0, V, n + 1).astype(np.int64)
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


@contextlib.contextmanager
def block_runner(blocks: Sequence[slice]) -> Iterator[Callable[[Callable[[slice], Any]], list[Any]]]:
    """``run(fn) -> [fn(block) for block in blocks]``, the blocks on threads of one pool.

    The pool lives as long as the ``with`` block, so a loop over frame chunks
    runs every chunk's blocks on the same threads.  ``fn`` must treat the
    vertices of its block independently of the others (each vertex's numbers
    are then the serial ones) and spend its time in code that releases the
    GIL (numpy's array loops, BLAS and LAPACK, numba ``nogil`` kernels).
    Block 0 runs in the calling thread, which would otherwise only wait.
    """
    if len(blocks) == 1:
        yield lambda fn: [fn(blocks[0])]
        return
    with ThreadPoolExecutor(max_workers=len(blocks) - 1, thread_name_prefix="famc-jobs") as pool:
        def run(fn: Callable[[slice], Any]) -> list[Any]:
            with _FORK_LOCK:                # a thread may start: never beside a fork
                rest = [pool.submit(fn, b) for b in blocks[1:]]
            first = fn(blocks[0])
            return [first, *(f.result() for f in rest)]
        yield run


class Beside:
    """What :func:`alongside` ran: its return value, set when the ``with`` block ends."""
    value: Any = None


@contextlib.contextmanager
def alongside(check: Callable[..., Any], *args: Any, **kwargs: Any) -> Iterator[Beside]:
    """Run ``check(*args, **kwargs)`` on a thread of its own while the ``with`` block runs
    (``--jobs`` 2 or more); serially it runs first.  Its return value is the yielded
    :class:`Beside`'s ``value`` once the block has ended.

    For work the block does not need (a check that only refuses, the faces' coding
    order): its error is raised when the block ends, and in place of the block's own error
    if both fail (the serial order: it would have refused first), so the encoder's
    message is the same for every number of jobs; an interrupt (Ctrl-C) stays one.
    """
    out = Beside()
    if current_jobs() < 2:
        out.value = check(*args, **kwargs)
        yield out
        return
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="famc-jobs") as pool:
        with _FORK_LOCK:
            pending = pool.submit(check, *args, **kwargs)
        try:
            yield out
        except Exception as exc:
            refusal = pending.exception()
            if refusal is not None:
                raise refusal from exc
            raise
        out.value = pending.result()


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
    or more, ``work`` vertex-frames from :data:`POOL_MIN_WORK`); serially it runs when the
    block first asks for the yielded :class:`Forked`'s ``result()``, or never.

    For a price the block may need beside one it computes itself (the vertex order's: the
    two layouts' first segments, the second only when the payloads are close).  ``task``
    reaches the worker through fork, its result comes back pickled; its error is raised by
    ``result()``, as serially.  A result not asked for by the end of the block is not
    waited for: the worker is terminated.
    """
    token = next(_TOKENS)
    _TASKS[token] = lambda _: task()        # before the fork
    workers, forked = None, None
    try:
        if _pool_size(current_jobs(), 2, work):
            workers = _fork_workers(token, 1)
        if workers is not None:
            workers.submit(0)
        forked = Forked(task, workers)
        yield forked
    finally:
        if forked is not None:
            forked.closed = True
        del _TASKS[token]
        if workers is not None:
            workers.close()


def _first_result(workers: _Workers) -> tuple[bool, Any]:
    while True:
        done = workers.collect()
        if done:
            return done[0][1]


def read_ahead(read: Callable[[Any], Any], keys: Iterable[Any], *, enabled: bool = True) -> Iterator[tuple[Any, Any]]:
    """``(key, read(key))`` for each of ``keys`` in order, the next one read on a thread of
    its own while the caller works on the current one (``--jobs`` 2 or more and ``enabled``).

    For the loops over frame chunks whose reading (a point cache converted to
    float64 grid units) is serial work between their threaded parts: the
    values read are the same, only when they are read changes.  One chunk more
    is in memory.
    """
    keys = list(keys)
    if not enabled or current_jobs() < 2 or len(keys) < 2:
        for key in keys:
            yield key, read(key)
        return
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="famc-read") as pool:
        with _FORK_LOCK:
            pending = pool.submit(read, keys[0])
        for i, key in enumerate(keys):
            value = pending.result()
            if i + 1 < len(keys):
                pending = pool.submit(read, keys[i + 1])    # its one thread is running already
            yield key, value
            del value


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


def _fork_workers(token: int, size: int) -> _Workers | None:
    """``size`` workers of pool ``token`` forked now, or None while another thread of ours
    is alive (the caller then runs serially: the same results; module docstring)."""
    with _FORK_LOCK:
        if threads_alive():
            return None
        return _Workers(token, size)


def _pool_size(jobs: int, count: int, work: int) -> int:
    """Worker processes for ``count`` tasks of ``work`` vertex-frames in all (0: stay serial)."""
    if jobs < 2 or count < 2 or work < POOL_MIN_WORK or multiprocessing.current_process().daemon:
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
            with _FORK_LOCK:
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
    plain loop) for one job, one task, or less than :data:`POOL_MIN_WORK`
    vertex-frames of ``work``.
    """
    size = _pool_size(current_jobs(), count, work)
    if size == 0:
        for index in range(count):
            yield task(index)
        return
    token = next(_TOKENS)
    _TASKS[token] = task                # before the fork: every worker sees it
    workers = None
    try:
        workers = _fork_workers(token, size)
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
    finally:
        del _TASKS[token]
        if workers is not None:
            workers.close()


def segments(code: Callable[[int], tuple[Any, np.ndarray]], count: int, ctx: Any, *,
             work: int) -> Iterator[tuple[Any, np.ndarray]]:
    """The ``count`` segments ``code(i) -> (payload, reconstruction)`` in order (7.4).

    A payload travels without its decoding context (the sequence header, mesh
    and skinning model, which the parent has): it gets ``ctx`` back here.
    """
    if _pool_size(current_jobs(), count, work) == 0:
        yield from (code(i) for i in range(count))
        return
    for payload, recon in ordered_map(lambda i: _without_ctx(*code(i)), count, work=work):
        payload.ctx = ctx
        yield payload, recon


def searched_segments(code: Callable[[int], tuple[Any, np.ndarray]],
                      search: Callable[[int], Generator[list[Any], dict[Any, float], Any]],
                      candidate: Callable[[int, Any], tuple[float, Any, np.ndarray]],
                      chosen: Callable[[Any, np.ndarray], tuple[Any, np.ndarray]],
                      count: int, ctx: Any, *, work: int) -> Iterator[tuple[Any, np.ndarray]]:
    """The ``count`` segments in order (7.4), each the best of the candidates its search codes.

    Serial, ``code(i) -> (payload, reconstruction)`` is segment *i* (one job, or
    less than :data:`POOL_MIN_WORK` vertex-frames of ``work``).  With workers,
    every candidate is a task of its own, so that a few segments, or segments
    of uneven length, still keep every worker busy: ``search(i)`` is a
    generator that yields the candidate keys it needs coded, is sent the
    scores of all those coded so far and returns the key it chooses (the
    serial ``code`` must make the same choice: it drives the same generator);
    ``candidate(i, key) -> (score, payload, reconstruction)`` codes one in a
    worker; ``chosen(payload, reconstruction)`` makes the segment of the winner.
    Every candidate is a function of the model, ``i`` and ``key`` alone, so the
    choice and the stream are the serial ones for every number of jobs.
    """
    size = _pool_size(current_jobs(), 2 * count, work)     # a search codes 2 candidates or more
    if size == 0:
        yield from (code(i) for i in range(count))
        return
    token = next(_TOKENS)
    _TASKS[token] = lambda key: _scored_without_ctx(*candidate(*key))   # before the fork
    workers = None
    try:
        workers = _fork_workers(token, size)
        if workers is None:
            yield from (code(i) for i in range(count))
            return
        yield from _searches(workers, search, chosen, count, ctx, size)
    finally:
        del _TASKS[token]
        if workers is not None:
            workers.close()


def _searches(workers: _Workers, search: Callable[[int], Generator[list[Any], dict[Any, float], Any]],
              chosen: Callable[[Any, np.ndarray], tuple[Any, np.ndarray]], count: int, ctx: Any,
              size: int) -> Iterator[tuple[Any, np.ndarray]]:
    """:func:`searched_segments` on ``workers``: the segments in order, as their searches end.

    The candidates are scheduled by :class:`_Schedule` on the threads that read the
    workers' results, so a worker gets its next candidate the moment it sends one, also
    while this thread is away (the caller serialising the segment handed over: a
    measured 0.2-0.5 s of idle worker per gap on dance, experiments/par18_timeline.py).
    """
    plan = _Schedule(workers, search, count, ctx, size)
    workers.read_on_threads(plan.deliver)
    for want in range(count):
        with plan.cond:
            plan.want = want
            plan.fill()
            while plan.failure is None and (want not in plan.searches or plan.searches[want].result is None):
                if not workers.busy:
                    raise AssertionError(f"segment {want}'s search waits for nothing")
                plan.cond.wait()
            if plan.failure is not None:
                raise plan.failure
            result = plan.searches.pop(want).result
        yield chosen(*result)


class _Schedule:
    """The candidates of :func:`_searches`: those of the earliest segments first; a
    segment's search starts when fewer than ``size`` candidates wait for a worker, and
    at most ``2 · size`` segments past the one awaited (each finished segment waiting
    to be handed over holds its winner only).  Shared by the parent's main thread and
    the result readers (:meth:`_Workers.read_on_threads`) under :attr:`cond`."""

    def __init__(self, workers: _Workers, search: Callable[[int], Generator[list[Any], dict[Any, float], Any]],
                 count: int, ctx: Any, size: int) -> None:
        self.workers, self.search, self.count, self.ctx, self.size = workers, search, count, ctx, size
        self.cond = threading.Condition()
        self.queue: list[tuple[int, int, Any]] = []          # (segment, order asked, key): a heap
        self.asked = itertools.count()
        self.searches: dict[int, _Search] = {}
        self.started = self.want = 0
        self.failure: BaseException | None = None

    def fill(self) -> None:
        """Start the searches the window allows and hand every idle worker a candidate
        (``cond`` held)."""
        while self.started < self.count and self.started <= self.want + 2 * self.size \
                and len(self.queue) < self.size:
            self.searches[self.started] = _Search(self.search(self.started))
            for key in self.searches[self.started].waiting:
                heapq.heappush(self.queue, (self.started, next(self.asked), key))
            self.started += 1
        while self.workers.idle and self.queue:
            i, _, key = heapq.heappop(self.queue)
            self.workers.submit((i, key))

    def deliver(self, conn: Connection, message: tuple[bool, Any] | None,
                error: BaseException | None) -> None:
        """A worker's result (on a reader thread), or its death."""
        with self.cond:
            try:
                if error is not None:
                    raise error
                key = self.workers.finished(conn)
                ok, value = message
                if not ok:
                    raise value
                i, bl = key
                score, payload, recon = value
                payload.ctx = self.ctx
                for new in self.searches[i].record(bl, score, (payload, recon)):
                    heapq.heappush(self.queue, (i, next(self.asked), new))
                if self.failure is None:
                    self.fill()
            except BaseException as exc:        # noqa: BLE001 — raised in the main thread
                if self.failure is None:
                    self.failure = exc
            self.cond.notify_all()


class _Search:
    """One segment's search in the parent: its generator, the candidates it waits for
    and those coded (dropped once it has chosen)."""

    def __init__(self, gen: Generator[list[Any], dict[Any, float], Any]) -> None:
        self.gen = gen
        self.scores: dict[Any, float] = {}
        self.results: dict[Any, tuple[Any, np.ndarray]] = {}
        self.result: tuple[Any, np.ndarray] | None = None
        self.waiting: list[Any] = []
        self._ask(next(gen))
        if not self.waiting:
            raise AssertionError("a segment's search asked for no candidate")

    def _ask(self, keys: list[Any]) -> list[Any]:
        new = [k for k in dict.fromkeys(keys) if k not in self.scores and k not in self.waiting]
        self.waiting.extend(new)
        return new

    def record(self, key: Any, score: float, result: tuple[Any, np.ndarray]) -> list[Any]:
        """Record candidate ``key``; the candidates the search asks for next (none once
        it has chosen, :attr:`result` then holds the winner's)."""
        self.waiting.remove(key)
        self.scores[key] = score
        self.results[key] = result
        while not self.waiting:
            try:
                new = self._ask(self.gen.send(dict(self.scores)))
            except StopIteration as stop:
                self.result, self.results = self.results[stop.value], {}
                return []
            if new:
                return new
        return []


def _scored_without_ctx(score: float, payload: Any, recon: np.ndarray) -> tuple[float, Any, np.ndarray]:
    """A candidate as a worker sends it (:func:`_without_ctx`)."""
    return (score, *_without_ctx(payload, recon))


def _without_ctx(payload: Any, recon: np.ndarray) -> tuple[Any, np.ndarray]:
    """The payload as a worker sends it: its context is the parent's already."""
    payload.ctx = None
    return payload, recon


#: A payload as a worker sends it, for the other workers than these forks (famc-batch's split).
without_ctx = _without_ctx
