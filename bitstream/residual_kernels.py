"""The residual coefficient syntax (docs/residuals.md 7.4.2), written once as a compiled walk.

:func:`walk_levels` is the one description of ``segment_residuals( )``: it asks
a bin sink (:mod:`famc.bitstream.cabac.sink`) for every bin, so the same code
decodes, encodes, counts bits for the encoder's decisions and traces every
element.  It walks a segment's levels (N, V, 3) in the order of paper eq. 10 — frequency, then vertex, then x, y, z — and code, per
frequency, ``band_sig_flag``; per vertex of a significant band,
``vertex_sig_flag``; per coordinate of a significant vertex,
``coeff_sig_flag``, ``coeff_gt1_flag``, ``coeff_abs_level_minus2`` (UEGk with
an adaptive order) and ``coeff_sign_flag``.  Contexts use what both sides know
at that point: the band class of the frequency, the levels of the same vertex
at the previous frequency, and those of its already-coded mesh neighbours
(index < v) at the same frequency, from a CSR adjacency.  The sign's context is
the sign of the neighbours' level sum and of the previous frequency's level:
after motion compensation a residual field is spatially smooth, so
neighbouring vertices' coefficients tend to share their sign.

The kernels follow the engine's conventions (``famc.bitstream.cabac.engine``):
no allocation, no raising; the decoder stops at the first engine error or
out-of-range level and reports it through ``info``.
"""
from __future__ import annotations


import numpy as np

from numba import njit

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import D_ERR, D_OVERREAD, E_BINS, cabac_jit
from famc.bitstream.limits import MAX_LEVEL
from famc.bitstream.cabac.sink import (SINK_COUNT, SINK_DECODE, SINK_ENCODE, mark, record, restart,
                                       s_decision, s_uegk)

#: The walk's per-vertex step is inlined at numba's IR level (a call per vertex passing a
#: dozen arrays cost the encoding walk ~10 % on the largest mesh).
_inline = njit(cache=True, _nrt=False, inline="always")

#: Band classes of a frequency k: 0 (k = 0), 1 (1..2), 2 (3..7), 3 (8..).
NUM_BAND_CLASSES = 4
#: Activity classes of a coefficient's template (see :func:`_coeff_class`).
NUM_COEFF_CLASSES = 9
#: uCoff of the coeff_abs_level_minus2 prefix and its contexts per band class.
REM_UCOFF = 14
REM_CTX_PER_CLASS = 2
#: Largest Exp-Golomb order of the remainder.
REM_MAX_K = 12

# Context offsets (relative to the codec's ctx_base), Table 9-3 of docs/residuals.md.
CTX_BAND_SIG = 0                                           # band class x previous band sig
CTX_VERTEX_SIG = CTX_BAND_SIG + 2 * NUM_BAND_CLASSES        # band class x prev sig x nbr class
CTX_COEFF_SIG = CTX_VERTEX_SIG + 6 * NUM_BAND_CLASSES       # band class x coeff class
CTX_GT1 = CTX_COEFF_SIG + NUM_COEFF_CLASSES * NUM_BAND_CLASSES
CTX_REM = CTX_GT1 + NUM_COEFF_CLASSES * NUM_BAND_CLASSES    # band class x REM_CTX_PER_CLASS
CTX_SIGN = CTX_REM + REM_CTX_PER_CLASS * NUM_BAND_CLASSES   # nbr sum sign x prev level sign
NUM_SIGN_CONTEXTS = 9
NUM_CONTEXTS = CTX_SIGN + NUM_SIGN_CONTEXTS


#: ``info[0]`` codes left by the decoding kernel.
RES_OK = 0
RES_ENGINE = 1        #: the engine reported an error or an over-read (see ds)
RES_LEVEL = 2         #: a decoded |level| exceeds MAX_LEVEL; info[1:4] = k, v, c


@cabac_jit
def band_class(k):
    """Band class of frequency k (Table 9-3): 0 (k = 0), 1 (1..2), 2 (3..7), 3 (8..)."""
    if k == 0:
        return 0
    if k <= 2:
        return 1
    if k <= 7:
        return 2
    return 3


@cabac_jit
def _coeff_class(a, b, nb):
    """3 x 3 classes: min(a, 2) of the previous frequency, and the neighbours' sum b over nb.

    Neighbour class 0: no coded neighbour is non-zero; 1: their mean |level| is
    at most 1; 2: larger.
    """
    if b == 0:
        n = 0
    elif b <= nb:
        n = 1
    else:
        n = 2
    return 3 * min(a, 2) + n


@cabac_jit
def _rem_order(a, b, nb):
    """Exp-Golomb order of coeff_abs_level_minus2 from the template t = a + ceil(b / nb).

    k = floor(log2(t)) - 1 for t >= 4 (else 0), capped at REM_MAX_K: the order
    follows the expected magnitude, as the Rice parameter of HEVC does.
    """
    t = a
    if nb > 0:
        t += (b + nb - 1) // nb
    k = 0
    t >>= 2
    while t > 0 and k < REM_MAX_K:
        k += 1
        t >>= 1
    return k


@cabac_jit
def _sign_class(x):
    """0, 1, 2 for x < 0, x == 0, x > 0."""
    if x < 0:
        return 0
    if x == 0:
        return 1
    return 2


@cabac_jit
def _sign_context(levels, k, v, c, tpl):
    """ctxIdx offset of coeff_sign_flag[k][v][c]: 3 · sgn class of the neighbours' level sum
    (tpl[7 + c]) + sgn class of level[k − 1][v][c] (level 0 at k = 0)."""
    prev = levels[k - 1, v, c] if k > 0 else 0
    return CTX_SIGN + 3 * _sign_class(tpl[7 + c]) + _sign_class(prev)


@cabac_jit
def vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl):
    """Vertex context class (0..5) at frequency k; fills tpl[0:3] with the neighbour sums
    of |level| per coordinate, tpl[3] with the neighbour count, tpl[4:7] with the
    previous frequency's |level| of v, tpl[7:10] with the neighbours' signed level sums."""
    nsig = 0
    nb = 0
    for i in range(3):
        tpl[i] = 0
        tpl[7 + i] = 0
    for j in range(nbr_ptr[v], nbr_ptr[v + 1]):
        u = nbr_idx[j]
        m0 = abs(levels[k, u, 0])
        m1 = abs(levels[k, u, 1])
        m2 = abs(levels[k, u, 2])
        tpl[0] += m0
        tpl[1] += m1
        tpl[2] += m2
        tpl[7] += levels[k, u, 0]
        tpl[8] += levels[k, u, 1]
        tpl[9] += levels[k, u, 2]
        if m0 + m1 + m2 > 0:
            nsig += 1
        nb += 1
    tpl[3] = nb
    prev = 0
    for c in range(3):
        a = abs(levels[k - 1, v, c]) if k > 0 else 0
        tpl[4 + c] = a
        prev += a
    if nsig == 0:
        ncls = 0
    elif nsig < nb:
        ncls = 1
    else:
        ncls = 2
    return (3 if prev > 0 else 0) + ncls


#: Element ids of the trace rows (famc.bitstream.cabac.sink.TRACE_COLS), names in ELEMENT_NAMES.
EL_BAND_SIG, EL_VERTEX_SIG, EL_COEFF_SIG, EL_GT1, EL_REM, EL_SIGN = 1, 2, 3, 4, 5, 6
ELEMENT_NAMES = {EL_BAND_SIG: "band_sig_flag", EL_VERTEX_SIG: "vertex_sig_flag",
                 EL_COEFF_SIG: "coeff_sig_flag", EL_GT1: "coeff_gt1_flag",
                 EL_REM: "coeff_abs_level_minus2", EL_SIGN: "coeff_sign_flag"}


# ---- elements over the sinks, traced unless ``trace`` is None (sink.mark / sink.record) -------

@cabac_jit
def _flag(mode, st, data, out, ctx, acc, trace, idx, value, element, k, v, c):
    """One context-coded flag as an element."""
    cost, pos = mark(mode, st, acc, trace)
    b = s_decision(mode, st, data, out, ctx, acc, idx, value)
    record(trace, acc, cost, pos, element, k, v, c, b, idx)
    return b


@cabac_jit
def _vertex_significant(levels, k, v):
    return 1 if (levels[k, v, 0] != 0 or levels[k, v, 1] != 0 or levels[k, v, 2] != 0) else 0


@cabac_jit
def _band_significant(levels, k):
    for v in range(levels.shape[1]):
        if _vertex_significant(levels, k, v):
            return 1
    return 0


@cabac_jit
def vertex_sig_inferred(v, num_vertices, nsigv):
    """7.4.2: the vertex_sig_flag of the last vertex of a significant band with no significant
    vertex before it is not coded: it is 1."""
    return v == num_vertices - 1 and nsigv == 0


@cabac_jit
def _stopped(mode, st, info):
    """Decoding only: stop at the first engine error (corrupt data must not run on)."""
    if mode == SINK_DECODE and (st[D_ERR] != 0 or st[D_OVERREAD] > 0):
        info[0] = RES_ENGINE
        return True
    return False


@cabac_jit
def _magnitude(mode, st, data, out, ctx, acc, trace, base, bc, cc, a, b, nb, m, k, v, c, info):
    """|level| of a significant coefficient: coeff_gt1_flag, then coeff_abs_level_minus2."""
    g = _flag(mode, st, data, out, ctx, acc, trace, base + CTX_GT1 + NUM_COEFF_CLASSES * bc + cc,
              1 if m > 1 else 0, EL_GT1, k, v, c)
    if g == 0:
        return 1
    cost, pos = mark(mode, st, acc, trace)
    rem = s_uegk(mode, st, data, out, ctx, acc, m - 2, base + CTX_REM + REM_CTX_PER_CLASS * bc,
                 REM_CTX_PER_CLASS, _rem_order(a, b, nb), REM_UCOFF, False)
    record(trace, acc, cost, pos, EL_REM, k, v, c, rem, -1)
    if rem + 2 > MAX_LEVEL:
        info[0] = RES_LEVEL
        info[1] = k
        info[2] = v
        info[3] = c
    return rem + 2


@cabac_jit
def _coefficients(mode, st, data, out, ctx, acc, trace, levels, k, v, bc, base, tpl, info):
    """The coefficients of a significant vertex v at frequency k (x, y, z)."""
    ncoded = 0
    for c in range(3):
        lev = levels[k, v, c]
        m = abs(lev)
        a, b, nb = tpl[4 + c], tpl[c], tpl[3]
        cc = _coeff_class(a, b, nb)
        sig = 1
        # z of a significant vertex whose x and y are zero is inferred non-zero.
        if c < 2 or ncoded > 0:
            sig = _flag(mode, st, data, out, ctx, acc, trace,
                        base + CTX_COEFF_SIG + NUM_COEFF_CLASSES * bc + cc, 1 if m > 0 else 0,
                        EL_COEFF_SIG, k, v, c)
        if sig == 0:
            continue
        ncoded += 1
        m = _magnitude(mode, st, data, out, ctx, acc, trace, base, bc, cc, a, b, nb, m, k, v, c, info)
        if info[0] != RES_OK:
            return
        neg = _flag(mode, st, data, out, ctx, acc, trace, base + _sign_context(levels, k, v, c, tpl),
                    1 if lev < 0 else 0, EL_SIGN, k, v, c)
        if mode == SINK_DECODE:
            levels[k, v, c] = -m if neg == 1 else m


@_inline
def code_band(mode, st, data, out, ctx, acc, trace, sig, k, prev_band, base):
    """``band_sig_flag[k]`` (value ``sig`` when encoding or counting); returns it."""
    return _flag(mode, st, data, out, ctx, acc, trace, base + CTX_BAND_SIG + 2 * band_class(k) + prev_band,
                 sig, EL_BAND_SIG, k, -1, -1)


@_inline
def code_vertex(mode, st, data, out, ctx, acc, trace, levels, k, v, vcls, inferred, base, tpl, info):
    """Vertex v of the significant band k: its vertex_sig_flag (not coded when ``inferred``,
    :func:`vertex_sig_inferred`), then its coefficients if significant; returns the flag.

    ``vcls`` and ``tpl`` are :func:`vertex_context` of v.  Encoding and counting code
    ``levels[k, v]``, decoding fills it (zeroed).  The walk's step, which the encoder's
    RDOQ (famc.encoder.rdoq) also runs over the counting sink to price a vertex's candidates.
    """
    bc = band_class(k)
    vs = 1
    if not inferred:
        vs = _flag(mode, st, data, out, ctx, acc, trace, base + CTX_VERTEX_SIG + 6 * bc + vcls,
                   _vertex_significant(levels, k, v) if mode != SINK_DECODE else 0,
                   EL_VERTEX_SIG, k, v, -1)
    if vs == 1:
        _coefficients(mode, st, data, out, ctx, acc, trace, levels, k, v, bc, base, tpl, info)
    return vs


@cabac_jit
def walk_levels(mode, st, data, out, ctx, acc, trace, levels, nbr_ptr, nbr_idx, base, tpl, info):
    """segment_residuals( ) (7.4.2) over the sink ``mode`` (famc.bitstream.cabac.sink).

    Decoding fills the zeroed ``levels`` (N, V, 3); encoding and counting read
    them (ranges checked by the caller).  ``info[0]`` = RES_* on return.
    """
    N = levels.shape[0]
    V = levels.shape[1]
    info[0] = RES_OK
    prev_band = 0
    for k in range(N):
        sig = code_band(mode, st, data, out, ctx, acc, trace,
                        _band_significant(levels, k) if mode != SINK_DECODE else 0, k, prev_band, base)
        prev_band = sig
        if sig == 0:
            continue
        nsigv = 0
        for v in range(V):
            if _stopped(mode, st, info):
                return
            vcls = vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl)
            nsigv += code_vertex(mode, st, data, out, ctx, acc, trace, levels, k, v, vcls,
                                 vertex_sig_inferred(v, V, nsigv), base, tpl, info)
            if info[0] != RES_OK:
                return
    _stopped(mode, st, info)


# ---- entry points: the walk over each sink (famc.bitstream.cabac.sink, "running a walk") ------

@cabac_jit
def encode_levels(es, out, ctx, acc, trace, no_data, levels, nbr_ptr, nbr_idx, base, tpl, info):
    """:func:`walk_levels` encoding; returns the bins coded."""
    restart(acc)
    bins0 = es[E_BINS]
    walk_levels(SINK_ENCODE, es, no_data, out, ctx, acc, trace, levels, nbr_ptr, nbr_idx, base, tpl, info)
    return es[E_BINS] - bins0


@cabac_jit
def decode_levels(ds, data, ctx, acc, trace, no_out, levels, nbr_ptr, nbr_idx, base, tpl, info):
    """:func:`walk_levels` decoding."""
    walk_levels(SINK_DECODE, ds, data, no_out, ctx, acc, trace, levels, nbr_ptr, nbr_idx, base, tpl, info)
    return 0


@cabac_jit
def count_levels(st, data, out, ctx, acc, trace, levels, nbr_ptr, nbr_idx, base, tpl, info):
    """:func:`walk_levels` counting: the cost of ``levels`` from the states in ``ctx``
    (advanced as the encoder would), added to ``acc[A_COST]``."""
    walk_levels(SINK_COUNT, st, data, out, ctx, acc, trace, levels, nbr_ptr, nbr_idx, base, tpl, info)
    return 0


#: Scratch size of ``tpl`` (neighbour |level| sums x3, neighbour count, previous |levels| x3,
#: neighbour signed level sums x3).
TEMPLATE_SIZE = 10

# numba checks only this file's source; the engine it inlines lives elsewhere.
jitcache.refresh_kernels(__file__, encode_levels)


def new_template() -> np.ndarray:
    """Scratch array of the kernels' context template."""
    return np.zeros(TEMPLATE_SIZE, dtype=np.int64)


__all__ = ["NUM_CONTEXTS", "MAX_LEVEL", "RES_OK", "RES_ENGINE", "RES_LEVEL", "walk_levels", "encode_levels",
           "decode_levels", "count_levels", "code_band", "code_vertex", "vertex_context", "band_class",
           "vertex_sig_inferred", "TEMPLATE_SIZE", "ELEMENT_NAMES", "new_template", "CTX_BAND_SIG", "CTX_VERTEX_SIG", "CTX_COEFF_SIG",
           "CTX_GT1", "CTX_REM", "CTX_SIGN", "REM_UCOFF", "REM_CTX_PER_CLASS", "REM_MAX_K"]
