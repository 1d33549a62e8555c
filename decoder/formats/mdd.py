"""MDD point cache (``.mdd``) writer.

Layout (big endian): ``int32 frames``, ``int32 verts``, ``float32 times[frames]``
in seconds, then ``frames x verts x 3`` float32.  No rest-pose frame is
appended (readers, famc's included, accept files with or without one).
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


def write_mdd(path: str | os.PathLike, frames: object, fps: float = 25.0) -> None:
    """Write ``frames`` (F, V, 3) as an MDD file, atomically, frame t at time ``t / fps`` seconds."""
    a = check_frames(frames, os.fspath(path))
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise OutputError(f"{os.fspath(path)}: fps must be a positive number, got {fps!r}")
    times = (np.arange(a.shape[0], dtype=np.float64) / rate).astype(">f4")
    data = np.ascontiguousarray(a, dtype=">f4")
    with atomic_write(path, "wb") as f:
        f.write(_HEADER.pack(a.shape[0], a.shape[1]))
        f.write(memoryview(times).cast("B"))
        f.write(memoryview(data).cast("B"))
