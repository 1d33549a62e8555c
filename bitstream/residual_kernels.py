"""Compiled CABAC kernels of the residual coefficient syntax (docs/residuals.md 7.4.2).

One encoding and one decoding kernel walk a segment's levels (N, V, 3) in the
order of paper eq. 10 — frequency, then vertex, then x, y, z — and code, per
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

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.binarization import dec_uegk, enc_uegk
from famc.bitstream.cabac.engine import (D_ERR, D_OVERREAD, E_BINS, cabac_jit, dec_decision,
                                         enc_decision)

#: Band classes of a frequency k: 0 (k = 0), 1 (1..2), 2 (3..7), 3 (8..).
NUM_BAND_CLASSES = 4
#: Activity classes of a coefficient's template (see :func:`_coeff_class`).
NUM_COEFF_CLASSES = 9
#: uCoff of the coeff_abs_level_minus2 prefix and its contexts per band class.
REM_UCOFF = 14
REM_CTX_PER_CLASS = 2
#: Largest Exp-Golomb order of the remainder.
REM_MAX_K = 12

# Context offsets (relative to the codec's ctx_base), Table 7-x of docs/residuals.md.
CTX_BAND_SIG = 0                                           # band class x previous band sig
CTX_VERTEX_SIG = CTX_BAND_SIG + 2 * NUM_BAND_CLASSES        # band class x prev sig x nbr class
CTX_COEFF_SIG = CTX_VERTEX_SIG + 6 * NUM_BAND_CLASSES       # band class x coeff class
CTX_GT1 = CTX_COEFF_SIG + NUM_COEFF_CLASSES * NUM_BAND_CLASSES
CTX_REM = CTX_GT1 + NUM_COEFF_CLASSES * NUM_BAND_CLASSES    # band class x REM_CTX_PER_CLASS
CTX_SIGN = CTX_REM + REM_CTX_PER_CLASS * NUM_BAND_CLASSES   # nbr sum sign x prev level sign
NUM_SIGN_CONTEXTS = 9
NUM_CONTEXTS = CTX_SIGN + NUM_SIGN_CONTEXTS

#: Largest |level| (7.4): |level| < 2^20.
MAX_LEVEL = (1 << 20) - 1

#: ``info[0]`` codes left by the decoding kernel.
RES_OK = 0
RES_ENGINE = 1        #: the engine reported an error or an over-read (see ds)
RES_LEVEL = 2         #: a decoded |level| exceeds MAX_LEVEL; info[1:4] = k, v, c


@cabac_jit
def _band_class(k):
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
def _vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl):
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


@cabac_jit
def encode_levels(es, out, ctx, levels, nbr_ptr, nbr_idx, base, tpl):
    """Code levels (N, V, 3) (ranges checked by the caller); returns the bins coded."""
    N = levels.shape[0]
    V = levels.shape[1]
    bins0 = es[E_BINS]
    prev_band = 0
    for k in range(N):
        bc = _band_class(k)
        sig = 0
        for v in range(V):
            if levels[k, v, 0] != 0 or levels[k, v, 1] != 0 or levels[k, v, 2] != 0:
                sig = 1
                break
        enc_decision(es, out, ctx, base + CTX_BAND_SIG + 2 * bc + prev_band, sig)
        prev_band = sig
        if sig == 0:
            continue
        nsigv = 0
        for v in range(V):
            vs = 1 if (levels[k, v, 0] != 0 or levels[k, v, 1] != 0 or levels[k, v, 2] != 0) else 0
            vcls = _vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl)
            # The last vertex of a significant band with no significant vertex yet is inferred.
            if v < V - 1 or nsigv > 0:
                enc_decision(es, out, ctx, base + CTX_VERTEX_SIG + 6 * bc + vcls, vs)
            if vs == 0:
                continue
            nsigv += 1
            ncoded = 0
            for c in range(3):
                lev = levels[k, v, c]
                m = abs(lev)
                a, b, nb = tpl[4 + c], tpl[c], tpl[3]
                cc = _coeff_class(a, b, nb)
                # z of a significant vertex whose x and y are zero is inferred non-zero.
                if c < 2 or ncoded > 0:
                    enc_decision(es, out, ctx, base + CTX_COEFF_SIG + NUM_COEFF_CLASSES * bc + cc,
                                 1 if m > 0 else 0)
                if m == 0:
                    continue
                ncoded += 1
                enc_decision(es, out, ctx, base + CTX_GT1 + NUM_COEFF_CLASSES * bc + cc,
                             1 if m > 1 else 0)
                if m > 1:
                    enc_uegk(es, out, ctx, m - 2, base + CTX_REM + REM_CTX_PER_CLASS * bc,
                             REM_CTX_PER_CLASS, _rem_order(a, b, nb), REM_UCOFF, False)
                enc_decision(es, out, ctx, base + _sign_context(levels, k, v, c, tpl),
                             1 if lev < 0 else 0)
    return es[E_BINS] - bins0


@cabac_jit
def decode_levels(ds, data, ctx, levels, nbr_ptr, nbr_idx, base, tpl, info):
    """Decode into the zeroed ``levels`` (N, V, 3); ``info[0]`` = RES_* (0 when all went well)."""
    N = levels.shape[0]
    V = levels.shape[1]
    info[0] = RES_OK
    prev_band = 0
    for k in range(N):
        bc = _band_class(k)
        sig = dec_decision(ds, data, ctx, base + CTX_BAND_SIG + 2 * bc + prev_band)
        prev_band = sig
        if sig == 0:
            continue
        nsigv = 0
        for v in range(V):
            # Stop at the first error: corrupt data must not run through the whole segment.
            if ds[D_ERR] != 0 or ds[D_OVERREAD] > 0:
                info[0] = RES_ENGINE
                return 0
            vcls = _vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl)
            vs = 1
            if v < V - 1 or nsigv > 0:
                vs = dec_decision(ds, data, ctx, base + CTX_VERTEX_SIG + 6 * bc + vcls)
            if vs == 0:
                continue
            nsigv += 1
            ncoded = 0
            for c in range(3):
                a, b, nb = tpl[4 + c], tpl[c], tpl[3]
                cc = _coeff_class(a, b, nb)
                s = 1
                if c < 2 or ncoded > 0:
                    s = dec_decision(ds, data, ctx, base + CTX_COEFF_SIG + NUM_COEFF_CLASSES * bc + cc)
                if s == 0:
                    continue
                ncoded += 1
                m = 1 + dec_decision(ds, data, ctx, base + CTX_GT1 + NUM_COEFF_CLASSES * bc + cc)
                if m > 1:
                    m += dec_uegk(ds, data, ctx, base + CTX_REM + REM_CTX_PER_CLASS * bc,
                                  REM_CTX_PER_CLASS, _rem_order(a, b, nb), REM_UCOFF, False)
                    if m > MAX_LEVEL:
                        info[0] = RES_LEVEL
                        info[1] = k
                        info[2] = v
                        info[3] = c
                        return 0
                neg = dec_decision(ds, data, ctx, base + _sign_context(levels, k, v, c, tpl))
                levels[k, v, c] = -m if neg == 1 else m
    if ds[D_ERR] != 0 or ds[D_OVERREAD] > 0:
        info[0] = RES_ENGINE
    return 0


#: Scratch size of ``tpl`` (neighbour |level| sums x3, neighbour count, previous |levels| x3,
#: neighbour signed level sums x3).
TEMPLATE_SIZE = 10

# numba checks a cached kernel against this file only, but the kernels embed the CABAC
# engine and binarisations: drop our cache files when any of those sources changed.


# numba checks only this file's source; the engine it inlines lives elsewhere.
jitcache.refresh_kernels(__file__, encode_levels)


def new_template() -> np.ndarray:
    """Scratch array of the kernels' context template."""
    return np.zeros(TEMPLATE_SIZE, dtype=np.int64)


__all__ = ["NUM_CONTEXTS", "MAX_LEVEL", "RES_OK", "RES_ENGINE", "RES_LEVEL", "encode_levels",
           "decode_levels", "new_template", "CTX_BAND_SIG", "CTX_VERTEX_SIG", "CTX_COEFF_SIG",
           "CTX_GT1", "CTX_REM", "CTX_SIGN", "REM_UCOFF", "REM_CTX_PER_CLASS", "REM_MAX_K"]
