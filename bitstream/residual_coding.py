"""The residual coefficient levels of an animation segment as one bulk ``ae(v)`` structure.

:class:`ResidualCodec` is the block codec the ANIMATION_SEGMENT payload passes to
``rw.ae_block(s, "levels", codec, name="residual_levels")``: it takes the sizes
from the decoding context (N frames of the segment, V vertices of the sequence,
the mesh faces for the neighbour contexts), checks them and the levels' range,
and runs the compiled kernels of :mod:`famc.bitstream.residual_kernels`.
Syntax, binarisations and contexts: docs/residuals.md, 7.4.2 and 9.6.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import residual_kernels as rk
from famc.bitstream.derived import derived
from famc.bitstream.errors import BitstreamError
from famc.bitstream.units import UnitType

ELEMENT = "residual_levels"

#: preCtxState of the residual contexts (9.2.1): band and vertex significance
#: start biased toward 0 (most bands and vertices are zero at high frequencies);
#: the others start equiprobable and adapt.
_PRE_BAND_SIG = 64
_PRE_VERTEX_SIG = 40
_PRE_OTHER = 64


def _pre_ctx_state() -> np.ndarray:
    pre = np.full(rk.NUM_CONTEXTS, _PRE_OTHER, dtype=np.int64)
    pre[rk.CTX_BAND_SIG:rk.CTX_VERTEX_SIG] = _PRE_BAND_SIG
    pre[rk.CTX_VERTEX_SIG:rk.CTX_COEFF_SIG] = _PRE_VERTEX_SIG
    return pre


def lower_neighbours(faces: np.ndarray | None, num_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR of each vertex's mesh neighbours with a smaller index: ``(ptr (V+1,), idx)`` int64.

    Two vertices are neighbours when an edge of a face joins them; each pair
    appears once, neighbours in increasing index.  No faces: no neighbours.
    """
    V = int(num_vertices)
    if faces is None or len(faces) == 0:
        return np.zeros(V + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    f = np.asarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or f.min() < 0 or f.max() >= V:
        raise BitstreamError("mesh faces do not index the sequence's vertices", element="faces",
                             value=f"shape {f.shape}", allowed=f"(T, 3) indices in 0..{V - 1}")
    a = f[:, [0, 1, 2]].reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    hi, lo = np.maximum(a, b), np.minimum(a, b)
    keys = np.unique(hi[hi != lo] * V + lo[hi != lo])   # sorted by vertex, then neighbour
    hi, lo = keys // V, keys % V
    ptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(np.bincount(hi, minlength=V), out=ptr[1:])
    return ptr, np.ascontiguousarray(lo)


class ResidualCodec:
    """Block codec of ``residual_levels`` (N, V, 3) int64, |level| <= 2^20 - 1 (7.4.2).

    ``ctx_base`` is the index of the codec's first context variable in the
    enclosing CABAC block; the block's preCtxState holds :attr:`pre_ctx_state`
    at ``ctx_base .. ctx_base + num_contexts - 1``.
    """

    def __init__(self, ctx_base: int = 0) -> None:
        if not isinstance(ctx_base, (int, np.integer)) or ctx_base < 0:
            raise ValueError(f"ctx_base must be a non-negative int, got {ctx_base!r}")
        self.ctx_base = int(ctx_base)

    @property
    def num_contexts(self) -> int:
        return rk.NUM_CONTEXTS

    @property
    def pre_ctx_state(self) -> np.ndarray:
        """preCtxState values of the codec's contexts, in context order (1..126)."""
        return _pre_ctx_state()

    # -- sizes from the decoding context ------------------------------------------------
    @staticmethod
    def shape(s: Any) -> tuple[int, int]:
        """(N, V) of segment ``s``: its frame count and the sequence's vertex count."""
        seq = s.ctx.seq
        first, end = seq.segment_range(int(s.segment_index))
        N, V = end - first, int(seq.num_vertices)
        if N < 1 or V < 1:
            raise BitstreamError("animation segment has no frames or no vertices",
                                 element="segment_index", value=int(s.segment_index),
                                 allowed=f"0..{seq.num_segments - 1}")
        return N, V

    @staticmethod
    def _neighbours(s: Any, V: int) -> tuple[np.ndarray, np.ndarray]:
        mesh = s.ctx.get(UnitType.MESH)
        return derived(s.ctx, f"lower_neighbours/{V}", (mesh,),
                       lambda: lower_neighbours(None if mesh is None else mesh.faces, V))

    def _check_block(self, coder: Any) -> None:
        coder._check_ctx(self.ctx_base, rk.NUM_CONTEXTS, ELEMENT)

    # -- BlockCodec -------------------------------------------------------------------
    def encode(self, enc: Any, s: Any, levels: np.ndarray) -> None:
        """Code ``levels`` of segment ``s`` into the open block ``enc`` (a CabacEncoder)."""
        N, V = self.shape(s)
        arr = np.asarray(levels)
        if arr.shape != (N, V, 3) or not np.issubdtype(arr.dtype, np.integer):
            raise BitstreamError("residual levels do not match the segment's size", element=ELEMENT,
                                 bitpos=enc.bitpos, value=f"shape {arr.shape} dtype {arr.dtype}",
                                 allowed=f"({N}, {V}, 3) integers")
        arr = np.ascontiguousarray(arr, dtype=np.int64)
        if arr.size and int(np.abs(arr).max()) > rk.MAX_LEVEL:
            where = np.unravel_index(int(np.abs(arr).argmax()), arr.shape)
            raise BitstreamError("residual level out of range", element=f"{ELEMENT}{list(where)}",
                                 bitpos=enc.bitpos, value=int(arr[where]),
                                 allowed=f"-{rk.MAX_LEVEL}..{rk.MAX_LEVEL}")
        self._check_block(enc)
        ptr, idx = self._neighbours(s, V)
        enc.run(rk.encode_levels, arr, ptr, idx, self.ctx_base, rk.new_template(), element=ELEMENT)

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        """Decode the levels of segment ``s`` from the open block ``dec`` (a CabacDecoder)."""
        N, V = self.shape(s)
        self._check_block(dec)
        ptr, idx = self._neighbours(s, V)
        levels = np.zeros((N, V, 3), dtype=np.int64)
        info = np.zeros(4, dtype=np.int64)
        dec.run(rk.decode_levels, levels, ptr, idx, self.ctx_base, rk.new_template(), info,
                element=ELEMENT)
        if info[0] == rk.RES_LEVEL:
            k, v, c = (int(x) for x in info[1:4])
            raise BitstreamError("residual level out of range",
                                 element=f"coeff_abs_level_minus2[{k}][{v}][{c}]",
                                 bitpos=dec.bitpos, allowed=f"|level| <= {rk.MAX_LEVEL}")
        if info[0] != rk.RES_OK:
            # dec.run raised already when the engine failed; anything else is ours.
            raise BitstreamError("residual decoding stopped", element=ELEMENT, bitpos=dec.bitpos,
                                 value=int(info[0]))
        return levels

    def summary(self, levels: np.ndarray) -> str:
        arr = np.asarray(levels)
        if arr.ndim != 3 or arr.size == 0:
            return f"levels of shape {arr.shape}"
        nz = arr != 0
        bands = int(np.any(nz.reshape(arr.shape[0], -1), axis=1).sum())
        return (f"{arr.shape[0]}x{arr.shape[1]}x3 levels: {int(nz.sum())} non-zero in {bands} "
                f"significant bands, max |level| {int(np.abs(arr).max())}")


__all__ = ["ResidualCodec", "lower_neighbours", "ELEMENT"]
