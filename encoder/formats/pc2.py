"""Point Cache 2 (``.pc2``) reader: every frame's vertex positions.

Layout (little endian; ``data/README.md``): ``char[12] "POINTCACHE2\\0"``,
``int32 version (=1)``, ``int32 numPoints``, ``float32 startFrame``,
``float32 sampleRate``, ``int32 numSamples``, then
``numSamples x numPoints x 3`` float32, frame after frame.  The header is
validated against the file size before any sample is read, so a truncated
or mislabelled file fails at once with the expected and actual sizes.
"""
from __future__ import annotations

import os
import struct

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats.files import open_input, read_exactly
from famc.encoder.formats.header import read_cache_header

__all__ = ["PC2_MAGIC", "PC2_HEADER", "read_pc2"]

PC2_MAGIC = b"POINTCACHE2\0"
#: magic, version, numPoints, startFrame, sampleRate, numSamples
PC2_HEADER = struct.Struct("<12siiffi")


def read_pc2(path: str | os.PathLike) -> tuple[np.ndarray, float, float]:
    """Read a PC2 file: ``(frames (F, V, 3) float32, start_frame, sample_rate)``.

    ``sample_rate`` is PC2's frame step between samples (1.0 = every frame),
    not frames per second.  Raises :class:`InputError` for a bad magic or
    version, non-positive counts, and a file size that disagrees with the
    header (truncated or with trailing bytes).
    """
    with open_input(path, "a .pc2 file") as (name, f, size):
        _, (magic, version, points, start, rate, samples) = read_cache_header(
            f, name, size, PC2_HEADER, "PC2")
        if magic != PC2_MAGIC:
            raise InputError(f"{name}: not a PC2 file: magic {magic!r}, expected {PC2_MAGIC!r}")
        if version != 1:
            raise InputError(f"{name}: PC2 version {version} is not supported (only version 1 "
                             "exists)")
        if points <= 0 or samples <= 0:
            raise InputError(f"{name}: PC2 header has numPoints={points}, numSamples={samples}; "
                             "both must be positive")
        # Python integers: a header claiming 2^31 frames cannot wrap around to the file size.
        expected = PC2_HEADER.size + 12 * points * samples
        if size != expected:
            problem = "truncated" if size < expected else "has trailing data"
            raise InputError(f"{name}: PC2 file {problem}: header says {samples} frames x "
                             f"{points} vertices = {expected} bytes, the file has {size} bytes")
        payload = read_exactly(f, expected - PC2_HEADER.size, name, "PC2")
    frames = np.frombuffer(payload, dtype="<f4").reshape(samples, points, 3)
    return frames.astype(np.float32, copy=False), float(start), float(rate)
