"""``--jobs N``: the encoder's independent work on several cores (issue 15, item 2).

Two kinds of work are independent and take most of an encode (measured with
cProfile on chicken and dance at qp 30, docs in benchmarks/parallel.py):

* **the segments** (20-25 % of the time): each ANIMATION_SEGMENT restarts its
  CABAC contexts from ``SEGMENT_PRE_CTX_STATE`` and predicts its transforms
  from the identity (7.4), so once the model (mesh, skinning, transforms) is
  built, segment *i* is a function of the model and *i* alone.
  :func:`famc.encoder.segment_search.searched_segments` codes each candidate
  transform precision of each segment as a task of its own in forked worker
  processes (so that 4 uneven segments still keep both workers busy),
  :func:`famc.encoder.workers.segments` whole segments;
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
(:func:`famc.encoder.workers.in_fork`).  The segment candidates are scheduled on the threads
that read the workers' results (:class:`famc.encoder.segment_search._Schedule`), so a worker gets its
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
and thread starts take one lock (:data:`FORK_LOCK`), and a pool that would
fork beside a live thread (two encodes in two threads of one application)
runs serially instead: the same results.  Other libraries' threads (a
progress bar's monitor) are not ours to stop; the workers touch none of
their state.

The worker processes, their signals and errors are :mod:`famc.encoder.workers`; this
module holds the jobs of an encode, the thresholds and the threads.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from contextvars import ContextVar
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

#: Fewest vertex-frames (V · F) of an animation for which segments go to worker processes.
POOL_MIN_WORK = 200_000
#: Fewest multiply-adds (e.g. K · V · F of the error rows) split across threads.
THREAD_MIN_WORK = 2_000_000
#: Fewest vertices of a block :func:`vertex_blocks` hands a thread.
MIN_BLOCK_VERTICES = 64

_JOBS: ContextVar[int] = ContextVar("famc_encoder_jobs", default=1)
#: Held while worker processes are forked and while one of our threads starts, so that no
#: thread of ours is alive or starting at a fork (module docstring).  Reentrant: a worker
#: inherits it held by its one thread.
FORK_LOCK = threading.RLock()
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
            with FORK_LOCK:                # a thread may start: never beside a fork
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
        with FORK_LOCK:
            pending = pool.submit(check, *args, **kwargs)
        try:
            yield out
        except Exception as exc:
            refusal = pending.exception()
            if refusal is not None:
                raise refusal from exc
            raise
        out.value = pending.result()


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
        with FORK_LOCK:
            pending = pool.submit(read, keys[0])
        for i, key in enumerate(keys):
            value = pending.result()
            if i + 1 < len(keys):
                pending = pool.submit(read, keys[i + 1])    # its one thread is running already
            yield key, value
            del value
