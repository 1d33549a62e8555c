"""Production assets end to end (issue 11): seams welded, polygons, texture coordinates, materials.

Encode an exporter-like variant of a sample animation with the Asset
profile and decode it: seam copies come back bit-identical in every frame,
the vertex count and order are the input's, polygons come back as the same
polygons, texture coordinates within the precision, materials by name.
"""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream.levels import Profile
from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import corner_uvs, grow_charts, merge_quads, split_seams
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.errors import InputError
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import make_sample


@pytest.fixture(scope="module")
def variant():
    s = make_sample("articulated_chain")
    faces = np.asarray(s.faces, dtype=np.int64)
    return split_seams(s.frames[:24], faces, grow_charts(faces, 12, seed=3))


def _cyclic(p: list[int]) -> tuple[int, ...]:
    """A polygon up to rotation (its orientation kept)."""
    i = p.index(min(p))
    return tuple(p[i:] + p[:i])


def _profile(data: bytes) -> int:
    from famc.bitstream.stream import DecodingContext, parse_payload
    from famc.bitstream.units import split_units
    return parse_payload(data, split_units(data)[0], DecodingContext())[0].profile_idc


def test_seam_copies_decode_bit_identical_and_keep_the_vertex_order(variant):
    r = encode_animation(variant.frames, variant.faces)
    d = decode(r.data)
    assert _profile(r.data) == Profile.ASSET
    assert d.frames.shape == variant.frames.shape
    assert np.array_equal(d.frames, r.reconstruction)
    pairs = variant.seam_pairs
    assert pairs.size
    assert np.array_equal(d.frames[:, pairs[:, 0]], d.frames[:, pairs[:, 1]])   # no crack, ever
    assert np.abs(d.frames - variant.frames).max() < 0.05
    assert sorted(map(tuple, np.sort(d.faces, axis=1))) == sorted(map(tuple, np.sort(variant.faces, axis=1)))


def test_welding_off_codes_every_vertex(variant):
    r = encode_animation(variant.frames, variant.faces, EncoderConfig(weld=False))
    assert _profile(r.data) == Profile.MAIN


def test_weld_tolerance_joins_near_copies_within_it(variant):
    frames = variant.frames.copy()
    pairs = variant.seam_pairs
    frames[:, pairs[:, 1], 0] += 1e-6                 # exporter noise on one side of each seam
    r_exact = encode_animation(frames, variant.faces)
    r_tol = encode_animation(frames, variant.faces, EncoderConfig(weld_tolerance=1e-5))
    d = decode(r_tol.data)
    assert np.array_equal(d.frames[:, pairs[:, 0]], d.frames[:, pairs[:, 1]])
    assert len(r_tol.data) < len(r_exact.data)


def test_polygons_uvs_and_materials_round_trip(variant):
    quads = merge_quads(variant.faces, seed=1)
    polygons = Polygons.from_lists(quads)
    uvs = corner_uvs(variant, quads, seed=2)
    flat = np.array([uv for poly in uvs for uv in poly], dtype=np.float32)
    materials = np.array([i % 3 - 1 for i in range(polygons.count)], dtype=np.int64)   # -1: none
    surface = Surface(polygons, flat, np.arange(flat.shape[0], dtype=np.int64), ["skin", "cloth"],
                      materials, "chain.mtl")
    r = encode_animation(variant.frames, polygons.fans()[0], surface=surface)
    d = decode(r.data)
    got = d.surface
    assert got is not None and got.polygons.count == polygons.count
    # Same polygons with the same orientation, each with its corners' UVs and its material.
    want = {_cyclic(p): (i, p) for i, p in enumerate(quads)}
    out = got.polygons.to_lists()
    assert sorted(map(_cyclic, out)) == sorted(want)
    uv_of = got.texcoords[got.corner_texcoords]
    start = got.polygons.offsets
    for q, p in enumerate(out):
        i, orig = want[_cyclic(p)]
        shift = orig.index(p[0])
        expect = np.roll(np.array(uvs[i]), -shift, axis=0)
        assert np.abs(uv_of[start[q]:start[q + 1]] - expect).max() <= 1e-4
        m = got.face_materials[q]
        assert (got.materials[m] if m >= 0 else None) == (surface.materials[materials[i]]
                                                          if materials[i] >= 0 else None)
    assert got.mtllib == "chain.mtl"


def test_keep_face_order_keeps_polygon_order_and_first_corner(variant):
    quads = merge_quads(variant.faces, seed=4)
    polygons = Polygons.from_lists(quads)
    r = encode_animation(variant.frames, polygons.fans()[0], EncoderConfig(keep_face_order=True),
                         surface=Surface(polygons))
    assert decode(r.data).surface.polygons.to_lists() == quads


def test_lossless_texcoords_are_binary32_exact(variant):
    quads = merge_quads(variant.faces, seed=5)
    polygons = Polygons.from_lists(quads)
    rng = np.random.default_rng(0)
    uv = rng.normal(size=(polygons.corners.size, 2)).astype(np.float32)
    surface = Surface(polygons, uv, np.arange(uv.shape[0], dtype=np.int64))
    r = encode_animation(variant.frames, polygons.fans()[0], EncoderConfig(texcoord_precision=0.0,
                                                                           keep_face_order=True),
                         surface=surface)
    got = decode(r.data).surface
    assert np.array_equal(got.texcoords[got.corner_texcoords].view(np.uint32), uv.view(np.uint32))


def test_surface_must_match_the_faces(variant):
    polygons = Polygons.from_lists(merge_quads(variant.faces, seed=1))
    with pytest.raises(InputError, match="fan triangles"):
        encode_animation(variant.frames, variant.faces, surface=Surface(polygons))
