"""OBJ sequences: printf patterns, directories in natural order, consistency checks."""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream.fileio import OutputError
from famc.decoder.formats import write_animation, write_obj, write_obj_sequence
from famc.decoder.formats.obj import _sequence_pattern
from famc.encoder.errors import InputError
from famc.encoder.formats import read_animation
from famc.encoder.formats.sequence import is_pattern, natural_key, sequence_files

TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def _frames(n: int, v: int = 4) -> np.ndarray:
    return np.random.default_rng(n).normal(size=(n, v, 3)).astype(np.float32)


def test_pattern_roundtrip_numbered_from_one(tmp_path):
    frames = _frames(5)
    paths = write_obj_sequence(str(tmp_path / "seq" / "f%04d.obj"), frames, TETRA_F)
    assert [p.rsplit("/", 1)[1] for p in paths] == [f"f{i:04d}.obj" for i in range(1, 6)]
    anim = read_animation(str(tmp_path / "seq" / "f%04d.obj"))
    assert np.array_equal(anim.frames.astype(np.float32), frames) and np.array_equal(anim.faces, TETRA_F)
    assert anim.source.endswith("(5 files)")


def test_pattern_starts_at_first_existing_index(tmp_path):
    frames = _frames(3)
    for t, n in enumerate((7, 8, 9)):
        write_obj(tmp_path / f"m_{n}.obj", frames[t], TETRA_F)
    (tmp_path / "m_x.obj").write_text("not a frame")         # does not render the pattern
    (tmp_path / "m_007.obj").write_text("not a frame either")  # %d never renders 007
    files = sequence_files(str(tmp_path / "m_%d.obj"))
    assert [f.rsplit("/", 1)[1] for f in files] == ["m_7.obj", "m_8.obj", "m_9.obj"]
    assert np.array_equal(read_animation(str(tmp_path / "m_%d.obj")).frames.astype(np.float32), frames)


def test_pattern_gap_is_an_error(tmp_path):
    frames = _frames(4)
    for n in (1, 2, 4):
        write_obj(tmp_path / f"{n:03d}.obj", frames[n - 1], TETRA_F)
    with pytest.raises(InputError, match=r"frames 1..2 exist but .*003\.obj' is missing .*\(4..4\)"):
        read_animation(str(tmp_path / "%03d.obj"))


@pytest.mark.parametrize("pattern, message", [
    ("a%d_%d.obj", "exactly one integer conversion"),
    ("a%s%d.obj", "exactly one integer conversion"),
    ("a%d.obj%", "exactly one integer conversion"),
])
def test_bad_patterns(tmp_path, pattern, message):
    with pytest.raises(InputError, match=message):
        read_animation(str(tmp_path / pattern))


def test_pattern_errors_missing_dir_and_no_match(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_animation(str(tmp_path / "nowhere" / "%d.obj"))
    with pytest.raises(InputError, match="no file matches"):
        read_animation(str(tmp_path / "%d.obj"))
    with pytest.raises(InputError, match="frame number must be in the file name"):
        read_animation(str(tmp_path / "d%d" / "x.obj"))


def test_percent_literal_and_detection():
    assert is_pattern("out/%04d.obj") and is_pattern("a%%%d.obj")
    assert not is_pattern("100%%.obj") and not is_pattern("plain.obj")


def test_directory_natural_order(tmp_path):
    frames = _frames(12)
    for t in range(12):   # frame2 must come before frame10
        write_obj(tmp_path / f"frame{t + 1}.obj", frames[t], TETRA_F)
    (tmp_path / "notes.txt").write_text("ignored")
    anim = read_animation(tmp_path)
    assert np.array_equal(anim.frames.astype(np.float32), frames)
    assert sorted(["b10", "b2", "a1", "B3"], key=natural_key) == ["a1", "b2", "B3", "b10"]


def test_empty_directory(tmp_path):
    with pytest.raises(InputError, match="holds no .obj files"):
        read_animation(tmp_path)


def test_vertex_count_differs_names_frame(tmp_path):
    frames = _frames(3, v=5)
    write_obj_sequence(str(tmp_path / "%02d.obj"), frames[:2], TETRA_F)
    write_obj(tmp_path / "03.obj", frames[2, :4], TETRA_F)
    with pytest.raises(InputError, match=r"03\.obj: frame 3 of the sequence has 4 vertices, "
                                         r"frame 1 .* has 5"):
        read_animation(str(tmp_path / "%02d.obj"))


def test_faces_differ_names_frame_and_face(tmp_path):
    frames = _frames(3)
    write_obj_sequence(str(tmp_path / "%d.obj"), frames, TETRA_F)
    write_obj(tmp_path / "2.obj", frames[1], TETRA_F[[0, 1, 3, 2]])
    with pytest.raises(InputError, match=r"2\.obj: frame 2 .*different connectivity.*face 3 is "
                                         r"\[2, 3, 4\], in frame 1 it is \[1, 4, 3\]"):
        read_animation(str(tmp_path / "%d.obj"))
    write_obj(tmp_path / "2.obj", frames[1], TETRA_F[:3])
    with pytest.raises(InputError, match="3 faces, frame 1 has 4"):
        read_animation(str(tmp_path / "%d.obj"))


def test_write_animation_sequences(tmp_path):
    frames = _frames(3)
    paths = write_animation(str(tmp_path / "out") + "/", frames, TETRA_F)
    assert [p.rsplit("/", 1)[1] for p in paths] == ["frame_0001.obj", "frame_0002.obj",
                                                    "frame_0003.obj"]
    assert np.array_equal(read_animation(tmp_path / "out").frames.astype(np.float32), frames)
    write_animation(str(tmp_path / "p_%d.obj"), frames, TETRA_F)
    assert np.array_equal(read_animation(str(tmp_path / "p_%d.obj")).frames.astype(np.float32), frames)
    with pytest.raises(OutputError, match="must be of .obj files"):
        write_animation(str(tmp_path / "p_%d.pc2"), frames, TETRA_F)
    with pytest.raises(OutputError, match="exactly one integer conversion"):
        write_obj_sequence(str(tmp_path / "q_%d_%d.obj"), frames, TETRA_F)


def test_directory_names_widen_for_long_sequences(tmp_path):
    assert _sequence_pattern(str(tmp_path), 10000).endswith("frame_%05d.obj")
    assert _sequence_pattern(str(tmp_path), 9999).endswith("frame_%04d.obj")
