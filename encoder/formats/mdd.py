"""MDD point cache (``.mdd``, LightWave / Blender) reader.

Layout (big endian): ``int32 frames``, ``int32 verts``,
``float32 times[frames]`` (seconds), then ``frames x verts x 3`` float32.
Some exporters (Blender's among them) append the rest pose as one extra
frame; a file holding ``frames + 1`` frames is accepted and that trailing
frame dropped.  The header is checked against the file size before reading.
The times give the frame rate and the first frame's number
(:func:`mdd_timing`); they must increase evenly.
"""
from __future__ import annotations

import os
import struct

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats.files import open_input, read_exactly
from famc.encoder.formats.header import read_cache_header
from famc.encoder.formats.timing import MAX_FPS, MIN_FPS
from famc.encoder.framesource import CacheFrames

__all__ = ["MDD_HEADER", "read_mdd", "open_mdd", "mdd_fps", "mdd_timing"]

MDD_HEADER = struct.Struct(">ii")


def _sizes(count: int, points: int) -> tuple[int, int]:
    """File sizes of an MDD without and with the trailing rest-pose frame."""
    plain = MDD_HEADER.size + 4 * count + 12 * points * count
    return plain, plain + 12 * points


def _little_endian_fits(head: bytes, size: int) -> bool:
    """True when the header read little endian matches the file size (a common exporter bug)."""
    count, points = struct.unpack("<ii", head)
    return count > 0 and points > 0 and size in _sizes(count, points)


def _layout_error(name: str, head: bytes, size: int) -> InputError:
    """The most useful explanation of a header that does not fit the file."""
    count, points = MDD_HEADER.unpack(head)
    if _little_endian_fits(head, size):
        return InputError(f"{name}: this MDD file is written little endian; MDD is big endian "
                          "(re-export it, or swap the bytes of every 32-bit field)")
    if count <= 0 or points <= 0:
        return InputError(f"{name}: MDD header has frames={count}, verts={points}; both must be "
                          "positive")
    plain, with_rest = _sizes(count, points)
    problem = "truncated" if size < plain else "has an unexpected size"
    return InputError(f"{name}: MDD file {problem}: header says {count} frames x {points} "
                      f"vertices = {plain} bytes ({with_rest} with a rest pose), "
                      f"the file has {size} bytes")


def read_mdd(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read an MDD file: ``(frames (F, V, 3) float32, times (F,) float32 seconds)``.

    A trailing rest-pose frame (file size of ``frames + 1`` frames) is
    dropped.  Raises :class:`InputError` for non-positive counts or a size
    matching neither layout (the message gives both expected sizes).
    """
    with open_input(path, "an .mdd file") as (name, f, size):
        head, (count, points) = read_cache_header(f, name, size, MDD_HEADER, "MDD")
        # Compared with the file size before anything is allocated (Python integers, no wrap).
        if count <= 0 or points <= 0 or size not in _sizes(count, points):
            raise _layout_error(name, head, size)
        times = np.frombuffer(read_exactly(f, 4 * count, name, "MDD"), dtype=">f4")
        frames = np.frombuffer(read_exactly(f, 12 * count * points, name, "MDD"), dtype=">f4")
    return (frames.reshape(count, points, 3).astype(np.float32),
            times.astype(np.float32))


def open_mdd(path: str | os.PathLike) -> tuple[CacheFrames, np.ndarray]:
    """As :func:`read_mdd`, with the frames left on disk: a :class:`CacheFrames` that reads
    them a block at a time (a trailing rest pose is left out; the size is checked here)."""
    with open_input(path, "an .mdd file") as (name, f, size):
        head, (count, points) = read_cache_header(f, name, size, MDD_HEADER, "MDD")
        if count <= 0 or points <= 0 or size not in _sizes(count, points):
            raise _layout_error(name, head, size)
        times = np.frombuffer(read_exactly(f, 4 * count, name, "MDD"), dtype=">f4")
    return (CacheFrames(name, MDD_HEADER.size + 4 * count, count, points, ">f4"),
            times.astype(np.float32))


def _rate(times: np.ndarray) -> tuple[float | None, str | None]:
    """``(fps, None)`` for evenly spaced increasing ``times``, else ``(None, what is wrong)``.

    One frame gives ``(None, None)``: no rate, nothing wrong.  The spacing may
    vary by 1/1000 of a step plus the float32 rounding of the times (one ulp
    of the largest), so the float32 times of any writer of ``t / fps`` pass.
    """
    t = np.asarray(times, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        return None, f"frame {bad[0] + 1} has the time {t[bad[0]]} s, not a number of seconds"
    if t.size < 2:
        return None, None
    steps = np.diff(t)
    k = int(np.argmin(steps))
    if steps[k] <= 0:
        return None, (f"the frame times do not increase: frame {k + 2} is at {t[k + 1]:.9g} s, "
                      f"frame {k + 1} at {t[k]:.9g} s")
    ulp = float(np.spacing(np.float32(np.abs(t).max())))
    if steps.max() - steps.min() > 1e-3 * steps.mean() + 2 * ulp:
        return None, (f"the frame times are not evenly spaced (steps from {steps.min():.6g} to "
                      f"{steps.max():.6g} s) and a famc stream has one frame rate")
    fps = round((t.size - 1) / (t[-1] - t[0]), 3)
    # Times 1e30 s apart (or 1e-30 s) are no frame rate; the stream's time_scale could not
    # hold them either (32 bits of millihertz).
    if not MIN_FPS <= fps <= MAX_FPS:
        return None, (f"the frame times make {(t.size - 1) / (t[-1] - t[0]):.6g} frames per second, "
                      f"outside {MIN_FPS:g}..{MAX_FPS:.0f}")
    return fps, None


def mdd_fps(times: np.ndarray) -> float | None:
    """Frames per second implied by MDD sample times, or ``None`` (one frame, or no rate).

    ``(F - 1) / (t_last - t_first)`` rounded to 3 decimals, so the float32
    times that :func:`famc.decoder.formats.write_mdd` stores for 25 or
    29.97 fps give back exactly 25.0 or 29.97.  Times that are not finite,
    increasing and evenly spaced, or a rate outside ``MIN_FPS..MAX_FPS``,
    give ``None``; :func:`mdd_timing` says why instead.
    """
    return _rate(times)[0]


def mdd_timing(times: np.ndarray, name: str) -> tuple[float | None, float]:
    """``(fps or None, start frame)`` of an MDD file's frame times.

    The start frame is the first time × fps, to 1/1000 (0 for one frame).  Raises
    :class:`InputError` naming ``name`` when the times are not finite, do not
    increase, are not evenly spaced or make a rate outside
    ``MIN_FPS..MAX_FPS``; the message says that ``--fps`` replaces them.
    """
    fps, problem = _rate(times)
    if problem is not None:
        raise InputError(f"{name}: {problem}; fix the file or give --fps to ignore its times")
    return fps, (0.0 if fps is None else round(float(times[0]) * fps, 3))
