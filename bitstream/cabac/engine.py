"""The CABAC arithmetic coding engine (docs/cabac.md, 9.2 and 9.3), encoder and decoder.

The engine is the M-coder of H.264 (ITU-T H.264 9.3.1.2, 9.3.3.2, 9.3.4) with the
slice QP removed from the context initialisation.  Everything here is a numba
``@njit(cache=True)`` function over plain arrays so that bulk kernels written
elsewhere can call the per-bin functions and be compiled into one loop:

* a context model is one ``np.uint8`` entry ``(pStateIdx << 1) | valMPS`` of the
  array ``ctx`` (9.2.1);
* the encoder state ``es`` is an ``np.int64`` array indexed by the ``E_*``
  constants, its output a caller-supplied ``np.uint8`` buffer ``out`` filled MSB
  first.  When ``out`` is full the engine sets ``es[E_OVERFLOW]`` and keeps
  counting bits without storing them, so a caller can retry with the exact
  capacity (``enc_bytes_needed``): encoding is deterministic;
* the decoder state ``ds`` is an ``np.int64`` array indexed by the ``D_*``
  constants; it reads ``data[start_byte:end_byte]``.  Bits past ``end_byte``
  read as zero and are counted in ``ds[D_OVERREAD]``: a correct block is never
  over-read (the decoder reads exactly the bits the encoder wrote), so any
  over-read is corruption or truncation.  No function indexes outside ``data``.

The per-bin functions do not check ``ctx_idx`` against ``ctx`` (that costs a
branch per bin): callers pass valid indices; the binarisations and the Python
classes of :mod:`famc.bitstream.cabac.coder` check them once per element.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from famc.bitstream.cabac.tables import (PACKED_NEXT_LPS, PACKED_NEXT_MPS,
                                         PACKED_RANGE_LPS, RENORM_SHIFT)

# -- encoder state es[] ------------------------------------------------------------------
E_LOW = 0            #: codILow (10 bits: bit 9 is the carry), 9.3.4.1
E_RANGE = 1          #: codIRange (9 bits)
E_OUTSTANDING = 2    #: bitsOutstanding, 9.3.4.2
E_FIRST = 3          #: firstBitFlag
E_BITS = 4           #: bits put into the stream so far (stored or not, see E_OVERFLOW)
E_ACC = 5            #: the E_BITS % 8 bits of the byte being assembled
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
D_RANGE = 0          #: codIRange, 9.3.1.2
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
    """Packed context models from preCtxState values in 1..126 (9.2.1).

    pStateIdx = 63 - pre, valMPS = 0 for pre <= 63; pStateIdx = pre - 64,
    valMPS = 1 for pre >= 64 (H.264 9.3.1.1 without the SliceQPY term).
    """
    pre = np.asarray(pre_ctx_state)
    if pre.ndim != 1 or not np.issubdtype(pre.dtype, np.integer):
        raise ValueError(f"pre_ctx_state must be a 1-D integer array, got shape {pre.shape} "
                         f"dtype {pre.dtype}")
    bad = np.flatnonzero((pre < 1) | (pre > 126))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"preCtxState[{i}] = {int(pre[i])} outside 1..126 "
                         f"({bad.size} bad entries)")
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

@njit(cache=True)
def enc_init(es):
    """InitEncoder (9.3.1.3): codILow = 0, codIRange = 510, firstBitFlag = 1."""
    for i in range(es.shape[0]):
        es[i] = 0
    es[E_RANGE] = 510
    es[E_FIRST] = 1


@njit(cache=True)
def _emit(es, out, b):
    """Append one bit to the stream; store the byte once it is complete."""
    acc = (es[E_ACC] << 1) | b
    n = es[E_BITS] + 1
    es[E_BITS] = n
    if (n & 7) == 0:
        i = (n >> 3) - 1
        if i < out.shape[0]:
            out[i] = acc
        else:
            es[E_OVERFLOW] = 1
        acc = 0
    es[E_ACC] = acc


@njit(cache=True)
def _put_bit(es, out, b):
    """PutBit (9.3.4.2, Figure 9-8): the bit, then the outstanding opposite bits."""
    if es[E_FIRST] != 0:
        es[E_FIRST] = 0
    else:
        _emit(es, out, b)
    n = es[E_OUTSTANDING]
    if n > 0:
        es[E_OUTSTANDING] = 0
        for _ in range(n):
            _emit(es, out, 1 - b)


@njit(cache=True)
def _renorm_e(es, out, low, rng):
    """RenormE (9.3.4.2, Figure 9-7) on codILow/codIRange held by the caller; stores both."""
    while rng < 256:
        if low < 256:
            _put_bit(es, out, 0)
        elif low >= 512:
            low -= 512
            _put_bit(es, out, 1)
        else:
            low -= 256
            es[E_OUTSTANDING] += 1
        rng <<= 1
        low <<= 1
    es[E_LOW] = low
    es[E_RANGE] = rng


@njit(cache=True)
def enc_decision(es, out, ctx, ctx_idx, bin_val):
    """EncodeDecision (9.3.4.2 = H.264 Figure 9-7) of ``bin_val`` with context ``ctx[ctx_idx]``."""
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
        _renorm_e(es, out, low, rng)
    else:
        es[E_LOW] = low
        es[E_RANGE] = rng


@njit(cache=True)
def enc_bypass(es, out, bin_val):
    """EncodeBypass (9.3.4.4 = H.264 Figure 9-9): one equiprobable bin."""
    low = es[E_LOW] << 1
    if bin_val != 0:
        low += es[E_RANGE]
    if low >= 1024:
        _put_bit(es, out, 1)
        low -= 1024
    elif low < 512:
        _put_bit(es, out, 0)
    else:
        low -= 512
        es[E_OUTSTANDING] += 1
    es[E_LOW] = low
    es[E_BINS] += 1


@njit(cache=True)
def _flush(es, out):
    """EncodeFlush (9.3.4.5 = H.264 Figure 9-12): codIRange = 2, RenormE, PutBit, 2 bits."""
    _renorm_e(es, out, es[E_LOW], np.int64(2))
    low = es[E_LOW]
    _put_bit(es, out, (low >> 9) & 1)
    # WriteBits(((codILow >> 7) & 3) | 1, 2): the final 1 is the codeword's stop bit.
    _emit(es, out, (low >> 8) & 1)
    _emit(es, out, 1)
    es[E_DONE] = 1


@njit(cache=True)
def enc_terminate(es, out, bin_val):
    """EncodeTerminate (9.3.4.5 = H.264 Figure 9-11); a 1 ends the block (EncodeFlush)."""
    rng = es[E_RANGE] - 2
    low = es[E_LOW]
    es[E_BINS] += 1
    if bin_val != 0:
        es[E_LOW] = low + rng
        es[E_RANGE] = rng
        _flush(es, out)
    elif rng < 256:
        _renorm_e(es, out, low, rng)
    else:
        es[E_RANGE] = rng


@njit(cache=True)
def enc_finish(es, out):
    """End the block: terminate bin 1 (unless already coded), then zero bits to a byte.

    Returns the number of bytes of the block; if ``es[E_OVERFLOW]`` is set, only the
    first ``len(out)`` of them were stored and the caller retries with that capacity.
    """
    if es[E_DONE] == 0:
        enc_terminate(es, out, 1)
    while (es[E_BITS] & 7) != 0:
        _emit(es, out, 0)
    return es[E_BITS] >> 3


@njit(cache=True)
def enc_bit_estimate(es):
    """Length in bits the block would have if it were finished now, before byte padding.

    Every renormalisation shift yields one bit (stored, outstanding, or the suppressed
    first bit) and EncodeFlush adds 9 more after the final terminate (docs/cabac.md 9.3.5).
    """
    shifts = es[E_BITS] + es[E_OUTSTANDING] + (1 - es[E_FIRST])
    return shifts + 9


# ======================================================================= decoder ========

@njit(cache=True)
def _dec_fail(ds, code):
    """Record the first error and where it happened."""
    if ds[D_ERR] == 0:
        ds[D_ERR] = code
        ds[D_ERR_POS] = ds[D_POS]


@njit(cache=True)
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


@njit(cache=True)
def _read_bits(ds, data, n):
    """read_bits(n), 0 <= n <= 9, MSB first (H.264 7.2), from data[start:end]."""
    pos = ds[D_POS]
    byte = pos >> 3
    if ((byte + 3) << 3) > ds[D_END]:
        return _read_slow(ds, data, n)
    w = (np.int64(data[byte]) << 16) | (np.int64(data[byte + 1]) << 8) | np.int64(data[byte + 2])
    ds[D_POS] = pos + n
    return (w >> (24 - (pos & 7) - n)) & ((1 << n) - 1)


@njit(cache=True)
def dec_init(ds, data, start_byte, end_byte):
    """InitDecodingEngine (9.3.1.2): codIRange = 510, codIOffset = read_bits(9).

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


@njit(cache=True)
def dec_decision(ds, data, ctx, ctx_idx):
    """DecodeDecision (9.3.3.1 = H.264 9.3.3.2.1, Figure 9-2) followed by RenormD."""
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
        # RenormD (Figure 9-3) in one step: the range after a decision is >= 6, so the
        # shift count is RENORM_SHIFT[rng >> 3] and its bits are read at once.
        n = np.int64(RENORM_SHIFT[rng >> 3])
        rng <<= n
        off = (off << n) | _read_bits(ds, data, n)
    ds[D_RANGE] = rng
    ds[D_OFFSET] = off
    return bin_val


@njit(cache=True)
def dec_bypass(ds, data):
    """DecodeBypass (9.3.3.2 = H.264 9.3.3.2.3, Figure 9-5)."""
    off = (ds[D_OFFSET] << 1) | _read_bits(ds, data, 1)
    ds[D_BINS] += 1
    rng = ds[D_RANGE]
    if off >= rng:
        ds[D_OFFSET] = off - rng
        return 1
    ds[D_OFFSET] = off
    return 0


@njit(cache=True)
def dec_terminate(ds, data):
    """DecodeTerminate (9.3.3.3 = H.264 9.3.3.2.2.3, Figure 9-4); a 1 ends the block."""
    rng = ds[D_RANGE] - 2
    off = ds[D_OFFSET]
    ds[D_BINS] += 1
    if off >= rng:
        # No renormalisation: the last bit read is the codeword's stop bit (9.3.5).
        ds[D_RANGE] = rng
        ds[D_DONE] = 1
        return 1
    if rng < 256:
        rng <<= 1
        off = (off << 1) | _read_bits(ds, data, 1)
    ds[D_RANGE] = rng
    ds[D_OFFSET] = off
    return 0


@njit(cache=True)
def dec_finish(ds, data):
    """Decode the block's final terminate bin (unless done) and check the block's end.

    Consistent termination (docs/cabac.md 9.3.5): the terminate bin is 1, nothing
    was read past the end, the last bit read (the last bit inserted into codIOffset)
    is the stop bit 1, the bits up to the next byte boundary are 0 and that boundary is the end
    of the block.  Returns 0 or the first error code (also left in ds[D_ERR]).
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


@njit(cache=True)
def dec_status(ds):
    """0 when the decoder is healthy, else DERR_OVERREAD or the recorded error code."""
    if ds[D_ERR] != 0:
        return ds[D_ERR]
    if ds[D_OVERREAD] > 0:
        return DERR_OVERREAD
    return 0


def enc_bytes_needed(es: np.ndarray) -> int:
    """Bytes ``out`` must hold for what has been coded so far (the retry capacity)."""
    return int((es[E_BITS] + 7) >> 3)


__all__ = [
    "E_LOW", "E_RANGE", "E_OUTSTANDING", "E_FIRST", "E_BITS", "E_ACC", "E_OVERFLOW", "E_BINS",
    "E_ERR", "E_DONE", "ES_SIZE", "EERR_NONE", "EERR_VALUE", "EERR_ARG",
    "D_RANGE", "D_OFFSET", "D_POS", "D_END", "D_START", "D_OVERREAD", "D_ERR", "D_ERR_POS",
    "D_BINS", "D_DONE", "DS_SIZE", "DERR_NONE", "DERR_RANGE", "DERR_INIT_OFFSET", "DERR_UNARY",
    "DERR_EGK", "DERR_ARG", "DERR_TERMINATE", "DERR_STOP_BIT", "DERR_PADDING", "DERR_LENGTH",
    "DERR_OVERREAD", "DECODER_ERRORS",
    "init_contexts", "new_encoder_state", "new_decoder_state", "enc_init", "enc_decision",
    "enc_bypass", "enc_terminate", "enc_finish", "enc_bit_estimate", "enc_bytes_needed",
    "dec_init", "dec_decision", "dec_bypass", "dec_terminate", "dec_finish", "dec_status"]
