"""Point Cache 2 (``.pc2``) reader: every frame's vertex positions.

Layout (little endian; ``data/README.md``): ``char[12] "POINTCACHE2\\0"``,
``int32 version (=1)``, ``int32 numPoints``, ``float32 startFrame``,
``float32 sampleRate``, ``int32 numSamples``, then
``numSamples x numPoints x 3`` float32, frame after frame.  The header is
validated against the file size before any sample is read, so a truncated
or mislabelled file fails at once with the expected and actual sizes.

Timing (:func:`pc2_timing`): PC2 counts in frames of the scene it is played
in.  ``startFrame`` is the scene frame of the first sample and
``sampleRate`` the number of scene frames from one sample to the next (1.0:
one sample per frame; 0.5: two) — Blender's exporter and 3ds Max's
PointCache2 write them so.  No frames per second are recorded.
"""
from __future__ import annotations

import math
import os
import struct

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats.files import open_input, read_exactly
from famc.encoder.formats.header import read_cache_header
from famc.encoder.formats.timing import DEFAULT_FPS, MAX_FPS, MIN_FPS
from famc.encoder.framesource import CacheFrames

__all__ = ["PC2_MAGIC", "PC2_HEADER", "read_pc2", "open_pc2", "pc2_timing"]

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
        points, start, rate, samples = _header(f, name, size)
        payload = read_exactly(f, 12 * points * samples, name, "PC2")
    frames = np.frombuffer(payload, dtype="<f4").reshape(samples, points, 3)
    return frames.astype(np.float32, copy=False), float(start), float(rate)


def open_pc2(path: str | os.PathLike) -> tuple[CacheFrames, float, float]:
    """As :func:`read_pc2`, with the frames left on disk: a :class:`CacheFrames` that reads
    them a block at a time (the header is checked against the file size here)."""
    with open_input(path, "a .pc2 file") as (name, f, size):
        points, start, rate, samples = _header(f, name, size)
    return CacheFrames(name, PC2_HEADER.size, samples, points, "<f4"), float(start), float(rate)


def _header(f, name: str, size: int) -> tuple[int, float, float, int]:
    """``(numPoints, startFrame, sampleRate, numSamples)``, checked against the file ``size``."""
    _, (magic, version, points, start, rate, samples) = read_cache_header(f, name, size, PC2_HEADER, "PC2")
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
    return points, start, rate, samples


def pc2_timing(start_frame: float, sample_rate: float, name: str) -> tuple[float | None, float]:
    """``(fps or None, start frame)`` of a PC2 header's ``startFrame`` and ``sampleRate``.

    A ``sample_rate`` of 1 (a sample every frame) gives no frame rate: the
    file does not record one.  Any other gives ``DEFAULT_FPS / sample_rate``
    rounded to 1/1000 (a scene at the default rate assumed: 0.5 -> 50 fps).
    Raises :class:`InputError` naming ``name`` for a sample rate that is zero,
    negative or not a number, for a start frame that is not finite, and for a
    rate outside ``MIN_FPS..MAX_FPS``; each message says that ``--fps``
    replaces the file's timing.
    """
    if not math.isfinite(start_frame):
        raise InputError(f"{name}: PC2 startFrame is {start_frame}, not a frame number; fix the "
                         "header or give --fps to ignore the file's timing")
    if not (math.isfinite(sample_rate) and sample_rate > 0):
        raise InputError(f"{name}: PC2 sampleRate is {sample_rate:g} frames per sample; it must be "
                         "positive (1.0: one sample per frame); fix the header or give --fps to "
                         "ignore the file's timing")
    if sample_rate == 1.0:
        return None, float(start_frame)
    fps = round(DEFAULT_FPS / sample_rate, 3)
    if not MIN_FPS <= fps <= MAX_FPS:
        raise InputError(f"{name}: PC2 sampleRate {sample_rate:g} frames per sample makes "
                         f"{DEFAULT_FPS / sample_rate:.6g} samples per second at {DEFAULT_FPS:g} fps, "
                         f"outside {MIN_FPS:g}..{MAX_FPS:.0f}; give --fps")
    return fps, float(start_frame)
