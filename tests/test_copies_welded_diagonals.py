"""The welded form with polygon_diagonals( ) (welded_faces_flag 1 with polygon_diagonals_flag 1;
docs/mesh.md 7.2.1, 8.1.4.2, docs/copies.md 8.1.8).

welded_vertex_copies( ), mesh_faces( ) over the welded vertices, corner_copies( ) without
fans and polygon_diagonals( ) over the rebuilt output triangles round-trip over random seamed
polygon soups in both numberings (chart by chart, vertex by vertex) and rebuild the input's
polygons; damaged blocks raise BitstreamError only; the encoder prices the form against the
split one and the welded fans, and its streams decode to the input asset.
"""
from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.copies import check_first, coded_index
from famc.bitstream.corner_copies import (decode_corner_copies, decode_welded_copies, encode_corner_copies,
                                          encode_welded_copies)
from famc.bitstream.diagonals import decode_diagonals, encode_diagonals, label_errors, polygons_of
from famc.bitstream.errors import BitstreamError
from famc.bitstream.mesh import MESH_PRE_CTX_STATE, decode_faces, encode_faces


def _soup(rng: np.random.Generator, V: int, P: int, charts: int, vertex_major: bool):
    """(output polygons as lists, first) of P random triangles and quads over V welded vertices
    (distinct corners each), cut into random charts, every vertex split once per chart using it."""
    welded = [list(rng.choice(V, size=int(rng.integers(3, 5)), replace=False)) for _ in range(P)]
    chart = rng.integers(0, charts, P)
    keys = sorted({(int(chart[p]), int(w)) for p in range(P) for w in welded[p]})
    if vertex_major:
        keys.sort(key=lambda k: (k[1], k[0]))
    index = {k: i for i, k in enumerate(keys)}
    polygons = [[index[(int(chart[p]), int(w))] for w in welded[p]] for p in range(P)]
    src = np.array([k[1] for k in keys])
    first_of: dict[int, int] = {}
    for i, w in enumerate(src):
        first_of.setdefault(int(w), i)
    return polygons, check_first(np.array([first_of[int(w)] for w in src], np.int64))


def _triangulated(polygons: list, rng: np.random.Generator):
    """A free triangulation (random first corner of each fan, triangles shuffled and rotated)
    and every triangle's polygon."""
    tris, label = [], []
    for p, poly in enumerate(polygons):
        r = int(rng.integers(len(poly)))
        q = poly[r:] + poly[:r]
        for k in range(1, len(q) - 1):
            tris.append([q[0], q[k], q[k + 1]])
            label.append(p)
    order = rng.permutation(len(tris))
    faces = np.array([np.roll(tris[i], int(rng.integers(3))) for i in order], np.int64).reshape(-1, 3)
    return faces, np.array(label, np.int64)[order]


def _encode(faces, label, first):
    welded = coded_index(first)[faces]
    V, Vout = int(welded.max()) + 1, first.size
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_welded_copies(enc, first)
    encode_faces(enc, welded, V)
    encode_corner_copies(enc, welded, faces, first)
    encode_diagonals(enc, faces, label, Vout)
    return enc.finish(), welded, V


def _decode(data, T, Vout, V):
    """The block's four structures in order (docs/copies.md 8.1.8): the diagonals over the output
    triangles corner_copies( ) rebuilt and the Vout output vertices."""
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    first, _ = decode_welded_copies(dec, Vout, V)
    welded, _ = decode_faces(dec, T, V)
    faces, _ = decode_corner_copies(dec, welded, first)
    label, _ = decode_diagonals(dec, faces, Vout)
    dec.finish()
    return first, welded, faces, label


def _canonical(polygons: list) -> list:
    """Each polygon rotated to start at its smallest vertex (orientation kept), sorted."""
    out = []
    for p in polygons:
        p = [int(x) for x in p]
        i = p.index(min(p))
        out.append(tuple(p[i:] + p[:i]))
    return sorted(out)


@settings(max_examples=60, deadline=None)
@given(st.integers(4, 30), st.integers(1, 25), st.integers(1, 5), st.booleans(), st.integers(0, 2**32 - 1))
def test_round_trip_rebuilds_the_polygons(V, P, charts, vertex_major, seed):
    rng = np.random.default_rng(seed)
    polygons, first = _soup(rng, V, P, charts, vertex_major)
    faces, label = _triangulated(polygons, rng)
    # A random soup can hide a diagonal's partner (repeated edges): the encoder then codes fans.
    assume(label_errors(faces, label, first.size) is None)
    data, welded, Vw = _encode(faces, label, first)
    got_first, got_welded, got_faces, got_label = _decode(data, faces.shape[0], first.size, Vw)
    assert np.array_equal(got_first, first) and np.array_equal(got_welded, welded)
    assert np.array_equal(got_faces, faces)
    rebuilt = polygons_of(got_faces, got_label, first.size)[0]
    assert _canonical(rebuilt.to_lists()) == _canonical(polygons)


def test_damaged_blocks_raise_only_bitstream_errors():
    rng = np.random.default_rng(5)
    polygons, first = _soup(rng, 25, 30, 3, True)
    faces, label = _triangulated(polygons, rng)
    assert label_errors(faces, label, first.size) is None
    data, welded, V = _encode(faces, label, first)
    T, Vout = faces.shape[0], first.size
    for n in range(len(data)):
        with pytest.raises(BitstreamError):
            _decode(data[:n], T, Vout, V)
    r = random.Random(7)
    rejected = 0
    for _ in range(200):
        buf = bytearray(data)
        buf[r.randrange(len(buf))] ^= 1 << r.randrange(8)
        try:
            got_first, got_welded, got_faces, got_label = _decode(bytes(buf), T, Vout, V)
        except BitstreamError:
            rejected += 1
            continue
        # Whatever decodes is consistent: corners in their groups, labels a partition of the triangles.
        assert np.array_equal(coded_index(check_first(got_first))[got_faces], got_welded)
        assert got_label.shape == (T,) and np.all(got_label[got_label] == got_label)
    assert rejected > 100


def test_the_header_reads_welded_faces_flag_with_the_diagonals():
    # c24 (conformance) has both flags and the traversal order; c20 and c22 have the diagonals
    # and welded_faces_flag 0 (the header bit present, 7.2.1).
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.units import UnitType
    from famc.conformance.generate import spec_by_name  # noqa: F401  (the suite's names)
    import famc.conformance
    from pathlib import Path
    streams = Path(famc.conformance.__file__).parent / "streams"
    flags = {}
    for name in ("famc_c20_asset_seams", "famc_c22_asset_shared_uvs", "famc_c24_asset_welded_diagonals"):
        m = parse_stream((streams / f"{name}.famc").read_bytes()).of_type(UnitType.MESH)[0]
        flags[name] = (m.polygon_diagonals_flag, m.welded_faces_flag, m.vertex_order_flag)
    assert flags == {"famc_c20_asset_seams": (True, False, True),
                     "famc_c22_asset_shared_uvs": (True, False, True),
                     "famc_c24_asset_welded_diagonals": (True, True, True)}


# ---- the encoder's choice and the whole stream ----------------------------------------------

def _asset():
    from famc.conformance.asset_streams import _asset as build
    from famc.encoder.samples import make_sample
    s = make_sample("elastic_wave", frames=4)
    frames, surface = build(s, charts=30, seed=13, uv_scale=1.0, vertex_major=True)
    return frames, surface


def _form(data: bytes) -> str:
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.units import UnitType
    m = parse_stream(data).of_type(UnitType.MESH)[0]
    return "split" if not m.welded_faces_flag else ("diag" if m.polygon_diagonals_flag else "fans")


@pytest.mark.parametrize("uvs", [False, True])
def test_the_encoder_prices_the_welded_diagonals_and_the_asset_round_trips(uvs):
    from famc.bitstream.surface import Surface
    from famc.decoder import decode
    from famc.encoder.config import EncoderConfig
    from famc.encoder.pipeline import encode_animation
    frames, surface = _asset()
    if not uvs:
        surface = Surface(surface.polygons)
    got = {}
    for diagonals in (False, True):
        cfg = EncoderConfig(qp=18, segment_frames=4, jobs=1, welded_choice="full" if diagonals else "fans")
        r = encode_animation(frames, surface.polygons.fans()[0], cfg, surface=surface)
        got[diagonals] = _form(r.data), len(r.data)
        out = decode(r.data)
        assert np.array_equal(out.frames.shape, frames.shape)
        assert _canonical(out.surface.polygons.to_lists()) == _canonical(surface.polygons.to_lists())
        if uvs:     # every corner's texture coordinate within the default precision
            corners = out.surface.polygons.corners
            want = {}
            for c, tc in zip(surface.polygons.corners, surface.corner_texcoords):
                want[int(c)] = surface.texcoords[tc]
            err = max(np.abs(out.surface.texcoords[t] - want[int(c)]).max()
                      for c, t in zip(corners, out.surface.corner_texcoords))
            assert err <= 1e-4
    # Vertex by vertex with random quads: the welded form wins, its diagonals below its fans.
    assert got[False][0] == "fans"
    assert got[True][0] == "diag"
    assert got[True][1] < got[False][1]
