"""Binarisations of CABAC (docs/cabac.md 9.5): FL, U, TU, EGk and UEGk, encoder and decoder.

Each binarisation is a pair of :data:`~famc.bitstream.cabac.engine.cabac_jit`
functions over the engine's arrays, ``enc_xxx(es, out, [ctx,] value, ...)`` and
``dec_xxx(ds, data, [ctx,] ...) -> value``, callable from bulk kernels.

Context-coded bins use ``ctx[ctx_base + min(binIdx, n_ctx - 1)]`` (9.5.6): the
first ``n_ctx - 1`` bins have a context each, the later ones share the last.

Errors never raise inside the compiled code.  An encoder function given a value
or parameters outside the ranges of 9.5.7 codes nothing, records EERR_VALUE or
EERR_ARG in ``es[E_ERR]`` and returns that code (else 0).  A decoder function
meeting an impossible bin string or parameters records DERR_* in ``ds[D_ERR]``
and returns 0.  Every loop is bounded by the limits of 9.5.7, so corrupt data
(which reads as zeros past the end of the block) cannot make a decoder hang.
"""
from __future__ import annotations

from famc.bitstream.cabac.engine import (D_ERR, D_ERR_POS, D_POS, DERR_ARG, DERR_EGK,
                                         DERR_UNARY, E_ERR, EERR_ARG, EERR_VALUE,
                                         cabac_jit, dec_bypass, dec_decision, enc_bypass,
                                         enc_decision)

#: Largest value of the U binarisation and largest cMax of TU / uCoff of UEGk (9.5.7).
U_MAX = 65535
#: Largest value of an EGk code, and of the EGk suffix of UEGk (9.5.7).
EGK_MAX = (1 << 32) - 1
#: Largest Exp-Golomb order k (9.5.7).
K_MAX = 31
#: Largest number of bits of FL (9.5.1).
FL_MAX_BITS = 32


@cabac_jit
def _enc_fail(es, code):
    if es[E_ERR] == 0:
        es[E_ERR] = code
    return code


@cabac_jit
def _dec_fail(ds, code):
    if ds[D_ERR] == 0:
        ds[D_ERR] = code
        ds[D_ERR_POS] = ds[D_POS]
    return 0


@cabac_jit
def _bad_contexts(ctx, ctx_base, n_ctx):
    return ctx_base < 0 or n_ctx < 1 or ctx_base + n_ctx > ctx.shape[0]


# ---- FL (9.5.1) -------------------------------------------------------------------------

@cabac_jit
def enc_fl(es, out, value, nbits):
    """FL: ``nbits`` (0..32) bypass bins, the value's bits MSB first; 0 <= value < 2**nbits."""
    if nbits < 0 or nbits > FL_MAX_BITS:
        return _enc_fail(es, EERR_ARG)
    if value < 0 or value >= (1 << nbits):
        return _enc_fail(es, EERR_VALUE)
    for i in range(nbits - 1, -1, -1):
        enc_bypass(es, out, (value >> i) & 1)
    return 0


@cabac_jit
def dec_fl(ds, data, nbits):
    """FL: ``nbits`` bypass bins read MSB first (9.5.1)."""
    if nbits < 0 or nbits > FL_MAX_BITS:
        return _dec_fail(ds, DERR_ARG)
    value = 0
    for _ in range(nbits):
        value = (value << 1) | dec_bypass(ds, data)
    return value


# ---- TU and U (9.5.2, 9.5.3) ------------------------------------------------------------

@cabac_jit
def enc_tu(es, out, ctx, value, ctx_base, n_ctx, cmax):
    """TU: ``value`` ones, then a zero unless value == cMax; 0 <= value <= cMax <= U_MAX."""
    if cmax < 0 or cmax > U_MAX or _bad_contexts(ctx, ctx_base, n_ctx):
        return _enc_fail(es, EERR_ARG)
    if value < 0 or value > cmax:
        return _enc_fail(es, EERR_VALUE)
    last = n_ctx - 1
    for i in range(value):
        enc_decision(es, out, ctx, ctx_base + min(i, last), 1)
    if value < cmax:
        enc_decision(es, out, ctx, ctx_base + min(value, last), 0)
    return 0


@cabac_jit
def dec_tu(ds, data, ctx, ctx_base, n_ctx, cmax):
    """TU: count ones up to the first zero or to cMax ones (9.5.3)."""
    if cmax < 0 or cmax > U_MAX or _bad_contexts(ctx, ctx_base, n_ctx):
        return _dec_fail(ds, DERR_ARG)
    last = n_ctx - 1
    for i in range(cmax):
        if dec_decision(ds, data, ctx, ctx_base + min(i, last)) == 0:
            return i
    return cmax


@cabac_jit
def enc_unary(es, out, ctx, value, ctx_base, n_ctx):
    """U: ``value`` ones and a zero, 0 <= value <= U_MAX (9.5.2)."""
    if _bad_contexts(ctx, ctx_base, n_ctx):
        return _enc_fail(es, EERR_ARG)
    if value < 0 or value > U_MAX:
        return _enc_fail(es, EERR_VALUE)
    last = n_ctx - 1
    for i in range(value):
        enc_decision(es, out, ctx, ctx_base + min(i, last), 1)
    enc_decision(es, out, ctx, ctx_base + min(value, last), 0)
    return 0


@cabac_jit
def dec_unary(ds, data, ctx, ctx_base, n_ctx):
    """U: count ones up to the first zero; more than U_MAX ones is DERR_UNARY (9.5.2)."""
    if _bad_contexts(ctx, ctx_base, n_ctx):
        return _dec_fail(ds, DERR_ARG)
    last = n_ctx - 1
    for i in range(U_MAX + 1):
        if dec_decision(ds, data, ctx, ctx_base + min(i, last)) == 0:
            return i
    return _dec_fail(ds, DERR_UNARY)


# ---- EGk (9.5.4) ------------------------------------------------------------------------

@cabac_jit
def enc_egk(es, out, value, k):
    """EGk in the suffix form of H.264 9.3.2.3, all bypass; 0 <= value <= EGK_MAX."""
    if k < 0 or k > K_MAX:
        return _enc_fail(es, EERR_ARG)
    if value < 0 or value > EGK_MAX:
        return _enc_fail(es, EERR_VALUE)
    # value < 2**32 bounds the prefix: each 1 removes 2**k and k grows.
    while value >= (1 << k):
        enc_bypass(es, out, 1)
        value -= 1 << k
        k += 1
    enc_bypass(es, out, 0)
    for i in range(k - 1, -1, -1):
        enc_bypass(es, out, (value >> i) & 1)
    return 0


@cabac_jit
def dec_egk(ds, data, k):
    """EGk (9.5.4); a prefix or suffix giving a value above EGK_MAX is DERR_EGK."""
    if k < 0 or k > K_MAX:
        return _dec_fail(ds, DERR_ARG)
    value = 0
    # After n ones value >= 2**n - 1, so 33 ones exceed EGK_MAX: the loop ends by then.
    for _ in range(34):
        if dec_bypass(ds, data) == 0:
            break
        value += 1 << k
        k += 1
        if value > EGK_MAX:
            return _dec_fail(ds, DERR_EGK)
    suffix = 0
    for _ in range(k):
        suffix = (suffix << 1) | dec_bypass(ds, data)
    value += suffix
    if value > EGK_MAX:
        return _dec_fail(ds, DERR_EGK)
    return value


# ---- UEGk (9.5.5) -----------------------------------------------------------------------

@cabac_jit
def enc_uegk(es, out, ctx, value, ctx_base, n_ctx, k, ucoff, signed):
    """UEGk: TU prefix (cMax = uCoff, context-coded), EGk suffix, bypass sign (9.5.5).

    Unsigned: 0 <= value <= uCoff + EGK_MAX; signed: |value| within the same bound.
    """
    if (ucoff < 0 or ucoff > U_MAX or k < 0 or k > K_MAX
            or _bad_contexts(ctx, ctx_base, n_ctx)):
        return _enc_fail(es, EERR_ARG)
    mag = abs(value)
    if (value < 0 and not signed) or mag - ucoff > EGK_MAX:
        return _enc_fail(es, EERR_VALUE)
    enc_tu(es, out, ctx, min(mag, ucoff), ctx_base, n_ctx, ucoff)
    if mag >= ucoff:
        enc_egk(es, out, mag - ucoff, k)
    if signed and value != 0:
        enc_bypass(es, out, 1 if value < 0 else 0)
    return 0


@cabac_jit
def dec_uegk(ds, data, ctx, ctx_base, n_ctx, k, ucoff, signed):
    """UEGk (9.5.5): the signed or unsigned value."""
    if (ucoff < 0 or ucoff > U_MAX or k < 0 or k > K_MAX
            or _bad_contexts(ctx, ctx_base, n_ctx)):
        return _dec_fail(ds, DERR_ARG)
    mag = dec_tu(ds, data, ctx, ctx_base, n_ctx, ucoff)
    if mag >= ucoff:
        mag += dec_egk(ds, data, k)
    if signed and mag != 0 and dec_bypass(ds, data) == 1:
        return -mag
    return mag


__all__ = ["U_MAX", "EGK_MAX", "K_MAX", "FL_MAX_BITS", "enc_fl", "dec_fl", "enc_tu", "dec_tu",
           "enc_unary", "dec_unary", "enc_egk", "dec_egk", "enc_uegk", "dec_uegk"]
