"""The transform syntax of an animation segment (docs/transforms.md 7.4.3), written once as a compiled walk.

:func:`walk_transforms` is the one description of ``segment_transforms( )``: it
asks a bin sink (:mod:`famc.bitstream.cabac.sink`) for every bin, so the same
code decodes, encodes, counts bits for the encoder's decisions and traces every
element.  It codes ``transform_pred_mode[c]`` and ``parent_innovation_weight[c]``
(TU, cMax 2 each) per parameter class, then the values of ``tq`` (N, K, 12) frame by frame, part by part, entry by
entry (:func:`code_residual`).  Each value is predicted along time from the
decoded values of the same part and entry, plus ``w/2`` of the parent part's
temporal innovation at the same frame (7.4.3.2), and its residual ``r`` is
binarised as

* ``transform_residual_abs_quotient`` = ``Abs(r) >> kR``: UEG0 (uCoff 12), its TU
  prefix on a context set chosen by the parameter class, the magnitudes of the
  previous residual of the same parameter and of the same-frame residual of
  the part's parent in the part graph, and which of the two is larger (7.4.3.3);
* ``transform_residual_abs_lsb``: the ``kR`` low bits of ``Abs(r)``, FL(kR), bypass;
* ``transform_residual_sign``: one context-coded bin when ``r != 0``, its
  context chosen by the class and the signs of the same two residuals.

The Rice parameter ``kR`` and the context set derive from the same magnitude, so
the prefix codes a scale-normalised quantity whatever ``bl`` and ``bt`` are.
Neighbouring parts of an articulated or elastic body move together: the
parent's residual at the same frame predicts the magnitude and the sign of
the part's own (docs/transforms.md, measurements).  The parent's *innovation*
``x_p − tpred_p`` (its value less its own temporal prediction) also enters the
prediction with the signalled weight: the parent is decoded before the part in
every frame (``parent[k] < k``), and with the weight 0 of a class the
prediction of a frame depends on earlier frames alone.

Errors never raise inside compiled code: the decoder records one of the
``TERR_*`` codes with the (n, k, e) of the value and stops; the Python wrapper
(:mod:`famc.bitstream.transform_coding`) raises.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import D_POS, E_ERR, cabac_jit, dec_status
from famc.bitstream.cabac.sink import (SINK_COUNT, SINK_DECODE, SINK_ENCODE, mark, record, restart,
                                       s_decision, s_fl, s_tu, s_uegk)

#: Decorator of the kernels: cached, no reference-counting runtime (they allocate nothing).
transform_jit = cabac_jit
#: The walk's own helpers are inlined into it at numba's IR level: LLVM does not inline
#: functions of a dozen array arguments, and a call per value cost the walk about a fifth
#: of its time against the kernel pair it replaces; the engine and the sinks stay calls.
_inline = njit(cache=True, _nrt=False, inline="always")

NUM_CLASSES = 3          #: parameter classes: diagonal linear, off-diagonal linear, translation
NUM_MAG_SETS = 6         #: magnitude sets per class, by the bit length of the context magnitude
NUM_DIRECTIONS = 3       #: per magnitude set: parent's residual shorter, as long, longer than the previous
CTX_PER_SET = 4          #: TU prefix contexts of one set (bins 0, 1, 2, then 3 and later)
PREFIX_UCOFF = 12        #: uCoff of the UEG0 prefix
RICE_OFFSET = 2          #: kR = Max(0, BitLength(a) - RICE_OFFSET)
MAX_MODE = 2             #: transform_pred_mode 0..2
MAX_WEIGHT = 2           #: parent_innovation_weight 0..2 (the innovation times w / 2)
#: Contexts of the residual magnitudes; the sign contexts, then the mode flags follow them.
NUM_VALUE_CONTEXTS = NUM_CLASSES * NUM_MAG_SETS * NUM_DIRECTIONS * CTX_PER_SET
SIGN_CTX_PER_CLASS = 9   #: by the signs (-, 0 or absent, +) of the parent's and the previous residual
NUM_SIGN_CONTEXTS = NUM_CLASSES * SIGN_CTX_PER_CLASS
MODE_CTX_PER_CLASS = 2   #: TU(cMax 2) contexts of transform_pred_mode of one class
MODE_CTX_OFFSET = NUM_VALUE_CONTEXTS + NUM_SIGN_CONTEXTS
WEIGHT_CTX_PER_CLASS = 2  #: TU(cMax 2) contexts of parent_innovation_weight of one class
WEIGHT_CTX_OFFSET = MODE_CTX_OFFSET + NUM_CLASSES * MODE_CTX_PER_CLASS

#: Decoder error codes of the kernels (beyond the engine's own).
TERR_NONE = 0
TERR_ENGINE = 1          #: the CABAC engine reported an error (dec_status / es[E_ERR])
TERR_RANGE = 2           #: a reconstructed value lies outside its legal range

#: Element ids of the trace rows (famc.bitstream.cabac.sink.TRACE_COLS), names in ELEMENT_NAMES.
EL_MODE, EL_QUOTIENT, EL_LSB, EL_SIGN, EL_WEIGHT = 1, 2, 3, 4, 5
ELEMENT_NAMES = {EL_MODE: "transform_pred_mode", EL_QUOTIENT: "transform_residual_abs_quotient",
                 EL_LSB: "transform_residual_abs_lsb", EL_SIGN: "transform_residual_sign",
                 EL_WEIGHT: "parent_innovation_weight"}


@_inline
def param_class(e):
    """7.4.3.3: class 0 for the diagonal of L (entries 0, 4, 8), 1 off-diagonal, 2 translation."""
    if e >= 9:
        return 2
    if e == 0 or e == 4 or e == 8:
        return 0
    return 1


@_inline
def bit_length(a):
    """Number of bits of a >= 0 (0 for 0)."""
    b = 0
    while a > 0 and b < 64:
        a >>= 1
        b += 1
    return b


@_inline
def prediction(tq, ident, n, k, e, mode):
    """7.4.3.2: identity at n = 0, x[n-1] at n = 1, else x1 + (mode * (x1 - x2)) >> 1."""
    if n == 0:
        return ident[k, e]
    x1 = tq[n - 1, k, e]
    if n == 1:
        return x1
    return x1 + ((mode * (x1 - tq[n - 2, k, e])) >> 1)


@_inline
def full_prediction(tq, ident, parent, n, k, e, modes, weights):
    """7.4.3.2: the temporal :func:`prediction` plus ``(w · (x[n][p][e] − tpred_p)) >> 1``, the
    parent p's innovation at the same frame weighted by ``w = weights[cls(e)]`` (p decoded first)."""
    c = param_class(e)
    pred = prediction(tq, ident, n, k, e, modes[c])
    p = parent[k]
    w = weights[c]
    if p >= 0 and w != 0:
        pred += (w * (tq[n, p, e] - prediction(tq, ident, n, p, e, modes[c]))) >> 1
    return pred


@_inline
def _sign3(v):
    """0, 1, 2 for v < 0, v = 0, v > 0."""
    return 0 if v < 0 else (2 if v > 0 else 1)


@_inline
def value_params(res, parent, n, k, e, ctx_base):
    """7.4.3.3: (kR, ctxIdx of the prefix's first bin) of ``r[n][k][e]``.

    ``t = |r[n-1][k][e]|`` (the same parameter one frame earlier, when n > 0) and
    ``q = |r[n][p][e]|`` (the parent p = parent[k] at the same frame, when p >= 0):
    ``a`` is their rounded mean, or the one available; the direction says which
    of the two has more bits.
    """
    p = parent[k]
    t = abs(res[n - 1, k, e]) if n > 0 else 0
    q = abs(res[n, p, e]) if p >= 0 else 0
    d = 1
    if n > 0 and p >= 0:
        a = (t + q + 1) >> 1
        d += max(-1, min(1, bit_length(q) - bit_length(t)))
    else:
        a = t + q                     # at most one of them is available
    b = bit_length(a)
    krice = max(0, b - RICE_OFFSET)
    cset = (param_class(e) * NUM_MAG_SETS + min(b, NUM_MAG_SETS - 1)) * NUM_DIRECTIONS + d
    return krice, ctx_base + cset * CTX_PER_SET


@_inline
def sign_context(res, parent, n, k, e, ctx_base):
    """7.4.3.3: ctxIdx of ``transform_residual_sign[n][k][e]`` from the parent's and the previous sign."""
    p = parent[k]
    sq = _sign3(res[n, p, e]) if p >= 0 else 1
    st = _sign3(res[n - 1, k, e]) if n > 0 else 1
    return ctx_base + NUM_VALUE_CONTEXTS + param_class(e) * SIGN_CTX_PER_CLASS + 3 * sq + st


@_inline
def _pred_modes(mode, st, data, out, ctx, acc, trace, modes, ctx_base):
    """``transform_pred_mode[c]`` for c = 0..2: TU (cMax 2) on the class's two contexts (7.4.3.3)."""
    for c in range(NUM_CLASSES):
        base = ctx_base + MODE_CTX_OFFSET + c * MODE_CTX_PER_CLASS
        cost, pos = mark(mode, st, acc, trace)
        m = s_tu(mode, st, data, out, ctx, acc, modes[c], base, MODE_CTX_PER_CLASS, MAX_MODE)
        record(trace, acc, cost, pos, EL_MODE, c, -1, -1, m, base)
        if mode == SINK_DECODE:
            modes[c] = m


@_inline
def _parent_weights(mode, st, data, out, ctx, acc, trace, weights, ctx_base):
    """``parent_innovation_weight[c]`` for c = 0..2: TU (cMax 2) on the class's two contexts (7.4.3.3)."""
    for c in range(NUM_CLASSES):
        base = ctx_base + WEIGHT_CTX_OFFSET + c * WEIGHT_CTX_PER_CLASS
        cost, pos = mark(mode, st, acc, trace)
        w = s_tu(mode, st, data, out, ctx, acc, weights[c], base, WEIGHT_CTX_PER_CLASS, MAX_WEIGHT)
        record(trace, acc, cost, pos, EL_WEIGHT, c, -1, -1, w, base)
        if mode == SINK_DECODE:
            weights[c] = w


@_inline
def code_residual(mode, st, data, out, ctx, acc, trace, res, parent, n, k, e, r, ctx_base):
    """The three elements of the residual ``r[n][k][e]`` (7.4.3.2, 7.4.3.3); returns the residual.

    Encoding and counting code ``r``; decoding ignores it and returns the residual
    read.  Its contexts come from ``res[n-1][k][e]`` and ``res[n][parent[k]][e]``,
    coded before it, never from ``res[n][k][e]``: an encoder may price several
    candidates of one entry against the same ``res`` (famc.encoder.transform_rdo).
    The quotient's trace row names the context of its first bin (that choice is what
    the contexts of 7.4.3.3 decide; the later bins follow from it).
    """
    krice, cbase = value_params(res, parent, n, k, e, ctx_base)
    mag = abs(r)
    cost, pos = mark(mode, st, acc, trace)
    got = s_uegk(mode, st, data, out, ctx, acc, mag >> krice, cbase, CTX_PER_SET, 0, PREFIX_UCOFF, False)
    record(trace, acc, cost, pos, EL_QUOTIENT, n, k, e, got, cbase)
    if krice > 0:
        cost, pos = mark(mode, st, acc, trace)
        low = s_fl(mode, st, data, out, acc, mag & ((1 << krice) - 1), krice)
        record(trace, acc, cost, pos, EL_LSB, n, k, e, low, -1)
        got = (got << krice) | low
    if got != 0:
        sctx = sign_context(res, parent, n, k, e, ctx_base)
        cost, pos = mark(mode, st, acc, trace)
        neg = s_decision(mode, st, data, out, ctx, acc, sctx, 1 if r < 0 else 0)
        record(trace, acc, cost, pos, EL_SIGN, n, k, e, neg, sctx)
        if neg == 1:
            got = -got
    return got


@_inline
def _reconstruct(tq, res, n, k, e, x, r, lin_max, tr_max, where):
    """Decoding: keep ``x = pred + r`` as ``tq[n][k][e]`` if it is in range (7.4.3.4), else TERR_RANGE."""
    top = tr_max if e >= 9 else lin_max
    res[n, k, e] = r
    if x > top or x < -top:
        where[4] = x
        return TERR_RANGE
    tq[n, k, e] = x
    return TERR_NONE


@_inline
def _mark(mode, st, where, n, k, e):
    """Decoding: remember which value is being read, for the error message."""
    if mode == SINK_DECODE:
        where[0] = n
        where[1] = k
        where[2] = e
        where[3] = st[D_POS]


@transform_jit
def walk_transforms(mode, st, data, out, ctx, acc, trace, tq, ident, modes, weights, parent, res, ctx_base,
                    lin_max, tr_max, where):
    """segment_transforms( ) (7.4.3.2) over the sink ``mode``; returns a TERR_* code.

    Decoding fills ``modes`` and ``weights`` (3,), ``tq`` and ``res`` (N, K, 12) and
    stops at the first engine error or value outside ``|x| <= lin_max`` (linear) /
    ``tr_max``, ``where`` = (n, k, e, bitpos, value) naming it (n = -1: a mode,
    n = -2: a weight).  Encoding and counting read ``modes``, ``weights`` and ``tq``
    (ranges checked by the caller) and fill ``res``.  ``parent`` (K,) is the part tree
    (7.4.3.1, ``-1 <= parent[k] < k``).
    """
    _mark(mode, st, where, -1, -1, -1)
    _pred_modes(mode, st, data, out, ctx, acc, trace, modes, ctx_base)
    if mode == SINK_DECODE and dec_status(st) != 0:
        return TERR_ENGINE
    _mark(mode, st, where, -2, -1, -1)
    _parent_weights(mode, st, data, out, ctx, acc, trace, weights, ctx_base)
    if mode == SINK_DECODE and dec_status(st) != 0:
        return TERR_ENGINE
    for n in range(tq.shape[0]):
        for k in range(tq.shape[1]):
            for e in range(12):
                _mark(mode, st, where, n, k, e)
                pred = full_prediction(tq, ident, parent, n, k, e, modes, weights)
                r = code_residual(mode, st, data, out, ctx, acc, trace, res, parent, n, k, e,
                                  tq[n, k, e] - pred, ctx_base)
                if mode != SINK_DECODE:
                    res[n, k, e] = r
                elif dec_status(st) != 0:
                    return TERR_ENGINE
                elif _reconstruct(tq, res, n, k, e, pred + r, r, lin_max, tr_max, where) != TERR_NONE:
                    return TERR_RANGE
            if mode == SINK_ENCODE and st[E_ERR] != 0:
                return TERR_ENGINE
    return TERR_NONE


# ---- entry points: the walk over each sink (famc.bitstream.cabac.sink, "running a walk") ------

@transform_jit
def encode_transforms(es, out, ctx, acc, trace, no_data, tq, ident, modes, weights, parent, res, ctx_base,
                      lin_max, tr_max, where):
    """:func:`walk_transforms` encoding."""
    restart(acc)
    return walk_transforms(SINK_ENCODE, es, no_data, out, ctx, acc, trace, tq, ident, modes, weights, parent,
                           res, ctx_base, lin_max, tr_max, where)


@transform_jit
def decode_transforms(ds, data, ctx, acc, trace, no_out, tq, ident, modes, weights, parent, res, ctx_base,
                      lin_max, tr_max, where):
    """:func:`walk_transforms` decoding."""
    return walk_transforms(SINK_DECODE, ds, data, no_out, ctx, acc, trace, tq, ident, modes, weights, parent,
                           res, ctx_base, lin_max, tr_max, where)


@transform_jit
def count_transforms(st, data, out, ctx, acc, trace, tq, ident, modes, weights, parent, res, ctx_base,
                     lin_max, tr_max, where):
    """:func:`walk_transforms` counting: the cost of ``modes``, ``weights`` and ``tq`` from the states
    in ``ctx`` (advanced as the encoder would), added to ``acc[A_COST]``."""
    return walk_transforms(SINK_COUNT, st, data, out, ctx, acc, trace, tq, ident, modes, weights, parent,
                           res, ctx_base, lin_max, tr_max, where)


# numba checks only this file's source; the engine and the sinks it inlines live elsewhere.
jitcache.refresh_kernels(__file__, decode_transforms)
