"""MDD point cache (``.mdd``, LightWave / Blender) reader.

Layout (big endian): ``int32 frames``, ``int32 verts``,
``float32 times[frames]`` (seconds), then ``frames x verts x 3`` float32.
Some exporters (Blender's among them) append the rest pose as one extra
frame; a file holding ``frames + 1`` frames is accepted and that trailing
frame dropped.  The header is checked against the file size before reading.
"""
from __future__ import annotations

import os
import struct

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats.files import open_input, read_exactly
from famc.encoder.formats.header import read_cache_header

__all__ = ["MDD_HEADER", "read_mdd", "mdd_fps"]

MDD_HEADER = struct.Struct(">ii")
#: Frame rates kept from MDD times; others are not rates (and would not fit the stream's header).
MIN_FPS, MAX_FPS = 1e-3, 1e6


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


def mdd_fps(times: np.ndarray) -> float | None:
    """Frames per second implied by MDD sample times, or ``None`` if not uniform.

    ``(F - 1) / (t_last - t_first)`` rounded to 3 decimals, so the float32
    times that :func:`famc.decoder.formats.write_mdd` stores for 25 or
    29.97 fps give back exactly 25.0 or 29.97.  A rate outside
    ``MIN_FPS..MAX_FPS`` is ``None`` too.
    """
    t = np.asarray(times, dtype=np.float64)
    if t.size < 2:
        return None
    steps = np.diff(t)
    if not np.all(np.isfinite(steps)) or steps.min() <= 0:
        return None
    if steps.max() - steps.min() > 1e-3 * steps.mean():
        return None
    fps = round((t.size - 1) / (t[-1] - t[0]), 3)
    # Times 1e30 s apart (or 1e-30 s) are no frame rate; the stream's time_scale could not
    # hold them either (32 bits of millihertz), so the rate is dropped, not the animation.
    return fps if MIN_FPS <= fps <= MAX_FPS else None
