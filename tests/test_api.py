"""The Python API: famc.encoder.encode / encode_result and famc.decoder.decode / iter_frames,
and the progress line the encoder's loops share (tiny synthetic animations only)."""
from __future__ import annotations

import io
from dataclasses import fields

import numpy as np
import pytest

import famc.decoder
import famc.encoder
from famc.decoder import decode, iter_frames
from famc.decoder.errors import DecodeOptionError
from famc.decoder.formats import write_obj, write_pc2
from famc.encoder import encode, encode_result
from famc.encoder.config import EncoderConfig
from famc.encoder.errors import InputError, OptionError
from famc.encoder.formats import read_animation
from famc.encoder.progress import Progress
from famc.encoder.samples import make_sample

OPTIONS = {"qp": 24, "segment_frames": 4}


@pytest.fixture(scope="module")
def sample():
    return make_sample("rigid_parts", parts=2, resolution=4, frames=8, seed=1)


@pytest.fixture(scope="module")
def files(sample, tmp_path_factory):
    folder = tmp_path_factory.mktemp("api")
    write_obj(folder / "base.obj", sample.frames[0], sample.faces)
    write_pc2(folder / "base.pc2", sample.frames)
    return folder / "base.obj", folder / "base.pc2"


@pytest.fixture(scope="module")
def result(sample):
    return encode_result(sample.frames, sample.faces, **OPTIONS)


def test_encode_reads_files_as_famc_encode_does(files):
    obj, pc2 = files
    anim = read_animation(obj, pc2)
    from_files = encode(str(obj), cache=pc2, **OPTIONS)
    assert from_files == encode(anim.frames, anim.faces, **OPTIONS)
    assert decode(encode(obj, cache=str(pc2), fps=24, **OPTIONS)).fps == 24.0
    with pytest.raises(InputError, match="cache="):
        encode(obj, pc2)                      # the second argument is the faces of arrays
    with pytest.raises(InputError, match="cache="):
        encode(anim.frames, anim.faces, cache=pc2)
    with pytest.raises(InputError, match="faces"):
        encode(anim.frames)


def test_a_wrong_option_names_the_nearest_and_lists_them_all(sample):
    with pytest.raises(OptionError) as info:
        encode(sample.frames, sample.faces, qpp=30)
    message = str(info.value)
    assert message.startswith("unknown option 'qpp'; did you mean 'qp'? valid: ")
    assert "\n" not in message
    valid = message.split("valid: ")[1].split(", ")
    assert {f.name for f in fields(EncoderConfig)} | {"fps", "config", "cache", "target_kg"} <= set(valid)
    with pytest.raises(OptionError, match=r"qp must be an integer in 0\.\.60, got 99"):
        encode(sample.frames, sample.faces, qp=99)
    with pytest.raises(OptionError, match="target_kg or target_rmse"):
        encode(sample.frames, sample.faces, target_kg=0.1, target_rmse=0.001)
    with pytest.raises(OptionError, match="target_rmse must be a positive number"):
        encode(sample.frames, sample.faces, target_rmse="0.1")
    with pytest.raises(OptionError, match="progress must be True or False"):
        encode(sample.frames, sample.faces, progress="no")


def test_the_docstring_lists_every_option_with_its_type_and_range():
    doc = famc.encoder.encode.__doc__
    for f in fields(EncoderConfig):
        assert f"- {f.name} (" in doc
    assert "- qp (int 0..60; default 30)" in doc
    assert "- segment_frames (int 1..1024; default 64)" in doc      # MAX_SEGMENT_FRAMES, limits.py
    assert "- fps (float 0.001..1e6" in doc and "- config (path)" in doc
    assert "- qp (" in famc.encoder.encode_result.__doc__


def test_result_fields_agree_with_the_decoder_and_the_metrics(sample, result):
    from famc.encoder.metrics import bbox_diagonal, kg_error, rmse_rel
    F, V = sample.frames.shape[:2]
    assert result.stream == encode(sample.frames, sample.faces, **OPTIONS)
    back = decode(result.stream)
    assert result.reconstruction.dtype == np.float32
    assert np.array_equal(back.frames, result.reconstruction)
    assert sum(result.unit_bytes.values()) == len(result.stream)
    assert result.mesh_bytes == result.unit_bytes["MESH"] > 0
    assert {"mesh_faces", "mesh_first_frame", "segment_transforms", "segment_residuals"} <= set(
        result.component_bytes)
    assert result.bpvf == pytest.approx(8 * len(result.stream) / (V * F))
    assert result.kg == pytest.approx(kg_error(sample.frames, back.frames))
    assert result.rmse == pytest.approx(rmse_rel(sample.frames, back.frames))
    errors = np.linalg.norm(sample.frames - back.frames.astype(np.float64), axis=2)
    frame, vertex = np.unravel_index(np.argmax(errors), errors.shape)
    assert result.max_error == pytest.approx(errors.max() / bbox_diagonal(sample.frames), rel=1e-6)
    assert result.max_error_at == (frame + 1, vertex + 1)
    assert result.config.residual_qstep is not None          # resolved: what the stream holds
    text = result.summary()
    assert f"total {len(result.stream)} bytes" in text and f"KG {result.kg:.4f} %" in text


def test_decode_takes_bytes_a_path_or_a_file_object(result, tmp_path):
    path = tmp_path / "s.famc"
    path.write_bytes(result.stream)
    expected = decode(result.stream).frames
    for source in (path, str(path), io.BytesIO(result.stream), bytearray(result.stream)):
        assert np.array_equal(decode(source).frames, expected)
    with open(path, "rb") as f:
        assert np.array_equal(decode(f, frames=(2, 7)).frames, expected[2:7])
    with pytest.raises(DecodeOptionError, match="no such file"):
        decode(tmp_path / "missing.famc")
    with pytest.raises(DecodeOptionError, match="binary mode"):
        decode(io.StringIO("text"))
    with pytest.raises(DecodeOptionError, match="got int"):
        decode(3)


def test_iter_frames_is_exported_and_streams_segment_by_segment(result, tmp_path):
    assert famc.decoder.iter_frames is famc.decoder.api.iter_frames
    assert "segment" in famc.decoder.iter_frames.__doc__
    path = tmp_path / "s.famc"
    path.write_bytes(result.stream)
    info, blocks = iter_frames(path, frames=(3, 8))
    assert info.first_frame == 3 and info.frames.shape == (5, 0, 3) and info.num_frames_total == 8
    blocks = list(blocks)
    assert [len(b) for b in blocks] == [1, 4]                # segments of 4 frames: 3 | 4..7
    assert np.array_equal(np.concatenate(blocks), decode(result.stream).frames[3:8])


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_names_every_stage_on_a_terminal_only(sample):
    from famc.encoder.config import from_options
    from famc.encoder.pipeline import encode_animation
    from famc.encoder.ratecontrol import TargetMissed, encode_to_target
    screen = _Terminal()
    with Progress(True, file=screen, mininterval=0) as bar:
        # This 8-frame sample reaches KG 0.63 at best near 0.5: the rate control now says so
        # (TargetMissed, issue 15) instead of returning it; the stages shown are what is tested.
        with pytest.raises(TargetMissed, match="not met within 5%"):
            encode_to_target(sample.frames, sample.faces, from_options(effort=1, **OPTIONS), kind="kg",
                             target=0.5, progress=bar)
    text = screen.getvalue()
    for stage in ("rate control 1: qp 24", "effort search", "rules of qp-3", "model: segmentation",
                  "skinning weights", "coding segments"):
        assert stage in text
    log = io.StringIO()                                      # not a terminal: nothing drawn
    with Progress(True, file=log) as bar:
        encode_animation(sample.frames, sample.faces, from_options(**OPTIONS), progress=bar)
    assert log.getvalue() == ""
