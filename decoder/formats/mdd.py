"""MDD point cache (``.mdd``) writer.

Layout (big endian): ``int32 frames``, ``int32 verts``, ``float32 times[frames]``
in seconds, then ``frames x verts x 3`` float32.  No rest-pose frame is
appended (readers, famc's included, accept files with or without one).
Frame ``first_frame + t`` is at ``(first_frame + t) / fps`` seconds, so a
range decoded with ``famc-decode --frames A:B`` keeps its place in time.
"""
from __future__ import annotations

import math
import os
import struct

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write
from famc.decoder.formats.pc2 import check_frames

__all__ = ["write_mdd"]

_HEADER = struct.Struct(">ii")


def write_mdd(path: str | os.PathLike, frames: object, fps: float = 25.0,
              first_frame: int = 0) -> None:
    """Write ``frames`` (F, V, 3) as an MDD file, atomically.

    Row ``t`` is frame ``first_frame + t``, at ``(first_frame + t) / fps``
    seconds.  Raises :class:`OutputError` for an ``fps`` that is not a
    positive number and for times that float32 cannot keep increasing.
    """
    a = check_frames(frames, os.fspath(path))
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise OutputError(f"{os.fspath(path)}: fps must be a positive number, got {fps!r}")
    if isinstance(first_frame, bool) or not isinstance(first_frame, (int, np.integer)):
        raise OutputError(f"{os.fspath(path)}: first_frame must be an integer, got {first_frame!r}")
    times = ((int(first_frame) + np.arange(a.shape[0], dtype=np.float64)) / rate).astype(">f4")
    if a.shape[0] > 1 and not np.all(np.diff(times.astype(np.float64)) > 0):
        raise OutputError(f"{os.fspath(path)}: the times of frames {first_frame}.."
                          f"{first_frame + a.shape[0] - 1} at {rate:g} fps do not increase in "
                          "float32 seconds; write a PC2 (it counts frames, not seconds)")
    data = np.ascontiguousarray(a, dtype=">f4")
    with atomic_write(path, "wb") as f:
        f.write(_HEADER.pack(a.shape[0], a.shape[1]))
        f.write(memoryview(times).cast("B"))
        f.write(memoryview(data).cast("B"))
