"""One long animation split across Dask workers by segment, once its model is built (issue 15, item 4).

An ANIMATION_SEGMENT restarts its CABAC contexts and predicts its transforms
from the identity (7.4), so once the model (grid, segmentation, skinning,
transforms, first frame and mesh) is built, segment *i* is a function of the
model and *i* alone — the property ``--jobs`` already uses for its forked
workers (:mod:`famc.encoder.workers`).  Here:

1. the calling process (famc-batch's client) runs :func:`encode_animation`
   as famc-encode does — the same reading, checks, layout and model;
2. the model without its frames is held by one task, whose result the workers fetch
   once each;
3. the segments are coded by Dask tasks, each a contiguous range of
   segments (:func:`segment_ranges`) coded by the pipeline's own
   :func:`~famc.encoder.segment_coding.best_segment`, and each reading only the
   frames it codes: a PC2/MDD point cache is read by the worker itself, a
   block at a time from its memory map (the workers see the file at the same
   path, as famc-batch already requires); frames in memory are shipped, only
   the range's window (:class:`WindowFrames`);
4. the client puts the payloads back in order and assembles the stream with
   :func:`~famc.encoder.assembly.assemble_stream`, checking every segment's
   reconstruction against the input as a local encode does.

So the stream is famc-encode's byte for byte (tests/test_batch_split.py).  A
task whose worker dies or that raises is retried (Dask's ``retries``); once
the retries are spent the animation fails with that error and no stream is
written.  A data error (:class:`~famc.bitstream.errors.FamcError`, e.g. a
residual out of range) is returned rather than raised, so it is not retried.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from famc.bitstream.errors import FamcError
from famc.encoder.framesource import CacheFrames, ColumnFrames, FrameSource, GridFrames

__all__ = ["SPLIT_MIN_WORK", "TASK_MIN_WORK", "DaskSegments", "WindowFrames", "code_range",
           "encode_split", "segment_ranges", "should_split"]

#: Fewest vertex-frames (V · F) of an animation famc-batch splits without being told to
#: (``--split-segments auto``): 10 M, about 20 s of segment coding at 2 µs per vertex-frame
#: (parallel.py), against which the split's own costs — the model built in the client
#: while the workers wait (bounded: the segmentation sees at most 2 M vertex-frames),
#: the model sent to the workers, the reconstructions sent back — are small (benchmarks/batch.py).
SPLIT_MIN_WORK = 10_000_000
#: Fewest vertex-frames one task codes (about 2 s): Dask's per-task cost (tens of ms:
#: scheduling, the result's transfer) stays a few percent of it.
TASK_MIN_WORK = 1_000_000
#: Tasks per worker at most: the last ones to finish leave the other workers idle for
#: at most a quarter of a worker's share.
TASKS_PER_WORKER = 4


class WindowFrames(FrameSource):
    """Frames ``first..first + len(block) - 1`` of an F-frame animation, shipped to a task.

    ``block`` holds them as the source stores them; reading them gives the source's
    float64 values, so the task computes what the client would.  Reading any other
    frame is an error (a task never needs one: never a silently wrong segment).
    """

    def __init__(self, block: np.ndarray, first: int, num_frames: int) -> None:
        super().__init__(num_frames, block.shape[1])
        self.block, self.first = block, int(first)

    def read(self, first: int, end: int) -> np.ndarray:
        lo, hi = self.first, self.first + len(self.block)
        if first < lo or end > hi:
            raise IndexError(f"frames {first}..{end - 1} are outside the frames {lo}..{hi - 1} "
                             "shipped to this task")
        return np.asarray(self.block[first - lo:end - lo], dtype=np.float64)


def _on_disk(source: FrameSource) -> bool:
    """True when ``source`` reads a point cache on disk (a worker can read it itself)."""
    while isinstance(source, ColumnFrames):
        source = source.source
    return isinstance(source, CacheFrames)


def segment_ranges(num_segments: int, work: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous ``(first, end)`` ranges of segments, one per task, as even as they divide.

    ``work`` is the animation's vertex-frames: each task codes at least
    :data:`TASK_MIN_WORK` of them, and there are at most :data:`TASKS_PER_WORKER`
    tasks per worker.
    """
    count = max(1, min(num_segments, TASKS_PER_WORKER * max(1, workers), work // TASK_MIN_WORK))
    edges = np.linspace(0, num_segments, count + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def code_range(model: Any, grid: GridFrames, cfg: Any, first: int, end: int) -> Any:
    """Segments ``first..end-1`` of ``model`` on the frames ``grid`` reads (a Dask task).

    Returns ``(worker, [(payload without its context, reconstruction), ...])``, or
    the :class:`FamcError` a segment raised (a data error: not worth a retry).
    """
    from famc.encoder.batch.task import worker_name
    from famc.encoder.workers import without_ctx
    from famc.encoder.segment_coding import best_segment
    model = dataclasses.replace(model, grid=grid)      # the model held is shared: not modified
    try:
        coded = [without_ctx(*best_segment(model, model.transforms, i, cfg)) for i in range(first, end)]
    except FamcError as exc:
        return exc
    return worker_name(), coded


def _held(value: Any) -> Any:
    """``value``, as the result of a task (what the range tasks share)."""
    return value


class DaskSegments:
    """A :data:`~famc.encoder.pipeline.SegmentCoder` running :func:`code_range` tasks on ``client``.

    ``retries`` is each task's (Dask's ``retries``); ``ship_frames`` ships the frames
    even of a point cache (for workers that do not see the file); ``fn`` is the task
    function (a test's failing one).  After the encode, ``workers`` names the workers
    that coded segments.
    """

    def __init__(self, client: Any, *, retries: int = 2, ship_frames: bool = False,
                 fn: Callable[..., Any] = code_range) -> None:
        self.client, self.retries, self.ship_frames, self.fn = client, retries, ship_frames, fn
        self.workers: list[str] = []

    def _grid(self, grid: GridFrames, first: int, end: int) -> Any:
        """What the task of frames ``first..end-1`` reads them through (a window of them when shipped)."""
        source = grid.source
        if _on_disk(source) and not self.ship_frames:
            return GridFrames(source, grid.origin, grid.step)      # a path: the worker maps it
        window = WindowFrames(source.read_stored(first, end), first, source.shape[0])
        return GridFrames(window, grid.origin, grid.step)

    def _submit(self, fn: Callable[..., Any], *args: Any, retries: int = 0) -> Any:
        """``client.submit``, with the model or the shipped frames inside the task (so that the
        scheduler can run it again): Dask's warning about a large task is moot, every byte is read."""
        import dask
        with dask.config.set({"distributed.admin.large-graph-warning-threshold": "1TiB"}):
            return self.client.submit(fn, *args, retries=retries, pure=False)

    def __call__(self, model: Any, cfg: Any) -> Iterator[tuple[Any, np.ndarray]]:
        seq = model.ctx.seq
        workers = max(1, len(self.client.scheduler_info()["workers"]))
        ranges = segment_ranges(seq.num_segments, seq.num_frames * seq.num_vertices, workers)
        # A task holds the model, not client.scatter: data scattered to a worker that dies is
        # lost for good, a task's result is computed again (a worker dying mid-task is retried).
        shared = self._submit(_held, dataclasses.replace(model, grid=None))
        futures: list[Any] = []
        ahead = 2 * workers               # results not yet consumed stay bounded on the workers

        def submit() -> None:
            lo, hi = ranges[len(futures)]
            first, end = seq.segment_range(lo)[0], seq.segment_range(hi - 1)[1]
            futures.append(self._submit(self.fn, shared, self._grid(model.grid, first, end), cfg, lo, hi,
                                        retries=self.retries))
        try:
            for k in range(len(ranges)):
                while len(futures) < min(len(ranges), k + 1 + ahead):
                    submit()
                value = futures[k].result()
                futures[k].release()
                if isinstance(value, FamcError):
                    raise value
                worker, coded = value
                if worker not in self.workers:
                    self.workers.append(worker)
                for index, (payload, recon) in enumerate(coded, ranges[k][0]):
                    if payload.segment_index != index:    # never a stream with a segment out of place
                        raise RuntimeError(f"task {ranges[k]} sent segment {payload.segment_index} "
                                           f"where segment {index} belongs")
                    payload.ctx = model.ctx
                    yield payload, recon
        finally:
            for future in futures:
                future.cancel()
            shared.cancel()


def encode_split(client: Any, frames: Any, faces: np.ndarray, cfg: Any = None, *,
                 fps: float | None = None, surface: Any = None, labels: np.ndarray | None = None,
                 progress: Any = False, retries: int = 2, ship_frames: bool = False):
    """:func:`~famc.encoder.pipeline.encode_animation` with the segments coded on Dask workers.

    The model is built here (with ``cfg.jobs`` threads), the segments by the
    workers of ``client`` (a :class:`distributed.Client`); ``frames`` is an
    array or a frame source (:func:`~famc.encoder.formats.open_animation`: the
    workers then read the point cache themselves, unless ``ship_frames``).
    Returns the :class:`~famc.encoder.pipeline.EncodeResult` the local encode
    returns, the same stream byte for byte.  With ``cfg.effort`` ≥ 1 the parameter
    search (its trials, and its winner when it covers every frame) runs here.
    """
    from famc.encoder.pipeline import encode_animation
    coder = DaskSegments(client, retries=retries, ship_frames=ship_frames)
    return encode_animation(frames, faces, cfg, fps=fps, progress=progress, labels=labels,
                            surface=surface, segment_coder=coder)


def cache_work(cache: str | None) -> int:
    """An animation's vertex-frames from its point cache's size (0 without one): 12 bytes each."""
    import os
    if not cache:
        return 0
    try:
        return os.path.getsize(cache) // 12
    except OSError:
        return 0


def should_split(work: int, batch_work: int, workers: int) -> bool:
    """``--split-segments auto``: split an animation of ``work`` vertex-frames when it is long
    (:data:`SPLIT_MIN_WORK`) and, alone on one worker, would outlast the batch's share of a
    worker (``batch_work / workers``): only then does splitting it shorten the batch."""
    return workers >= 2 and work >= SPLIT_MIN_WORK and work > math.ceil(batch_work / workers)
