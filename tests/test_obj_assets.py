"""Issue 11 items 2-3, OBJ side: polygons, texture coordinates and materials read and written back.

The reader (:mod:`famc.encoder.formats.obj`) gives a :class:`Surface` for
OBJ files with polygons, ``vt`` indices or ``usemtl``; the writer
(:mod:`famc.decoder.formats.obj`) writes it back.  Round trips are exact
(same polygons and first corners, float32-exact UVs per corner, same
material per face); every refusal names the file and line; the vectorised
corner parser agrees with the one-line checker that words its messages.
"""
from __future__ import annotations

import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from famc.bitstream.fileio import OutputError
from famc.bitstream.surface import Polygons, Surface
from famc.decoder.formats.obj import float32_text, write_obj, write_obj_sequence
from famc.encoder.errors import InputError
from famc.encoder.formats import read_animation, read_obj, read_obj_mesh
from famc.encoder.formats.obj_faces import line_problem
from test_robustness_readers import assert_valid, mutated, run_reader

# FAMC_FUZZ_EXAMPLES=5000 for a deeper run than CI's few seconds.
SETTINGS = settings(max_examples=int(os.environ.get("FAMC_FUZZ_EXAMPLES", 60)), deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])
QUAD = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"


def _write(tmp_path, data: bytes | str, name: str = "m.obj"):
    path = tmp_path / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def corner_uv(s: Surface) -> np.ndarray:
    """(C, 2) the bits of each corner's UV: what must survive a round trip."""
    return s.texcoords[s.corner_texcoords].view(np.uint32)


def face_names(s: Surface) -> list[str | None]:
    if s.face_materials is None:
        return [None] * s.polygons.count
    return [s.materials[m] if m >= 0 else None for m in s.face_materials.tolist()]


def assert_same_surface(a: Surface, b: Surface) -> None:
    assert np.array_equal(a.polygons.offsets, b.polygons.offsets)
    assert np.array_equal(a.polygons.corners, b.polygons.corners)
    assert a.has_texcoords == b.has_texcoords
    if a.has_texcoords:
        assert np.array_equal(corner_uv(a), corner_uv(b))
    assert face_names(a) == face_names(b)
    assert a.mtllib == b.mtllib


# ---------------------------------------------------------------- reading


def test_polygons_texcoords_materials(tmp_path):
    text = ("# exported\nmtllib shop.mtl\no Cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0\n"
            "vt 0 0\nvt 9 9\nvt 1 0 0.5\nvt 1 1\nvt 0 1\nvn 0 0 1\ns off\ng side\n"
            "f 1/1 2/3 3/4\n"                      # no material yet
            "usemtl wood\nf 1/1 2/3 3/4 4/5\n"    # a quad; vt 2 is never used
            "usemtl metal\nf 4/5/1 3/4/1 5/1/1\n"
            "usemtl wood\nf -2/-1 -3/-2 -4/-3 -5/-5 -1/-3\n"
            "usemtl\nf 1/1//1 2/3//1 3/4//1\n".replace("//1", "/1"))
    mesh = read_obj_mesh(_write(tmp_path, text))
    s = mesh.surface
    assert s.polygons.to_lists() == [[0, 1, 2], [0, 1, 2, 3], [3, 2, 4], [3, 2, 1, 0, 4], [0, 1, 2]]
    # vt in first-use order, the unused "vt 9 9" dropped, w ignored.
    assert s.texcoords.dtype == np.float32
    assert s.texcoords.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]
    assert s.corner_texcoords.tolist() == [0, 1, 2, 0, 1, 2, 3, 3, 2, 0, 3, 2, 1, 0, 1, 0, 1, 2]
    assert s.materials == ["wood", "metal"] and s.face_materials.tolist() == [-1, 0, 1, 0, -1]
    assert s.mtllib == "shop.mtl"
    assert np.array_equal(mesh.faces, s.polygons.fans()[0])


def test_quads_without_uvs_and_negative_indices(tmp_path):
    mesh = read_obj_mesh(_write(tmp_path, QUAD + b"f 1 2 3 4\nv 2 2 0\nf -3 -2 -1\nf 1//3 3//3 -1//3 4//3\n"))
    assert mesh.surface.polygons.to_lists() == [[0, 1, 2, 3], [2, 3, 4], [0, 2, 4, 3]]
    assert not mesh.surface.has_texcoords and not mesh.surface.has_materials
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3], [2, 3, 4], [0, 2, 4], [0, 4, 3]]
    assert np.array_equal(read_obj(tmp_path / "m.obj")[1], mesh.faces)


def test_plain_triangles_have_no_surface(tmp_path):
    # vt and vn lines, mtllib and groups alone change nothing: the Main profile's input.
    text = QUAD + b"vt 0 0\nvn 0 0 1\nmtllib a.mtl\ng x\nf 1 2 3\nf 1//1 3//1 4//1\n"
    mesh = read_obj_mesh(_write(tmp_path, text))
    assert mesh.surface is None and mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    anim = read_animation(tmp_path / "m.obj")
    assert anim.surface is None


def test_triangles_with_uvs_or_materials_have_a_surface(tmp_path):
    uv = read_obj_mesh(_write(tmp_path, QUAD + b"vt 0.25 0.5\nf 1/1 2/1 3/1\n", "uv.obj")).surface
    assert uv.polygons.is_triangles() and uv.texcoords.tolist() == [[0.25, 0.5]] and not uv.has_materials
    mat = read_obj_mesh(_write(tmp_path, QUAD + b"usemtl red\nf 1 2 3\n", "mat.obj")).surface
    assert mat.materials == ["red"] and mat.face_materials.tolist() == [0] and not mat.has_texcoords
    # A usemtl after the last face names nothing.
    assert read_obj_mesh(_write(tmp_path, QUAD + b"f 1 2 3\nusemtl red\n", "late.obj")).surface is None


def test_repeated_vertices_are_kept(tmp_path):
    """A triangle soup may repeat indices today; a polygon may too (exporters bridge holes so)."""
    mesh = read_obj_mesh(_write(tmp_path, QUAD + b"f 1 1 2\nf 1 2 3 1 4\n"))
    assert mesh.surface.polygons.to_lists() == [[0, 0, 1], [0, 1, 2, 0, 3]]


def test_material_names_keep_spaces_and_utf8(tmp_path):
    mesh = read_obj_mesh(_write(tmp_path, QUAD + "mtllib a b.mtl\nmtllib c.mtl a\nusemtl Matériau 1 \t\n"
                                                 "f 1 2 3\n".encode()))
    assert mesh.surface.materials == ["Matériau 1"] and mesh.surface.mtllib == "a b.mtl c.mtl"


def test_read_animation_keeps_the_surface_with_a_cache(tmp_path):
    import struct
    obj = _write(tmp_path, QUAD + b"vt 0 0\nvt 1 1\nusemtl m\nf 1/1 2/2 3/1 4/2\n")
    frames = np.arange(2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)
    pc2 = tmp_path / "a.pc2"
    pc2.write_bytes(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, 4, 0.0, 1.0, 2) + frames.tobytes())
    anim = read_animation(obj, pc2)
    assert anim.surface.polygons.to_lists() == [[0, 1, 2, 3]] and anim.surface.materials == ["m"]
    assert anim.faces.tolist() == [[0, 1, 2], [0, 2, 3]] and anim.n_frames == 2


# ---------------------------------------------------------------- refusals, each with file:line


@pytest.mark.parametrize("faces, message", [
    (b"vt 0 0\nf 1/1 2/2 3/1\n", r":6: face texture coordinate index 2 is out of range: the file has 1 "
                                 r"texture coordinates"),
    (b"vt 0 0\nf 1/1 2/-2 3/1\n", r":6: face texture coordinate index -2 is out of range: only 1 texture "
                                  r"coordinates \('vt' lines\) are defined before this line"),
    (b"vt 0 0\nf 1/0 2/1 3/1\n", r":6: face texture coordinate index 0 is out of range: 0 is not a valid"),
    (b"f 1 2\n", r":5: face is only 2 vertex index\(es\); a face needs at least 3"),
    (b"f\n", r":5: face is only 0 vertex index"),
    (b"vt 0 0\nf 1 2 3\nf 1/1 2/1 3/1\n", r":7: face corner '1/1' has a texture coordinate index but the "
                                          r"first face corner \(line 6\) has none"),
    (b"vt 0 0\nf 1/1 2/1 3\n", r":6: face corner '3' has no texture coordinate index but the first face "
                               r"corner \(line 6\) has one"),
    (b"vt 0 0\nf 1/1 2/1 3//1\n", r":6: face corner '3//1' has no texture coordinate"),
    (b"f 1/1/1/1 2 3\n", r":5: face corner '1/1/1/1' has 4 '/'-separated fields"),
    (b"vt 0 0\nf 1/x 2/1 3/1\n", r":6: face texture coordinate index '1/x' is not an integer"),
    (b"vt 0 0\nf 1/1_0 2/1 3/1\n", r":6: face texture coordinate index '1/1_0' is not an integer"),
    (b"vt 0\nf 1/1 2/1 3/1\n", r":5: texture coordinate statement has 1 coordinate\(s\), needs u v"),
    (b"vt 0 y\nf 1/1 2/1 3/1\n", r":5: texture coordinate 'y' is not a number"),
    (b"vt 0 nan\nf 1/1 2/1 3/1\n", r":5: texture coordinate \[0.0, nan\] is not a finite binary32"),
    (b"vt 0 1e39\nf 1/1 2/1 3/1\n", r":5: texture coordinate \[0.0, 1e\+39\] is not a finite binary32"),
    (b"usemtl \xff\nf 1 2 3\n", r":5: the usemtl name '.' is not UTF-8 text"),
    (b"f 1 2 3\nf 1 2 3 9\n", r":6: face vertex index 9 is out of range: the file has 4 vertices"),
])
def test_bad_input_names_file_and_line(tmp_path, faces, message):
    path = _write(tmp_path, QUAD + faces)
    with pytest.raises(InputError, match=re.escape(str(path)) + message) as info:
        read_obj_mesh(path)
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


def test_first_bad_line_is_reported(tmp_path):
    # Line 6 has an out-of-range index, line 7 two corners: the first one in the file is named.
    path = _write(tmp_path, QUAD + b"f 1 2 3\nf 1 2 7\nf 1 2\n")
    with pytest.raises(InputError, match=r"m\.obj:6: face vertex index 7"):
        read_obj_mesh(path)


# ---------------------------------------------------------------- the bulk parser against the line checker

CORNER = st.sampled_from([b"1", b"2", b"3", b"4", b"-1", b"-4", b"+2", b"0", b"5", b"-5", b"007", b"x",
                          b"1_0", b"-", b"1/1", b"2/2", b"3/-1", b"4/2/7", b"1//3", b"2/", b"3//", b"1/0",
                          b"2/3", b"1/x", b"/1", b"1/1/1/1", b"1//", b"0000000000000000000003",
                          b"99999999999999999999", b"2/1/zz", b"3/+2", b"/", b"//", b"1/2/", b"/1/1",
                          b"4611686018427387904", b"-4611686018427387905"])
SEPARATOR = st.sampled_from([b" ", b"\t", b"  ", b"\x0c", b"\x0b "])


def _index(token: bytes, before: int) -> int:
    k = int(token)
    return k - 1 if k > 0 else before + k


@SETTINGS
@given(lines=st.lists(st.lists(CORNER, min_size=0, max_size=6), min_size=1, max_size=6),
       vt_first=st.booleans(), sep=SEPARATOR)
def test_bulk_parse_agrees_with_line_checker(tmp_path, lines, vt_first, sep):
    """Whatever the corners, the reader's result is the line-by-line reference's (values or message)."""
    vt = b"vt 0 0\nvt 1 0\n"
    head = QUAD + vt if vt_first else QUAD
    text = head + b"".join(b"f" + sep + sep.join(c) + b"\n" for c in lines) + (b"" if vt_first else vt)
    path = _write(tmp_path, text)
    first = len(head.splitlines()) + 1
    vt_before = 2 if vt_first else 0
    mode = None
    if any(lines):
        k = next(i for i, line in enumerate(lines) if line)
        parts = lines[k][0].split(b"/")
        mode = (len(parts) > 1 and parts[1] != b"", first + k)
    expected = None
    for i, line in enumerate(lines):
        problem = line_problem(b"f " + b" ".join(line), 4, 4, vt_before, 2, mode)
        if problem:
            expected = f"{path}:{first + i}: {problem}"
            break
    if expected is not None:
        with pytest.raises(InputError) as info:
            read_obj_mesh(path)
        assert str(info.value) == expected
        return
    mesh = read_obj_mesh(path)
    polys = [[_index(c.split(b"/")[0], 4) for c in line] for line in lines]
    got = mesh.surface.polygons.to_lists() if mesh.surface else mesh.faces.tolist()
    assert got == polys
    if mode[0]:
        uv = [[float(_index(c.split(b"/")[1], vt_before)), 0.0] for line in lines for c in line]
        assert mesh.surface.texcoords[mesh.surface.corner_texcoords].tolist() == uv
    else:
        assert mesh.surface is None or not mesh.surface.has_texcoords


ASSET_OBJ = (b"mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nusemtl red\n"
             b"f 1/1 2/2 3/3 4/1\nusemtl\nf 1/1/1 3/3/1 -1/-2/1\nusemtl blue\nf 4//1 3//1 2//1\n")


@settings(max_examples=int(os.environ.get("FAMC_FUZZ_EXAMPLES", 120)), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=mutated(ASSET_OBJ))
def test_fuzz_asset_obj(tmp_path, data):
    """Mutated asset OBJs: a valid animation with a consistent surface, or one-line FamcError naming the file."""
    path = _write(tmp_path, data)
    anim = run_reader(lambda: read_animation(path), [str(path)], len(data))
    if anim is None:
        return
    assert_valid(anim)
    s = anim.surface
    if s is not None:
        assert np.array_equal(anim.faces, s.polygons.fans()[0])
        assert (s.polygons.degrees >= 3).all() and s.polygons.corners.max() < anim.n_vertices
        if s.has_texcoords:
            assert s.texcoords.dtype == np.float32 and np.isfinite(s.texcoords).all()
            assert s.corner_texcoords.shape == s.polygons.corners.shape
            # First-use order: each new entry is the next one.
            used, first = np.unique(s.corner_texcoords, return_index=True)
            assert np.array_equal(used, np.arange(len(s.texcoords))) and (np.diff(first) > 0).all()
        if s.has_materials:
            assert s.face_materials.max() < len(s.materials) and s.face_materials.min() >= -1


# ---------------------------------------------------------------- round trips

NAMES = st.text(st.characters(blacklist_categories=("Cs", "Cc", "Zl", "Zp")), min_size=1, max_size=8).map(
    str.strip).filter(bool)
FLOAT32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


@st.composite
def surfaces(draw) -> tuple[int, Surface]:
    """A random polygon soup over V vertices, maybe with UVs (shared or not) and material runs."""
    V = draw(st.integers(1, 12))
    degrees = draw(st.lists(st.integers(3, 7), min_size=1, max_size=12))
    corners = draw(st.lists(st.integers(0, V - 1), min_size=sum(degrees), max_size=sum(degrees)))
    offsets = np.concatenate([[0], np.cumsum(degrees)]).astype(np.int64)
    s = Surface(Polygons(offsets, np.array(corners, dtype=np.int64)))
    if draw(st.booleans()):
        N = draw(st.integers(1, 10))
        s.texcoords = np.array(draw(st.lists(st.tuples(FLOAT32, FLOAT32), min_size=N, max_size=N)),
                               dtype=np.float32).reshape(N, 2)
        s.corner_texcoords = np.array(draw(st.lists(st.integers(0, N - 1), min_size=len(corners),
                                                    max_size=len(corners))), dtype=np.int64)
    if draw(st.booleans()):
        s.materials = draw(st.lists(NAMES, min_size=1, max_size=3, unique=True))
        s.face_materials = np.array(draw(st.lists(st.integers(-1, len(s.materials) - 1),
                                                  min_size=len(degrees), max_size=len(degrees))), dtype=np.int64)
    s.mtllib = draw(st.none() | st.text("abc.-_/", min_size=1, max_size=6))
    return V, s


@SETTINGS
@given(case=surfaces(), seed=st.integers(0, 2**32 - 1))
def test_round_trip_random_polygon_soups(tmp_path, case, seed):
    V, s = case
    vertices = np.random.default_rng(seed).normal(size=(V, 3)).astype(np.float32)
    write_obj(tmp_path / "a.obj", vertices, None, s)
    mesh = read_obj_mesh(tmp_path / "a.obj")
    assert np.array_equal(mesh.vertices.astype(np.float32), vertices)
    assert np.array_equal(mesh.faces, s.polygons.fans()[0])
    back = mesh.surface
    if s.face_materials is not None and (s.face_materials < 0).all():
        s.face_materials, s.materials = None, []            # no material anywhere: no materials
    if back is None:            # plain triangles: the faces say it all
        assert s.polygons.is_triangles() and not s.has_texcoords and not s.has_materials
        return
    assert_same_surface(s, back)
    # Read back, the surface is in first-use order: from there writing and reading is a fixed point.
    write_obj(tmp_path / "b.obj", vertices, mesh.faces, back)
    write_obj(tmp_path / "c.obj", vertices, mesh.faces, read_obj_mesh(tmp_path / "b.obj").surface)
    assert (tmp_path / "b.obj").read_bytes() == (tmp_path / "c.obj").read_bytes()


def test_round_trip_is_a_fixed_point_after_one_read(tmp_path):
    s = Surface(Polygons.from_lists([[0, 1, 2, 3], [3, 2, 4]]), np.array([[0.5, 0.25], [0.1, 0.2]], np.float32),
                np.array([1, 0, 1, 0, 0, 1, 1]), ["a", "b"], np.array([1, 0]), "x.mtl")
    v = np.eye(5, 3, dtype=np.float32)
    write_obj(tmp_path / "a.obj", v, None, s)
    text = (tmp_path / "a.obj").read_text()
    assert text.splitlines() == ["# famc: 5 vertices, 2 faces", "mtllib x.mtl", "v 1 0 0", "v 0 1 0", "v 0 0 1",
                                 "v 0 0 0", "v 0 0 0", "vt 0.5 0.25", "vt 0.1 0.2", "usemtl b",
                                 "f 1/2 2/1 3/2 4/1", "usemtl a", "f 4/1 3/2 5/2"]
    back = read_obj_mesh(tmp_path / "a.obj").surface
    assert back.materials == ["b", "a"] and back.face_materials.tolist() == [0, 1]
    assert back.texcoords.tolist() == [[np.float32(0.1), np.float32(0.2)], [0.5, 0.25]]
    assert_same_surface(s, back)
    write_obj(tmp_path / "b.obj", v, None, back)
    write_obj(tmp_path / "c.obj", v, None, read_obj_mesh(tmp_path / "b.obj").surface)
    assert (tmp_path / "b.obj").read_bytes() == (tmp_path / "c.obj").read_bytes()


def test_sequence_round_trip(tmp_path):
    s = Surface(Polygons.from_lists([[0, 1, 2, 3], [0, 3, 4]]), np.array([[0, 0], [1, 0.5]], np.float32),
                np.array([0, 1, 0, 1, 0, 1, 1]), ["m"], np.array([-1, 0]), None)
    frames = np.random.default_rng(1).normal(size=(3, 5, 3)).astype(np.float32)
    paths = write_obj_sequence(str(tmp_path / "f_%03d.obj"), frames, s.polygons.fans()[0], s)
    assert len(paths) == 3
    anim = read_animation(str(tmp_path / "f_%03d.obj"))
    assert np.array_equal(anim.frames.astype(np.float32), frames)
    assert_same_surface(s, anim.surface)


def _sequence(tmp_path, second: bytes) -> str:
    _write(tmp_path, QUAD + b"vt 0 0\nvt 1 1\nusemtl a\nf 1/1 2/2 3/1 4/2\n", "f1.obj")
    _write(tmp_path, second, "f2.obj")
    return str(tmp_path / "f%d.obj")


@pytest.mark.parametrize("second, message", [
    (QUAD + b"vt 0 0\nvt 1 1\nusemtl a\nf 1/1 2/2 3/1\n", r"different connectivity .*: face 1 is \[1, 2, 3\], "
                                                         r"in frame 1 it is \[1, 2, 3, 4\]"),
    (QUAD + b"vt 0 0\nvt 1 1\nusemtl a\nf 2/1 3/2 4/1 1/2\n", r"face 1 is \[2, 3, 4, 1\], in frame 1 it is"),
    (QUAD + b"f 1 2 3 4\n", r"differs from frame 1 .*: texture coordinates missing, frame 1 has them"),
    (QUAD + b"vt 0 0\nvt 1 1\nusemtl a\nf 1/1 2/2 3/2 4/2\n", r"the texture coordinates of face 1 differ"),
    (QUAD + b"vt 0 0\nvt 1 1\nusemtl b\nf 1/1 2/2 3/1 4/2\n", r"face 1 has material 'b', in frame 1 'a'"),
    (QUAD + b"vt 0 0\nvt 1 1\nf 1/1 2/2 3/1 4/2\n", r"face 1 has material '\(none\)', in frame 1 'a'"),
])
def test_sequence_frames_must_agree(tmp_path, second, message):
    with pytest.raises(InputError, match=r"f2\.obj: frame 2 of the sequence .*" + message):
        read_animation(_sequence(tmp_path, second))


def test_sequence_accepts_the_same_uvs_in_another_vt_order(tmp_path):
    anim = read_animation(_sequence(tmp_path, QUAD + b"vt 1 1\nvt 0 0\nusemtl a\nf 1/2 2/1 3/2 4/1\n"))
    assert anim.n_frames == 2 and anim.surface.texcoords.tolist() == [[0, 0], [1, 1]]


# ---------------------------------------------------------------- the writer


def test_float32_text_is_shortest_and_exact():
    x = np.array([0.1, 1 / 3, 1e-40, -0.0, 3.4e38, 0.5, 1e-7, 123456.79], np.float32)
    text = float32_text(x)
    assert text[:4] == ["0.1", "0.33333334", "9.99995e-41", "-0"] and text[5] == "0.5"
    assert np.array_equal(np.array(text, dtype=np.float64).astype(np.float32).view(np.uint32), x.view(np.uint32))


@pytest.mark.parametrize("change, message", [
    (dict(polygons=Polygons(np.array([0, 3]), np.array([0, 1, 5]))), r"polygon corners span 0\.\.5, allowed 0\.\.3"),
    (dict(polygons=Polygons(np.array([0, 2]), np.array([0, 1]))), "grow by 3 or more"),
    (dict(corner_texcoords=np.array([0, 1, 2])), r"corner texture coordinates span 0\.\.2, allowed 0\.\.1"),
    (dict(texcoords=np.zeros((2, 2))), "finite float32"),
    (dict(texcoords=np.array([[0, np.nan], [0, 0]], np.float32)), "finite float32"),
    (dict(face_materials=np.array([1])), r"face materials span 1\.\.1, allowed -1\.\.0"),
    (dict(materials=["a\nb"]), r"material name 'a\\nb' must not .* line break"),
    (dict(materials=[" a"]), "must not start or end with white space"),
    (dict(mtllib=""), "mtllib '' must be a non-empty str"),
])
def test_writer_refuses_surfaces_it_cannot_write_faithfully(tmp_path, change, message):
    s = Surface(Polygons.from_lists([[0, 1, 2]]), np.zeros((2, 2), np.float32), np.array([0, 1, 0]), ["a"],
                np.array([0]), "m.mtl")
    for key, value in change.items():
        setattr(s, key, value)
    with pytest.raises(OutputError, match=message):
        write_obj(tmp_path / "x.obj", np.zeros((4, 3), np.float32), None, s)
    assert not (tmp_path / "x.obj").exists()


def test_writer_checks_faces_against_the_polygons(tmp_path):
    s = Surface(Polygons.from_lists([[0, 1, 2, 3]]))
    with pytest.raises(OutputError, match="not a triangulation of the surface.s polygons"):
        write_obj(tmp_path / "x.obj", np.zeros((4, 3), np.float32), np.array([[0, 1, 2], [1, 2, 3]]), s)
    write_obj(tmp_path / "x.obj", np.zeros((4, 3), np.float32), np.array([[0, 1, 2], [0, 2, 3]]), s)
    assert (tmp_path / "x.obj").read_text().endswith("\nf 1 2 3 4\n")


# ---------------------------------------------------------------- size


def test_large_quad_obj_with_uvs_reads_whole(tmp_path):
    """100 000 triangles' worth of quads with vt and usemtl read completely (the read's speed
    is a figure for a benchmark to print, not a timed test)."""
    n = 224
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    quads = np.stack([a, a + 1, a + n + 1, a + n], axis=1) + 1
    lines = ["v %d %d 0\n" % (k % n, k // n) for k in range(n * n)]
    lines += ["vt %g %g\n" % (k % n / n, k // n / n) for k in range(n * n)]
    for k, q in enumerate(quads.tolist()):
        if k % 5000 == 0:
            lines.append(f"usemtl m{k // 5000 % 3}\n")
        lines.append("f %d/%d %d/%d %d/%d %d/%d\n" % (q[0], q[0], q[1], q[1], q[2], q[2], q[3], q[3]))
    path = _write(tmp_path, "".join(lines))
    mesh = read_obj_mesh(path)
    assert mesh.surface.polygons.count == len(quads) and len(mesh.faces) == 2 * len(quads)
    assert mesh.surface.materials == ["m0", "m1", "m2"]
    assert np.array_equal(mesh.surface.polygons.corners, quads.ravel() - 1)
