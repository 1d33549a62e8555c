"""Issue 13: ``residual_levels( )`` is one walk over bin sinks — decode, encode, count, trace.

The bin order is checked directly against a hand-computed element sequence
(not only through encode→decode round trips), the counting sink against the
coder, and the element trace for completeness: the levels rebuilt from the
traced values alone re-encode to the stream's own bits.
"""
from __future__ import annotations

import numpy as np
import pytest
from walk_checks import Element, assert_prices_match, check_trace_complete

from famc.bitstream import residual_kernels as rk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.residual_coding import (ResidualCodec, count_levels, decode_levels, encode_levels,
                                            lower_neighbours)
from famc.bitstream.units import UnitType

CODEC = ResidualCodec()
NO_NEIGHBOURS = lower_neighbours(None, 2)

TINY = np.array([[[0, 0, 0], [1, 0, -2]],
                 [[0, 0, 0], [0, 0, 0]]], dtype=np.int64)
B, VS, CS, G1, REM, SG = (rk.EL_BAND_SIG, rk.EL_VERTEX_SIG, rk.EL_COEFF_SIG, rk.EL_GT1, rk.EL_REM,
                          rk.EL_SIGN)
#: (element, k, v, c, value, ctxIdx) of TINY, worked out from docs/residuals.md 7.4.2 and 9.6:
#: band 0 (class 0, previous band 0) significant; vertex 0 coded 0 with class 0; vertex 1
#: inferred significant (last vertex, none before); x = 1 (gt1 0, sign +: sign class of
#: an empty neighbour sum and of k = -1 is 1, so ctx CTX_SIGN + 4); y = 0; z coded (x was
#: non-zero) = -2 (gt1 1, remainder 0, sign -); band 1 (class 1, previous band 1) not significant.
EXPECTED = [
    (B, 0, -1, -1, 1, rk.CTX_BAND_SIG + 0),
    (VS, 0, 0, -1, 0, rk.CTX_VERTEX_SIG + 0),
    (CS, 0, 1, 0, 1, rk.CTX_COEFF_SIG + 0),
    (G1, 0, 1, 0, 0, rk.CTX_GT1 + 0),
    (SG, 0, 1, 0, 0, rk.CTX_SIGN + 4),
    (CS, 0, 1, 1, 0, rk.CTX_COEFF_SIG + 0),
    (CS, 0, 1, 2, 1, rk.CTX_COEFF_SIG + 0),
    (G1, 0, 1, 2, 1, rk.CTX_GT1 + 0),
    (REM, 0, 1, 2, 0, -1),
    (SG, 0, 1, 2, 1, rk.CTX_SIGN + 4),
    (B, 1, -1, -1, 0, rk.CTX_BAND_SIG + 2 * 1 + 1),
]


def _rows(trace: np.ndarray, n: int) -> list[tuple[int, ...]]:
    cols = [sink.T_ELEMENT, sink.T_I0, sink.T_I1, sink.T_I2, sink.T_VALUE, sink.T_CTX]
    return [tuple(int(x) for x in r[cols]) for r in trace[:n]]


def test_the_walk_visits_the_hand_computed_elements_in_order():
    enc = CabacEncoder(CODEC.pre_ctx_state)
    trace = sink.new_trace(64)
    encode_levels(enc, TINY, NO_NEIGHBOURS, trace=trace)
    n = int(np.count_nonzero(trace[:, sink.T_ELEMENT]))
    assert _rows(trace, n) == EXPECTED


def test_its_bins_are_the_hand_computed_ones():
    # The same bins coded one by one through the Python coder give the same block.
    walk = CabacEncoder(CODEC.pre_ctx_state)
    encode_levels(walk, TINY, NO_NEIGHBOURS)
    by_hand = CabacEncoder(CODEC.pre_ctx_state)
    for element, k, v, c, value, ctx in EXPECTED:
        if element == REM:
            by_hand.uegk(value, rk.CTX_REM + rk.REM_CTX_PER_CLASS * 0, rk.REM_CTX_PER_CLASS, 0, rk.REM_UCOFF)
        else:
            by_hand.decision(ctx, value)
    assert walk.finish() == by_hand.finish()


def _random_levels(seed: int, shape=(12, 30, 3)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lv = np.rint(rng.laplace(scale=0.8, size=shape) * (rng.random(shape) < 0.3)).astype(np.int64)
    lv[3, 4, 1] = 70000                        # an Exp-Golomb suffix too
    return lv


def test_decode_and_trace_agree_with_encode():
    faces = np.array([[i, i + 1, i + 2] for i in range(28)])
    nbr = lower_neighbours(faces, 30)
    levels = _random_levels(1)
    enc = CabacEncoder(CODEC.pre_ctx_state)
    encode_levels(enc, levels, nbr)
    data = enc.finish()
    dec = CabacDecoder(data, pre_ctx_state=CODEC.pre_ctx_state)
    got, rows = decode_levels(dec, levels.shape, nbr, trace=sink.new_trace(20000))
    assert np.array_equal(got, levels) and rows > 0
    dec.finish()


def test_the_counting_sink_prices_what_the_coder_spends():
    faces = np.array([[i, i + 1, i + 2] for i in range(28)])
    nbr = lower_neighbours(faces, 30)
    for seed in range(4):
        levels = _random_levels(seed)
        enc = CabacEncoder(CODEC.pre_ctx_state)
        encode_levels(enc, levels, nbr)
        real = 8 * len(enc.finish())
        ctx = np.array(CabacEncoder(CODEC.pre_ctx_state).ctx)
        before = ctx.copy()
        estimate = count_levels(ctx, levels, nbr)
        assert_prices_match(estimate, real)
        assert not np.array_equal(ctx, before)     # the states advanced as the coder's would


def _levels_from_trace(obj, found: list[Element]) -> dict[str, np.ndarray]:
    """The levels rebuilt from the elements alone (flags, remainders and signs)."""
    levels = np.zeros(obj.levels.shape, dtype=np.int64)
    mag: dict[tuple[int, ...], int] = {}
    for e in found:
        if e.name == "coeff_sig_flag" and e.value:
            mag[e.idx] = 1
        elif e.name == "coeff_gt1_flag" and e.value:
            mag[e.idx] = 2
        elif e.name == "coeff_abs_level_minus2":
            mag[e.idx] = 2 + e.value
        elif e.name == "coeff_sign_flag":
            # A z inferred significant has no coeff_sig_flag but has its sign: magnitude 1.
            levels[e.idx] = -mag.get(e.idx, 1) if e.value else mag.get(e.idx, 1)
    return {"levels": levels}


@pytest.mark.parametrize("name", ["famc_c12_transform_precisions", "famc_c13_coarse_grid",
                                  "famc_c15_no_faces"])
def test_the_element_trace_is_complete(name):
    found = check_trace_complete(name, UnitType.ANIMATION_SEGMENT, rk.ELEMENT_NAMES.values(),
                                 _levels_from_trace)
    assert any(e.name == "coeff_sign_flag" for e in found)      # some level is non-zero


def test_the_sink_binarisations_code_what_the_engine_pair_codes():
    # FL, TU and UEGk over the sinks against the engine's own enc_/dec_ pair (bit-exact).
    from numba import njit

    from famc.bitstream.cabac import binarization as bz

    @njit
    def both(es_a, out_a, es_b, no_data, out_b, ctx_a, ctx_b, acc, values):
        for x in values:
            bz.enc_fl(es_a, out_a, x & 1023, 10)
            sink.s_fl(sink.SINK_ENCODE, es_b, no_data, out_b, acc, x & 1023, 10)
            bz.enc_tu(es_a, out_a, ctx_a, x % 7, 0, 3, 6)
            sink.s_tu(sink.SINK_ENCODE, es_b, no_data, out_b, ctx_b, acc, x % 7, 0, 3, 6)
            bz.enc_uegk(es_a, out_a, ctx_a, x - 500, 3, 2, 1, 9, True)
            sink.s_uegk(sink.SINK_ENCODE, es_b, no_data, out_b, ctx_b, acc, x - 500, 3, 2, 1, 9, True)

    from famc.bitstream.cabac import engine as en
    values = np.random.default_rng(3).integers(0, 100000, 500)
    es_a, es_b = en.new_encoder_state(), en.new_encoder_state()
    out_a, out_b = np.zeros(1 << 16, np.uint8), np.zeros(1 << 16, np.uint8)
    pre = np.full(5, 64, dtype=np.int64)
    ctx_a, ctx_b = en.init_contexts(pre), en.init_contexts(pre)
    no_data = np.zeros(1, np.uint8)
    no_data.setflags(write=False)
    both(es_a, out_a, es_b, no_data, out_b, ctx_a, ctx_b, sink.new_accumulator(), values)
    n_a, n_b = en.enc_finish(es_a, out_a), en.enc_finish(es_b, out_b)
    assert n_a == n_b and np.array_equal(out_a[:n_a], out_b[:n_b])


def test_a_rerun_after_a_full_buffer_traces_each_element_once():
    levels = _random_levels(7, shape=(16, 60, 3))
    nbr = lower_neighbours(None, 60)
    small = CabacEncoder(CODEC.pre_ctx_state, capacity=16)      # forces the rerun
    big = CabacEncoder(CODEC.pre_ctx_state, capacity=1 << 20)
    t_small, t_big = sink.new_trace(200000), sink.new_trace(200000)
    encode_levels(small, levels, nbr, trace=t_small)
    encode_levels(big, levels, nbr, trace=t_big)
    assert small.finish() == big.finish()
    assert np.array_equal(t_small, t_big)


def test_the_counting_sink_refuses_what_the_walk_would_index_unchecked():
    nbr = lower_neighbours(None, 2)
    good = np.array(CabacEncoder(CODEC.pre_ctx_state).ctx)
    read_only = good.copy()
    read_only.setflags(write=False)
    for ctx in (good[:-1].copy(), good.astype(np.int64), read_only):
        with pytest.raises(ValueError, match="context states"):
            count_levels(ctx, TINY, nbr)
    with pytest.raises(ValueError, match="context states"):
        count_levels(good.copy(), TINY, nbr, ctx_base=1)           # one context short
    with pytest.raises(ValueError, match="level"):
        count_levels(good.copy(), TINY * (rk.MAX_LEVEL + 1), nbr)
    with pytest.raises(ValueError, match="neighbours"):
        count_levels(good.copy(), TINY, lower_neighbours(None, 3))
    assert count_levels(good, TINY, nbr) > 0
