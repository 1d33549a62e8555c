"""Per-corner texture coordinates of the Asset profile's mesh unit (docs/texcoords.md 7.2.6, 8.1.6).

Two parts: ``texcoord_header( )``, fixed-length syntax in the mesh payload's
header (the grid or the lossless mode, texcoord_bits, num_texcoords), and
``corner_texcoords( )``, bulk CABAC data in the mesh block coded by the walk of
:mod:`famc.bitstream.texcoord_kernels`: per polygon corner an index into the
N entries, per entry two integers on the texcoord grid.  The decoder turns the
integers into binary32 values with :func:`dequantise_texcoords` (8.1.6 g).

What the walk needs from the rest of the mesh unit (all decoded before it): the
output polygons (their corner order is the coding order), every output vertex's
coded vertex (vertex_copies( )) and the first-frame grid coordinates q1.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from famc.bitstream import mesh_kernels as mk
from famc.bitstream import texcoord_kernels as tk
from famc.bitstream.cabac import sink
from famc.bitstream.errors import BitstreamError
from famc.bitstream.levels import LEVELS
from famc.bitstream.surface import Polygons
from famc.bitstream.syntax import SyntaxEngine, TraceLine, syntax_structure

#: Largest bit pattern of a positive finite binary32 (as mesh.FLOAT32_MAX_BITS; not imported
#: from there: mesh_payload( ) imports this module).
FLOAT32_MAX_BITS = 0x7F7FFFFF
MAX_GRID_BITS = 24            #: texcoord_bits of the grid mode
LOSSLESS_BITS = tk.MAX_TEXCOORD_BITS
#: Largest num_texcoords: 3 corners per fan triangle of the largest level (Table 10-1); the
#: decoder checks N <= C, the stream's corner count, before allocating anything for N.
MAX_TEXCOORDS = 3 * max(level.max_faces for level in LEVELS.values())
STEP_2_POW_M13 = 0x39000000   #: binary32 2^-13, the encoder's default grid step


@dataclass
class TexcoordHeader:
    """7.2.6 texcoord_header( )."""
    texcoord_lossless_flag: bool = False
    texcoord_origin: list = field(default_factory=lambda: [0, 0])
    texcoord_step: int = STEP_2_POW_M13
    texcoord_bits: int = 14
    num_texcoords: int = 1


def _check_finite(rw: SyntaxEngine, value: int, element: str) -> None:
    if (int(value) >> 23) & 0xFF == 0xFF:
        raise BitstreamError("texcoord_origin is not a finite binary32 value", element=element,
                             bitpos=rw.pos, value=f"0x{int(value):08X}", allowed="exponent field 0..254")


@syntax_structure("texcoord_header")
def texcoord_header(rw: SyntaxEngine, s: TexcoordHeader) -> None:
    rw.flag(s, "texcoord_lossless_flag")
    if not s.texcoord_lossless_flag:
        for i in range(2):
            rw.u(s.texcoord_origin, i, 32, name="texcoord_origin")
            _check_finite(rw, s.texcoord_origin[i], f"texcoord_origin[{i}]")
        rw.u(s, "texcoord_step", 32, 1, FLOAT32_MAX_BITS)
        rw.u(s, "texcoord_bits", 5, 1, MAX_GRID_BITS)
    else:
        rw.infer(s, "texcoord_bits", LOSSLESS_BITS)
    rw.ue(s, "num_texcoords", 1, MAX_TEXCOORDS)


@dataclass
class CornerTexcoords:
    """corner_texcoords( )'s value: ``corner_tc`` (C,) entry of every corner (polygon corner
    order), ``values`` (N, 2) int64 grid coordinates (lossless: keys, 8.1.6 g) of the entries."""
    corner_tc: np.ndarray
    values: np.ndarray


# ---- 8.1.6 g: grid coordinates to binary32 --------------------------------------------------

def key_to_float32(key: np.ndarray) -> np.ndarray:
    """The lossless mode's keys 0 .. 2^32 − 1 as binary32 bit patterns (uint32): the inverse of
    the order-preserving map b XOR 0x80000000 for a clear sign bit, NOT b for a set one
    (−0.0 → 0x7FFFFFFF, +0.0 → 0x80000000; the encoder's side is
    famc.encoder.texcoords.float32_to_key)."""
    k = np.asarray(key, dtype=np.int64)
    return np.where(k >= 0x80000000, k ^ 0x80000000, k ^ 0xFFFFFFFF).astype(np.uint32)


def dequantise_texcoords(h: TexcoordHeader, values: np.ndarray) -> np.ndarray:
    """8.1.6 g: the (N, 2) binary32 texture coordinates of the entries.

    Grid: binary32(binary64(origin[i]) + binary64(q) × binary64(step)), each binary64
    operation rounded to nearest even, no fused multiply-add (q < 2^24 and a binary32
    step make the product exact); beyond binary32's range it is a BitstreamError.
    Lossless: the binary32 whose bit pattern maps to the key; a key of an infinity or
    NaN pattern is a BitstreamError.
    """
    q = np.asarray(values, dtype=np.int64).reshape(-1, 2)
    if h.texcoord_lossless_flag:
        bits = key_to_float32(q)
        bad = (bits >> 23) & 0xFF == 0xFF
        if bad.any():
            i = int(np.flatnonzero(bad.reshape(-1))[0])
            raise BitstreamError("decoded texture coordinate is not a finite binary32 value",
                                 element="corner_texcoords", value=f"entry {i // 2} key {int(q.reshape(-1)[i])}",
                                 allowed="keys of finite binary32 patterns")
        return bits.view(np.float32)
    origin = np.array(h.texcoord_origin, dtype=np.uint32).view(np.float32).astype(np.float64)
    step = np.float64(np.array(h.texcoord_step, dtype=np.uint32).view(np.float32))
    x = origin + q.astype(np.float64) * step
    limit = float(np.finfo(np.float32).max)
    if x.size and not np.all(np.abs(x) <= limit):
        raise BitstreamError("decoded texture coordinate outside the binary32 range", element="texcoord_step",
                             value=float(np.abs(x).max()), allowed=f"|value| <= {limit:.6g}")
    return x.astype(np.float32)


# ---- the walk run by the block coders and the counting sink --------------------------------------

_NO_DATA = np.zeros(1, dtype=np.uint8)
_NO_DATA.setflags(write=False)
_NO_OUT = np.zeros(1, dtype=np.uint8)


def _int64(a: Any) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int64)


def _inputs(polygons: Polygons, coded_of_output: np.ndarray, q1: np.ndarray,
            num_texcoords: int) -> tuple[np.ndarray, ...]:
    """(offsets, corners, coded, q1) as the walk indexes them unchecked; ValueError if inconsistent.

    The decoder's own data (decoded polygons, copies map, q1) satisfy these by construction."""
    offsets, corners = _int64(polygons.offsets), _int64(polygons.corners)
    coded, q = _int64(coded_of_output), _int64(q1)
    P, C, Vout = offsets.shape[0] - 1, corners.shape[0], coded.shape[0]
    if (offsets.ndim != 1 or P < 0 or offsets[0] != 0 or offsets[-1] != C
            or (P and np.diff(offsets).min() < 3)):
        raise ValueError("polygon offsets must start at 0, grow by >= 3 and end at the corner count")
    if C and (corners.min() < 0 or corners.max() >= Vout):
        raise ValueError(f"polygon corners must be output vertices 0..{Vout - 1}")
    if q.ndim != 2 or q.shape[1] != 3 or (Vout and (coded.min() < 0 or coded.max() >= q.shape[0])):
        raise ValueError(f"coded_of_output must map to q1's {q.shape[0]} coded vertices")
    if num_texcoords < 1 or num_texcoords > max(C, 1):
        raise ValueError(f"num_texcoords must be in 1..{C} (every entry is used by a corner)")
    return offsets, corners, coded, q


def _work(P: int, C: int, Vout: int, N: int) -> tuple[np.ndarray, ...]:
    """Work arrays of the walk after ``values``: vlist, vcnt, alloc, known, res_abs, tri, head,
    nxt, newc, cand, info (reset by the walk)."""
    T = C - 2 * P
    return (np.zeros((Vout, tk.MAX_VERTEX_ENTRIES), np.int64), np.zeros(Vout, np.int64), np.zeros(N, np.int64),
            np.zeros(N, np.int64), np.zeros((N, 2), np.int64), np.zeros((T, 3), np.int64), np.zeros(N, np.int64),
            np.zeros(3 * T, np.int64), np.zeros(C, np.int64), np.zeros(tk.MAX_VERTEX_ENTRIES, np.int64),
            np.zeros(4, np.int64))


def _check_value(tc: CornerTexcoords, C: int, bits: int) -> tuple[np.ndarray, np.ndarray]:
    """corner_tc and values of ``tc`` as the encoder's walk reads them; ValueError otherwise."""
    ctc, vals = _int64(tc.corner_tc), _int64(tc.values)
    N = vals.shape[0] if vals.ndim == 2 else -1
    if ctc.shape != (C,) or vals.ndim != 2 or vals.shape[1] != 2 or N < 1:
        raise ValueError(f"corner_tc must be ({C},) and values (N, 2) with N >= 1")
    if not 1 <= bits <= tk.MAX_TEXCOORD_BITS:
        raise ValueError(f"texcoord_bits must be in 1..{tk.MAX_TEXCOORD_BITS}")
    if C and (ctc.min() < 0 or ctc.max() >= N or np.unique(ctc).shape[0] != N):
        raise ValueError(f"corner_tc must use every entry 0..{N - 1} (unused entries cannot be coded)")
    if vals.min() < 0 or vals.max() > (1 << bits) - 1:
        raise ValueError(f"texcoord values must be grid coordinates in 0..2^{bits} - 1")
    return ctc, vals


def _trace_or_none(trace: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray]:
    tr = None if trace is None or trace.shape[0] == 0 else trace
    return tr, sink.new_accumulator(meter=tr is not None)


def encode_corner_texcoords(enc: Any, polygons: Polygons, coded_of_output: np.ndarray, q1: np.ndarray,
                            bits: int, tc: CornerTexcoords, trace: np.ndarray | None = None) -> int:
    """Code ``tc`` into the open mesh block ``enc`` (7.2.6); returns the trace rows written."""
    N = int(np.shape(tc.values)[0])
    offsets, corners, coded, q = _inputs(polygons, coded_of_output, q1, N)
    ctc, vals = _check_value(tc, corners.shape[0], int(bits))
    tr, acc = _trace_or_none(trace)
    enc.run(tk.encode_corner_texcoords, acc, tr, _NO_DATA, offsets, corners, coded, q, int(bits), ctc, vals,
            *_work(offsets.shape[0] - 1, corners.shape[0], coded.shape[0], N), element="corner_texcoords")
    return int(acc[sink.A_ROWS])


_KERNEL_ERRORS = {tk.TERR_NEW: "new texcoord entry index", tk.TERR_OLD: "earlier texcoord entry index",
                  tk.TERR_VALUE: "texcoord grid coordinate", tk.TERR_UNUSED: "count of used texcoord entries"}


def _raise_kernel_error(info: np.ndarray, bitpos: int) -> None:
    """The walk's report (texcoord_kernels.TERR_*) as a BitstreamError naming the place and range."""
    code, i, value, top = (int(x) for x in info[:4])
    if code == tk.TERR_NONE:
        return
    if code == tk.TERR_VALUE:
        where, allowed = f"entry {i // 2} coordinate {i % 2}", f"0..{top}"
    elif code == tk.TERR_UNUSED:
        where, allowed = "the end", f"{top} (every entry used by a corner)"
    else:
        used = "not yet used" if code == tk.TERR_NEW else "already used"
        where, allowed = f"corner {i}", f"0..{top}, an entry {used}"
    raise BitstreamError(f"decoded {_KERNEL_ERRORS.get(code, 'value')} out of range at {where}",
                         element="corner_texcoords", bitpos=bitpos, value=value, allowed=allowed)


def decode_corner_texcoords_full(dec: Any, polygons: Polygons, coded_of_output: np.ndarray, q1: np.ndarray,
                                 bits: int, num_texcoords: int, trace: np.ndarray | None = None
                                 ) -> tuple[CornerTexcoords, int, np.ndarray]:
    """Decode corner_texcoords( ) from the open block: (value, trace rows, |residual| (N, 2))."""
    N = int(num_texcoords)
    C = int(np.shape(polygons.corners)[0])
    if not 1 <= N <= max(C, 1):
        raise BitstreamError("num_texcoords exceeds the number of polygon corners", element="num_texcoords",
                             value=N, allowed=f"1..{C}")
    offsets, corners, coded, q = _inputs(polygons, coded_of_output, q1, N)
    tr, acc = _trace_or_none(trace)
    ctc = np.zeros(C, np.int64)
    vals = np.zeros((N, 2), np.int64)
    work = _work(offsets.shape[0] - 1, C, coded.shape[0], N)
    start = dec.bitpos
    dec.run(tk.decode_corner_texcoords, acc, tr, _NO_OUT, offsets, corners, coded, q, int(bits), ctc, vals, *work,
            element="corner_texcoords")
    _raise_kernel_error(work[-1], start)
    return CornerTexcoords(ctc, vals), int(acc[sink.A_ROWS]), work[4]


def decode_corner_texcoords(dec: Any, polygons: Polygons, coded_of_output: np.ndarray, q1: np.ndarray,
                            bits: int, num_texcoords: int) -> CornerTexcoords:
    """Decode corner_texcoords( ) (7.2.6, 8.1.6) from the open mesh block ``dec``."""
    return decode_corner_texcoords_full(dec, polygons, coded_of_output, q1, bits, num_texcoords)[0]


def count_corner_texcoords(ctx: np.ndarray, polygons: Polygons, coded_of_output: np.ndarray, q1: np.ndarray,
                           bits: int, tc: CornerTexcoords) -> float:
    """Bits corner_texcoords( ) of ``tc`` costs from the mesh block's context states ``ctx``
    (advanced in place as the encoder would): the coder's own walk through the counting sink."""
    if not (isinstance(ctx, np.ndarray) and ctx.dtype == np.uint8 and ctx.shape == (mk.NUM_MESH_CTX,)
            and ctx.flags.c_contiguous and ctx.flags.writeable):
        raise ValueError(f"ctx must be the mesh block's {mk.NUM_MESH_CTX} writable uint8 context states")
    N = int(np.shape(tc.values)[0])
    offsets, corners, coded, q = _inputs(polygons, coded_of_output, q1, N)
    ctc, vals = _check_value(tc, corners.shape[0], int(bits))
    acc = sink.new_accumulator(meter=True)
    st, data, out = sink.count_state()
    data.setflags(write=False)
    tk.count_corner_texcoords(st, data, out, ctx, acc, None, offsets, corners, coded, q, int(bits), ctc, vals,
                              *_work(offsets.shape[0] - 1, corners.shape[0], coded.shape[0], N))
    return acc[sink.A_COST] / sink.ONE_BIT


#: What the codec reads from the payload being coded: (polygons, coded_of_output, q1, header).
Inputs = Callable[[Any], tuple[Polygons, np.ndarray, np.ndarray, TexcoordHeader]]


def payload_inputs(s: Any) -> tuple[Polygons, np.ndarray, np.ndarray, TexcoordHeader]:
    """The default :data:`Inputs`: ``s.polygons``, ``s.coded_of_output``, ``s.q1``, ``s.texcoord_header``."""
    return s.polygons, s.coded_of_output, s.q1, s.texcoord_header


class TexcoordsCodec:
    """7.2.6 corner_texcoords( ) as a BlockCodec for ``rw.ae_block`` (value: CornerTexcoords)."""

    def __init__(self, inputs: Inputs = payload_inputs) -> None:
        self.inputs = inputs

    def encode(self, enc: Any, s: Any, value: CornerTexcoords) -> None:
        polygons, coded, q1, h = self.inputs(s)
        if int(np.shape(value.values)[0]) != h.num_texcoords:
            raise BitstreamError("texcoord entries do not match num_texcoords", element="corner_texcoords",
                                 value=int(np.shape(value.values)[0]), allowed=str(h.num_texcoords))
        try:
            encode_corner_texcoords(enc, polygons, coded, q1, h.texcoord_bits, value)
        except ValueError as e:
            raise BitstreamError(str(e), element="corner_texcoords") from None

    def decode(self, dec: Any, s: Any) -> CornerTexcoords:
        polygons, coded, q1, h = self.inputs(s)
        return decode_corner_texcoords(dec, polygons, coded, q1, h.texcoord_bits, h.num_texcoords)

    def decode_elements(self, dec: Any, s: Any) -> tuple[CornerTexcoords, list[TraceLine]]:
        """The value and one trace line per element; a first decode from a fork sizes the trace
        (at most 3 index elements a corner, bitLength(|r|) + 1 elements a residual)."""
        polygons, coded, q1, h = self.inputs(s)
        args = (polygons, coded, q1, h.texcoord_bits, h.num_texcoords)
        res_abs = decode_corner_texcoords_full(dec.fork(), *args)[2]
        n_bits = (res_abs[..., None] >> np.arange(tk.MAX_TEXCOORD_BITS + 1)).astype(bool).sum()
        trace = sink.new_trace(int(3 * np.shape(polygons.corners)[0] + res_abs.size + n_bits))
        value, rows, _ = decode_corner_texcoords_full(dec, *args, trace=trace)
        return value, sink.element_lines(trace, rows, tk.ELEMENT_NAMES)

    def summary(self, value: CornerTexcoords) -> str:
        return f"{np.shape(value.corner_tc)[0]} corners, {np.shape(value.values)[0]} texture coordinates"


TEXCOORDS_CODEC = TexcoordsCodec()

__all__ = ["TexcoordHeader", "texcoord_header", "CornerTexcoords", "key_to_float32",
           "dequantise_texcoords", "encode_corner_texcoords", "decode_corner_texcoords",
           "decode_corner_texcoords_full", "count_corner_texcoords", "TexcoordsCodec", "TEXCOORDS_CODEC",
           "payload_inputs", "MAX_GRID_BITS", "LOSSLESS_BITS", "MAX_TEXCOORDS", "STEP_2_POW_M13"]
