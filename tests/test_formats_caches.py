"""PC2 and MDD point caches: round trips against the writers, header validation."""
from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from famc.bitstream.fileio import OutputError
from famc.decoder.formats import write_animation, write_mdd, write_pc2
from famc.encoder.errors import InputError
from famc.encoder.formats import read_animation, read_mdd, read_pc2
from famc.encoder.formats.mdd import mdd_fps

TETRA_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])

# Any float32 bit pattern except NaN/inf: the caches must carry them bit for bit.
frames32 = hnp.arrays(np.float32, st.tuples(st.integers(1, 6), st.integers(1, 30), st.just(3)),
                      elements=st.floats(width=32, allow_nan=False, allow_infinity=False))


@settings(max_examples=40, deadline=None)
@given(frames=frames32, start=st.floats(-1e3, 1e3, width=32), step=st.floats(0.125, 10, width=32))
def test_pc2_roundtrip(tmp_path_factory, frames, start, step):
    path = tmp_path_factory.mktemp("pc2") / "a.pc2"
    write_pc2(path, frames, start, step)
    back, start2, step2 = read_pc2(path)
    assert back.dtype == np.float32 and back.dtype.isnative
    assert np.array_equal(back, frames) and (start2, step2) == (start, step)
    assert path.stat().st_size == 32 + frames.size * 4


@settings(max_examples=40, deadline=None)
@given(frames=frames32, fps=st.sampled_from([24.0, 25.0, 29.97, 30.0, 60.0]))
def test_mdd_roundtrip(tmp_path_factory, frames, fps):
    path = tmp_path_factory.mktemp("mdd") / "a.mdd"
    write_mdd(path, frames, fps)
    back, times = read_mdd(path)
    assert back.dtype == np.float32 and np.array_equal(back, frames)
    np.testing.assert_allclose(times, np.arange(len(frames)) / fps, rtol=1e-6)
    assert mdd_fps(times) == (fps if len(frames) > 1 else None)


def test_mdd_with_rest_pose_drops_it(tmp_path):
    frames = np.arange(2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)
    rest = np.full((4, 3), -7, dtype=np.float32)
    path = tmp_path / "rest.mdd"
    path.write_bytes(struct.pack(">ii", 2, 4) + np.array([0, 0.04], ">f4").tobytes()
                     + frames.astype(">f4").tobytes() + rest.astype(">f4").tobytes())
    back, times = read_mdd(path)
    assert np.array_equal(back, frames) and len(times) == 2


def _pc2_bytes(magic=b"POINTCACHE2\0", version=1, points=4, samples=2, payload=None):
    data = np.zeros((samples, points, 3), "<f4") if payload is None else payload
    return struct.pack("<12siiffi", magic, version, points, 0.0, 1.0, samples) + data.tobytes()


@pytest.mark.parametrize("raw, message", [
    (b"", "the file is empty"),
    (b"POINTCACHE2\0\1\0", r"truncated PC2 header: 14 bytes"),
    (_pc2_bytes(magic=b"POINTCACHE3\0"), r"not a PC2 file: magic b'POINTCACHE3\\x00'"),
    (_pc2_bytes(version=2), "PC2 version 2 is not supported"),
    (_pc2_bytes(points=0, payload=np.zeros(0, "<f4")), "numPoints=0"),
    (_pc2_bytes()[:-5], r"truncated: header says 2 frames x 4 vertices = 128 bytes, the file has 123"),
    (_pc2_bytes() + b"\0" * 12, r"has trailing data: .* 128 bytes, the file has 140"),
])
def test_bad_pc2(tmp_path, raw, message):
    path = tmp_path / "bad.pc2"
    path.write_bytes(raw)
    with pytest.raises(InputError, match=message):
        read_pc2(path)


@pytest.mark.parametrize("raw, message", [
    (b"", "the file is empty"),
    (b"\0\0\0\2", "truncated MDD header"),
    (struct.pack("<ii", 2, 4) + b"\0" * 104, "written little endian; MDD is big endian"),
    (struct.pack(">ii", 0, 4), "frames=0"),
    (struct.pack(">ii", 2, 4) + b"\0" * 50, r"truncated: header says 2 frames x 4 vertices = 112 "
                                            r"bytes \(160 with a rest pose\), the file has 58"),
])
def test_bad_mdd(tmp_path, raw, message):
    path = tmp_path / "bad.mdd"
    path.write_bytes(raw)
    with pytest.raises(InputError, match=message):
        read_mdd(path)


def test_read_animation_obj_plus_cache(tmp_path):
    (tmp_path / "m.obj").write_text(TETRA_OBJ)
    frames = np.random.default_rng(1).normal(size=(3, 4, 3)).astype(np.float32)
    write_pc2(tmp_path / "a.pc2", frames)
    write_mdd(tmp_path / "a.mdd", frames, fps=30.0)
    for cache, fps in (("a.pc2", None), ("a.mdd", 30.0)):
        anim = read_animation(tmp_path / "m.obj", tmp_path / cache)
        assert anim.frames.dtype == np.float64 and np.array_equal(anim.frames, frames)
        assert np.array_equal(anim.faces, TETRA_F) and anim.fps == fps
        assert anim.source.endswith(cache) and anim.n_frames == 3 and anim.n_vertices == 4


def test_vertex_count_mismatch_between_obj_and_cache(tmp_path):
    (tmp_path / "m.obj").write_text(TETRA_OBJ)
    write_pc2(tmp_path / "a.pc2", np.zeros((2, 5, 3), np.float32))
    with pytest.raises(InputError, match=r"has 4 vertices but the cache .* has 5"):
        read_animation(tmp_path / "m.obj", tmp_path / "a.pc2")


def test_nan_in_cache_names_frame_and_vertex(tmp_path):
    (tmp_path / "m.obj").write_text(TETRA_OBJ)
    frames = np.zeros((3, 4, 3), np.float32)
    frames[2, 1, 0] = np.nan
    write_pc2(tmp_path / "a.pc2", frames)
    with pytest.raises(InputError, match=r"frame 3 of 3, vertex 2 "):
        read_animation(tmp_path / "m.obj", tmp_path / "a.pc2")


def test_cache_without_mesh_and_unknown_formats(tmp_path):
    write_pc2(tmp_path / "a.pc2", np.zeros((2, 4, 3), np.float32))
    with pytest.raises(InputError, match="holds positions but no triangles.*--cache"):
        read_animation(tmp_path / "a.pc2")
    with pytest.raises(InputError, match="unsupported input"):
        read_animation(tmp_path / "a.ply")
    (tmp_path / "m.obj").write_text(TETRA_OBJ)
    with pytest.raises(InputError, match="unsupported extension '.abc'"):
        read_animation(tmp_path / "m.obj", tmp_path / "a.abc")


def test_write_animation_caches(tmp_path):
    frames = np.random.default_rng(2).normal(size=(4, 5, 3)).astype(np.float32)
    assert write_animation(tmp_path / "o.pc2", frames, TETRA_F) == [str(tmp_path / "o.pc2")]
    write_animation(tmp_path / "o.mdd", frames, TETRA_F, fps=24)
    assert np.array_equal(read_pc2(tmp_path / "o.pc2")[0], frames)
    back, times = read_mdd(tmp_path / "o.mdd")
    assert np.array_equal(back, frames) and mdd_fps(times) == 24.0


@pytest.mark.parametrize("frames", [np.zeros((0, 4, 3)), np.zeros((4, 3)), np.zeros((2, 4, 2))])
def test_writers_reject_bad_shapes(tmp_path, frames):
    for writer, name in ((write_pc2, "x.pc2"), (write_mdd, "x.mdd")):
        with pytest.raises(OutputError, match=r"\(F, V, 3\)"):
            writer(tmp_path / name, frames)
    with pytest.raises(OutputError, match="fps must be a positive number"):
        write_mdd(tmp_path / "x.mdd", np.zeros((1, 1, 3)), fps=0)
    assert not list(tmp_path.iterdir())
