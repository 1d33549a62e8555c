"""The CABAC arithmetic coding engine (docs/cabac.md 9.2 to 9.4), decoder and encoder.

The engine is the M-coder of H.264 (ITU-T H.264 9.3.1.2, 9.3.3.2, 9.3.4) with the
slice QP removed from the context initialisation.  Everything here is a numba
function (``@njit(cache=True, _nrt=False)``, :data:`cabac_jit`) over plain arrays,
so that bulk kernels written elsewhere call the per-bin functions in their own
compiled loops:

* a context model is one ``np.uint8`` entry ``(pStateIdx << 1) | valMPS`` of the
  array ``ctx`` (9.2.1);
* the encoder state ``es`` is an ``np.int64`` array indexed by the ``E_*``
  constants, its output a caller-supplied ``np.uint8`` buffer ``out`` filled MSB
  first.  When ``out`` is full the engine sets ``es[E_OVERFLOW]`` and keeps
  counting bytes without storing them, so a caller can retry with the exact
  capacity (the count :func:`enc_finish` returns): encoding is deterministic;
* the decoder state ``ds`` is an ``np.int64`` array indexed by the ``D_*``
  constants; it reads ``data[start_byte:end_byte]``.  Bits past ``end_byte``
  read as zero and are counted in ``ds[D_OVERREAD]``: a correct block is never
  over-read (the decoder reads exactly the bits the encoder wrote), so any
  over-read is corruption or truncation.  No function indexes outside ``data``.

The per-bin functions do not check ``ctx_idx`` against ``ctx`` (that costs a
branch per bin): callers pass valid indices; the binarisations and the Python
classes of :mod:`famc.bitstream.cabac.coder` check them once per element.  Nor do
they stop on errors: a decoding kernel checks :func:`dec_status` after its loop
(and may inside it, to stop early), an encoding kernel ``es[E_ERR]``.

Numba caches a compiled function together with the code it calls and the global
arrays it reads, and checks only the function's own source file.  The package
drops its own stale cache files at import (:mod:`~famc.bitstream.cabac.jitcache`);
modules elsewhere whose *cached* kernels call the engine must do the same.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from famc.bitstream.cabac.tables import (PACKED_NEXT_LPS, PACKED_NEXT_MPS,
                                         PACKED_RANGE_LPS, RENORM_SHIFT)
from famc.bitstream.errors import BitstreamError

#: The decorator of every engine and binarisation function.  ``_nrt=False``: they
#: allocate nothing, and without numba's reference-counting runtime a kernel that
#: calls them once per bin does not incref/decref its arrays on every call (that
#: alone halves the throughput).  ``inline="always"`` is not used for the same
#: reason: numba's IR inlining brings the reference counting back.
cabac_jit = njit(cache=True, _nrt=False)

# -- encoder state es[] ------------------------------------------------------------------
E_LOW = 0            #: codILow with E_PEND more digits above its 10 bits (9.4.5)
E_RANGE = 1          #: codIRange (9 bits)
E_PEND = 2           #: codeword digits in E_LOW not yet taken as a byte (0..7)
E_NBUF = 3           #: bytes held back for a carry: E_BUF then E_NBUF - 1 times 0xFF
E_BUF = 4            #: the first held-back byte
E_NBYTES = 5         #: bytes of the stream released so far (stored or not, see E_OVERFLOW)
E_OVERFLOW = 6       #: 1 once a byte did not fit into ``out``
E_BINS = 7           #: bins coded (all kinds)
E_ERR = 8            #: first encoder error code (EERR_*), 0 = none
E_DONE = 9           #: 1 after the final terminate bin (EncodeFlush done)
ES_SIZE = 10

#: Encoder error codes (es[E_ERR]).
EERR_NONE = 0
EERR_VALUE = 1       #: a binarisation got a value outside its range
EERR_ARG = 2         #: a binarisation got impossible parameters (nbits, k, cMax, contexts)

# -- decoder state ds[] ------------------------------------------------------------------
D_RANGE = 0          #: codIRange (9.3.1)
D_OFFSET = 1         #: codIOffset
D_POS = 2            #: absolute bit position of the next bit to read in ``data``
D_END = 3            #: absolute bit position of the end of the block (8 * end_byte)
D_START = 4          #: absolute bit position of the start of the block (8 * start_byte)
D_OVERREAD = 5       #: bits read past D_END (each read as 0)
D_ERR = 6            #: first decoder error code (DERR_*), 0 = none
D_ERR_POS = 7        #: D_POS when D_ERR was set
D_BINS = 8           #: bins decoded (all kinds)
D_DONE = 9           #: 1 after a terminate bin equal to 1 (end of the block)
DS_SIZE = 10

#: Decoder error codes (ds[D_ERR]); messages in :data:`DECODER_ERRORS`.
DERR_NONE = 0
DERR_RANGE = 1       #: start_byte / end_byte outside the data
DERR_INIT_OFFSET = 2  #: codIOffset read at initialisation is 510 or 511 (9.3.1)
DERR_UNARY = 3       #: unary prefix longer than U_MAX
DERR_EGK = 4         #: Exp-Golomb value beyond EGK_MAX
DERR_ARG = 5         #: impossible binarisation parameters
DERR_TERMINATE = 6   #: the final terminate bin is 0
DERR_STOP_BIT = 7    #: the last bit of the arithmetic codeword is not 1
DERR_PADDING = 8     #: non-zero bits between the codeword and the byte boundary
DERR_LENGTH = 9      #: the codeword ends before the last byte of the block
DERR_OVERREAD = 10   #: the block was read past its end

DECODER_ERRORS = {
    DERR_RANGE: "start_byte/end_byte outside the data",
    DERR_INIT_OFFSET: "codIOffset at initialisation is 510 or 511 (forbidden, 9.3.1)",
    DERR_UNARY: "unary prefix longer than the largest value U_MAX",
    DERR_EGK: "Exp-Golomb code of a value larger than EGK_MAX",
    DERR_ARG: "impossible binarisation parameters",
    DERR_TERMINATE: "the block's final terminate bin is 0",
    DERR_STOP_BIT: "the arithmetic codeword does not end with a 1 bit",
    DERR_PADDING: "non-zero padding bits after the arithmetic codeword",
    DERR_LENGTH: "the arithmetic codeword ends before the end of the block",
    DERR_OVERREAD: "the block was read past its end",
}


def init_contexts(pre_ctx_state: np.ndarray) -> np.ndarray:
    """Packed context models ``(pStateIdx << 1) | valMPS`` from preCtxState in 1..126 (9.2.1).

    pStateIdx = 63 - pre, valMPS = 0 for pre <= 63; pStateIdx = pre - 64,
    valMPS = 1 for pre >= 64 (H.264 9.3.1.1 without the SliceQPY term).
    """
    pre = np.asarray(pre_ctx_state)
    if pre.ndim != 1 or not np.issubdtype(pre.dtype, np.integer):
        raise BitstreamError("preCtxState must be a 1-D integer array", element="preCtxState",
                             value=f"shape {pre.shape} dtype {pre.dtype}")
    bad = np.flatnonzero((pre < 1) | (pre > 126))
    if bad.size:
        i = int(bad[0])
        raise BitstreamError(f"preCtxState out of range ({bad.size} bad entries)",
                             element=f"preCtxState[{i}]", value=int(pre[i]), allowed="1..126")
    pre = pre.astype(np.int64)
    mps = (pre > 63).astype(np.int64)
    state = np.where(mps == 1, pre - 64, 63 - pre)
    return ((state << 1) | mps).astype(np.uint8)


def new_encoder_state() -> np.ndarray:
    """A fresh, initialised encoder state array."""
    es = np.zeros(ES_SIZE, dtype=np.int64)
    enc_init(es)
    return es


def new_decoder_state() -> np.ndarray:
    """An uninitialised decoder state array (call :func:`dec_init`)."""
    return np.zeros(DS_SIZE, dtype=np.int64)


# ======================================================================= encoder ========
#
# The encoder keeps codILow with extra precision and emits whole bytes (the scheme of
# the HEVC test model): the bits it writes are exactly those of RenormE / PutBit /
# bitsOutstanding (9.4.2), which tests/cabac_reference.py transcribes and the tests
# compare against.  Why they agree (9.4.5): the codeword is the binary expansion of
# the final codILow taken as an exact integer; PutBit resolves the carries into
# that expansion bit by bit with bitsOutstanding, this coder byte by byte.
# es[E_LOW] holds the exact low bits: E_PEND shifted-out digits not yet taken as a
# byte sit above the 10-bit register, with one carry bit above them; taken bytes
# wait in the buffer (E_BUF, then E_NBUF - 1 bytes 0xFF) until no carry can reach them.

@cabac_jit
def enc_init(es):
    """InitEncoder (9.4.1): codILow = 0, codIRange = 510, nothing output."""
    for i in range(es.shape[0]):
        es[i] = 0
    es[E_RANGE] = 510
    # A first byte 0xFF is held back like any 0xFF; it can never receive a carry
    # (codILow + codIRange <= 510 at the start: the codeword is a fraction < 1).
    es[E_BUF] = 0xFF


@cabac_jit
def _write_byte(es, out, byte):
    """Store one byte of the stream, or note the overflow and only count it."""
    n = es[E_NBYTES]
    if n < out.shape[0]:
        out[n] = byte
    else:
        es[E_OVERFLOW] = 1
    es[E_NBYTES] = n + 1


@cabac_jit
def _release(es, out, carry):
    """Write the buffered bytes with ``carry`` (0 or 1) added to the buffered number."""
    nbuf = es[E_NBUF]
    if nbuf > 0:
        _write_byte(es, out, es[E_BUF] + carry)
        ff = (0xFF + carry) & 0xFF
        for _ in range(nbuf - 1):
            _write_byte(es, out, ff)
    es[E_NBUF] = 0


@cabac_jit
def _take_byte(es, out, low, pend):
    """Move the top 8 pending digits of ``low`` into the byte buffer; returns the new low.

    A byte 0xFF stays buffered (a later carry would turn it into 0x00); any other
    byte releases the buffer with the carry it brings and becomes the new buffer.
    """
    shift = pend + 1
    lead = low >> shift
    low &= (np.int64(1) << shift) - 1
    es[E_PEND] = pend - 8
    if lead == 0xFF:
        es[E_NBUF] += 1
    else:
        _release(es, out, lead >> 8)
        es[E_BUF] = lead & 0xFF
        es[E_NBUF] = 1
    return low


@cabac_jit
def enc_decision(es, out, ctx, ctx_idx, bin_val):
    """EncodeDecision + RenormE (9.4.2 = H.264 9.3.4.2) of ``bin_val`` with ``ctx[ctx_idx]``."""
    s = np.int64(ctx[ctx_idx])
    rng = es[E_RANGE]
    low = es[E_LOW]
    lps = np.int64(PACKED_RANGE_LPS[(s << 2) | ((rng >> 6) & 3)])
    rng -= lps
    if bin_val != (s & 1):
        low += rng
        rng = lps
        ctx[ctx_idx] = PACKED_NEXT_LPS[s]
    else:
        ctx[ctx_idx] = PACKED_NEXT_MPS[s]
    es[E_BINS] += 1
    if rng < 256:
        # RenormE in one step: a decision leaves codIRange >= 6 (Table 9-1).
        n = np.int64(RENORM_SHIFT[rng >> 3])
        rng <<= n
        low <<= n
        pend = es[E_PEND] + n
        es[E_PEND] = pend
        if pend >= 8:
            low = _take_byte(es, out, low, pend)
    es[E_LOW] = low
    es[E_RANGE] = rng


@cabac_jit
def enc_bypass(es, out, bin_val):
    """EncodeBypass (9.4.3 = H.264 9.3.4.4): one equiprobable bin."""
    low = es[E_LOW] << 1
    if bin_val != 0:
        low += es[E_RANGE]
    pend = es[E_PEND] + 1
    es[E_PEND] = pend
    es[E_BINS] += 1
    if pend >= 8:
        low = _take_byte(es, out, low, pend)
    es[E_LOW] = low


@cabac_jit
def _flush(es, out):
    """EncodeFlush (9.4.4 = H.264 9.3.4.5) after codILow += codIRange.

    RenormE shifts 7 times; then the remaining digits down to bit 8 of codILow and
    the stop bit 1 (the ``| 1`` of WriteBits(((codILow >> 7) & 3) | 1, 2)) complete
    the codeword, and zero bits pad it to a byte boundary.
    """
    low = es[E_LOW] << 7
    pend = es[E_PEND] + 7
    if pend >= 8:
        low = _take_byte(es, out, low, pend)
        pend -= 8
    _release(es, out, low >> (pend + 9))
    # Tail: digits at bit positions pend+8 .. 8 of low, then the stop bit.
    nbits = pend + 2
    tail = (((low >> 8) & ((np.int64(1) << (pend + 1)) - 1)) << 1) | 1
    pad = (-nbits) & 7
    tail <<= pad
    nbits += pad
    while nbits > 0:
        nbits -= 8
        _write_byte(es, out, (tail >> nbits) & 0xFF)
    es[E_LOW] = 0
    es[E_PEND] = 0
    es[E_RANGE] = 2
    es[E_DONE] = 1


@cabac_jit
def enc_terminate(es, out, bin_val):
    """EncodeTerminate (9.4.4 = H.264 9.3.4.5); a 1 ends the block (EncodeFlush)."""
    rng = es[E_RANGE] - 2
    es[E_BINS] += 1
    if bin_val != 0:
        es[E_LOW] += rng
        _flush(es, out)
        return
    if rng < 256:
        # codIRange was >= 256, so one shift restores it.
        rng <<= 1
        low = es[E_LOW] << 1
        pend = es[E_PEND] + 1
        es[E_PEND] = pend
        if pend >= 8:
            low = _take_byte(es, out, low, pend)
        es[E_LOW] = low
    es[E_RANGE] = rng


@cabac_jit
def enc_finish(es, out):
    """End the block (9.4.4): terminate bin 1 unless coded already; EncodeFlush; padding.

    Returns the number of bytes of the block; if ``es[E_OVERFLOW]`` is set, only the
    first ``len(out)`` of them were stored and the caller retries with that capacity.
    """
    if es[E_DONE] == 0:
        enc_terminate(es, out, 1)
    return es[E_NBYTES]


@cabac_jit
def enc_bit_estimate(es):
    """Length in bits the block would have if it ended now, before byte padding.

    Every renormalisation shift yields one bit of the codeword (the first one is
    implicit) and the final terminate bin adds 9 more (9.4.5).
    """
    if es[E_DONE] != 0:
        return es[E_NBYTES] << 3
    return ((es[E_NBYTES] + es[E_NBUF]) << 3) + es[E_PEND] + 9


# ======================================================================= decoder ========

@cabac_jit
def _dec_fail(ds, code):
    """Record the first error and where it happened."""
    if ds[D_ERR] == 0:
        ds[D_ERR] = code
        ds[D_ERR_POS] = ds[D_POS]


@cabac_jit
def _read_slow(ds, data, n):
    """read_bits(n) near or past the end of the block: zero bits past D_END, counted."""
    pos = ds[D_POS]
    end = ds[D_END]
    v = 0
    for i in range(n):
        p = pos + i
        b = 0
        if p < end:
            b = (np.int64(data[p >> 3]) >> (7 - (p & 7))) & 1
        else:
            ds[D_OVERREAD] += 1
        v = (v << 1) | b
    ds[D_POS] = pos + n
    return v


@cabac_jit
def _read_bits(ds, data, n):
    """read_bits(n), 0 <= n <= 9, MSB first, from the block (zeros past its end, 9.3.1)."""
    pos = ds[D_POS]
    byte = pos >> 3
    if ((byte + 3) << 3) > ds[D_END]:
        return _read_slow(ds, data, n)
    w = (np.int64(data[byte]) << 16) | (np.int64(data[byte + 1]) << 8) | np.int64(data[byte + 2])
    ds[D_POS] = pos + n
    return (w >> (24 - (pos & 7) - n)) & ((1 << n) - 1)


@cabac_jit
def dec_init(ds, data, start_byte, end_byte):
    """InitDecodingEngine (9.3.1 = H.264 9.3.1.2): codIRange = 510, codIOffset = read_bits(9).

    A range ``start_byte..end_byte`` outside ``data`` sets DERR_RANGE and is clamped
    to an empty block (reads then yield zeros and count as over-read).
    """
    for i in range(ds.shape[0]):
        ds[i] = 0
    n = data.shape[0]
    if start_byte < 0 or end_byte < start_byte or end_byte > n:
        s = min(max(start_byte, 0), n)
        ds[D_START] = s << 3
        ds[D_END] = s << 3
        ds[D_POS] = s << 3
        _dec_fail(ds, DERR_RANGE)
    else:
        ds[D_START] = start_byte << 3
        ds[D_END] = end_byte << 3
        ds[D_POS] = start_byte << 3
    ds[D_RANGE] = 510
    ds[D_OFFSET] = _read_bits(ds, data, 9)
    if ds[D_OFFSET] >= 510:
        _dec_fail(ds, DERR_INIT_OFFSET)


@cabac_jit
def dec_decision(ds, data, ctx, ctx_idx):
    """DecodeDecision (9.3.2 = H.264 9.3.3.2.1) followed by RenormD (9.3.3)."""
    s = np.int64(ctx[ctx_idx])
    rng = ds[D_RANGE]
    off = ds[D_OFFSET]
    lps = np.int64(PACKED_RANGE_LPS[(s << 2) | ((rng >> 6) & 3)])
    rng -= lps
    if off >= rng:
        bin_val = 1 - (s & 1)
        off -= rng
        rng = lps
        ctx[ctx_idx] = PACKED_NEXT_LPS[s]
    else:
        bin_val = s & 1
        ctx[ctx_idx] = PACKED_NEXT_MPS[s]
    ds[D_BINS] += 1
    if rng < 256:
        # RenormD in one step: a decision leaves codIRange >= 6, so the loop of 9.3.3
        # runs RENORM_SHIFT[rng >> 3] times and its bits can be read at once.
        n = np.int64(RENORM_SHIFT[rng >> 3])
        rng <<= n
        off = (off << n) | _read_bits(ds, data, n)
    ds[D_RANGE] = rng
    ds[D_OFFSET] = off
    return bin_val


@cabac_jit
def dec_bypass(ds, data):
    """DecodeBypass (9.3.4 = H.264 9.3.3.2.3)."""
    off = (ds[D_OFFSET] << 1) | _read_bits(ds, data, 1)
    ds[D_BINS] += 1
    rng = ds[D_RANGE]
    if off >= rng:
        ds[D_OFFSET] = off - rng
        return 1
    ds[D_OFFSET] = off
    return 0


@cabac_jit
def dec_terminate(ds, data):
    """DecodeTerminate (9.3.5 = H.264 9.3.3.2.2.3); a 1 ends the block."""
    rng = ds[D_RANGE] - 2
    off = ds[D_OFFSET]
    ds[D_BINS] += 1
    if off >= rng:
        # No renormalisation: the last bit read is the codeword's stop bit (9.3.6).
        ds[D_RANGE] = rng
        ds[D_DONE] = 1
        return 1
    if rng < 256:
        rng <<= 1
        off = (off << 1) | _read_bits(ds, data, 1)
    ds[D_RANGE] = rng
    ds[D_OFFSET] = off
    return 0


@cabac_jit
def dec_finish(ds, data):
    """Decode the block's final terminate bin (unless done) and check the block's end.

    Consistent termination (9.3.6): the terminate bin is 1, nothing was read past the
    end, the last bit read (the last one inserted into codIOffset) is the stop bit 1,
    the bits up to the next byte boundary are 0 and that boundary is the end of the
    block.  Returns 0 or the first error code (also left in ds[D_ERR]).
    """
    if ds[D_DONE] == 0:
        if dec_terminate(ds, data) != 1:
            _dec_fail(ds, DERR_TERMINATE)
            return ds[D_ERR]
    if ds[D_OVERREAD] > 0:
        _dec_fail(ds, DERR_OVERREAD)
    elif ((np.int64(data[(ds[D_POS] - 1) >> 3]) >> (7 - ((ds[D_POS] - 1) & 7))) & 1) != 1:
        # D_POS - 1 >= D_START + 8 here: dec_init read 9 bits and nothing was over-read.
        _dec_fail(ds, DERR_STOP_BIT)
    else:
        pos = ds[D_POS]
        aligned = (pos + 7) & ~np.int64(7)
        if aligned != ds[D_END]:
            _dec_fail(ds, DERR_LENGTH)
        elif aligned > pos and _read_bits(ds, data, aligned - pos) != 0:
            ds[D_POS] = pos
            _dec_fail(ds, DERR_PADDING)
    return ds[D_ERR]


@cabac_jit
def dec_status(ds):
    """0 when the decoder is healthy, else DERR_OVERREAD or the recorded error code."""
    if ds[D_ERR] != 0:
        return ds[D_ERR]
    if ds[D_OVERREAD] > 0:
        return DERR_OVERREAD
    return 0


def enc_bytes_needed(es: np.ndarray) -> int:
    """Bytes ``out`` must hold for the bytes released so far (the retry capacity)."""
    return int(es[E_NBYTES])


__all__ = [
    "E_LOW", "E_RANGE", "E_PEND", "E_NBUF", "E_BUF", "E_NBYTES", "E_OVERFLOW", "E_BINS",
    "E_ERR", "E_DONE", "ES_SIZE", "EERR_NONE", "EERR_VALUE", "EERR_ARG",
    "D_RANGE", "D_OFFSET", "D_POS", "D_END", "D_START", "D_OVERREAD", "D_ERR", "D_ERR_POS",
    "D_BINS", "D_DONE", "DS_SIZE", "DERR_NONE", "DERR_RANGE", "DERR_INIT_OFFSET", "DERR_UNARY",
    "DERR_EGK", "DERR_ARG", "DERR_TERMINATE", "DERR_STOP_BIT", "DERR_PADDING", "DERR_LENGTH",
    "DERR_OVERREAD", "DECODER_ERRORS",
    "init_contexts", "new_encoder_state", "new_decoder_state", "enc_init", "enc_decision",
    "enc_bypass", "enc_terminate", "enc_finish", "enc_bit_estimate", "enc_bytes_needed",
    "dec_init", "dec_decision", "dec_bypass", "dec_terminate", "dec_finish", "dec_status"]
