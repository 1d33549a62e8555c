"""Issue 13: ``segment_transforms( )`` is one walk over bin sinks — decode, encode, count, trace.

The bin order is checked directly against a hand-computed element sequence
(not only through encode→decode round trips), the counting sink against the
coder, and the element trace for completeness: the transforms rebuilt from the
traced values alone re-encode to the stream's own bits.
"""
from __future__ import annotations

import numpy as np
import pytest
from walk_checks import Element, assert_prices_match, check_trace_complete

from famc.bitstream import transform_kernels as tk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.transform_coding import (PRE_CTX_STATE, count_transforms, decode_transforms,
                                            encode_transforms, transform_limits)
from famc.bitstream.units import UnitType
from famc.encoder.transforms import predict_frame

MODE, QUO, LSB, SGN, WGT = tk.EL_MODE, tk.EL_QUOTIENT, tk.EL_LSB, tk.EL_SIGN, tk.EL_WEIGHT

# ---- the tiny block: N = 2 frames, K = 2 parts, part 1's parent is part 0 --------------------
PARENT = np.array([-1, 0], dtype=np.int64)
MODES = np.array([1, 0, 2], dtype=np.int64)
IDENT = np.zeros((2, 12), dtype=np.int64)
IDENT[:, [0, 4, 8]] = 1                       # bl = 0: L = I
IDENT[0, 9:], IDENT[1, 9:] = (10, 20, 30), (5, 5, 5)
#: The residuals r[n][k][e] (7.4.3.2: pred = ident at n = 0, tq[0] at n = 1); all others 0.
R = {(0, 0, 0): 3, (0, 0, 4): 6, (0, 0, 9): -1, (0, 0, 10): 13, (0, 1, 0): 2, (0, 1, 1): 4,
     (1, 0, 0): -5, (1, 0, 4): 7, (1, 1, 0): -1}
RES = np.zeros((2, 2, 12), dtype=np.int64)
for _i, _r in R.items():
    RES[_i] = _r
TQ = IDENT[None] + np.cumsum(RES, axis=0)

# The contexts, by hand from 7.4.3.3 (ctxBase 0).  With b = BitLength, a the context magnitude,
# s = Min(b(a), 5), kR = Max(0, b(a) - 2), d the direction (1 when only one of rt, rq exists):
# quotient ctx = 4 · (3 · (6 · cls + s) + d) + Min(binIdx, 3) (its TU bins); sign ctx =
# 216 + 9 · cls + 3 · sq + st.
# An entry whose a is 0 (s 0, d 1) has its quotient on 4 / 76 / 148 for class 0 / 1 / 2; every
# entry not listed below is such a zero (quotient 0, no lsb since kR = 0, no sign).
ZERO_CTX = {0: 4, 1: 76, 2: 148}
#: (n, k, e) -> rows (element, value, ctxIdx, FL length) of the entries that are not plain zeros.
BY_HAND = {
    # frame 0, part 0: no rt (n = 0), no rq (no parent): a = 0, sq = st = 1 -> sign ctx 216 + 9 cls + 4
    (0, 0, 0): [(QUO, 3, 4, 0), (SGN, 0, 220, 0)],
    (0, 0, 4): [(QUO, 6, 4, 0), (SGN, 0, 220, 0)],
    (0, 0, 9): [(QUO, 1, 148, 0), (SGN, 1, 238, 0)],
    (0, 0, 10): [(QUO, 13, 148, 0), (SGN, 0, 238, 0)],     # 13 >= uCoff 12: EG0 suffix 1
    # frame 0, part 1: a = q = |r[0][0][e]|, d = 1; sq = 1 + Sign(r[0][0][e]), st = 1
    (0, 1, 0): [(QUO, 2, 28, 0), (SGN, 0, 223, 0)],        # q 3: b 2, s 2 -> 4 * (3 * 2 + 1)
    (0, 1, 1): [(QUO, 4, 76, 0), (SGN, 0, 229, 0)],        # q 0: class 1 zero set; sign 216 + 9 + 4
    (0, 1, 4): [(QUO, 0, 40, 0), (LSB, 0, -1, 1)],         # q 6: b 3, s 3, kR 1 -> 4 * (3 * 3 + 1)
    (0, 1, 9): [(QUO, 0, 160, 0)],                         # q 1: b 1, s 1 -> 4 * (3 * 13 + 1)
    (0, 1, 10): [(QUO, 0, 196, 0), (LSB, 0, -1, 2)],       # q 13: b 4, s 4, kR 2 -> 4 * (3 * 16 + 1)
    # frame 1, part 0: a = t = |r[0][0][e]|, d = 1; sq = 1 (no parent), st = 1 + Sign(r[0][0][e])
    (1, 0, 0): [(QUO, 5, 28, 0), (SGN, 1, 221, 0)],        # t 3 -> set of 28; st 2 -> 216 + 3 + 2
    (1, 0, 4): [(QUO, 3, 40, 0), (LSB, 1, -1, 1), (SGN, 0, 221, 0)],   # t 6: kR 1, 7 = 3 << 1 | 1
    (1, 0, 9): [(QUO, 0, 160, 0), ],                       # t 1 -> set of 160
    (1, 0, 10): [(QUO, 0, 196, 0), (LSB, 0, -1, 2)],       # t 13 -> kR 2
    # frame 1, part 1: both: a = (t + q + 1) >> 1, d = 1 + Clip3(-1, 1, b(q) - b(t))
    (1, 1, 0): [(QUO, 0, 44, 0), (LSB, 1, -1, 1), (SGN, 1, 218, 0)],   # t 2, q 5: a 4, kR 1, d 2;
                                                                       # sq 0 (r -5), st 2 (r 2)
    (1, 1, 1): [(QUO, 0, 96, 0)],                          # t 4, q 0: a 2, s 2, d 0 -> 4 * (3 * 8)
    (1, 1, 4): [(QUO, 0, 44, 0), (LSB, 0, -1, 1)],         # t 0, q 7: a 4, kR 1, d 2
}


def _expected() -> list[tuple[int, int, int, int, int, int, int]]:
    """(element, i0, i1, i2, value, ctxIdx, FL length) of the tiny block in coding order."""
    rows = [(MODE, c, -1, -1, int(MODES[c]), 243 + 2 * c, 0) for c in range(3)]   # TU, cMax 2
    rows += [(WGT, c, -1, -1, 0, 249 + 2 * c, 0) for c in range(3)]      # TU, cMax 2
    for n in range(2):
        for k in range(2):
            for e in range(12):
                cls = int(tk.param_class(e))
                for el, value, ctx, nbits in BY_HAND.get((n, k, e), [(QUO, 0, ZERO_CTX[cls], 0)]):
                    rows.append((el, n, k, e, value, ctx, nbits))
    return rows


def _rows(trace: np.ndarray, n: int) -> list[tuple[int, ...]]:
    cols = [sink.T_ELEMENT, sink.T_I0, sink.T_I1, sink.T_I2, sink.T_VALUE, sink.T_CTX]
    return [tuple(int(x) for x in r[cols]) for r in trace[:n]]


def _encoder() -> CabacEncoder:
    return CabacEncoder(PRE_CTX_STATE)


def test_the_walk_visits_the_hand_computed_elements_in_order():
    trace = sink.new_trace(200)
    encode_transforms(_encoder(), TQ, IDENT, MODES, PARENT, trace=trace)
    n = int(np.count_nonzero(trace[:, sink.T_ELEMENT]))
    assert _rows(trace, n) == [r[:6] for r in _expected()]


def test_its_bins_are_the_hand_computed_ones():
    # The same elements coded one by one through the Python coder give the same block.
    walk = _encoder()
    encode_transforms(walk, TQ, IDENT, MODES, PARENT)
    by_hand = _encoder()
    for el, i0, _, _, value, ctx, nbits in _expected():
        if el in (MODE, WGT):
            by_hand.tu(value, ctx, 2, 2)
        elif el == QUO:
            by_hand.uegk(value, ctx, tk.CTX_PER_SET, 0, tk.PREFIX_UCOFF)
        elif el == LSB:
            by_hand.fl(value, nbits)
        else:
            by_hand.decision(ctx, value)
    assert walk.finish() == by_hand.finish()


def test_the_parent_innovation_enters_the_prediction_as_computed_by_hand():
    # Weights (2, 0, 1): part 1 at frame 0 is predicted by its identity plus w/2 of part 0's
    # displacement from its own identity (7.4.3.2).  e = 0 (class 0, w 2): 1 + (2 · 3) >> 1 = 4,
    # x = 3, r = -1.  e = 9 (class 2, w 1): 5 + (1 · -1) >> 1 = 5 - 1 = 4 (>> 1 rounds towards
    # -inf; a division would give 5), x = 5, r = 1.  Part 0 (no parent) codes as before.
    weights = np.array([2, 0, 1], dtype=np.int64)
    trace = sink.new_trace(200)
    enc = _encoder()
    encode_transforms(enc, TQ, IDENT, MODES, PARENT, trace=trace, weights=weights)
    rows = int(np.count_nonzero(trace[:, sink.T_ELEMENT]))
    got = {}
    for el, n, k, e, value, _ in _rows(trace, rows):
        if el == WGT:
            got[("w", n)] = value
        elif el in (QUO, SGN) and (n, k) == (0, 1) and e in (0, 9):
            got[(el, e)] = value
    assert got == {("w", 0): 2, ("w", 1): 0, ("w", 2): 1, (QUO, 0): 1, (SGN, 0): 1, (QUO, 9): 1, (SGN, 9): 0}
    dec = CabacDecoder(enc.finish(), pre_ctx_state=PRE_CTX_STATE)
    tq, modes, back, _ = decode_transforms(dec, (2, 2), IDENT, PARENT, transform_limits(4, 0))
    dec.finish()
    assert np.array_equal(tq, TQ) and np.array_equal(back, weights)


def test_decoding_the_tiny_block_traces_the_same_elements():
    enc = _encoder()
    encode_transforms(enc, TQ, IDENT, MODES, PARENT)
    dec = CabacDecoder(enc.finish(), pre_ctx_state=PRE_CTX_STATE)
    trace = sink.new_trace(200)
    # any precision whose range holds the values will do: bl = 4 allows |x| <= 127
    tq, modes, weights, rows = decode_transforms(dec, (2, 2), IDENT, PARENT, transform_limits(4, 0), trace=trace)
    dec.finish()
    assert np.array_equal(tq, TQ) and np.array_equal(modes, MODES) and not np.any(weights)
    assert _rows(trace, rows) == [r[:6] for r in _expected()]
    assert np.all(np.diff(trace[:rows, sink.T_BITPOS]) >= 0) and trace[0, sink.T_BITPOS] > 0
    # the meter: a bypass-only lsb costs exactly its FL length
    lsb = trace[:rows][trace[:rows, sink.T_ELEMENT] == LSB]
    assert lsb[:, sink.T_COST].tolist() == [r[6] * sink.ONE_BIT for r in _expected() if r[0] == LSB]


def _random_block(seed: int, N: int = 24, K: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    ident = np.zeros((K, 12), dtype=np.int64)
    ident[:, [0, 4, 8]] = 1 << 8
    ident[:, 9:] = rng.integers(0, 1 << 14, (K, 3))
    steps = np.rint(rng.laplace(scale=6.0, size=(N, K, 12)) * (rng.random((N, K, 12)) < 0.6))
    tq = ident[None] + np.cumsum(steps.astype(np.int64), axis=0)
    parent = np.array([-1] + [int(rng.integers(-1, k)) for k in range(1, K)], dtype=np.int64)
    return tq, ident, parent


def test_the_counting_sink_prices_what_the_coder_spends():
    for seed in range(4):
        tq, ident, parent = _random_block(seed)
        enc = _encoder()
        encode_transforms(enc, tq, ident, MODES, parent)
        real = 8 * len(enc.finish())
        ctx = np.array(_encoder().ctx)
        before = ctx.copy()
        estimate = count_transforms(ctx, tq, ident, MODES, parent)
        assert_prices_match(estimate, real)
        assert np.array_equal(ctx, enc.ctx)            # the states advanced exactly as the coder's
        assert not np.array_equal(ctx, before)


def test_one_residual_priced_alone_costs_what_the_walk_charges_it():
    # The element function the encoder's RD quantiser calls is the walk's own.
    tq, ident, parent = _random_block(9, N=6, K=3)
    trace = sink.new_trace(1000)
    enc = _encoder()
    encode_transforms(enc, tq, ident, MODES, parent, trace=trace)
    rows = int(np.count_nonzero(trace[:, sink.T_ELEMENT]))
    ctx = np.array(_encoder().ctx)
    count_transforms(ctx, tq[:2], ident, MODES, parent)          # the live states at frame 2
    res = tq - np.stack([predict_frame(tq, n, ident, MODES) for n in range(tq.shape[0])])
    st, data, out = sink.count_state()
    data.setflags(write=False)
    acc = sink.new_accumulator(meter=True)
    got = tk.code_residual(sink.SINK_COUNT, st, data, out, ctx, acc, None, res, parent,
                           2, 0, 0, res[2, 0, 0], 0)
    assert got == res[2, 0, 0]
    walk_cost = sum(int(r[sink.T_COST]) for r in trace[:rows]
                    if r[sink.T_I0] == 2 and r[sink.T_I1] == 0 and r[sink.T_I2] == 0
                    and r[sink.T_ELEMENT] != MODE)
    assert acc[sink.A_COST] == walk_cost > 0


def _tq_from_trace(obj, found: list[Element]) -> dict[str, np.ndarray]:
    """``tq`` rebuilt from the elements alone (modes, quotients, lsbs and signs), with kR of
    7.4.3.3 from the residuals rebuilt so far and the prediction of 7.4.3.2."""
    from famc.bitstream.transform_coding import _identity, _parents, segment_sizes
    N, K = segment_sizes(obj)
    ident, parent = _identity(obj, K), _parents(obj, K)
    modes = np.zeros(3, dtype=np.int64)
    weights = np.zeros(3, dtype=np.int64)
    parts: dict[tuple[int, ...], dict[str, int]] = {}
    for e in found:
        if e.name == "transform_pred_mode":
            modes[e.idx[0]] = e.value
        elif e.name == "parent_innovation_weight":
            weights[e.idx[0]] = e.value
        else:
            parts.setdefault(e.idx, {})[e.name.rsplit("_", 1)[-1]] = e.value
    res = np.zeros((N, K, 12), dtype=np.int64)
    tq = np.zeros((N, K, 12), dtype=np.int64)
    for n in range(N):
        for k in range(K):
            for e in range(12):
                got = parts[(n, k, e)]
                krice = int(tk.value_params(res, parent, n, k, e, 0)[0])
                mag = (got["quotient"] << krice) | got.get("lsb", 0)
                res[n, k, e] = -mag if got.get("sign", 0) else mag
        for k in range(K):          # in coding order: the parent's value at frame n first
            tq[n, k] = predict_frame(tq, n, ident, modes, parent, weights)[k] + res[n, k]
    return {"tq": tq}


@pytest.mark.parametrize("name", ["famc_c02_rigid_segments", "famc_c12_transform_precisions",
                                  "famc_c15_no_faces", "famc_c18_part_corners", "famc_c19_residual_corners"])
def test_the_element_trace_is_complete(name):
    found = check_trace_complete(name, UnitType.ANIMATION_SEGMENT, tk.ELEMENT_NAMES.values(), _tq_from_trace)
    assert {e.name for e in found} >= {"transform_pred_mode", "transform_residual_abs_quotient",
                                       "transform_residual_sign"}


def test_a_rerun_after_a_full_buffer_traces_each_element_once():
    # CabacEncoder.run reruns a call whose output buffer overflowed; the trace must not double.
    tq, ident, parent = _random_block(3)
    trace = sink.new_trace(20000)
    small = CabacEncoder(PRE_CTX_STATE, capacity=16)
    encode_transforms(small, tq, ident, MODES, parent, trace=trace)
    rows = int(np.count_nonzero(trace[:, sink.T_ELEMENT]))
    again = sink.new_trace(20000)
    big = CabacEncoder(PRE_CTX_STATE, capacity=1 << 16)
    encode_transforms(big, tq, ident, MODES, parent, trace=again)
    assert small.finish() == big.finish()
    assert np.array_equal(trace, again) and rows > 3
