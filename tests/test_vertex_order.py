"""The coded vertex order of the Asset profile (docs/copies.md 8.1.5.1, vertex_order_flag).

The traversal is checked against the one-queue walk the text gives, its
independence of the triangulation and of the polygons' order and rotation,
and end to end: a seam variant coded in traversal order decodes to the
encoder's reconstruction, seams bit-identical, vertex count and order kept;
the encoder codes the order of the lower price.
"""
from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from famc.bitstream.surface import Polygons
from famc.bitstream.vertex_order import ordered_index, polygon_edges, traversal_order
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import make_sample
from famc.encoder.welding import coincident_groups


def _one_queue(edges: np.ndarray, V: int) -> list[int]:
    """8.1.5.1 step 3 as written: one FIFO queue, components from the smallest unvisited vertex."""
    adj: list[list[int]] = [[] for _ in range(V)]
    for a, b in edges.tolist():
        adj[a].append(b)
    seen, out = [False] * V, []
    for s in range(V):
        if seen[s]:
            continue
        seen[s] = True
        q = deque([s])
        while q:
            x = q.popleft()
            out.append(x)
            for y in sorted(adj[x]):
                if not seen[y]:
                    seen[y] = True
                    q.append(y)
    return out


@st.composite
def graphs(draw):
    V = draw(st.integers(1, 30))
    pairs = draw(st.lists(st.tuples(st.integers(0, V - 1), st.integers(0, V - 1)), max_size=60))
    e = np.array([p for p in pairs if p[0] != p[1]], dtype=np.int64).reshape(-1, 2)
    e = np.unique(np.concatenate([e, e[:, ::-1]]), axis=0)
    return e, V


@settings(max_examples=150, deadline=None)
@given(graphs())
def test_the_traversal_is_the_one_queue_walk(case):
    edges, V = case
    assert traversal_order(edges, V).tolist() == _one_queue(edges, V)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_the_order_ignores_the_polygons_order_rotation_and_repeats(seed):
    rng = np.random.default_rng(seed)
    Vout = int(rng.integers(3, 25))
    P = int(rng.integers(1, 12))
    polys = [rng.integers(0, Vout, int(rng.integers(3, 6))).tolist() for _ in range(P)]
    first = np.arange(Vout)
    for v in range(1, Vout):            # some copies of earlier vertices
        if rng.random() < 0.3:
            first[v] = first[int(rng.integers(0, v))]
    shuffled = [p[k:] + p[:k] for p in (polys[i] for i in rng.permutation(P))
                for k in [int(rng.integers(0, len(p)))]]
    a = ordered_index(first, Polygons.from_lists(polys))
    b = ordered_index(first, Polygons.from_lists(shuffled))
    assert np.array_equal(a, b)
    assert np.array_equal(a, a[first]) and np.array_equal(np.unique(a), np.arange(a.max() + 1))


def test_polygon_edges_are_the_cycles_not_the_diagonals():
    quad = Polygons.from_lists([[0, 1, 2, 3]])
    e = polygon_edges(quad, np.arange(4)).tolist()
    assert e == [[0, 1], [0, 3], [1, 0], [1, 2], [2, 1], [2, 3], [3, 0], [3, 2]]   # no 0-2, no 1-3


@pytest.fixture(scope="module")
def variant():
    s = make_sample("articulated_chain")
    faces = np.asarray(s.faces, dtype=np.int64)
    return split_seams(s.frames[:16], faces, grow_charts(faces, 10, seed=4))


@pytest.fixture
def traversal(monkeypatch):
    """The encoder made to code vertex_order_flag 1 whatever it costs (a tie keeps the traversal)."""
    import famc.encoder.vertex_order_choice as choice
    monkeypatch.setattr(choice, "payload_bits", lambda model: 0)
    monkeypatch.setattr(choice, "segment_bits", lambda model, cfg: 0)


@pytest.mark.parametrize("quads", [False, True])
def test_traversal_order_round_trips_seams_bit_identical(variant, quads, traversal):
    from famc.bitstream.surface import Surface
    surface = None
    faces = variant.faces
    if quads:
        polygons = Polygons.from_lists(merge_quads(variant.faces, seed=2))
        surface, faces = Surface(polygons), polygons.fans()[0]
    on = encode_animation(variant.frames, faces, surface=surface)
    off = encode_animation(variant.frames, faces, EncoderConfig(vertex_order=False), surface=surface)
    d_on, d_off = decode(on.data), decode(off.data)
    pairs = variant.seam_pairs
    for r, d in ((on, d_on), (off, d_off)):
        assert d.frames.shape == variant.frames.shape           # the input's vertex count and order
        assert np.array_equal(d.frames, r.reconstruction)
        assert np.array_equal(d.frames[:, pairs[:, 0]], d.frames[:, pairs[:, 1]])
        assert np.abs(d.frames - variant.frames).max() < 0.05
    assert on.data != off.data


def test_the_flag_is_read_from_the_stream(variant, traversal):
    from famc.bitstream.stream import DecodingContext, parse_payload
    from famc.bitstream.units import UnitType, split_units
    for order in (True, False):
        data = encode_animation(variant.frames, variant.faces, EncoderConfig(vertex_order=order)).data
        ctx = DecodingContext()
        for unit in split_units(data):
            payload = parse_payload(data, unit, ctx)[0]
            ctx.remember(unit.unit_type, payload)
            if unit.unit_type == UnitType.MESH:
                assert payload.vertex_order_flag is order
                first = coincident_groups(variant.frames, 0.0)
                index = payload.coded_of_output
                assert np.array_equal(index, index[first])
                break


@pytest.mark.parametrize("margin", [float("inf"), 0.0])
@pytest.mark.parametrize("quads", [False, True])
def test_the_default_codes_the_order_of_the_lower_price(variant, quads, margin, monkeypatch):
    """vertex_order_flag by price (encoder/vertex_order_choice.py): both orders are priced,
    on one partition, and the stream is the one of the lower price coded in full: payloads
    plus first segments, or the payloads alone when they differ by more than
    PAYLOAD_MARGIN of the traversal's segment (then a losing twin's segment is not coded)."""
    import famc.encoder.vertex_order_choice as choice
    from famc.bitstream.surface import Surface
    surface, faces = None, variant.faces
    if quads:
        polygons = Polygons.from_lists(merge_quads(variant.faces, seed=2))
        surface, faces = Surface(polygons), polygons.fans()[0]
    payload, segment, payloads, segments, labels = choice.payload_bits, choice.segment_bits, {}, {}, {}

    def logged_payload(model):
        payloads[model.layout.ordered] = payload(model)
        labels[model.layout.ordered] = model.skin.labels[model.layout.coded_index]   # per output vertex
        return payloads[model.layout.ordered]

    def logged_segment(model, cfg):
        segments[model.layout.ordered] = segment(model, cfg)
        return segments[model.layout.ordered]
    monkeypatch.setattr(choice, "PAYLOAD_MARGIN", margin)
    monkeypatch.setattr(choice, "payload_bits", logged_payload)
    monkeypatch.setattr(choice, "segment_bits", logged_segment)
    chosen = encode_animation(variant.frames, faces, surface=surface).data
    assert set(payloads) == {True, False} and min(payloads.values()) > 0
    pairs = np.unique(np.stack([labels[True], labels[False]], axis=1), axis=0)
    # One partition, two numberings (its parts named in order of first coded vertex).
    assert len(pairs) == len(np.unique(labels[True])) == len(np.unique(labels[False]))
    if margin > 0:
        assert set(segments) == {True, False}
        traversal = payloads[True] + segments[True] <= payloads[False] + segments[False]
    else:
        assert set(segments) == ({True} if payloads[True] < payloads[False] else {True, False})
        traversal = payloads[True] <= payloads[False]
    monkeypatch.setattr(choice, "payload_bits", lambda model: 0)
    monkeypatch.setattr(choice, "segment_bits", lambda model, cfg: 0)
    on = encode_animation(variant.frames, faces, surface=surface).data
    off = encode_animation(variant.frames, faces, EncoderConfig(vertex_order=False), surface=surface).data
    assert chosen == (on if traversal else off)



@pytest.mark.parametrize("quads", [False, True])
def test_the_priced_payloads_are_the_streams(variant, quads, monkeypatch):
    """payload_bits keeps the MESH and SKINNING_MODEL bodies it wrote (``model.written``) and
    assemble_stream takes the winner's: the stream, its unit bytes and its block bits are those
    of the payloads serialised afresh."""
    import famc.encoder.assembly as assembly
    from famc.bitstream.surface import Surface
    surface, faces = None, variant.faces
    if quads:
        polygons = Polygons.from_lists(merge_quads(variant.faces, seed=2))
        surface, faces = Surface(polygons), polygons.fans()[0]
    reused = encode_animation(variant.frames, faces, surface=surface)
    add, offered = assembly._Units.add, []

    def afresh(self, unit_type, obj, written=None):
        offered.append(written is not None)
        return add(self, unit_type, obj)
    monkeypatch.setattr(assembly._Units, "add", afresh)
    fresh = encode_animation(variant.frames, faces, surface=surface)
    assert offered.count(True) == 2                 # MESH and SKINNING_MODEL were offered
    assert fresh.data == reused.data
    assert fresh.unit_bytes == reused.unit_bytes and fresh.block_bits == reused.block_bits


def test_the_cli_option_codes_the_output_order():
    from famc.encoder.cli import _config, build_parser
    on = _config(build_parser().parse_args(["--sample", "articulated_chain", "-o", "x.famc"]))
    off = _config(build_parser().parse_args(["--sample", "articulated_chain", "-o", "x.famc",
                                              "--output-vertex-order"]))
    assert on.vertex_order is True and off.vertex_order is False


@pytest.mark.parametrize("quads", [False, True])
def test_the_other_order_is_the_model_renumbered_not_fitted_again(variant, quads, monkeypatch):
    """vertex_order_choice.renumbered: the output-order model made from the traversal's has
    the skinning, quantised transforms, centroids, mesh and price of the one fitted on it."""
    import famc.encoder.vertex_order_choice as choice
    from famc.bitstream.surface import Surface
    surface, faces = None, variant.faces
    if quads:
        polygons = Polygons.from_lists(merge_quads(variant.faces, seed=2))
        surface, faces = Surface(polygons), polygons.fans()[0]
    seen, real = {}, choice.choose
    monkeypatch.setattr(choice, "choose", lambda *args: seen.setdefault("args", args) and real(*args))
    encode_animation(variant.frames, faces, surface=surface)
    build, layout, labels, columns = seen["args"]
    model, tq, cfg = build(columns(layout), layout.welded(layout.surface.polygons.fans()[0]), labels, layout)
    other = choice.output_order_layout(layout)
    twin, twin_tq = choice.renumbered(model, tq, cfg, other, columns(other))
    fitted, fitted_tq, _ = build(columns(other), other.welded(other.surface.polygons.fans()[0]),
                                 choice.transferred_labels(model.skin.labels, layout, other), other)
    assert twin.skin == fitted.skin and twin.skin.num_parts > 1
    assert np.array_equal(twin_tq, fitted_tq) and np.array_equal(twin.centroids, fitted.centroids)
    assert np.array_equal(twin.mesh.q1, fitted.mesh.q1) and np.array_equal(twin.mesh.faces, fitted.mesh.faces)
    assert np.allclose(twin.transforms, fitted.transforms, rtol=0, atol=1e-6)
    assert choice.payload_bits(twin) == choice.payload_bits(fitted)
    assert choice.segment_bits(twin, cfg) == choice.segment_bits(fitted, cfg)
    assert not np.array_equal(twin.skin.labels, model.skin.labels)     # another numbering indeed


def test_a_renumbered_skinning_model_keeps_each_vertex_influences_in_part_order():
    """vertex_order_choice._renumbered_skin (7.3: own part, then the others in increasing
    part index, then -1): the same (part, weight) pairs under the new part names."""
    from famc.bitstream.payloads import SkinningModelPayload
    from famc.encoder.vertex_order_choice import _renumbered_skin
    rng = np.random.default_rng(3)
    V, K, M, W = 60, 7, 4, 8
    labels = rng.integers(0, K, V)
    influences = np.full((V, M), -1)
    weights = np.zeros((V, M), dtype=np.int64)
    for v in range(V):
        others = np.sort(rng.choice(np.setdiff1d(np.arange(K), [labels[v]]), rng.integers(0, M), replace=False))
        influences[v, 0], influences[v, 1:1 + others.size] = labels[v], others
        weights[v, 1:1 + others.size] = rng.integers(1, 40, others.size)
    weights[:, 0] = (1 << W) - weights[:, 1:].sum(axis=1)
    skin = SkinningModelPayload(num_parts=K, weight_bits=W, max_influences=M, labels=labels,
                                influences=influences, weights=weights)
    here, part = rng.permutation(V), np.arange(K)[::-1].copy()
    got = _renumbered_skin(skin, here, part, part[labels[here]], None)
    assert np.array_equal(got.influences[:, 0], part[labels[here]])
    for v, old in enumerate(here):
        row = got.influences[v, 1:]
        used = row[row >= 0]
        assert np.all(np.diff(used) > 0) and np.all(row[used.size:] == -1)
        before = {(int(part[p]), int(w)) for p, w in zip(influences[old], weights[old]) if p >= 0}
        assert {(int(p), int(w)) for p, w in zip(got.influences[v], got.weights[v]) if p >= 0} == before
    assert np.all(got.weights.sum(axis=1) == 1 << W)


def test_the_winners_priced_segment_is_not_coded_again(variant, monkeypatch):
    """The price codes each order's first segment at linear_bits (vertex_order_choice.segment_bits);
    the segment coder takes the winner's (segment_coding.best_segment) instead of coding it a third
    time, and the stream is the same."""
    import famc.encoder.segment_coding as segment_coding
    import famc.encoder.vertex_order_choice as choice
    priced = choice.segment_bits
    monkeypatch.setattr(choice, "PAYLOAD_MARGIN", float("inf"))          # both segments priced
    monkeypatch.setattr(choice, "segment_bits", lambda model, cfg: (priced(model, cfg), model.primed.clear())[0])
    before = encode_animation(variant.frames, variant.faces).data          # every segment coded afresh
    monkeypatch.setattr(choice, "segment_bits", priced)
    real, calls = segment_coding.encode_segment, []

    def counted(model, tq, index, cfg, linear_bits=None, modes=None, weights=None):
        calls.append((index, linear_bits, model.layout.ordered))
        return real(model, tq, index, cfg, linear_bits, modes, weights)
    monkeypatch.setattr(segment_coding, "encode_segment", counted)
    assert encode_animation(variant.frames, variant.faces).data == before
    first = [c for c in calls if c[0] == 0]
    centre = [c for c in first if c[1] == first[0][1]]      # the price's precision: linear_bits
    assert len(centre) == 2 and {c[2] for c in centre} == {True, False}    # priced once each, not recoded
    assert len(first) > len(centre)                                       # the window's other precisions
