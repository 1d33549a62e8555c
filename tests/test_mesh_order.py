"""Encoder-side face order (famc.encoder.mesh_order): same triangles, fewer bits, opt-out kept."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from face_sets import canonical_faces, same_faces
from famc.decoder import decode
from famc.encoder.cli import main as encode_main
from famc.encoder.config import EncoderConfig, from_options
from famc.encoder.mesh_order import (MAX_PASSES, candidate_orders, faces_bits, faces_cost, newest_order,
                                     order_faces)
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import make_sample


def grid_faces(nx: int, ny: int, base: int = 0) -> np.ndarray:
    """A consistently oriented (nx × ny quads) triangle grid, vertices row by row from ``base``."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    a = (base + j * (nx + 1) + i).reshape(-1)
    b, c, d = a + 1, a + nx + 2, a + nx + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def awkward_mesh() -> tuple[np.ndarray, int]:
    """Two grid components, degenerate and duplicate faces, isolated vertices (V = 75)."""
    g1 = grid_faces(4, 3)                       # vertices 0..19
    g2 = grid_faces(3, 3, base=22)              # vertices 22..37, 20 and 21 isolated
    extra = np.array([[5, 5, 6], [7, 7, 7], [0, 1, 6], [0, 1, 6], [40, 74, 41], [38, 39, 38]])
    return np.concatenate([g2, extra, g1]), 75


def scrambled(faces: np.ndarray, seed: int) -> np.ndarray:
    """``faces`` in a random order, each face cyclically rotated at random."""
    rng = np.random.default_rng(seed)
    f = faces[rng.permutation(len(faces))]
    r = rng.integers(0, 3, len(f))
    return np.take_along_axis(f, (r[:, None] + np.arange(3)) % 3, axis=1)


def test_canonical_form_is_rotation_and_order_free():
    f = np.array([[3, 3, 1], [0, 1, 2], [2, 0, 1], [4, 5, 6]])
    g = np.array([[6, 4, 5], [1, 2, 0], [3, 1, 3], [0, 1, 2]])
    assert same_faces(f, g)
    assert not same_faces(f, g[:, ::-1])                   # orientation matters
    assert not same_faces(f, np.array([[3, 3, 1], [0, 1, 2], [4, 5, 6], [4, 5, 6]]))   # multiplicity
    assert canonical_faces(np.zeros((0, 3), np.int64)).shape == (0, 3)


@pytest.mark.parametrize("case", ["awkward", "single", "empty", "grid"])
def test_every_candidate_order_keeps_the_triangles(case):
    faces, V = {"awkward": awkward_mesh(), "single": (np.array([[2, 0, 1]]), 3),
                "empty": (np.zeros((0, 3), np.int64), 4), "grid": (grid_faces(6, 5), 42)}[case]
    for name, order in candidate_orders(faces, V).items():
        assert order.shape == faces.shape and same_faces(order, faces), name
    out = order_faces(faces, V)
    assert out.dtype == np.int64 and same_faces(out, faces)
    assert faces_bits(out, V) <= faces_bits(faces, V)      # never worse than the input order


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 30), st.integers(0, 60), st.integers(0, 2**32 - 1))
def test_random_face_soups_keep_their_triangles(V, T, seed):
    rng = np.random.default_rng(seed)
    faces = rng.integers(0, V, (T, 3)).astype(np.int64)
    for order in candidate_orders(faces, V).values():
        assert same_faces(order, faces)


def test_indices_outside_the_vertices_are_refused():
    # The compiled search indexes its per-vertex arrays by them unchecked.
    with pytest.raises(ValueError, match="0..3"):
        order_faces(np.array([[0, 1, 2], [2, 1, 4]]), 4)


def test_keep_order_is_the_identity():
    faces, V = awkward_mesh()
    assert np.array_equal(order_faces(faces, V, keep_order=True), faces)


def test_reordering_pays_on_a_scrambled_grid():
    """A 20 × 20 grid in random order: the reordered faces cost under a fifth of the bits."""
    faces = scrambled(grid_faces(20, 20), seed=1)
    V = 21 * 21
    before, after = faces_bits(faces, V), faces_bits(order_faces(faces, V), V)
    assert after < 0.2 * before                            # measured: 0.13
    # The vertex order is respected: by newest vertex already beats the scramble by far,
    # and the chosen order is at least as good as that.
    assert after <= faces_bits(newest_order(faces), V) < 0.6 * before


def test_candidates_are_priced_by_the_coders_counting_walk():
    """The search has no rate model of its own: every candidate is priced by the normative
    walk over the counting sink, which tracks the coded size, and the cheapest is kept."""
    faces = scrambled(grid_faces(12, 10), seed=3)
    V = 13 * 11
    orders = candidate_orders(faces, V)
    cost = {name: faces_cost(order, V) for name, order in orders.items()}
    for name, order in orders.items():
        assert abs(cost[name] - faces_bits(order, V)) <= 0.01 * cost[name] + 16, name
    assert np.array_equal(order_faces(faces, V), orders[min(cost, key=cost.__getitem__)])
    greedy = [order for name, order in orders.items() if name.startswith("greedy")]
    assert 1 <= len(greedy) <= MAX_PASSES            # the passes stop once one repeats the last
    assert not any(np.array_equal(a, b) for a, b in zip(greedy, greedy[1:]))


def test_a_search_continued_after_its_first_pass_gives_the_whole_searchs_order():
    """order_polygons(passes=1) is the cheapest of input, newest and the first greedy pass, whatever
    was searched before; asked again without ``passes`` it goes on from that pass and gives the
    order a search run to its end in one go gives (encoder.asset_mesh prices its forms on the
    first pass and searches the chosen one on)."""
    from famc.bitstream.surface import Polygons
    from famc.encoder import mesh_order
    V = 13 * 11
    faces = scrambled(np.random.default_rng(2).permutation(V)[grid_faces(12, 10)], seed=2)
    tris = Polygons.from_triangles(faces)
    orders = candidate_orders(faces, V)          # measured: 6 passes, the last the cheapest
    cost = {name: faces_cost(order, V) for name, order in orders.items()}
    first = min(["input", "newest", "greedy1"], key=cost.__getitem__)
    assert first != min(cost, key=cost.__getitem__)                    # else this checks little
    mesh_order._MEMO.clear()
    assert np.array_equal(mesh_order.order_polygons(tris, V, passes=1).triangles, orders[first])
    whole = mesh_order.order_polygons(tris, V).triangles              # continued
    assert np.array_equal(whole, orders[min(cost, key=cost.__getitem__)])
    assert np.array_equal(mesh_order.order_polygons(tris, V, passes=1).triangles, orders[first])
    mesh_order._MEMO.clear()
    assert np.array_equal(mesh_order.order_polygons(tris, V).triangles, whole)   # in one go


def test_round_trip_reorders_by_default_and_keeps_order_on_request():
    s = make_sample("components")
    faces = scrambled(s.faces, seed=2)
    cfg = EncoderConfig(segment_frames=16)
    default = encode_animation(s.frames, faces, cfg)
    decoded = decode(default.data)
    assert same_faces(decoded.faces, faces) and not np.array_equal(decoded.faces, faces)
    assert np.array_equal(decoded.frames, default.reconstruction)
    kept = encode_animation(s.frames, faces, EncoderConfig(segment_frames=16, keep_face_order=True))
    decoded = decode(kept.data)
    assert np.array_equal(decoded.faces, faces)
    assert np.array_equal(decoded.frames, kept.reconstruction)
    assert default.block_bits["mesh_faces"] < kept.block_bits["mesh_faces"]


def test_option_and_flag(tmp_path):
    cfg_file = tmp_path / "c.cfg"
    cfg_file.write_text("keep_face_order = true\n")
    assert from_options(cfg_file).keep_face_order and not from_options().keep_face_order
    out = tmp_path / "k.famc"
    assert encode_main(["--sample", "articulated_chain", "-b", str(out), "--keep-face-order", "-q"]) == 0
    assert np.array_equal(decode(out.read_bytes()).faces, make_sample("articulated_chain").faces)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_the_greedy_orders_fans_are_the_ones_rebuilt_from_their_order_and_rotation(seed):
    """order_polygons' memo keeps each candidate as its order and rotation only and rebuilds
    the fans with arrange( ): they must be the triangles and face_fan_flags the search made
    (polygons above MAX_ROTATED_DEGREE corners included)."""
    from famc.bitstream.surface import Polygons
    from famc.encoder.mesh_order import arrange, greedy_polygon_orders
    rng = np.random.default_rng(seed)
    V = int(rng.integers(20, 60))
    degrees = rng.choice([3, 3, 4, 4, 5, 7, 18, 20], size=int(rng.integers(2, 60)))
    polygons = Polygons.from_lists([list(rng.choice(V, size=k, replace=False)) for k in degrees])
    fans = not polygons.is_triangles()
    for o in greedy_polygon_orders(polygons, V, fans):
        rebuilt = arrange(polygons, o.order, o.rotation)
        assert np.array_equal(rebuilt.triangles, o.triangles)
        assert np.array_equal(rebuilt.fan_start, o.fan_start)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_a_greedy_pass_leaves_the_cache_marks_the_cache(seed):
    """The greedy search prices a polygon's fan on a copy of the cache whose registrations can
    push entries out of a full cache, marking them absent in the shared ``seen``; the trial
    must undo that (mesh_order._fan_cost), or a later price would miss a cached vertex.  After
    a pass, ``seen[v] == CACHED`` exactly for the vertices in the cache."""
    from famc.bitstream import mesh_kernels as mk
    from famc.bitstream.surface import Polygons
    from famc.encoder.mesh_order import _GreedySearch
    rng = np.random.default_rng(seed)
    V = int(rng.integers(300, 900))
    degrees = rng.choice([3, 4, 5, 7], size=int(rng.integers(200, 500)), p=[0.3, 0.5, 0.1, 0.1])
    lists = [rng.choice(V, size=d, replace=False).tolist() for d in degrees]
    polygons = Polygons.from_lists(lists)
    search = _GreedySearch(polygons, V, fans=True)
    assert search.next_order() is not None and search.work is not None
    cache, seen = search.work[2], search.work[5]
    fill = min(mk.CACHE_SIZE, np.unique(polygons.corners).size)
    assert set(np.flatnonzero(seen == mk.CACHED).tolist()) == set(cache[:fill].tolist())
