"""A point cache encoded from disk, a block of frames at a time, gives the in-memory stream
(issue 15, item 3: long captures in bounded memory)."""
from __future__ import annotations

import numpy as np
import pytest

from famc.decoder.formats import write_mdd, write_obj, write_pc2
from famc.encoder import framesource, pipeline, segment_coding
from famc.encoder.cli import main as encode_main
from famc.encoder.config import EncoderConfig
from famc.encoder.errors import InputError
from famc.encoder.formats import open_animation, read_animation
from famc.encoder.framesource import CacheFrames, GridFrames, as_source
from famc.encoder.samples import make_sample


@pytest.fixture
def capture(tmp_path):
    """A built-in sample written as OBJ + PC2 (and MDD), with its frames in memory."""
    s = make_sample("articulated_chain")
    obj, pc2, mdd = (str(tmp_path / f"chain.{e}") for e in ("obj", "pc2", "mdd"))
    write_obj(obj, s.frames[0], s.faces)
    write_pc2(pc2, s.frames)
    write_mdd(mdd, s.frames, fps=30.0)
    return obj, pc2, mdd


def _small_blocks(monkeypatch, V: int, frames: int = 5) -> None:
    """Blocks of ``frames`` frames: every frame-by-frame pass crosses block boundaries."""
    monkeypatch.setattr(framesource, "BLOCK_VALUES", 3 * V * frames)


@pytest.mark.parametrize("cache", [1, 2], ids=["pc2", "mdd"])
def test_streamed_encode_is_the_in_memory_encode(capture, monkeypatch, cache):
    obj, cache = capture[0], capture[cache]
    whole = read_animation(obj, cache)
    expected = pipeline.encode_animation(whole.frames, whole.faces, EncoderConfig(jobs=1))
    opened = open_animation(obj, cache)
    assert isinstance(opened.frames, CacheFrames) and opened.frames.shape == whole.frames.shape
    _small_blocks(monkeypatch, whole.n_vertices)
    got = pipeline.encode_animation(opened.frames, opened.faces, EncoderConfig(jobs=1))
    assert got.data == expected.data and got.md5 == expected.md5
    assert got.reconstruction is None                 # not kept: checked segment by segment
    assert got.max_error == expected.max_error        # the same largest error, at the same place
    from famc.encoder.metrics import compare
    m = compare(whole.frames, expected.reconstruction)
    assert got.distortion == pytest.approx((m["kg_error"], m["rmse_rel"]), rel=1e-9)


def test_long_capture_segmented_on_a_subset_streams_alike(capture, monkeypatch):
    """Above SEGMENTATION_VERTEX_FRAMES the segmentation sees an even subset of the frames,
    in memory and streamed alike; the other stages still use every frame."""
    obj, pc2 = capture[:2]
    whole = read_animation(obj, pc2)
    F, V = whole.frames.shape[:2]
    monkeypatch.setattr(pipeline, "SEGMENTATION_VERTEX_FRAMES", V * (F // 3))
    chosen = pipeline.segmentation_frames(F, V)
    assert chosen[0] == 0 and chosen[-1] == F - 1 and chosen.size == F // 3
    expected = pipeline.encode_animation(whole.frames, whole.faces, EncoderConfig(jobs=1))
    _small_blocks(monkeypatch, V, 7)
    opened = open_animation(obj, pc2)
    got = pipeline.encode_animation(opened.frames, opened.faces, EncoderConfig(jobs=1))
    assert got.data == expected.data


def test_streamed_segments_in_worker_processes(capture, monkeypatch):
    """--jobs 2: the forked workers read their segments' frames from the file themselves."""
    from famc.encoder import parallel
    obj, pc2 = capture[:2]
    whole = read_animation(obj, pc2)
    expected = pipeline.encode_animation(whole.frames, whole.faces, EncoderConfig(jobs=1, segment_frames=8))
    monkeypatch.setattr(parallel, "POOL_MIN_WORK", 0)
    opened = open_animation(obj, pc2)
    got = pipeline.encode_animation(opened.frames, opened.faces, EncoderConfig(jobs=2, segment_frames=8))
    assert expected.max_error is not None and got.data == expected.data


def test_famc_encode_streams_the_cache(capture, tmp_path, capsys):
    """The command line streams a plain encode; its stream and summary are the in-memory ones."""
    obj, pc2 = capture[:2]
    out = str(tmp_path / "s.famc")
    assert encode_main(["-i", obj, "--cache", pc2, "-b", out, "--jobs", "1", "--md5"]) == 0
    streamed = capsys.readouterr()
    whole = read_animation(obj, pc2)
    expected = pipeline.encode_animation(whole.frames, whole.faces, EncoderConfig(jobs=1))
    with open(out, "rb") as f:
        assert f.read() == expected.data
    assert f"MD5 {expected.md5}" in streamed.out
    # -o REC.pc2 is written segment by segment (tests below); the summary figures are the same.
    assert encode_main(["-i", obj, "--cache", pc2, "-b", out, "--jobs", "1",
                        "-o", str(tmp_path / "r.pc2")]) == 0
    in_memory = capsys.readouterr()
    pick = [line for line in streamed.err.splitlines() if line.startswith(("distortion", "largest"))]
    assert pick and pick == [line for line in in_memory.err.splitlines()
                             if line.startswith(("distortion", "largest"))]


def test_a_bad_value_on_disk_is_refused_naming_its_frame(capture, tmp_path, monkeypatch):
    obj, _, _ = capture
    s = make_sample("articulated_chain")
    frames = s.frames.copy()
    frames[9, 4, 1] = np.nan
    bad = str(tmp_path / "bad.pc2")
    _raw_pc2(bad, frames)
    _small_blocks(monkeypatch, frames.shape[1], 4)
    with pytest.raises(InputError) as streamed:
        open_animation(obj, bad)
    with pytest.raises(InputError) as in_memory:
        read_animation(obj, bad)
    assert str(streamed.value) == str(in_memory.value)
    assert f"frame 10 of {frames.shape[0]}, vertex 5" in str(streamed.value)


def _raw_pc2(path: str, frames: np.ndarray) -> None:
    """A PC2 file holding whatever ``frames`` hold (the writer refuses NaN)."""
    import struct
    with open(path, "wb") as f:
        f.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, frames.shape[1], 0.0, 1.0, frames.shape[0]))
        f.write(np.ascontiguousarray(frames, dtype="<f4").tobytes())


def test_sources_read_what_the_array_holds(capture, monkeypatch):
    obj, pc2 = capture[:2]
    whole = read_animation(obj, pc2).frames
    src = open_animation(obj, pc2).frames
    _small_blocks(monkeypatch, whole.shape[1], 3)
    assert np.array_equal(src[2:11], whole[2:11]) and np.array_equal(src[-1], whole[-1])
    cols = np.array([0, 5, 3])
    assert np.array_equal(src[1:9, cols], whole[1:9, cols])
    assert np.array_equal(src.take_frames(np.array([0, 4, 7])), whole[[0, 4, 7]])
    assert src.abs_max() == float(np.abs(whole).max())
    origin, step = np.array([0.5, -1.0, 2.0]), 0.01
    grid = GridFrames(src, origin, step)
    assert np.array_equal(grid[3:8], (whole[3:8].astype(np.float64) - origin) / step)
    assert np.array_equal(as_source(whole).materialise(), whole)
    with pytest.raises(TypeError):
        src[::2]


@pytest.mark.parametrize("ext", ["pc2", "mdd"])
def test_famc_encode_writes_the_reconstruction_segment_by_segment(capture, tmp_path, monkeypatch, ext):
    """-o REC.pc2 / REC.mdd is written as the segments are coded, without the whole reconstruction:
    the file write_reconstruction makes of the in-memory encode's, byte for byte."""
    from famc.encoder.formats import reconstruction
    obj, pc2 = capture[:2]
    whole = read_animation(obj, pc2)
    cfg = EncoderConfig(jobs=1, segment_frames=8)
    expected = pipeline.encode_animation(whole.frames, whole.faces, cfg, fps=30.0)
    ref, out, stream = (str(tmp_path / n) for n in (f"ref.{ext}", f"rec.{ext}", "s.famc"))
    reconstruction.write_reconstruction(ref, expected.reconstruction, 30.0, expected.data)

    def whole_file(*args):
        raise AssertionError("-o REC.pc2/.mdd must not wait for the whole reconstruction")
    monkeypatch.setattr(reconstruction, "write_reconstruction", whole_file)
    _small_blocks(monkeypatch, whole.n_vertices, 3)
    assert encode_main(["-i", obj, "--cache", pc2, "-b", stream, "--jobs", "1", "--segment-frames", "8",
                        "--fps", "30", "-o", out, "-q"]) == 0
    with open(out, "rb") as f, open(ref, "rb") as g:
        assert f.read() == g.read()
    with open(stream, "rb") as f:
        assert f.read() == expected.data


def test_on_segment_receives_the_reconstruction_of_arrays_too(monkeypatch):
    """encode_animation(on_segment=...) on arrays: the same stream, the reconstruction handed over
    in frame order and not kept, the error check made a few frames at a time (as streamed)."""
    from famc.encoder import stream_check
    s = make_sample("articulated_chain")
    cfg = EncoderConfig(jobs=1, segment_frames=8)
    expected = pipeline.encode_animation(s.frames, s.faces, cfg)
    monkeypatch.setattr(stream_check, "CHECK_VALUES", 3 * s.frames.shape[1] * 3)   # 3-frame blocks
    parts: list[tuple[int, np.ndarray]] = []
    got = pipeline.encode_animation(s.frames, s.faces, cfg,
                                    on_segment=lambda first, p: parts.append((first, p.copy())))
    assert got.data == expected.data and got.md5 == expected.md5 and got.reconstruction is None
    assert got.max_error == expected.max_error
    assert [first for first, _ in parts] == list(range(0, len(s.frames), 8))
    assert np.array_equal(np.concatenate([p for _, p in parts]), expected.reconstruction)


def test_an_unfinished_reconstruction_file_is_left_out(tmp_path):
    from famc.bitstream.fileio import OutputError
    from famc.encoder.formats.reconstruction import ReconstructionWriter
    out = tmp_path / "r.pc2"
    frames = np.zeros((3, 4, 3), dtype=np.float32)
    with pytest.raises(OutputError, match="2 of 5 frames"):
        with ReconstructionWriter(out, 5, None) as rec:
            rec.add(0, frames[:2])
    with pytest.raises(OutputError, match="do not follow"):
        with ReconstructionWriter(out, 5, None) as rec:
            rec.add(1, frames)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_segment_reconstruction_is_the_decoders(monkeypatch):
    """encode_segment reuses refine_levels' inverse DCT for its reconstruction and lets RDOQ
    overwrite the coefficients: the decoder's reconstruction and the levels of a fresh copy."""
    from famc.bitstream import process
    from famc.encoder import rdoq
    s = make_sample("articulated_chain")
    cfg = EncoderConfig(jobs=1, segment_frames=16).resolved()
    model, tq, cfg = pipeline.build_model(s.frames, s.faces, cfg, None)
    calls = []
    real = rdoq.decide

    def spy(coeffs, qstep, faces, kappa=None, overwrite=False):
        kept = np.array(coeffs, copy=True)
        out = real(coeffs, qstep, faces, kappa, overwrite)
        calls.append(overwrite)
        assert np.array_equal(out[0], real(kept, qstep, faces, kappa)[0])
        return out
    monkeypatch.setattr(rdoq, "decide", spy)
    for index in range(model.ctx.seq.num_segments):
        first, end = model.ctx.seq.segment_range(index)
        payload, recon = segment_coding.encode_segment(model, tq[first:end], index, cfg)
        assert np.array_equal(recon, process.reconstruct_segment(payload, model.mesh.q1, model.centroids,
                                                                 model.skin))
    assert calls and all(calls)
    c = np.random.default_rng(1).normal(scale=40.0, size=(16, s.frames.shape[1], 3))
    before = c.copy()
    real(c, cfg.residual_qstep, model.mesh.coded_faces, None, True)
    assert np.array_equal(c, np.abs(before) * (16 / cfg.residual_qstep))    # its memory was used


def test_decimation_drops_stale_heap_entries_without_changing_the_collapses(monkeypatch):
    """The collapse heap is compacted (its stale entries dropped) as it grows: the same parts."""
    from famc.encoder.segmentation import api, decimation, segment
    s = make_sample("articulated_chain")
    runs = []
    monkeypatch.setattr(api, "decimate", lambda *a: runs.append(decimation.decimate(*a)) or runs[-1])
    monkeypatch.setattr(decimation, "_COMPACT_MIN", 1 << 40)      # never compacted
    expected = segment(s.frames, s.faces, 0.01)
    monkeypatch.setattr(decimation, "_COMPACT_MIN", 8)            # compacted all along
    monkeypatch.setattr(decimation, "_COMPACT_GROWTH", 1)
    got = segment(s.frames, s.faces, 0.01)
    assert runs[0].compactions == 0 and runs[1].compactions > 100
    assert runs[1].collapses == runs[0].collapses
    assert np.array_equal(runs[1].labels, runs[0].labels)
    assert got.num_parts == expected.num_parts
    assert np.array_equal(got.labels, expected.labels)
