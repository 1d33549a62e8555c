"""The residual coefficient levels of an animation segment as one bulk ``ae(v)`` structure.

:class:`ResidualCodec` is the block codec the ANIMATION_SEGMENT payload passes to
``rw.ae_block(s, "levels", codec, name="segment_residuals")``: it takes the sizes
from the decoding context (N frames of the segment, V vertices of the sequence,
the mesh faces for the neighbour contexts), checks them and the levels' range,
and runs the compiled kernels of :mod:`famc.bitstream.residual_kernels`.
Syntax, binarisations and contexts: docs/residuals.md, 7.4.2 and 9.6.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import residual_kernels as rk
from famc.bitstream.cabac import sink
from famc.bitstream.arrays import sorted_unique
from famc.bitstream.derived import derived
from famc.bitstream.errors import BitstreamError
from famc.bitstream.units import UnitType

ELEMENT = "segment_residuals"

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
    keys = sorted_unique(hi[hi != lo] * V + lo[hi != lo])   # sorted by vertex, then neighbour
    hi, lo = keys // V, keys % V
    ptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(np.bincount(hi, minlength=V), out=ptr[1:])
    return ptr, np.ascontiguousarray(lo)


def encode_levels(enc: Any, levels: np.ndarray, nbr: tuple[np.ndarray, np.ndarray], ctx_base: int = 0,
                  trace: np.ndarray | None = None) -> int:
    """Code ``levels`` (N, V, 3) int64 into the open block ``enc`` with :func:`rk.walk_levels`;
    returns the bins coded.  Ranges are the caller's to check."""
    bins, _ = sink.encode_walk(enc, rk.encode_levels, levels, nbr[0], nbr[1], ctx_base, rk.new_template(),
                               np.zeros(4, dtype=np.int64), trace=trace, element=ELEMENT)
    return int(bins)


def decode_levels(dec: Any, shape: tuple[int, int, int], nbr: tuple[np.ndarray, np.ndarray],
                  ctx_base: int = 0, trace: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Decode (N, V, 3) levels from the open block ``dec``: ``(levels, trace rows written)``.

    With a ``trace`` buffer (:func:`sink.new_trace`), every element is recorded
    there with its indices, value, context and cost.
    """
    levels = np.zeros(shape, dtype=np.int64)
    info = np.zeros(4, dtype=np.int64)
    _, rows = sink.decode_walk(dec, rk.decode_levels, levels, nbr[0], nbr[1], ctx_base, rk.new_template(),
                               info, trace=trace, element=ELEMENT)
    if info[0] == rk.RES_LEVEL:
        k, v, c = (int(x) for x in info[1:4])
        raise BitstreamError("residual level out of range",
                             element=f"coeff_abs_level_minus2[{k}][{v}][{c}]",
                             bitpos=dec.bitpos, allowed=f"|level| <= {rk.MAX_LEVEL}")
    if info[0] != rk.RES_OK:
        # dec.run raised already when the engine failed; anything else is ours.
        raise BitstreamError("residual decoding stopped", element=ELEMENT, bitpos=dec.bitpos,
                             value=int(info[0]))
    return levels, rows


def count_levels(ctx: np.ndarray, levels: np.ndarray, nbr: tuple[np.ndarray, np.ndarray],
                 ctx_base: int = 0) -> float:
    """Bits ``levels`` cost from the context states ``ctx`` (advanced in place as the
    encoder would): the same walk as the coder, through the counting sink.  Levels
    beyond the syntax's range are refused (the walk would code them unchecked)."""
    arr = np.ascontiguousarray(levels, dtype=np.int64)
    if arr.ndim != 3 or arr.shape[2] != 3 or (arr.size and int(np.abs(arr).max()) > rk.MAX_LEVEL):
        raise ValueError(f"levels must be (N, V, 3) with |level| <= {rk.MAX_LEVEL}")
    ptr, idx = nbr
    if ptr.shape != (arr.shape[1] + 1,) or (idx.size and (idx.min() < 0 or idx.max() >= arr.shape[1])):
        raise ValueError("the neighbours do not index the levels' vertices")
    return sink.count_bits(rk.count_levels, ctx, arr, ptr, idx, int(ctx_base), rk.new_template(),
                           np.zeros(4, dtype=np.int64), contexts=int(ctx_base) + rk.NUM_CONTEXTS)


def element_count(levels: np.ndarray) -> int:
    """How many syntax elements ``segment_residuals( )`` of ``levels`` has (an upper bound:
    inferred flags are counted as coded)."""
    nz = levels != 0
    vertex_sig = nz.any(axis=2)
    bands = vertex_sig.any(axis=1)
    V = levels.shape[1]
    return int(levels.shape[0] + V * bands.sum() + 3 * vertex_sig.sum() + 3 * nz.sum())


def _element_name(row: np.ndarray) -> str:
    name = rk.ELEMENT_NAMES.get(int(row[sink.T_ELEMENT]), "element")
    idx = "".join(f"[{int(i)}]" for i in row[sink.T_I0:sink.T_I2 + 1] if i >= 0)
    return name + idx


def _element_value(row: np.ndarray) -> str:
    ctx = int(row[sink.T_CTX])
    where = f"ctx {ctx}, " if ctx >= 0 else ""
    return f"{int(row[sink.T_VALUE])}  ({where}{row[sink.T_COST] / sink.ONE_BIT:.3f} bits)"


class ResidualCodec:
    """Block codec of ``segment_residuals( )`` (N, V, 3) int64, |level| <= 2^20 - 1 (7.4.2).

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
                       lambda: lower_neighbours(None if mesh is None else mesh.coded_faces, V))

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
        encode_levels(enc, arr, self._neighbours(s, V), self.ctx_base)

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        """Decode the levels of segment ``s`` from the open block ``dec`` (a CabacDecoder)."""
        N, V = self.shape(s)
        self._check_block(dec)
        return decode_levels(dec, (N, V, 3), self._neighbours(s, V), self.ctx_base)[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list]:
        """The levels of segment ``s`` and one trace line per syntax element (``famc-trace --elements``).

        The block is decoded twice from the same state: once plainly, which gives
        the number of elements, then with a trace buffer of exactly that size.
        """
        from famc.bitstream.syntax import TraceLine
        N, V = self.shape(s)
        self._check_block(dec)
        nbr = self._neighbours(s, V)
        probe = dec.fork()
        levels = decode_levels(probe, (N, V, 3), nbr, self.ctx_base)[0]
        trace = sink.new_trace(element_count(levels))
        levels, rows = decode_levels(dec, (N, V, 3), nbr, self.ctx_base, trace)
        return levels, [TraceLine(int(r[sink.T_BITPOS]), _element_name(r), None, _element_value(r))
                        for r in trace[:rows]]

    def summary(self, levels: np.ndarray) -> str:
        arr = np.asarray(levels)
        if arr.ndim != 3 or arr.size == 0:
            return f"levels of shape {arr.shape}"
        nz = arr != 0
        bands = int(np.any(nz.reshape(arr.shape[0], -1), axis=1).sum())
        return (f"{arr.shape[0]}x{arr.shape[1]}x3 levels: {int(nz.sum())} non-zero in {bands} "
                f"significant bands, max |level| {int(np.abs(arr).max())}")


__all__ = ["ResidualCodec", "lower_neighbours", "encode_levels", "decode_levels", "count_levels", "ELEMENT"]
