"""Issue 16, timing: the frame rate from the input (MDD times, PC2 sampleRate, ``--fps``,
``encode(fps=)``) through the stream to every output, ``--frames`` offsets, refusals of
timing that is no timing, and ``famc-encode -o REC`` equal to the decoder's file.
"""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from famc.bitstream.fileio import OutputError
from famc.decoder.api import iter_frames
from famc.decoder.cli import main as decode_main
from famc.decoder.formats import output_files, write_animation, write_mdd, write_obj, write_pc2
from famc.decoder.formats.gltf_read import parse_glb, read_accessor
from famc.decoder.formats.pc2 import write_pc2_segments
from famc.encoder import encode
from famc.encoder.cli import build_parser
from famc.encoder.cli import main as encode_main
from famc.encoder.errors import InputError, OptionError
from famc.encoder.formats import read_animation, read_mdd, read_pc2
from famc.encoder.formats.reconstruction import stream_frame_rate, write_reconstruction
from famc.encoder.samples import make_sample

PC2_HEAD = struct.Struct("<12siiffi")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """rigid_parts (30 frames) as base.obj with a PC2 (sampleRate 1) and a 24 fps MDD."""
    d = tmp_path_factory.mktemp("timing")
    s = make_sample("rigid_parts")
    frames = s.frames.astype(np.float32)
    write_obj(d / "base.obj", frames[0], s.faces)
    write_pc2(d / "a.pc2", frames)
    write_mdd(d / "a24.mdd", frames, 24.0)
    return d


def _pc2_with(path, source, start: float, rate: float):
    """A copy of the PC2 ``source`` with the header's startFrame and sampleRate replaced."""
    data = bytearray(source.read_bytes())
    struct.pack_into("<ff", data, 20, start, rate)
    path.write_bytes(bytes(data))
    return path


def _mdd_with(path, source, times):
    """A copy of the MDD ``source`` with its frame times replaced."""
    data = bytearray(source.read_bytes())
    data[8:8 + 4 * len(times)] = np.asarray(times, ">f4").tobytes()
    path.write_bytes(bytes(data))
    return path


def _encode(capsys, *args: object) -> str:
    """Run famc-encode (no progress bar), assert success, return its standard error."""
    assert encode_main([str(a) for a in args]) == 0
    return capsys.readouterr().err


def _decode(capsys, stream, output, *more: str) -> str:
    assert decode_main(["-b", str(stream), "-o", str(output), *more]) == 0
    return capsys.readouterr().err


def _pc2_timing(path) -> tuple[float, float]:
    return PC2_HEAD.unpack_from(path.read_bytes())[3:5]


def _glb_keys(path) -> tuple[np.ndarray, list[str]]:
    gltf, blob = parse_glb(path.read_bytes())
    sampler = gltf["animations"][0]["samplers"][0]
    return read_accessor(gltf, blob, sampler["input"])[:, 0], gltf["meshes"][0]["extras"]["targetNames"]


def _numbers(names: list[str]) -> set[int]:
    """The frame numbers in glTF target names (``frame_0012``, ``frame_0012_res``, ...)."""
    return {int(n.split("_")[1]) for n in names}


@pytest.fixture(scope="module")
def stream24(files):
    """The 24 fps MDD encoded (segments of 8 frames), with its reconstruction as REC.mdd."""
    out = files / "s24.famc"
    assert encode_main(["-i", str(files / "base.obj"), "--cache", str(files / "a24.mdd"), "-b", str(out),
                        "--segment-frames", "8", "-o", str(files / "rec24.mdd"), "-q"]) == 0
    return out


def test_mdd_rate_reaches_every_output(files, stream24, capsys, tmp_path):
    assert iter_frames(stream24.read_bytes())[0].fps == 24.0
    err = _decode(capsys, stream24, tmp_path / "d.mdd")
    assert "at 24 fps" in err
    # The decoded MDD's times are the input's, bit for bit (float32 of k / 24).
    assert read_mdd(tmp_path / "d.mdd")[1].tobytes() == read_mdd(files / "a24.mdd")[1].tobytes()
    _decode(capsys, stream24, tmp_path / "d.pc2")
    assert _pc2_timing(tmp_path / "d.pc2") == (0.0, 1.0)        # PC2 counts frames: no rate field
    _decode(capsys, stream24, tmp_path / "d.glb")
    keys, names = _glb_keys(tmp_path / "d.glb")
    assert np.array_equal(keys, (np.arange(30) / 24.0).astype(np.float32))
    assert _numbers(names) <= set(range(1, 30)) and 29 in _numbers(names)


def test_a_pc2_records_no_rate_and_the_outputs_play_at_25(files, capsys, tmp_path):
    out = tmp_path / "p.famc"
    err = _encode(capsys, "-i", files / "base.obj", "--cache", files / "a.pc2", "-b", out,
                  "-o", tmp_path / "rec.pc2")
    assert "timing: 25 fps assumed (the input records no frame rate" in err
    assert iter_frames(out.read_bytes())[0].fps is None
    assert "at 25 fps (the stream records no rate)" in _decode(capsys, out, tmp_path / "d.mdd")
    np.testing.assert_array_equal(read_mdd(tmp_path / "d.mdd")[1], (np.arange(30) / 25.0).astype(np.float32))
    # -o REC.pc2 is the decoder's PC2, byte for byte (header and positions).
    _decode(capsys, out, tmp_path / "d.pc2")
    assert (tmp_path / "rec.pc2").read_bytes() == (tmp_path / "d.pc2").read_bytes()


def test_pc2_sample_rate_and_start_frame(files, capsys, tmp_path):
    half = _pc2_with(tmp_path / "half.pc2", files / "a.pc2", 10.0, 0.5)
    frames, start, rate = read_pc2(half)
    assert (start, rate) == (10.0, 0.5)
    out = tmp_path / "h.famc"
    err = _encode(capsys, "-i", files / "base.obj", "--cache", half, "-b", out)
    # Two samples per frame of a 25 fps scene: 50 samples per second; the start cannot be kept.
    assert "timing: 50 fps (from the input); the input starts at frame 10, which the stream does not keep" in err
    assert iter_frames(out.read_bytes())[0].fps == 50.0
    _decode(capsys, out, tmp_path / "d.pc2")
    assert _pc2_timing(tmp_path / "d.pc2") == (0.0, 1.0)
    mdd = _mdd_with(tmp_path / "late.mdd", files / "a24.mdd", (np.arange(30) + 48) / 24.0)
    anim = read_animation(files / "base.obj", mdd)
    assert anim.fps == 24.0 and anim.start_frame == 48.0


def test_fps_replaces_the_input_timing(files, capsys, tmp_path):
    out = tmp_path / "f.famc"
    err = _encode(capsys, "-i", files / "base.obj", "--cache", files / "a24.mdd", "-b", out, "--fps", "30")
    assert "timing: 30 fps (--fps)" in err
    assert iter_frames(out.read_bytes())[0].fps == 30.0
    _decode(capsys, out, tmp_path / "d.mdd")
    np.testing.assert_array_equal(read_mdd(tmp_path / "d.mdd")[1], (np.arange(30) / 30.0).astype(np.float32))
    # With --fps the file's own timing is not read: a broken header does not stop the encode.
    bad = _pc2_with(tmp_path / "bad.pc2", files / "a.pc2", math.nan, 0.0)
    assert read_animation(files / "base.obj", bad, fps=29.97, check_timing=True).fps == 29.97
    backwards = _mdd_with(tmp_path / "back.mdd", files / "a24.mdd", -np.arange(30.0))
    assert read_animation(files / "base.obj", backwards, fps=12, check_timing=True).fps == 12.0


def test_encode_api_records_fps():
    s = make_sample("single_triangle")
    assert stream_frame_rate(encode(s.frames, s.faces, fps=12.5)) == 12.5
    assert stream_frame_rate(encode(s.frames, s.faces)) is None
    for bad in (0, -1.0, math.nan, math.inf, 2e6, "fast", True):
        with pytest.raises(OptionError, match="fps must be a frame rate in 0.001..1000000"):
            encode(s.frames, s.faces, fps=bad)


def test_frames_keep_the_original_numbers(stream24, capsys, tmp_path):
    data = stream24.read_bytes()
    full = tmp_path / "full.pc2"
    _decode(capsys, stream24, full)
    a, b = 6, 11                                                 # across the first two segments
    assert "frames 6:11 of 30 at 24 fps" in _decode(capsys, stream24, tmp_path / "r.pc2", "--frames", f"{a}:{b}")
    assert _pc2_timing(tmp_path / "r.pc2") == (float(a), 1.0)
    np.testing.assert_array_equal(read_pc2(tmp_path / "r.pc2")[0], read_pc2(full)[0][a:b])
    _decode(capsys, stream24, tmp_path / "r.mdd", "--frames", f"{a}:{b}")
    frames, times = read_mdd(tmp_path / "r.mdd")
    np.testing.assert_array_equal(times, (np.arange(a, b) / 24.0).astype(np.float32))
    np.testing.assert_array_equal(frames, read_pc2(full)[0][a:b])
    _decode(capsys, stream24, tmp_path / "r.glb", "--frames", f"{a}:{b}")
    keys, names = _glb_keys(tmp_path / "r.glb")
    np.testing.assert_array_equal(keys, (np.arange(a, b) / 24.0).astype(np.float32))
    assert _numbers(names) <= set(range(a + 1, b)) and b - 1 in _numbers(names)   # the base is frame a
    _decode(capsys, stream24, tmp_path / "seq" / "f%04d.obj", "--frames", f"{a}:{b}")
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == [f"f{k:04d}.obj" for k in range(a + 1, b + 1)]
    assert "frame 7 (1 of the 5 written)" in (tmp_path / "seq" / "f0007.obj").read_text().splitlines()[0]
    _decode(capsys, stream24, str(tmp_path / "dir") + "/", "--frames", f"{a}:")
    assert sorted(p.name for p in (tmp_path / "dir").iterdir())[0] == "frame_0007.obj"
    assert len(list((tmp_path / "dir").iterdir())) == 30 - a
    # The whole animation is numbered from 1 as before.
    assert output_files(str(tmp_path / "all") + "/", 30)[0].endswith("frame_0001.obj")
    assert iter_frames(data, (a, b))[0].first_frame == a


def test_rec_mdd_equals_the_decoded_file(files, stream24, capsys, tmp_path):
    _decode(capsys, stream24, tmp_path / "d.mdd")
    assert (files / "rec24.mdd").read_bytes() == (tmp_path / "d.mdd").read_bytes()


@pytest.mark.parametrize("start, rate, message", [
    (0.0, 0.0, r"sampleRate is 0 frames per sample; it must be positive"),
    (0.0, -1.0, r"sampleRate is -1 frames per sample"),
    (0.0, math.nan, r"sampleRate is nan"),
    (math.inf, 1.0, r"startFrame is inf, not a frame number"),
    (0.0, 1e-9, r"outside 0.001..1000000"),
])
def test_bad_pc2_timing_is_refused(files, tmp_path, start, rate, message):
    bad = _pc2_with(tmp_path / "bad.pc2", files / "a.pc2", start, rate)
    with pytest.raises(InputError, match=message) as info:
        read_animation(files / "base.obj", bad, check_timing=True)
    text = str(info.value)
    assert "\n" not in text and text.startswith(str(bad)) and "--fps" in text
    # Readers that need only the positions (famc-metrics, famc-segment) get no rate instead.
    assert read_animation(files / "base.obj", bad).fps is None


@pytest.mark.parametrize("times, message", [
    (np.r_[0.0, 2.0, np.arange(2, 30)] / 24, r"do not increase: frame 3 is at"),
    (np.zeros(30), r"do not increase"),
    (-np.arange(30) / 24, r"do not increase"),
    (np.r_[np.arange(15), np.arange(15, 30) * 2.0] / 24, r"not evenly spaced"),
    (np.r_[np.arange(29) / 24, np.nan], r"frame 30 has the time nan s"),
    (np.arange(30) * 1e30, r"frames per second, outside 0.001..1000000"),
])
def test_bad_mdd_times_are_refused(files, tmp_path, times, message):
    bad = _mdd_with(tmp_path / "bad.mdd", files / "a24.mdd", times)
    with pytest.raises(InputError, match=message) as info:
        read_animation(files / "base.obj", bad, check_timing=True)
    text = str(info.value)
    assert "\n" not in text and text.startswith(str(bad)) and "give --fps" in text
    assert read_animation(files / "base.obj", bad).fps is None


def test_bad_timing_on_the_command_line(files, capsys, tmp_path):
    out = tmp_path / "x.famc"
    bad = _pc2_with(tmp_path / "zero.pc2", files / "a.pc2", 0.0, 0.0)
    assert encode_main(["-i", str(files / "base.obj"), "--cache", str(bad), "-b", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "zero.pc2: PC2 sampleRate is 0" in err[0]
    for value in ("0", "-25", "nan", "inf", "1e7"):
        assert encode_main(["--sample", "single_triangle", "-b", str(out), "--fps", value]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--fps must be a frame rate in 0.001..1000000" in err[0]
    assert not out.exists()


def test_rec_is_checked_before_any_work(files, capsys, tmp_path):
    out = tmp_path / "x.famc"
    before = (files / "a.pc2").read_bytes()
    base = ["-i", str(files / "base.obj"), "--cache", str(files / "a.pc2"), "-b", str(out)]
    assert encode_main(base + ["-o", str(files / "a.pc2")]) == 1
    assert "is the same file as input" in capsys.readouterr().err
    assert (files / "a.pc2").read_bytes() == before and not out.exists()
    assert encode_main(base + ["-o", str(out)]) == 1                    # a .famc is no reconstruction
    assert encode_main(base + ["-o", str(tmp_path / "r.glb")]) == 1
    err = capsys.readouterr().err
    assert "writes the reconstruction as a .pc2 or .mdd" in err and "famc-decode -b" in err
    assert encode_main(base[:-1] + [str(tmp_path / "r.pc2"), "-o", str(tmp_path / "r.pc2")]) == 1
    assert "are the same file" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "r.pc2").exists()


@pytest.mark.parametrize("fps", [None, 24.0, 29.97])
def test_the_encoder_writers_equal_the_decoder_writers(tmp_path, fps):
    frames = np.random.default_rng(3).normal(size=(5, 7, 3)).astype(np.float32)
    faces = np.array([[0, 1, 2]])
    for ext in (".pc2", ".mdd"):
        write_reconstruction(tmp_path / f"enc{ext}", frames, fps)
        write_animation(tmp_path / f"dec{ext}", frames, faces, fps=fps)
        assert (tmp_path / f"enc{ext}").read_bytes() == (tmp_path / f"dec{ext}").read_bytes()
    write_pc2_segments(tmp_path / "seg.pc2", 5, 7, [frames[:2], frames[2:]], start_frame=40)
    write_pc2(tmp_path / "one.pc2", frames, start_frame=40)
    assert (tmp_path / "seg.pc2").read_bytes() == (tmp_path / "one.pc2").read_bytes()
    assert _pc2_timing(tmp_path / "one.pc2") == (40.0, 1.0)


def test_writers_refuse_timing_they_cannot_write(tmp_path):
    frames = np.zeros((3, 2, 3), np.float32)
    with pytest.raises(OutputError, match="finite startFrame and a positive sampleRate"):
        write_pc2(tmp_path / "x.pc2", frames, start_frame=math.nan)
    with pytest.raises(OutputError, match="do not increase in float32 seconds"):
        write_mdd(tmp_path / "x.mdd", frames, 1e6, first_frame=2**40)
    with pytest.raises(OutputError, match="first_frame must be a frame number"):
        output_files(str(tmp_path / "f%04d.obj"), 3, -1)
    assert not list(tmp_path.iterdir())


def test_help_says_the_default_rate():
    text = " ".join(build_parser().format_help().split())
    assert "--fps" in text and "else 25" in text and "every output plays at 25 fps" in text
