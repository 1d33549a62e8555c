"""The encoder's texture-coordinate grid (non-normative; docs/texcoords.md "Encoder side").

:func:`quantise_texcoords` turns an asset's indexed texture coordinates (OBJ
``vt`` + per-corner indices, glTF TEXCOORD_0 after de-indexing) into what
``texcoord_header( )`` and ``corner_texcoords( )`` carry: the grid (or the
lossless mode), the entries' integer coordinates and every corner's entry.

* default: the largest power-of-two step <= 2 × 1e-4 (2^-13), so that every
  decoded coordinate lies within 1e-4 of the input; the origin a multiple of
  the step (with a power-of-two step the decoder's binary32 values are then
  exact multiples of it); when 24 bits cannot span the range at that step, or
  the decoded values miss the bound, the lossless mode;
* ``precision=p``: the same rule with bound p; ``step=s``: that grid step;
* ``lossless=True``: the binary32 values themselves, decoded bit-exactly.

Entries no corner uses are dropped (the bitstream has no way to carry them).
By default the others are renumbered in the order the coded corners first use
them, which costs almost nothing to code (8.1.6 a) and is the identity when the
input is in that order already; ``first_use_order=False`` keeps the input's
order at the price of tc_new_delta bits (docs/texcoords.md, measurements).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from famc.bitstream.texcoords import (LOSSLESS_BITS, MAX_GRID_BITS, CornerTexcoords, TexcoordHeader,
                                      dequantise_texcoords)
from famc.encoder.errors import InputError, OptionError
from famc.encoder.geometry import float32_bits

DEFAULT_PRECISION = 1e-4


@dataclass
class QuantisedTexcoords:
    """What the mesh unit codes, and how it relates to the input."""
    header: TexcoordHeader
    value: CornerTexcoords
    kept: np.ndarray        # (N,) input entry of every coded entry
    max_error: float        # largest |decoded − input| over the kept entries (0.0 lossless)


def float32_to_key(bits: np.ndarray) -> np.ndarray:
    """8.1.6 g, lossless mode: the order-preserving map of binary32 bit patterns to
    0 .. 2^32 − 1 that famc.bitstream.texcoords.key_to_float32 inverts: b XOR 0x80000000 for a
    clear sign bit, NOT b for a set one (−0.0 → 0x7FFFFFFF, +0.0 → 0x80000000)."""
    b = np.asarray(bits, dtype=np.int64) & 0xFFFFFFFF
    return np.where(b < 0x80000000, b ^ 0x80000000, b ^ 0xFFFFFFFF)


def _check_input(texcoords: np.ndarray, corner_texcoords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    uv = np.asarray(texcoords)
    ctc = np.asarray(corner_texcoords)
    if uv.ndim != 2 or uv.shape[1] != 2 or uv.shape[0] == 0:
        raise InputError(f"texture coordinates must have shape (N, 2) with N >= 1, got {uv.shape}")
    if ctc.ndim != 1 or ctc.shape[0] == 0 or ctc.dtype.kind not in "iu":
        raise InputError("per-corner texture coordinate indices must be a non-empty integer array")
    if ctc.min() < 0 or ctc.max() >= uv.shape[0]:
        raise InputError(f"texture coordinate index {int(ctc.max() if ctc.max() >= uv.shape[0] else ctc.min())} "
                         f"is out of range: there are {uv.shape[0]} texture coordinates")
    with np.errstate(over="ignore", invalid="ignore"):   # beyond binary32: infinite, refused below
        uv32 = uv.astype(np.float32)
    bad = ~np.isfinite(uv32).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"texture coordinate {i} is ({uv[i, 0]}, {uv[i, 1]}): NaN or infinite texture "
                         f"coordinates (or beyond binary32's range) cannot be coded; {int(bad.sum())} such")
    return uv32, ctc.astype(np.int64)


def _entries(uv32: np.ndarray, ctc: np.ndarray, first_use_order: bool) -> tuple[np.ndarray, np.ndarray]:
    """(kept input entries in coded order, corner entries in coded numbering)."""
    if first_use_order:
        _, first = np.unique(ctc, return_index=True)
        kept = ctc[np.sort(first)]
    else:
        kept = np.unique(ctc)
    rank = np.full(uv32.shape[0], -1, dtype=np.int64)
    rank[kept] = np.arange(kept.shape[0])
    return kept, rank[ctc]


def _grid_step(precision: float | None, step: float | None) -> np.float32:
    if step is not None:
        s = np.float32(step)
        if not (np.isfinite(s) and s > 0):
            raise OptionError(f"texture coordinate step must be a positive binary32 value, got {step!r}")
        return s
    p = DEFAULT_PRECISION if precision is None else float(precision)
    if not (math.isfinite(p) and p > 0):
        raise OptionError(f"texture coordinate precision must be a positive number, got {precision!r}")
    e = math.floor(math.log2(2.0 * p))
    return np.float32(2.0 ** max(e, -149))


def _lossless(uv: np.ndarray, ctc: np.ndarray, kept: np.ndarray) -> QuantisedTexcoords:
    keys = float32_to_key(uv.view(np.uint32))
    h = TexcoordHeader(texcoord_lossless_flag=True, texcoord_bits=LOSSLESS_BITS, num_texcoords=uv.shape[0])
    return QuantisedTexcoords(h, CornerTexcoords(ctc, keys.astype(np.int64)), kept, 0.0)


def quantise_texcoords(texcoords: np.ndarray, corner_texcoords: np.ndarray, *, precision: float | None = None,
                       step: float | None = None, lossless: bool = False,
                       first_use_order: bool = True) -> QuantisedTexcoords:
    """The header and value of ``corner_texcoords( )`` for (N, 2) ``texcoords`` and (C,)
    ``corner_texcoords`` (indices, in the order of the coded polygons' corners).

    Raises InputError (one line) for NaN / infinite coordinates, OptionError for a bad
    option or a user ``step`` too fine for 2^24 grid values over the range."""
    if precision is not None and step is not None:
        raise OptionError("give a texture coordinate precision or a step, not both")
    uv32, ctc = _check_input(texcoords, corner_texcoords)
    kept, coded_ctc = _entries(uv32, ctc, first_use_order)
    uv = np.ascontiguousarray(uv32[kept])
    if lossless:
        return _lossless(uv, coded_ctc, kept)
    s = _grid_step(precision, step)
    s64 = np.float64(s)
    # The origin: a multiple of the step at or below the minimum, exactly representable.
    origin = np.floor(uv.min(axis=0).astype(np.float64) / s64) * s64
    origin = origin.astype(np.float32)
    origin = np.where(origin.astype(np.float64) > uv.min(axis=0), origin - s, origin).astype(np.float32)
    q = np.rint((uv.astype(np.float64) - origin.astype(np.float64)) / s64)
    bits = max(1, int(q.max()).bit_length()) if np.isfinite(q).all() else MAX_GRID_BITS + 1
    if bits > MAX_GRID_BITS:
        if step is not None:
            raise OptionError(f"texture coordinate step {float(s)!r} needs {bits} bits over the coordinates' "
                              f"range; at most {MAX_GRID_BITS}: use a larger step or the lossless mode")
        return _lossless(uv, coded_ctc, kept)
    h = TexcoordHeader(texcoord_origin=[float32_bits(float(o)) for o in origin], texcoord_step=float32_bits(float(s)),
                       texcoord_bits=bits, num_texcoords=uv.shape[0])
    qi = np.clip(q, 0, (1 << bits) - 1).astype(np.int64)
    err = float(np.abs(dequantise_texcoords(h, qi).astype(np.float64) - uv).max())
    bound = DEFAULT_PRECISION if precision is None else float(precision)
    if step is None and err > bound:
        return _lossless(uv, coded_ctc, kept)
    return QuantisedTexcoords(h, CornerTexcoords(coded_ctc, qi), kept, err)


__all__ = ["QuantisedTexcoords", "quantise_texcoords", "float32_to_key", "DEFAULT_PRECISION"]
