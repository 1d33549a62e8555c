"""Point Cache 2 (``.pc2``) writer.

Layout (little endian): ``char[12] "POINTCACHE2\\0"``, ``int32 version (=1)``,
``int32 numPoints``, ``float32 startFrame``, ``float32 sampleRate``,
``int32 numSamples``, then ``numSamples x numPoints x 3`` float32 — the
layout :func:`famc.encoder.formats.read_pc2` reads.

Timing: PC2 counts in frames of the scene it is played in (Blender's
exporter and 3ds Max's PointCache2 define ``sampleRate`` as scene frames per
sample) and records no frames per second.  famc writes ``startFrame`` = the
number of the first frame written (0, or ``A`` of ``famc-decode --frames
A:B``) and ``sampleRate`` = 1.0: one sample per frame of a scene running at
the stream's rate, which ``famc-decode`` reports.
"""
from __future__ import annotations

import math
import os
import struct
from typing import Iterable

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write

__all__ = ["write_pc2", "write_pc2_segments", "check_frames"]

_HEADER = struct.Struct("<12siiffi")
_INT32_MAX = 2**31 - 1


def check_frames(frames: object, what: str) -> np.ndarray:
    """``frames`` as an (F, V, 3) array with F, V >= 1, else :class:`OutputError`."""
    a = np.asarray(frames)
    if a.dtype.kind not in "fiu" or a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape[:2]:
        raise OutputError(f"{what}: frames must be a non-empty real (F, V, 3) array, "
                          f"got {a.dtype} {a.shape}")
    if a.shape[0] * a.shape[1] * 3 > _INT32_MAX:
        raise OutputError(f"{what}: {a.shape[0]} frames x {a.shape[1]} vertices exceed the "
                          "int32 counts of the file header")
    return a


def _header(name: str, num_vertices: int, num_frames: int, start_frame: float,
            sample_rate: float) -> bytes:
    """The PC2 header; :class:`OutputError` for a start frame or sample rate no reader can use."""
    try:
        start, rate = float(start_frame), float(sample_rate)
    except (TypeError, ValueError):
        start = rate = math.nan
    if not (math.isfinite(start) and math.isfinite(rate) and rate > 0):
        raise OutputError(f"{name}: PC2 needs a finite startFrame and a positive sampleRate, got "
                          f"{start_frame!r} and {sample_rate!r}")
    return _HEADER.pack(b"POINTCACHE2\0", 1, num_vertices, start, rate, num_frames)


def write_pc2(path: str | os.PathLike, frames: object, start_frame: float = 0.0,
              sample_rate: float = 1.0) -> None:
    """Write ``frames`` (F, V, 3) as a PC2 file, atomically; values are stored as float32.

    ``start_frame`` is the first frame's number; ``sample_rate`` is PC2's
    frame step between samples (1.0 = every frame).
    """
    a = check_frames(frames, os.fspath(path))
    data = np.ascontiguousarray(a, dtype="<f4")
    header = _header(os.fspath(path), a.shape[1], a.shape[0], start_frame, sample_rate)
    with atomic_write(path, "wb") as f:
        f.write(header)
        f.write(memoryview(data).cast("B"))


def write_pc2_segments(path: str | os.PathLike, num_frames: int, num_vertices: int,
                       segments: Iterable[np.ndarray], start_frame: float = 0.0) -> None:
    """Write a PC2 file from consecutive blocks of frames, atomically.

    Memory stays bounded by one block (a decoded segment); the blocks must add
    up to ``num_frames`` frames of ``num_vertices`` vertices.  ``start_frame``
    is the first frame's number (``sampleRate`` is 1.0).
    """
    name = os.fspath(path)
    header = _header(name, num_vertices, num_frames, start_frame, 1.0)
    written = 0
    with atomic_write(path, "wb") as f:
        f.write(header)
        for block in segments:
            a = check_frames(block, name)
            if a.shape[1] != num_vertices:
                raise OutputError(f"{name}: a block of {a.shape[1]} vertices in a cache of {num_vertices}")
            f.write(memoryview(np.ascontiguousarray(a, dtype="<f4")).cast("B"))
            written += a.shape[0]
        if written != num_frames:
            raise OutputError(f"{name}: {written} frames written, the header says {num_frames}")
