"""The work of one famc-batch task: the only code a Dask worker runs.

A task reads one animation, encodes it exactly as ``famc-encode`` does with
the same options (:func:`~famc.encoder.formats.read_animation`, then
:func:`~famc.encoder.pipeline.encode_animation` or, with a quality target,
:func:`~famc.encoder.ratecontrol.encode_to_target`, with the input's frame
rate), writes the stream atomically and returns an :class:`Outcome`.

A data error (:class:`~famc.bitstream.errors.FamcError`: a corrupt input, an
option out of range, an output that cannot be written) is returned as an
``Outcome`` with its message: it would fail the same way on every try, so it
is not retried.  Anything else (a worker killed, memory, a bug) propagates
and Dask retries the task.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from famc.bitstream.errors import FamcError
from famc.encoder.config import EncoderConfig

__all__ = ["Task", "Outcome", "encode_task", "worker_name"]


@dataclass(frozen=True)
class Task:
    """One encode: absolute paths (workers may run elsewhere), the configuration, a target."""
    input: str
    cache: str | None
    output: str
    config: EncoderConfig
    target: tuple[str, float] | None = None     # ("kg" | "rmse", goal): famc-encode's rate control
    fps: float | None = None                    # --fps: replaces the input's timing, as in famc-encode


@dataclass
class Outcome:
    """What a task reports: the stream's figures, or the error that stopped it."""
    bytes: int | None = None
    bpvf: float | None = None
    kg: float | None = None               # KG error, percent
    frames: int | None = None
    vertices: int | None = None
    qp: int | None = None                 # the qp the stream was coded at (rate control chooses it)
    encode_s: float | None = None         # the encode alone, as famc-encode's summary times it
    worker: str = ""
    md5: str = ""                         # MD5 of the reconstruction, as famc-encode --md5 prints it
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def worker_name() -> str:
    """The Dask worker running this task (its address), or ``local`` outside Dask."""
    try:
        from distributed import get_worker
        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def _encode(task: Task, segment_coder=None, progress: bool = False):
    """(animation, result) of famc-encode's steps for ``task``; ``segment_coder`` codes the
    segments elsewhere (:mod:`.split`: the point cache then stays on disk, as famc-encode streams it)."""
    from famc.encoder.formats import open_animation, read_animation
    from famc.encoder.pipeline import encode_animation
    # famc-encode's reading: --fps replaces the files' timing, broken timing is refused.
    read = read_animation if segment_coder is None else open_animation
    anim = read(task.input, task.cache, fps=task.fps, check_timing=True)
    start = time.perf_counter()
    if task.target is not None:
        from famc.encoder.ratecontrol import encode_to_target
        kind, goal = task.target
        result, _reached = encode_to_target(anim.frames, anim.faces, task.config, kind=kind,
                                            target=goal, fps=anim.fps, surface=anim.surface)
    else:
        result = encode_animation(anim.frames, anim.faces, task.config, fps=anim.fps,
                                  surface=anim.surface, segment_coder=segment_coder,
                                  progress=progress)
    return anim, result, time.perf_counter() - start


def encode_task(task: Task, segment_coder=None, progress: bool = False) -> Outcome:
    """Encode ``task``'s animation into ``task.output``; report its figures or its data error.

    With ``segment_coder`` (famc-batch's split, :class:`.split.DaskSegments`) this runs
    in the client and the worker column names the workers that coded the segments.
    """
    from famc.bitstream.fileio import atomic_write
    from famc.bitstream.tool import one_line
    try:
        anim, result, seconds = _encode(task, segment_coder, progress)
        with atomic_write(task.output) as f:
            f.write(result.data)
    except FamcError as exc:
        return Outcome(worker=worker_name(), error=one_line(exc))
    from famc.encoder.metrics import kg_error     # the encoder's own (BRIEF §4) metrics
    size, frames, vertices = len(result.data), anim.n_frames, anim.n_vertices
    # A streamed encode keeps no reconstruction: its KG was accumulated segment by segment.
    kg = result.distortion[0] if result.reconstruction is None else kg_error(anim.frames,
                                                                           result.reconstruction)
    worker = worker_name() if segment_coder is None else " ".join(segment_coder.workers)
    return Outcome(bytes=size, bpvf=8.0 * size / (frames * vertices), kg=float(kg), frames=frames,
                   vertices=vertices, qp=result.config.qp, encode_s=seconds, worker=worker,
                   md5=result.md5)
