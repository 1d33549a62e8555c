"""The segments' candidate precisions coded side by side on ``--jobs`` worker processes
(issue 15 item 2; the pool itself: :mod:`famc.encoder.parallel`).

Each segment's search (encoder.segment_coding.best_segment) codes two or more candidate
transform precisions and keeps the best; every candidate is a function of the model, the
segment and the precision alone.  So :func:`searched_segments` makes every candidate a task
of its own (a few segments, or uneven ones, still keep every worker busy), the searches in
the parent choose exactly as the serial loop does, and the segments come out in order:
the stream is the serial one for every number of jobs.
"""
from __future__ import annotations

import heapq
import itertools
import threading
from multiprocessing.connection import Connection
from typing import Any, Callable, Generator, Iterator

import numpy as np

from famc.encoder import parallel
from famc.encoder.workers import _Workers, forked_workers, pool_size, without_ctx


def searched_segments(code: Callable[[int], tuple[Any, np.ndarray]],
                      search: Callable[[int], Generator[list[Any], dict[Any, float], Any]],
                      candidate: Callable[[int, Any], tuple[float, Any, np.ndarray]],
                      chosen: Callable[[Any, np.ndarray], tuple[Any, np.ndarray]],
                      count: int, ctx: Any, *, work: int) -> Iterator[tuple[Any, np.ndarray]]:
    """The ``count`` segments in order (7.4), each the best of the candidates its search codes.

    Serial, ``code(i) -> (payload, reconstruction)`` is segment *i* (one job, or
    less than :data:`~famc.encoder.parallel.POOL_MIN_WORK` vertex-frames of ``work``).  With workers,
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
    size = pool_size(parallel.current_jobs(), 2 * count, work)   # a search codes 2 candidates or more
    with forked_workers(lambda key: _scored_without_ctx(*candidate(*key)), size) as workers:
        if workers is None:
            yield from (code(i) for i in range(count))
            return
        yield from _searches(workers, search, chosen, count, ctx, size)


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
    the result readers (:meth:`~famc.encoder.workers._Workers.read_on_threads`) under :attr:`cond`."""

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
    """A candidate as a worker sends it (:func:`famc.encoder.workers.without_ctx`)."""
    return (score, *without_ctx(payload, recon))
