"""Issue 13: ``part_labels( )`` and ``vertex_influences( )`` are one walk each over bin sinks.

The element order and contexts are checked against sequences worked out by hand
from docs/skinning-model.md (7.3.2, 7.3.3, 8.2.3, 8.2.4, Tables 7-3 and 7-4), the
bins against the same elements coded one by one with the Python CabacEncoder,
the counting sink against the coder, and the element trace for completeness:
the model rebuilt from the traced values alone re-encodes to the stream's bits.
"""
from __future__ import annotations

import types

import numpy as np
import pytest
from walk_checks import Element, assert_prices_match, check_trace_complete, element

from famc.bitstream import skinning_kernels as sk
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.influences import part_graph, vertex_adjacency
from famc.bitstream.skinning_model import (INFLUENCES, LABELS, PRE_CTX_STATE,
                                           SkinningModelPayload)
from famc.bitstream.stream import DecodingContext
from famc.bitstream.units import UnitType

RANK, PREV, VALUE, USED, WEIGHT = sk.EL_RANK, sk.EL_PREV, sk.EL_VALUE, sk.EL_USED, sk.EL_WEIGHT


def payload(faces: list, labels: list, K: int, W: int = 0, M: int = 1,
            influences: list | None = None, weights: list | None = None) -> SkinningModelPayload:
    V = len(labels)
    ctx = DecodingContext(seq=SequenceHeader(num_vertices=V, num_faces=len(faces)))
    f = np.array(faces, dtype=np.int64)
    ctx.by_type[int(UnitType.MESH)] = types.SimpleNamespace(faces=f, coded_faces=f)   # no vertex copies
    lab = np.array(labels, dtype=np.int64)
    infl = np.array(influences, dtype=np.int64) if influences else lab[:, None].copy()
    wts = np.array(weights, dtype=np.int64) if weights else np.ones((V, 1), dtype=np.int64)
    return SkinningModelPayload(ctx=ctx, num_parts=K, weight_bits=W, max_influences=M, labels=lab,
                                influences=infl, weights=wts)


# -- a tiny label list ---------------------------------------------------------------------
# Faces (a strip 0-1-2-3-4-5, and vertex 8 hanging on 0 by a degenerate face; 6, 7 isolated):
#   N(0) = {1, 2, 8}, N(1) = {0, 2, 3}, N(2) = {0, 1, 3, 4}, N(3) = {1, 2, 4, 5},
#   N(4) = {2, 3, 5}, N(5) = {3, 4}, N(6) = N(7) = {}, N(8) = {0}.
# K = 3, so part_label_value is FL(2).  R(v) (8.2.3) scans the neighbours u < v downwards:
#   v0: R = ()      n = 0: no rank; no previous vertex        -> value 0
#   v1: R = (0)     n = 1, ctx 3·(1-1) = 0: label 0 is R[0]   -> rank 0
#   v2: R = (0)     (two 0s) label 1 not in R                 -> rank 1 (= n); label[1] = 0 is
#                   in R, so no prev flag                     -> value 1
#   v3: R = (1, 0)  (u = 2 first, one each) n = 2, ctx 3      -> rank 0
#   v4: R = (1)     label 2 not in R                          -> rank 1; label[3] in R -> value 2
#   v5: R = (2, 1)  n = 2, ctx 3: label 0 not in R            -> rank 2; label[4] in R -> value 0
#   v6: R = ()      label[5] = 0 not in R: prev flag (ctx 9 + 0) = 0 (label 2) -> value 2
#   v7: R = ()      prev flag (ctx 9) = 1: label[6] = 2
#   v8: R = (0)     rank 1 (ctx 0); label[7] = 2 not in R: prev flag (ctx 9 + 1) = 1
LABEL_FACES = [[0, 1, 2], [1, 3, 2], [2, 3, 4], [3, 5, 4], [0, 8, 8]]
LABEL_LIST = [0, 0, 1, 1, 2, 0, 2, 2, 2]
#: (element, vertex, value, ctxIdx of the first bin, n = cMax of the rank)
LABEL_ELEMENTS = [
    (VALUE, 0, 0, -1, 0),
    (RANK, 1, 0, 0, 1),
    (RANK, 2, 1, 0, 1), (VALUE, 2, 1, -1, 1),
    (RANK, 3, 0, 3, 2),
    (RANK, 4, 1, 0, 1), (VALUE, 4, 2, -1, 1),
    (RANK, 5, 2, 3, 2), (VALUE, 5, 0, -1, 2),
    (PREV, 6, 0, 9, 0), (VALUE, 6, 2, -1, 0),
    (PREV, 7, 1, 9, 0),
    (RANK, 8, 1, 0, 1), (PREV, 8, 1, 10, 1),
]

# -- a tiny influence block ----------------------------------------------------------------
# Faces [0,1,2], [1,3,2], [3,4,4], [2,5,5]: N(0) = {1, 2}, N(1) = {0, 2, 3}, N(2) = {0, 1, 3, 5},
# N(3) = {1, 2, 4}, N(4) = {3}, N(5) = {2}.  Labels (0, 0, 1, 1, 1, 2): the part graph is
# 0-1, 1-2, so θ = {1} for part 0, {0, 2} for part 1, {1} for part 2.  W = 6 (weight_delta
# order k = 1 with a prediction, 2 without), L = 3 (two influences at most).
# influence_used_flag ctx = 11 + 2·cls + Min(nused, 1); weight_delta contexts 19.. (cls 0), 23..
#   v0, k=1: no decoded neighbour: cls 3 -> ctx 17; used, w 3 = 0 + 3   (prefix 1110 at 23..26)
#   v1, k=1: u=0 same part uses 1 (w 3): cls 0, pred (6+1)//2 = 3 -> ctx 11; w 5: delta 2 (ctx 19)
#   v2, k=0: u=0,1 of part 0 = k: cls 2 -> ctx 15; w -2: delta -2 (ctx 23)
#       k=2: no neighbour of part 1 or 2: cls 3, nused 1 -> ctx 18; w 1: delta 1
#   v3, k=0: u=2 same part uses 0 (w -2): cls 0, pred (-4+1)//2 = -2 -> ctx 11: unused
#       k=2: u=2 uses 2 (w 1): cls 0, pred 1 -> ctx 11: unused
#   v4, k=0: u=3 same part, uses nothing: cls 1 -> ctx 13; w 7: delta 7 = uCoff 4 + EG2(3)
#       k=2: cls 1, nused 1 -> ctx 14: unused
#   v5, k=1: u=2 of part 1 = k: cls 2 -> ctx 15: unused
INFL_FACES = [[0, 1, 2], [1, 3, 2], [3, 4, 4], [2, 5, 5]]
INFL_LABELS = [0, 0, 1, 1, 1, 2]
INFL = [[0, 1, -1], [0, 1, -1], [1, 0, 2], [1, -1, -1], [1, 0, -1], [2, -1, -1]]
WTS = [[61, 3, 0], [59, 5, 0], [65, -2, 1], [64, 0, 0], [57, 7, 0], [64, 0, 0]]
#: (element, vertex, part, value, ctxIdx of the first bin, Exp-Golomb order of weight_delta)
INFL_ELEMENTS = [
    (USED, 0, 1, 1, 17, 0), (WEIGHT, 0, 1, 3, 23, 2),
    (USED, 1, 1, 1, 11, 0), (WEIGHT, 1, 1, 2, 19, 1),
    (USED, 2, 0, 1, 15, 0), (WEIGHT, 2, 0, -2, 23, 2),
    (USED, 2, 2, 1, 18, 0), (WEIGHT, 2, 2, 1, 23, 2),
    (USED, 3, 0, 0, 11, 0), (USED, 3, 2, 0, 11, 0),
    (USED, 4, 0, 1, 13, 0), (WEIGHT, 4, 0, 7, 23, 2), (USED, 4, 2, 0, 14, 0),
    (USED, 5, 1, 0, 15, 0),
]

_IDS = {name: el for el, name in sk.ELEMENT_NAMES.items()}


def row(e: Element) -> tuple[int, int, int, int, int, float]:
    """(element, vertex, part or -1, value, ctxIdx or -1, bits) of a traced element."""
    return _IDS[e.name], e.idx[0], e.idx[1] if len(e.idx) > 1 else -1, e.value, e.ctx, e.bits


def parsed(line) -> tuple[int, int, int, int, int, float]:
    return row(element(line))


def block(codec, s, value) -> bytes:
    enc = CabacEncoder(PRE_CTX_STATE)
    codec.encode(enc, s, value)
    return enc.finish()


def traced(codec, s, data: bytes) -> list[tuple]:
    _, lines = codec.decode_elements(CabacDecoder(data, pre_ctx_state=PRE_CTX_STATE), s)
    return [parsed(ln) for ln in lines]


def test_labels_walk_the_hand_computed_elements_and_contexts():
    s = payload(LABEL_FACES, LABEL_LIST, 3)
    rows = traced(LABELS, s, block(LABELS, s, s.labels))
    assert [r[:2] + r[3:5] for r in rows] == [(e, v, x, c) for e, v, x, c, _ in LABEL_ELEMENTS]
    assert all(r[2] == -1 for r in rows)


def test_labels_code_the_hand_computed_bins():
    s = payload(LABEL_FACES, LABEL_LIST, 3)
    by_hand = CabacEncoder(PRE_CTX_STATE)
    for element, _, value, ctx, n in LABEL_ELEMENTS:
        if element == RANK:
            by_hand.tu(value, ctx, 3, n)
        elif element == PREV:
            by_hand.decision(ctx, value)
        else:
            by_hand.fl(value, 2)
    assert block(LABELS, s, s.labels) == by_hand.finish()


def influence_model() -> SkinningModelPayload:
    return payload(INFL_FACES, INFL_LABELS, 3, W=6, M=3, influences=INFL, weights=WTS)


def test_influences_walk_the_hand_computed_elements_and_contexts():
    s = influence_model()
    rows = traced(INFLUENCES, s, block(INFLUENCES, s, s.influences))
    assert [r[:5] for r in rows] == [r[:5] for r in INFL_ELEMENTS]


def test_influences_code_the_hand_computed_bins():
    s = influence_model()
    by_hand = CabacEncoder(PRE_CTX_STATE)
    for element, _, _, value, ctx, k in INFL_ELEMENTS:
        if element == USED:
            by_hand.decision(ctx, value)
        else:
            by_hand.uegk(value, ctx, 4, k, 4, signed=True)
    assert block(INFLUENCES, s, s.influences) == by_hand.finish()


def test_the_hand_computed_model_decodes_back():
    s = influence_model()
    enc = CabacEncoder(PRE_CTX_STATE)
    LABELS.encode(enc, s, s.labels)
    INFLUENCES.encode(enc, s, s.influences)
    dec = CabacDecoder(enc.finish(), pre_ctx_state=PRE_CTX_STATE)
    back = SkinningModelPayload(ctx=s.ctx, num_parts=3, weight_bits=6, max_influences=3)
    back.labels = LABELS.decode(dec, back)
    back.influences = INFLUENCES.decode(dec, back)
    dec.finish()
    assert back == s


def random_model(seed: int, V: int = 400, K: int = 9, W: int = 8, M: int = 4) -> SkinningModelPayload:
    """A coherent partition of a random mesh of nearby vertices, with random used candidates."""
    rng = np.random.default_rng(seed)
    a = rng.integers(0, V - 8, 2 * V)
    faces = np.stack([a, a + rng.integers(1, 4, a.size), a + rng.integers(4, 8, a.size)], axis=1)
    labels = np.minimum(np.arange(V) * K // V + (rng.random(V) < 0.1), K - 1)
    ptr, parts = part_graph(faces, labels, K)
    infl = np.full((V, M), -1, dtype=np.int64)
    infl[:, 0] = labels
    wts = np.zeros((V, M), dtype=np.int64)
    for v in range(V):                            # small V: a test-only loop
        theta = parts[ptr[labels[v]]:ptr[labels[v] + 1]]
        pick = np.sort(theta[rng.random(theta.size) < 0.5])[:M - 1]
        infl[v, 1:1 + pick.size] = pick
        wts[v, 1:1 + pick.size] = rng.integers(-40, 90, pick.size)
    wts[:, 0] = (1 << W) - wts[:, 1:].sum(axis=1)
    return payload(faces.tolist(), labels.tolist(), K, W, M, infl.tolist(), wts.tolist())


@pytest.mark.parametrize("seed", range(4))
def test_the_counting_sink_prices_what_the_coder_spends(seed):
    s = random_model(seed)
    enc = CabacEncoder(PRE_CTX_STATE)
    LABELS.encode(enc, s, s.labels)
    INFLUENCES.encode(enc, s, s.influences)
    real = 8 * len(enc.finish())
    ctx = np.array(CabacEncoder(PRE_CTX_STATE).ctx)
    estimate = LABELS.count(ctx, s, s.labels) + INFLUENCES.count(ctx, s, s.influences)
    assert_prices_match(estimate, real)
    assert np.array_equal(ctx, enc.ctx)           # the states advanced exactly as the coder's
    with pytest.raises(ValueError):               # the compiled walk would index it unchecked
        LABELS.count(ctx[:5].copy(), s, s.labels)


def test_trace_costs_add_up_to_the_count():
    s = random_model(7)
    data = block(LABELS, s, s.labels)
    rows = traced(LABELS, s, data)
    ctx = np.array(CabacEncoder(PRE_CTX_STATE).ctx)
    assert sum(r[5] for r in rows) == pytest.approx(LABELS.count(ctx, s, s.labels), abs=0.01 * len(rows))


# -- trace completeness on conformance streams -----------------------------------------------

def rebuild(rows: list[tuple], s: SkinningModelPayload) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Labels, influences and weights from the traced element values alone, with the
    derivations of 8.2 (R(v), θ(v), the class and prediction of a candidate)."""
    faces = np.asarray(s.ctx.get(UnitType.MESH).faces, dtype=np.int64)
    V, K, W, M = len(s.labels), s.num_parts, s.weight_bits, s.max_influences
    ptr, adj = vertex_adjacency(faces, V)
    labels = np.zeros(V, dtype=np.int64)
    by_vertex: dict[int, list[tuple]] = {}
    for r in rows:
        by_vertex.setdefault(r[1], []).append(r)
    cnt, ranked = np.zeros(K, np.int64), np.zeros(K, np.int64)
    for v in range(V):
        got = {r[0]: r[3] for r in by_vertex.get(v, []) if r[0] in (RANK, PREV, VALUE)}
        n = min(sk.rank_labels(v, ptr, adj, labels, cnt, ranked), sk.MAX_RANK)
        if got.get(RANK, n) < n:
            labels[v] = ranked[got[RANK]]
        elif got.get(PREV) == 1:
            labels[v] = labels[v - 1]
        else:
            labels[v] = got.get(VALUE, 0)           # K = 1: nothing coded
    infl = np.full((V, M), -1, dtype=np.int64)
    infl[:, 0] = labels
    wts = np.zeros((V, M), dtype=np.int64)
    for v in range(V):
        nused = 0
        for r in by_vertex.get(v, []):
            if r[0] == WEIGHT:
                _, pred = sk.neighbour_context(v, r[2], labels[v], ptr, adj, labels, infl, wts)
                nused += 1
                infl[v, nused], wts[v, nused] = r[2], pred + r[3]
    wts[:, 0] = ((1 << W) - wts[:, 1:].sum(axis=1)) if W else 1
    return labels, infl, wts


@pytest.mark.parametrize("name, kinds", [("famc_c03_affine_influences", {RANK, VALUE, USED, WEIGHT}),
                                         ("famc_c07_elastic_wave", {RANK, VALUE, USED}),
                                         ("famc_c16_long_segment", {RANK, VALUE, USED}),
                                         ("famc_c04_one_hot_parts", {RANK, VALUE})])
def test_the_element_trace_is_complete(name, kinds):
    def rebuilt(obj, found):
        labels, infl, wts = rebuild([row(e) for e in found], obj)
        return {"labels": labels, "influences": infl, "weights": wts}

    found = check_trace_complete(name, UnitType.SKINNING_MODEL, sk.ELEMENT_NAMES.values(), rebuilt)
    assert kinds <= {_IDS[e.name] for e in found}
