"""Compiled kernels of the transform coding of an animation segment (docs/transforms.md, 7.4.3).

The values of ``tq`` (N, K, 12) are coded frame by frame, part by part, entry by
entry.  Each is predicted along time from the decoded values of the same part
and entry (7.4.3.2), and the prediction residual ``r`` is binarised as

* ``transform_residual_abs_prefix`` = ``Abs(r) >> kR``: UEG0 (uCoff 12), its TU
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
the part's own (docs/transforms.md, measurements).  Only contexts use it, never
the prediction, so the prediction of a frame depends on earlier frames alone.

Errors never raise inside compiled code: the decoder records one of the
``TERR_*`` codes with the (n, k, e) of the value and stops; the Python wrapper
(:mod:`famc.bitstream.transform_coding`) raises.
"""
from __future__ import annotations


from numba import njit

from famc.bitstream.cabac import binarization as bz
from famc.bitstream.cabac import engine as en
from famc.bitstream.cabac import jitcache

#: Decorator of the kernels: cached, no reference-counting runtime (they allocate nothing).
transform_jit = njit(cache=True, _nrt=False)

NUM_CLASSES = 3          #: parameter classes: diagonal linear, off-diagonal linear, translation
NUM_MAG_SETS = 6         #: magnitude sets per class, by the bit length of the context magnitude
NUM_DIRECTIONS = 3       #: per magnitude set: parent's residual shorter, as long, longer than the previous
CTX_PER_SET = 4          #: TU prefix contexts of one set (bins 0, 1, 2, then 3 and later)
PREFIX_UCOFF = 12        #: uCoff of the UEG0 prefix
RICE_OFFSET = 2          #: kR = Max(0, BitLength(a) - RICE_OFFSET)
MAX_MODE = 2             #: transform_pred_mode 0..2
#: Contexts of the residual magnitudes; the sign contexts, then the mode flags follow them.
NUM_VALUE_CONTEXTS = NUM_CLASSES * NUM_MAG_SETS * NUM_DIRECTIONS * CTX_PER_SET
SIGN_CTX_PER_CLASS = 9   #: by the signs (-, 0 or absent, +) of the parent's and the previous residual
NUM_SIGN_CONTEXTS = NUM_CLASSES * SIGN_CTX_PER_CLASS
MODE_CTX_PER_CLASS = 2   #: TU(cMax 2) contexts of transform_pred_mode of one class
MODE_CTX_OFFSET = NUM_VALUE_CONTEXTS + NUM_SIGN_CONTEXTS

#: Decoder error codes of the kernels (beyond the engine's own).
TERR_NONE = 0
TERR_ENGINE = 1          #: the CABAC engine reported an error (en.dec_status)
TERR_RANGE = 2           #: a reconstructed value lies outside its legal range
TERR_MODE = 3            #: transform_pred_mode > MAX_MODE (cannot happen with TU cMax 2)


@transform_jit
def param_class(e):
    """7.4.3.3: class 0 for the diagonal of L (entries 0, 4, 8), 1 off-diagonal, 2 translation."""
    if e >= 9:
        return 2
    if e == 0 or e == 4 or e == 8:
        return 0
    return 1


@transform_jit
def bit_length(a):
    """Number of bits of a >= 0 (0 for 0)."""
    b = 0
    while a > 0 and b < 64:
        a >>= 1
        b += 1
    return b


@transform_jit
def prediction(tq, ident, n, k, e, mode):
    """7.4.3.2: identity at n = 0, x[n-1] at n = 1, else x1 + (mode * (x1 - x2)) >> 1."""
    if n == 0:
        return ident[k, e]
    x1 = tq[n - 1, k, e]
    if n == 1:
        return x1
    return x1 + ((mode * (x1 - tq[n - 2, k, e])) >> 1)


@transform_jit
def _sign3(v):
    """0, 1, 2 for v < 0, v = 0, v > 0."""
    return 0 if v < 0 else (2 if v > 0 else 1)


@transform_jit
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


@transform_jit
def sign_context(res, parent, n, k, e, ctx_base):
    """7.4.3.3: ctxIdx of ``transform_residual_sign[n][k][e]`` from the parent's and the previous sign."""
    p = parent[k]
    sq = _sign3(res[n, p, e]) if p >= 0 else 1
    st = _sign3(res[n - 1, k, e]) if n > 0 else 1
    return ctx_base + NUM_VALUE_CONTEXTS + param_class(e) * SIGN_CTX_PER_CLASS + 3 * sq + st


@transform_jit
def context_table(res, parent, ctx_base, out):
    """(kR, prefix ctxIdx, sign ctxIdx) of every residual into ``out`` (N, K, 12, 3): for rate models and tests."""
    for n in range(res.shape[0]):
        for k in range(res.shape[1]):
            for e in range(12):
                out[n, k, e, 0], out[n, k, e, 1] = value_params(res, parent, n, k, e, ctx_base)
                out[n, k, e, 2] = sign_context(res, parent, n, k, e, ctx_base)


@transform_jit
def encode_transforms(es, out, ctx, tq, ident, modes, parent, res, ctx_base):
    """Code ``modes`` (3,) then every value of ``tq`` (N, K, 12); ``res`` (N, K, 12) is scratch.

    ``parent`` (K,) is the part graph's tree (7.4.3.1, ``-1 <= parent[k] < k``).
    The caller has checked every value's range; an error left by the engine is
    in ``es[E_ERR]``.
    """
    mode_base = ctx_base + MODE_CTX_OFFSET
    for c in range(NUM_CLASSES):
        bz.enc_tu(es, out, ctx, modes[c], mode_base + c * MODE_CTX_PER_CLASS,
                  MODE_CTX_PER_CLASS, MAX_MODE)
    N, K = tq.shape[0], tq.shape[1]
    for n in range(N):
        for k in range(K):
            for e in range(12):
                r = tq[n, k, e] - prediction(tq, ident, n, k, e, modes[param_class(e)])
                res[n, k, e] = r
                krice, cbase = value_params(res, parent, n, k, e, ctx_base)
                mag = abs(r)
                bz.enc_uegk(es, out, ctx, mag >> krice, cbase, CTX_PER_SET, 0, PREFIX_UCOFF, False)
                if krice > 0:
                    bz.enc_fl(es, out, mag & ((1 << krice) - 1), krice)
                if r != 0:
                    en.enc_decision(es, out, ctx, sign_context(res, parent, n, k, e, ctx_base),
                                    1 if r < 0 else 0)
            if es[en.E_ERR] != 0:
                return


@transform_jit
def decode_transforms(ds, data, ctx, tq, ident, modes, parent, res, ctx_base, lin_max, tr_max, where):
    """Decode ``modes`` and ``tq`` in place; returns a TERR_* code, ``where`` = (n, k, e, bitpos, value).

    Stops at the first error: an engine error (over-read, impossible bin string)
    or a reconstructed value outside ``|x| <= lin_max`` (linear) / ``tr_max``.
    ``parent`` as for :func:`encode_transforms` (the caller checks it).
    """
    mode_base = ctx_base + MODE_CTX_OFFSET
    for c in range(NUM_CLASSES):
        where[3] = ds[en.D_POS]
        modes[c] = bz.dec_tu(ds, data, ctx, mode_base + c * MODE_CTX_PER_CLASS,
                             MODE_CTX_PER_CLASS, MAX_MODE)
        if en.dec_status(ds) != 0:
            where[0] = -1
            return TERR_ENGINE
    N, K = tq.shape[0], tq.shape[1]
    for n in range(N):
        for k in range(K):
            for e in range(12):
                where[0] = n
                where[1] = k
                where[2] = e
                where[3] = ds[en.D_POS]
                krice, cbase = value_params(res, parent, n, k, e, ctx_base)
                mag = bz.dec_uegk(ds, data, ctx, cbase, CTX_PER_SET, 0, PREFIX_UCOFF, False)
                if krice > 0:
                    mag = (mag << krice) | bz.dec_fl(ds, data, krice)
                if mag != 0 and en.dec_decision(ds, data, ctx,
                                                sign_context(res, parent, n, k, e, ctx_base)) == 1:
                    mag = -mag
                if en.dec_status(ds) != 0:
                    return TERR_ENGINE
                res[n, k, e] = mag
                x = prediction(tq, ident, n, k, e, modes[param_class(e)]) + mag
                top = tr_max if e >= 9 else lin_max
                if x > top or x < -top:
                    where[4] = x
                    return TERR_RANGE
                tq[n, k, e] = x
    return TERR_NONE

# numba checks only this file's source; the engine it inlines lives elsewhere.
jitcache.refresh_kernels(__file__, decode_transforms)
