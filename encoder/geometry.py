"""Quantisation of the first frame onto the geometry grid of the MESH unit (docs/mesh.md 7.2.1).

The decoder reconstructs ``X = float32(origin + q * step)`` (8.6 of the
process); the encoder picks ``origin`` = the bounding-box minimum and one
``step`` for all axes so that the largest extent spans ``2^bits - 1`` steps,
then rounds every coordinate to the grid.  Origin and step are rounded to
binary32 *before* the coordinates are quantised, so that the grid the encoder
rounds onto is exactly the one the decoder uses.
"""
from __future__ import annotations

import numpy as np

from famc.bitstream.mesh import MAX_POSITION_BITS
from famc.encoder.errors import InputError, OptionError

_FLOAT32_MAX = float(np.finfo(np.float32).max)


def float32_bits(value: float) -> int:
    """The IEEE 754 binary32 bit pattern of ``value`` (how origin and step are coded, 7.2.1;
    the decoder's inverse is famc.bitstream.process.float32_from_bits)."""
    return int(np.array(value, dtype=np.float32).view(np.uint32))


def quantise_first_frame(X1: np.ndarray, bits: int) -> tuple[list[int], int, np.ndarray]:
    """``(origin_bits, step_bits, q1)`` for first-frame positions ``X1`` (V, 3).

    ``origin_bits`` are the binary32 bit patterns of the bounding-box minimum,
    ``step_bits`` that of ``extent / (2^bits - 1)`` (extent = the largest side
    of the box; 1.0 for a single point), and ``q1 = round((X1 - origin) / step)``
    (V, 3) int64 in ``[0, 2^bits)``.
    """
    if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) \
            or not 1 <= bits <= MAX_POSITION_BITS:
        raise OptionError(f"position bits must be an integer in 1..{MAX_POSITION_BITS}, got {bits!r}")
    X = np.asarray(X1, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or X.shape[0] == 0:
        raise InputError(f"first-frame positions must have shape (V, 3) with V >= 1, got {X.shape}")
    if not np.isfinite(X).all():
        raise InputError("first-frame positions contain NaN or infinite values")
    lo, hi = X.min(axis=0), X.max(axis=0)
    if np.abs(X).max() > _FLOAT32_MAX:
        raise InputError("first-frame positions exceed the binary32 range (|x| > 3.4e38); "
                         "rescale the animation")
    origin = lo.astype(np.float32)
    extent = float((hi - lo).max())
    levels = (1 << int(bits)) - 1
    step = np.float32(extent / levels) if extent > 0 else np.float32(1.0)
    if not np.isfinite(step) or step <= 0:
        # The extent underflows binary32 after the division: any positive step will do.
        step = np.float32(np.finfo(np.float32).tiny) if extent > 0 else np.float32(1.0)
    q = np.rint((X - origin.astype(np.float64)) / np.float64(step))
    q1 = np.clip(q, 0, levels).astype(np.int64)
    return [float32_bits(float(o)) for o in origin], float32_bits(float(step)), q1


__all__ = ["quantise_first_frame", "float32_bits"]
