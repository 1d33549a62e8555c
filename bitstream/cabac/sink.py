"""Bin sinks: one description of a bulk syntax structure for decoding, encoding and counting.

A bulk structure (docs/cabac.md 9.6) is written ONCE, as a compiled walk over its
syntax elements that asks a *sink* for every bin.  The sink is chosen by ``mode``:

* :data:`SINK_DECODE` — the bin comes from the arithmetic decoder (``st`` = ds,
  ``data`` the stream); the walk stores the decoded values;
* :data:`SINK_ENCODE` — the bin comes from the value the walk read, and is coded
  (``st`` = es, ``out`` the output buffer);
* :data:`SINK_COUNT` — nothing is read or written: each bin adds its cost under
  the live context state to ``acc[A_COST]`` and advances the state as the
  encoder would (the rate model of the encoder's decisions, which therefore
  can never drift from the coder).

``acc`` (:func:`new_accumulator`) also carries the *meter*: with ``acc[A_METER]``
set, decoding and encoding add each bin's cost too, which the element trace
records.  The cost of a decision is ``-log2 p`` of its bin under the context's
state (p of H.264's state machine, 9.2.2), in units of 2^-:data:`COST_FRAC_BITS`
bits; a bypass bin costs one bit.  These are the ideal code lengths; the
arithmetic coder's real output differs from their sum by a few bits per block.

The binarisations below (TU, EGk, UEGk) are written over the sinks as well, so
they too exist once.  Error handling follows the engine: nothing raises in
compiled code; decoding errors go to ``ds[D_ERR]``, encoding errors to ``es[E_ERR]``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from famc.bitstream.cabac.binarization import EGK_MAX, FL_MAX_BITS, K_MAX, U_MAX
from famc.bitstream.cabac.engine import (D_ERR, D_ERR_POS, D_POS, DERR_ARG, DERR_EGK, E_ERR, EERR_ARG,
                                         EERR_VALUE, cabac_jit, dec_bypass, dec_decision, enc_bypass,
                                         enc_decision)
from famc.bitstream.cabac.tables import NUM_STATES, PACKED_NEXT_LPS, PACKED_NEXT_MPS

SINK_DECODE, SINK_ENCODE, SINK_COUNT = 0, 1, 2

#: Fixed-point precision of the costs in ``acc[A_COST]``.
COST_FRAC_BITS = 16
ONE_BIT = 1 << COST_FRAC_BITS

# -- acc[]: what a walk accumulates besides the engine state --------------------------------
A_COST = 0       #: summed cost of the bins (fixed point), while metered
A_METER = 1      #: 1: add every bin's cost to A_COST (always on in SINK_COUNT)
A_ROWS = 2       #: trace rows written so far
ACC_SIZE = 3


def _bin_costs() -> np.ndarray:
    """COST[(packed << 1) | is_lps]: ``-log2 p`` of an MPS / LPS bin in each packed state.

    p_LPS(σ) = 0.5·α^σ with α = (0.01875 / 0.5)^(1/63), the model H.264's state
    machine approximates (9.2.2); state 63 (terminate) is given p_LPS = 2^-7.
    """
    sigma = np.arange(2 * NUM_STATES) >> 1
    alpha = (0.01875 / 0.5) ** (1.0 / 63.0)
    p_lps = np.where(sigma < 63, 0.5 * alpha ** sigma, 2.0 ** -7)
    cost = np.stack([-np.log2(1.0 - p_lps), -np.log2(p_lps)], axis=1)
    table = np.rint(cost * ONE_BIT).astype(np.int64).reshape(-1)
    table.setflags(write=False)
    return table


BIN_COST = _bin_costs()


def new_accumulator(meter: bool = False) -> np.ndarray:
    acc = np.zeros(ACC_SIZE, dtype=np.int64)
    acc[A_METER] = 1 if meter else 0
    return acc


def count_state() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(st, data, out) placeholders for a SINK_COUNT walk (it touches none of them); ``data``
    read-only, as the decoder's stream, so that every sink's walk has one numba signature."""
    data = np.zeros(1, dtype=np.uint8)
    data.setflags(write=False)
    return np.zeros(10, dtype=np.int64), data, np.zeros(1, dtype=np.uint8)


@cabac_jit
def _fail(mode, st, code_dec, code_enc):
    if mode == SINK_DECODE:
        if st[D_ERR] == 0:
            st[D_ERR] = code_dec
            st[D_ERR_POS] = st[D_POS]
    elif mode == SINK_ENCODE:
        if st[E_ERR] == 0:
            st[E_ERR] = code_enc


@cabac_jit
def s_decision(mode, st, data, out, ctx, acc, ctx_idx, value):
    """One context-coded bin: decoded, or ``value`` coded / counted; returns the bin."""
    s = np.int64(ctx[ctx_idx])
    if mode == SINK_DECODE:
        b = dec_decision(st, data, ctx, ctx_idx)
    elif mode == SINK_ENCODE:
        b = value
        enc_decision(st, out, ctx, ctx_idx, b)
    else:
        b = value
        ctx[ctx_idx] = PACKED_NEXT_MPS[s] if b == (s & 1) else PACKED_NEXT_LPS[s]
    if acc[A_METER] != 0:
        acc[A_COST] += BIN_COST[(s << 1) | (1 if b != (s & 1) else 0)]
    return b


@cabac_jit
def s_bypass(mode, st, data, out, acc, value):
    """One bypass bin (9.3.4 / 9.4.3)."""
    if mode == SINK_DECODE:
        b = dec_bypass(st, data)
    else:
        b = value
        if mode == SINK_ENCODE:
            enc_bypass(st, out, b)
    if acc[A_METER] != 0:
        acc[A_COST] += ONE_BIT
    return b


@cabac_jit
def s_fl(mode, st, data, out, acc, value, nbits):
    """FL (9.5.1): ``nbits`` bypass bins, MSB first."""
    if nbits < 0 or nbits > FL_MAX_BITS:
        _fail(mode, st, DERR_ARG, EERR_ARG)
        return 0
    got = 0
    for i in range(nbits - 1, -1, -1):
        got = (got << 1) | s_bypass(mode, st, data, out, acc, (value >> i) & 1)
    return got


@cabac_jit
def s_tu(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, cmax):
    """TU (9.5.3): ones then a zero unless cMax; bin i uses ctx[ctx_base + min(i, n_ctx - 1)]."""
    last = n_ctx - 1
    for i in range(cmax):
        b = s_decision(mode, st, data, out, ctx, acc, ctx_base + min(i, last), 1 if i < value else 0)
        if b == 0:
            return i
    return cmax


@cabac_jit
def s_egk(mode, st, data, out, acc, value, k):
    """EGk (9.5.4), all bypass; a decoded value above EGK_MAX is DERR_EGK."""
    got = 0
    rest = value
    for _ in range(34):          # 33 ones exceed EGK_MAX: the loop ends by then
        one = 1 if rest >= (1 << k) else 0
        if s_bypass(mode, st, data, out, acc, one) == 0:
            break
        got += 1 << k
        rest -= 1 << k
        k += 1
        if got > EGK_MAX:
            _fail(mode, st, DERR_EGK, EERR_VALUE)
            return 0
    suffix = 0
    for i in range(k - 1, -1, -1):
        suffix = (suffix << 1) | s_bypass(mode, st, data, out, acc, (rest >> i) & 1)
    got += suffix
    if got > EGK_MAX:
        _fail(mode, st, DERR_EGK, EERR_VALUE)
        return 0
    return got


@cabac_jit
def s_uegk(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, k, ucoff, signed):
    """UEGk (9.5.5): TU prefix (cMax = uCoff), EGk suffix, bypass sign when ``signed``."""
    if (ucoff < 0 or ucoff > U_MAX or k < 0 or k > K_MAX or ctx_base < 0 or n_ctx < 1
            or ctx_base + n_ctx > ctx.shape[0]):
        _fail(mode, st, DERR_ARG, EERR_ARG)
        return 0
    mag = abs(value)
    if mode != SINK_DECODE and ((value < 0 and not signed) or mag - ucoff > EGK_MAX):
        _fail(mode, st, DERR_ARG, EERR_VALUE)
        return 0
    got = s_tu(mode, st, data, out, ctx, acc, min(mag, ucoff), ctx_base, n_ctx, ucoff)
    if got >= ucoff:
        got += s_egk(mode, st, data, out, acc, mag - ucoff, k)
    if signed and got != 0:
        if s_bypass(mode, st, data, out, acc, 1 if value < 0 else 0) == 1:
            return -got
    return got


# -- running a walk: one pattern for every bulk structure ------------------------------------
# A structure's kernels module compiles three entry points per walk, each calling the walk
# with its sink as a global constant, so that numba specialises the walk per sink (the other
# sinks' branches fold away; called with a plain int ``mode`` it would compile one generic
# walk several times slower).  ``trace`` None is a type of its own to numba: an untraced walk
# is compiled without its trace code.  The entry points take, after the engine's arguments
# (those of ``CabacEncoder.run`` / ``CabacDecoder.run``), ``acc`` and ``trace``, then the
# placeholder of the buffer the sink does not use, then the walk's own arguments:
#
#     encode_x(es, out, ctx, acc, trace, no_data, *args)   -> walk(SINK_ENCODE, es, no_data, out, ...)
#     decode_x(ds, data, ctx, acc, trace, no_out, *args)   -> walk(SINK_DECODE, ds, data, no_out, ...)
#     count_x(st, data, out, ctx, acc, trace, *args)       -> walk(SINK_COUNT, st, data, out, ...)
#
# and the functions below run any of them.

#: The stream placeholder of an encoding walk (read-only, like the decoder's stream) and the
#: output placeholder of a decoding walk.
NO_DATA = np.zeros(1, dtype=np.uint8)
NO_DATA.setflags(write=False)
NO_OUT = np.zeros(1, dtype=np.uint8)


@cabac_jit
def restart(acc):
    """Cost and trace rows from zero, for an encoding entry point: ``CabacEncoder.run`` reruns
    a call whose output buffer overflowed, and the rerun must not append to the first run's rows."""
    acc[A_COST] = 0
    acc[A_ROWS] = 0


def _traced(trace: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray]:
    """The trace argument of a walk (None: untraced, compiled without the trace code) and an
    accumulator that meters the bins' costs when tracing (the trace rows record them)."""
    tr = None if trace is None or trace.shape[0] == 0 else trace
    return tr, new_accumulator(meter=tr is not None)


def encode_walk(enc: Any, kernel: Any, *args: Any, trace: np.ndarray | None = None,
                element: str | None = None) -> tuple[Any, int]:
    """Run the encoding entry point ``kernel`` in the open block ``enc`` (a CabacEncoder):
    ``(its result, trace rows written)``; ``trace`` (:func:`new_trace`) records every element."""
    tr, acc = _traced(trace)
    result = enc.run(kernel, acc, tr, NO_DATA, *args, element=element)
    return result, int(acc[A_ROWS])


def decode_walk(dec: Any, kernel: Any, *args: Any, trace: np.ndarray | None = None,
                element: str | None = None) -> tuple[Any, int]:
    """Run the decoding entry point ``kernel`` in the open block ``dec`` (a CabacDecoder):
    ``(its result, trace rows written)``; ``trace`` (:func:`new_trace`) records every element."""
    tr, acc = _traced(trace)
    result = dec.run(kernel, acc, tr, NO_OUT, *args, element=element)
    return result, int(acc[A_ROWS])


def count_bits(kernel: Any, ctx: np.ndarray, *args: Any, contexts: int) -> float:
    """Bits the counting entry point ``kernel`` charges from the context states ``ctx``, which
    it advances in place as the encoder would (the rate of an encoder's decision).

    ``contexts`` is how many states the walk indexes: ``ctx`` must be at least that long,
    uint8, C-contiguous and writable, since the compiled walk indexes and advances it unchecked.
    """
    if not (isinstance(ctx, np.ndarray) and ctx.dtype == np.uint8 and ctx.ndim == 1
            and ctx.shape[0] >= contexts and ctx.flags.c_contiguous and ctx.flags.writeable):
        raise ValueError(f"ctx must be the block's {contexts} (or more) writable uint8 context states")
    acc = new_accumulator(meter=True)
    st, data, out = count_state()
    kernel(st, data, out, ctx, acc, None, *args)
    return acc[A_COST] / ONE_BIT


# -- the element trace ------------------------------------------------------------------------
#: Columns of a trace row: element id, three indices, value, ctxIdx (-1: bypass only or
#: several), cost (fixed point), bit position of the decoder (-1 when encoding or counting).
TRACE_COLS = 8
T_ELEMENT, T_I0, T_I1, T_I2, T_VALUE, T_CTX, T_COST, T_BITPOS = range(TRACE_COLS)


def new_trace(rows: int = 0) -> np.ndarray:
    """A trace buffer of ``rows`` rows (0: no trace)."""
    return np.zeros((rows, TRACE_COLS), dtype=np.int64)


@cabac_jit
def element_start(mode, st, acc):
    """(cost, bit position) before an element, for :func:`trace_element`."""
    return acc[A_COST], (st[D_POS] if mode == SINK_DECODE else -1)


@cabac_jit
def trace_element(trace, acc, mark_cost, mark_pos, element, i0, i1, i2, value, ctx_idx):
    """Append one row to ``trace`` (nothing when it is full or empty)."""
    r = acc[A_ROWS]
    if r >= trace.shape[0]:
        return
    trace[r, T_ELEMENT] = element
    trace[r, T_I0] = i0
    trace[r, T_I1] = i1
    trace[r, T_I2] = i2
    trace[r, T_VALUE] = value
    trace[r, T_CTX] = ctx_idx
    trace[r, T_COST] = acc[A_COST] - mark_cost
    trace[r, T_BITPOS] = mark_pos
    acc[A_ROWS] = r + 1




#: Inlined at numba's IR level into the walks: an untraced walk then makes no call per element.
_inline = njit(cache=True, _nrt=False, inline="always")


@_inline
def mark(mode, st, acc, trace):
    """(cost, bit position) before an element when tracing (:func:`element_start`), nothing
    when ``trace`` is None: a walk writes each element once, between :func:`mark` and
    :func:`record`, and its untraced version is compiled without the trace code."""
    if trace is None:
        return np.int64(0), np.int64(-1)
    return element_start(mode, st, acc)


@_inline
def record(trace, acc, mark_cost, mark_pos, element, i0, i1, i2, value, ctx_idx):
    """The element's trace row (:func:`trace_element`) when tracing, nothing when ``trace`` is None."""
    if trace is not None:
        trace_element(trace, acc, mark_cost, mark_pos, element, i0, i1, i2, value, ctx_idx)


def element_lines(trace: np.ndarray, rows: int, names: dict[int, str]) -> list[Any]:
    """One ``famc-trace --elements`` line (a syntax TraceLine) per traced element of a walk:
    name[indices] value (ctx, bits), ``names`` mapping the walk's element ids to spec names."""
    from famc.bitstream.syntax import TraceLine   # the syntax engines import the coder, not this
    lines = []
    for r in trace[:rows]:
        name = names.get(int(r[T_ELEMENT]), "element")
        idx = "".join(f"[{int(i)}]" for i in r[T_I0:T_I2 + 1] if i >= 0)
        ctx = int(r[T_CTX])
        where = f"ctx {ctx}, " if ctx >= 0 else ""
        value = f"{int(r[T_VALUE])}  ({where}{r[T_COST] / ONE_BIT:.3f} bits)"
        lines.append(TraceLine(int(r[T_BITPOS]), name + idx, None, value))
    return lines


__all__ = ["SINK_DECODE", "SINK_ENCODE", "SINK_COUNT", "COST_FRAC_BITS", "ONE_BIT", "BIN_COST",
           "A_COST", "A_METER", "A_ROWS", "new_accumulator", "count_state", "NO_DATA", "NO_OUT", "restart",
           "encode_walk", "decode_walk", "count_bits", "s_decision", "s_bypass",
           "s_fl", "s_tu", "s_egk", "s_uegk", "TRACE_COLS", "new_trace", "element_start", "trace_element",
           "mark", "record", "element_lines"]
