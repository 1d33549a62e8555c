"""OBJ reading and writing: variants of the format, round trips and bad inputs."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from famc.bitstream.fileio import OutputError
from famc.decoder.formats import write_animation, write_obj
from famc.encoder.errors import InputError
from famc.encoder.formats import read_animation, read_obj, validate_animation

TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)


def _write(tmp_path, text: str | bytes, name: str = "m.obj"):
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


def test_plain_obj(tmp_path):
    p = _write(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    v, f = read_obj(p)
    assert v.dtype == np.float64 and f.dtype == np.int64
    np.testing.assert_array_equal(v, TETRA_V)
    np.testing.assert_array_equal(f, TETRA_F)


def test_slash_forms_comments_and_ignored_statements(tmp_path):
    text = ("# a comment\nmtllib m.mtl\no thing\n\n"
            "v 0 0 0\nv 1 0 0 1.0\nvt 0 0\nvt 1 0\nvn 0 0 1\n  v 0 1 0\nv 0 0 1 0.5 0.5 0.5\n"
            "g group\ns off\nusemtl red\n"
            "f 1/1 3/2 2/1\nf 1/2 2/1 4/2\nf\t1/1/1 4/2/1 3/1/1\nf 2/1 3/1/1 4/2\n")
    v, f = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(v, TETRA_V)
    np.testing.assert_array_equal(f, TETRA_F)


def test_negative_indices_are_relative_to_vertices_so_far(tmp_path):
    # The first face is written before vertex 4 exists: -1 there means vertex 3.
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -1 -2\nv 0 0 1\nf -4 -3 -1\nf 1 -1 3\nf -3 -2//1 -1\n"
    _, f = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(f, TETRA_F)


@pytest.mark.parametrize("newline", [b"\r\n", b"\r", b"\n"])
def test_line_endings(tmp_path, newline):
    lines = [b"v 0 0 0", b"v 1 0 0", b"v 0 1 0", b"v 0 0 1", b"f 1 3 2", b"f 1 2 4", b"f 1 4 3",
             b"f 2 3 4"]
    v, f = read_obj(_write(tmp_path, newline.join(lines) + newline))
    np.testing.assert_array_equal(v, TETRA_V)
    np.testing.assert_array_equal(f, TETRA_F)


def test_two_vertex_face_rejected(tmp_path):
    with pytest.raises(InputError, match=r":3: face is only 2"):
        read_obj(_write(tmp_path, "v 0 0 0\nv 1 0 0\nf 1 2\n"))


@pytest.mark.parametrize("face, why", [("f 1 2 5", "the file has 4 vertices"),
                                       ("f 0 1 2", "0 is not a valid"),
                                       ("f 1 2 -5", "only 4 vertices are defined")])
def test_out_of_range_index(tmp_path, face, why):
    p = _write(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n" + face + "\n")
    with pytest.raises(InputError, match=rf":6: face vertex index -?\d+ is out of range: {why}"):
        read_obj(p)


@pytest.mark.parametrize("text, message", [
    ("", "the file is empty"),
    ("  \n\n", "the file is empty"),
    ("# only a comment\nf 1 2 3\n", "no vertices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("v 0 0\nf 1 1 1\n", r":1: vertex statement has 2 coordinate"),
    ("v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", r":2: vertex coordinate 'x' is not a number"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 c\n", r":4: face vertex index 'c' is not an integer"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n", r":4: .* out of range: the file has 3"),
    ("v 0 0 0\nv\nv 0 1 0\nf 1 2 3\n", r":2: vertex statement has 0 coordinate"),
])
def test_bad_obj(tmp_path, text, message):
    with pytest.raises(InputError, match=message):
        read_obj(_write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_obj(tmp_path / "absent.obj")


def test_nan_vertex_reported_with_frame_and_vertex(tmp_path):
    p = _write(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\n")
    with pytest.raises(InputError, match=r"frame 1 of 1, vertex 3 .*non-finite.*1 vertex"):
        read_animation(p)


def test_single_obj_is_one_frame(tmp_path):
    write_obj(tmp_path / "t.obj", TETRA_V.astype(np.float32), TETRA_F)
    a = read_animation(tmp_path / "t.obj")
    assert a.frames.shape == (1, 4, 3) and a.frames.dtype == np.float64 and a.fps is None
    np.testing.assert_array_equal(a.faces, TETRA_F)


finite32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(v=hnp.arrays(np.float32, st.tuples(st.integers(3, 40), st.just(3)), elements=finite32),
       seed=st.integers(0, 2**32 - 1), n_faces=st.integers(1, 60))
def test_obj_roundtrip_float32_exact(tmp_path_factory, v, seed, n_faces):
    faces = np.random.default_rng(seed).integers(0, len(v), size=(n_faces, 3))
    path = tmp_path_factory.mktemp("obj") / "r.obj"
    write_obj(path, v, faces)
    v2, f2 = read_obj(path)
    assert np.array_equal(v2.astype(np.float32), v)      # %.9g round-trips float32 exactly
    assert np.array_equal(f2, faces)


@settings(max_examples=20, deadline=None)
@given(v=hnp.arrays(np.float64, (5, 3), elements=st.floats(allow_nan=False, allow_infinity=False)))
def test_obj_roundtrip_float64_exact(tmp_path_factory, v):
    path = tmp_path_factory.mktemp("obj64") / "r.obj"
    write_obj(path, v, TETRA_F)
    assert np.array_equal(read_obj(path)[0], v)


def test_write_obj_rejects_bad_faces(tmp_path):
    with pytest.raises(OutputError, match="face indices span 1..4, the mesh has 4 vertices"):
        write_obj(tmp_path / "x.obj", TETRA_V, TETRA_F + 1)
    with pytest.raises(OutputError, match="integer"):
        write_obj(tmp_path / "x.obj", TETRA_V, TETRA_F.astype(float))
    assert not (tmp_path / "x.obj").exists()


def test_write_animation_single_obj_refuses_many_frames(tmp_path):
    frames = np.stack([TETRA_V, TETRA_V + 1])
    with pytest.raises(OutputError, match=r"has 2; use a pattern such as '.*a_%04d\.obj'"):
        write_animation(tmp_path / "a.obj", frames, TETRA_F)
    with pytest.raises(OutputError, match="unsupported output extension '.ply'"):
        write_animation(tmp_path / "a.ply", frames, TETRA_F)


@pytest.mark.parametrize("frames, faces, message", [
    (np.zeros((4, 3)), TETRA_F, r"shape \(F, V, 3\).*frames\[None\]"),
    (np.zeros((0, 4, 3)), TETRA_F, "at least one"),
    (np.zeros((1, 4, 3), dtype=complex), TETRA_F, "real numbers"),
    (np.zeros((1, 4, 3)), TETRA_F.astype(float), "integer vertex indices"),
    (np.zeros((1, 4, 3)), np.zeros((2, 4), dtype=int), r"\(T, 3\).*triangulate"),
    (np.zeros((1, 4, 3)), np.zeros((0, 3), dtype=int), "no faces"),
    (np.zeros((1, 4, 3)), np.array([[0, 1, 4]]), r"face 0 \(0-based\) is \[0, 1, 4\]"),
    (np.zeros((1, 4, 3)), np.array([[0, -1, 2]]), "out of range 0..3"),
])
def test_validate_animation_rejects(frames, faces, message):
    with pytest.raises(InputError, match=message):
        validate_animation(frames, faces)


def test_validate_animation_reports_first_bad_frame_and_vertex():
    frames = np.zeros((5, 4, 3))
    frames[3, 2, 1] = np.inf
    frames[4, 0, 0] = np.nan
    with pytest.raises(InputError, match=r"frame 4 of 5, vertex 3 .*2 vertex position\(s\)"):
        validate_animation(frames, TETRA_F)


def test_validate_animation_normalises_dtypes():
    frames, faces = validate_animation(np.zeros((2, 4, 3), dtype=np.float32),
                                       TETRA_F.astype(np.uint16))
    assert frames.dtype == np.float64 and faces.dtype == np.int64
    assert frames.flags.c_contiguous and faces.flags.c_contiguous
