"""CABAC binarisations (docs/cabac.md 9.5): each one codes exactly the bin string of
its definition (checked through the spec-transcribed reference engine), round-trips
over its full range through the compiled functions and the Python classes, rejects
out-of-range input, and stays bounded on corrupt data."""
from __future__ import annotations


import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cabac_reference import RefEncoder, bins_egk, bins_fl, bins_tu, bins_uegk, bins_unary
from famc.bitstream.cabac import CabacDecoder, CabacEncoder, engine as en
from famc.bitstream.cabac import binarization as bz
from famc.bitstream.errors import BitstreamError

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
N_CTX_TOTAL = 16


@st.composite
def contexts(draw):
    pre = draw(st.lists(st.integers(1, 126), min_size=N_CTX_TOTAL, max_size=N_CTX_TOTAL))
    n_ctx = draw(st.integers(1, 6))
    ctx_base = draw(st.integers(0, N_CTX_TOTAL - n_ctx))
    return np.array(pre, dtype=np.int64), ctx_base, n_ctx


def small_or_full(lo, hi):
    """Values over the whole range, with the small ones (most of real data) over-weighted."""
    return st.one_of(st.integers(lo, min(hi, lo + 40)), st.integers(lo, hi))


# Each case: (enc method, dec method, reference bin string) as lambdas of (coder, value).

def _cases_fl(v, nbits):
    return (lambda e: e.fl(v, nbits), lambda d: d.fl(nbits), bins_fl(v, nbits),
            lambda es, out, ctx: bz.enc_fl(es, out, v, nbits),
            lambda ds, data, ctx: bz.dec_fl(ds, data, nbits))


def _check(pre, cases, ref_limit=5000):
    """Code the cases with the class, the compiled functions and the reference; decode both ways."""
    enc = CabacEncoder(pre, capacity=8)
    ref = RefEncoder(pre)
    es, ctx, out = en.new_encoder_state(), en.init_contexts(pre), np.zeros(1 << 16, np.uint8)
    n_ref_bins = 0
    for enc_m, _, bins, enc_f, _ in cases:
        enc_m(enc)
        assert enc_f(es, out, ctx) == 0
        ref.code(bins)
        n_ref_bins += len(bins)
    data = enc.finish()
    n = en.enc_finish(es, out)
    assert out[:n].tobytes() == data
    assert es[en.E_BINS] == n_ref_bins + 1
    if n_ref_bins <= ref_limit:
        assert ref.finish() == data
    dec = CabacDecoder(data, pre_ctx_state=pre)
    got = [dec_m(dec) for _, dec_m, _, _, _ in cases]
    dec.finish()
    ds, ctx, arr = en.new_decoder_state(), en.init_contexts(pre), np.frombuffer(data, np.uint8)
    en.dec_init(ds, arr, 0, arr.shape[0])
    got_f = [dec_f(ds, arr, ctx) for _, _, _, _, dec_f in cases]
    assert en.dec_finish(ds, arr) == 0
    return got, got_f


@SETTINGS
@given(contexts(), st.data())
def test_fl(cx, data):
    pre = cx[0]
    items = data.draw(st.lists(st.integers(0, 32).flatmap(
        lambda n: st.tuples(st.just(n), st.integers(0, (1 << n) - 1))), max_size=20))
    got, got_f = _check(pre, [_cases_fl(v, n) for n, v in items])
    assert got == got_f == [v for _, v in items]


@SETTINGS
@given(contexts(), st.data())
def test_tu_and_unary(cx, data):
    pre, ctx_base, n_ctx = cx
    items = data.draw(st.lists(st.one_of(
        small_or_full(0, bz.U_MAX).flatmap(lambda c: st.tuples(st.just(c), small_or_full(0, c))),
        st.tuples(st.just(None), small_or_full(0, bz.U_MAX))), max_size=12))
    cases = []
    for cmax, v in items:
        if cmax is None:
            cases.append((lambda e, v=v: e.unary(v, ctx_base, n_ctx),
                          lambda d: d.unary(ctx_base, n_ctx), bins_unary(v, ctx_base, n_ctx),
                          lambda es, out, ctx, v=v: bz.enc_unary(es, out, ctx, v, ctx_base, n_ctx),
                          lambda ds, dt, ctx: bz.dec_unary(ds, dt, ctx, ctx_base, n_ctx)))
        else:
            cases.append((lambda e, v=v, c=cmax: e.tu(v, ctx_base, n_ctx, c),
                          lambda d, c=cmax: d.tu(ctx_base, n_ctx, c),
                          bins_tu(v, ctx_base, n_ctx, cmax),
                          lambda es, out, ctx, v=v, c=cmax: bz.enc_tu(es, out, ctx, v, ctx_base,
                                                                      n_ctx, c),
                          lambda ds, dt, ctx, c=cmax: bz.dec_tu(ds, dt, ctx, ctx_base, n_ctx, c)))
    got, got_f = _check(pre, cases)
    assert got == got_f == [v for _, v in items]


@SETTINGS
@given(contexts(), st.lists(st.tuples(st.integers(0, bz.K_MAX), small_or_full(0, bz.EGK_MAX)),
                            max_size=20))
def test_egk(cx, items):
    pre = cx[0]
    cases = [(lambda e, v=v, k=k: e.egk(v, k), lambda d, k=k: d.egk(k), bins_egk(v, k),
              lambda es, out, ctx, v=v, k=k: bz.enc_egk(es, out, v, k),
              lambda ds, dt, ctx, k=k: bz.dec_egk(ds, dt, k)) for k, v in items]
    got, got_f = _check(pre, cases)
    assert got == got_f == [v for _, v in items]


@st.composite
def uegk_items(draw):
    signed = draw(st.booleans())
    k = draw(st.integers(0, bz.K_MAX))
    ucoff = draw(st.one_of(st.integers(0, 16), st.integers(0, bz.U_MAX)))
    top = ucoff + bz.EGK_MAX
    mag = draw(st.one_of(st.integers(0, ucoff + 40), st.integers(0, top)))
    sign = -1 if signed and draw(st.booleans()) else 1
    return sign * mag, k, ucoff, signed


@SETTINGS
@given(contexts(), st.lists(uegk_items(), max_size=8))
def test_uegk(cx, items):
    pre, ctx_base, n_ctx = cx
    cases = [(lambda e, v=v, k=k, u=u, s=s: e.uegk(v, ctx_base, n_ctx, k, u, s),
              lambda d, k=k, u=u, s=s: d.uegk(ctx_base, n_ctx, k, u, s),
              bins_uegk(v, ctx_base, n_ctx, k, u, s),
              lambda es, out, ctx, v=v, k=k, u=u, s=s: bz.enc_uegk(es, out, ctx, v, ctx_base,
                                                                   n_ctx, k, u, s),
              lambda ds, dt, ctx, k=k, u=u, s=s: bz.dec_uegk(ds, dt, ctx, ctx_base, n_ctx, k, u, s))
             for v, k, u, s in items]
    got, got_f = _check(pre, cases)
    assert got == got_f == [v for v, _, _, _ in items]


def test_known_bin_strings():
    """Spot checks of 9.5 against hand-derived strings."""
    assert [b for _, b in bins_egk(0, 0)] == [0]
    assert [b for _, b in bins_egk(3, 0)] == [1, 1, 0, 0, 0]       # EG0: 3 -> 11000
    assert [b for _, b in bins_egk(5, 1)] == [1, 0, 1, 1]          # EG1: 5 -> 1011
    assert [b[-1] for b in bins_tu(3, 0, 2, 3)] == [1, 1, 1]
    assert [b[1] for b in bins_tu(3, 4, 2, 5)] == [4, 5, 5, 5]
    assert [b[-1] for b in bins_uegk(-2, 0, 1, 0, 14, True)] == [1, 1, 0, 1]
    assert [b[-1] for b in bins_uegk(15, 0, 1, 0, 14, False)] == [1] * 14 + [1, 0, 0]


def test_encoder_rejects_out_of_range_values():
    pre = np.full(4, 64)
    enc = CabacEncoder(pre)
    bad = [lambda: enc.fl(8, 3), lambda: enc.fl(0, 33), lambda: enc.fl(-1, 4),
           lambda: enc.tu(6, 0, 2, 5), lambda: enc.tu(0, 0, 2, bz.U_MAX + 1),
           lambda: enc.unary(bz.U_MAX + 1, 0, 1), lambda: enc.egk(bz.EGK_MAX + 1, 0),
           lambda: enc.egk(1, bz.K_MAX + 1), lambda: enc.uegk(-1, 0, 1, 0, 14, False),
           lambda: enc.uegk(14 + bz.EGK_MAX + 1, 0, 1, 0, 14, True), lambda: enc.tu(0, 3, 2, 4),
           lambda: enc.uegk(1.5, 0, 1, 0, 14, True)]
    for f in bad:
        with pytest.raises(BitstreamError):
            f()
    assert enc.bins == 0
    # The compiled functions code nothing and report the error in es[E_ERR].
    es, ctx, out = en.new_encoder_state(), en.init_contexts(pre), np.zeros(16, np.uint8)
    before = es.copy()
    assert bz.enc_tu(es, out, ctx, 6, 0, 2, 5) == en.EERR_VALUE
    assert bz.enc_egk(es, out, 1, -1) == en.EERR_ARG
    assert bz.enc_uegk(es, out, ctx, 3, 3, 2, 0, 4, True) == en.EERR_ARG
    assert es[en.E_ERR] == en.EERR_VALUE
    es[en.E_ERR] = 0
    assert np.array_equal(es, before)


def test_decoders_are_bounded_on_garbage():
    """All-ones / all-zeros data: unary and Exp-Golomb stop with an error, never hang.

    "Never hang" is checked by the bins decoded (``D_BINS``), not by a clock: each of
    the four decoders reads at most one unary run of U_MAX + 1 bins (or an Exp-Golomb
    prefix of at most 32) before it gives up."""
    pre = np.full(2, 126)  # MPS 1 at the most skewed state: decisions keep decoding ones
    for fill in (0x00, 0xFF, 0x55):
        data = np.full(64, fill, dtype=np.uint8)
        data[0] = min(fill, 0xFE)
        ds, ctx = en.new_decoder_state(), en.init_contexts(pre)
        en.dec_init(ds, data, 0, 64)
        bz.dec_unary(ds, data, ctx, 0, 2)
        bz.dec_egk(ds, data, 0)
        bz.dec_uegk(ds, data, ctx, 0, 2, 0, bz.U_MAX, True)
        bz.dec_tu(ds, data, ctx, 0, 2, bz.U_MAX)
        if fill == 0x00:  # codIOffset stays 0: every decision is the MPS 1
            assert ds[en.D_ERR] == en.DERR_UNARY and ds[en.D_OVERREAD] > 0
        assert ds[en.D_BINS] <= 4 * (bz.U_MAX + 1 + 2 * 32), ds[en.D_BINS]
    ds, ctx = en.new_decoder_state(), en.init_contexts(pre)
    data = np.full(16, 0xFF, dtype=np.uint8)
    data[0] = 0xFE  # codIOffset 509 and ones: 2 * 509 + 1 - 510 = 509, every bypass bin is 1
    en.dec_init(ds, data, 0, 16)
    assert bz.dec_egk(ds, data, 0) == 0 and ds[en.D_ERR] == en.DERR_EGK
    assert ds[en.D_BINS] <= 2 * 32 + 1, ds[en.D_BINS]
    dec = CabacDecoder(bytes(64), pre_ctx_state=np.full(2, 126))
    with pytest.raises(BitstreamError):
        dec.unary(0, 2, element="runaway")
