"""Point Cache 2 (``.pc2``) writer.

Layout (little endian): ``char[12] "POINTCACHE2\\0"``, ``int32 version (=1)``,
``int32 numPoints``, ``float32 startFrame``, ``float32 sampleRate``,
``int32 numSamples``, then ``numSamples x numPoints x 3`` float32 — the
layout :func:`famc.encoder.formats.read_pc2` reads.
"""
from __future__ import annotations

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


def write_pc2(path: str | os.PathLike, frames: object, start_frame: float = 0.0,
              sample_rate: float = 1.0) -> None:
    """Write ``frames`` (F, V, 3) as a PC2 file, atomically; values are stored as float32.

    ``sample_rate`` is PC2's frame step between samples (1.0 = every frame).
    """
    a = check_frames(frames, os.fspath(path))
    data = np.ascontiguousarray(a, dtype="<f4")
    header = _HEADER.pack(b"POINTCACHE2\0", 1, a.shape[1], start_frame, sample_rate, a.shape[0])
    with atomic_write(path, "wb") as f:
        f.write(header)
        f.write(memoryview(data).cast("B"))


def write_pc2_segments(path: str | os.PathLike, num_frames: int, num_vertices: int,
                       segments: Iterable[np.ndarray]) -> None:
    """Write a PC2 file from consecutive blocks of frames, atomically.

    Memory stays bounded by one block (a decoded segment); the blocks must add
    up to ``num_frames`` frames of ``num_vertices`` vertices.
    """
    name = os.fspath(path)
    header = _HEADER.pack(b"POINTCACHE2\0", 1, num_vertices, 0.0, 1.0, num_frames)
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
