"""Issue 5, encoder side: bad and huge-but-valid inputs are refused with a message, and an
interrupted encode leaves no partial output (tested through famc.encoder.cli.main and the pipeline)."""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream.errors import FamcError, LevelError
from famc.encoder import cli
from famc.encoder.config import EncoderConfig
from famc.encoder.errors import InputError, OptionError
from famc.encoder.pipeline import encode_animation

TRI = np.array([[0, 1, 2]])


def _frames(F: int = 4, V: int = 3) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.cumsum(rng.normal(scale=0.01, size=(F, V, 3)), axis=0) + np.eye(3)[None, :V]


@pytest.mark.parametrize("frames, faces, match", [
    (np.full((3, 3, 3), np.nan), TRI, "NaN|nan|finite"),
    (_frames() * np.array([1, np.inf, 1]), TRI, "inf|finite"),
    (np.zeros((0, 3, 3)), TRI, "frame|empty"),
    (np.zeros((2, 0, 3)), np.zeros((0, 3), int), "vert|empty"),
    (_frames()[..., :2], TRI, "shape|3"),
    (_frames(), np.array([[0, 1, 3]]), "index|range|0..2"),
    (_frames(), np.array([[0, 1, -1]]), "index|range|0..2"),
    (_frames(), np.zeros((0, 3), int), "face|empty"),
    (_frames(), np.array([[0.5, 1, 2]]), "integer|dtype|type"),
], ids=["nan", "inf", "no_frames", "no_vertices", "2d_points", "face_index_high", "face_index_negative",
        "no_faces", "float_faces"])
def test_bad_input_is_refused_with_a_message(frames, faces, match):
    with pytest.raises(InputError, match=match):
        encode_animation(frames, faces, EncoderConfig())


def test_animation_beyond_the_largest_level_is_refused_before_any_modelling(monkeypatch):
    """Refused before any modelling work: the model builder must never be reached
    (checked by a trap, not a clock)."""
    import famc.encoder.pipeline as pipeline

    def trap(*args: object, **kwargs: object) -> None:
        raise AssertionError("the model was built before the level check")
    monkeypatch.setattr(pipeline, "build_model", trap)
    with pytest.raises(LevelError, match="exceeds the largest level"):
        encode_animation(_frames(F=(1 << 16) + 1), TRI, EncoderConfig())


@pytest.mark.parametrize("option", [dict(qp=61), dict(segment_frames=0), dict(segment_frames=1025),
                                    dict(weight_bits=13), dict(position_bits=19), dict(max_error=-1.0),
                                    dict(residual_qstep=0), dict(linear_bits=21)])
def test_options_out_of_range_are_refused(option):
    with pytest.raises(OptionError):
        encode_animation(_frames(), TRI, EncoderConfig(**option))


def test_cli_reports_errors_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out.famc"
    assert cli.main(["--sample", "single_triangle", "-b", str(out), "--qp", "99", "-q"]) == 1
    assert "qp" in capsys.readouterr().err and not out.exists()
    assert cli.main(["-i", str(tmp_path / "missing.obj"), "-b", str(out), "-q"]) == 1
    assert "famc-encode: error:" in capsys.readouterr().err and not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("existing", [False, True])
def test_interrupted_encode_leaves_no_partial_output(tmp_path, monkeypatch, capsys, existing):
    import famc.encoder.pipeline as pipeline
    out = tmp_path / "out.famc"
    if existing:
        out.write_bytes(b"previous")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "encode_animation", interrupted)
    assert cli.main(["--sample", "single_triangle", "-b", str(out), "-q"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == (["out.famc"] if existing else [])
    if existing:
        assert out.read_bytes() == b"previous"


def test_interrupted_while_writing_leaves_no_partial_output(tmp_path, monkeypatch):
    import famc.bitstream.fileio as fileio
    out = tmp_path / "out.famc"
    real = fileio.atomic_write

    class Stop(BaseException):
        pass

    def failing(path, mode="wb"):
        class Ctx:
            def __enter__(self):
                self.cm = real(path, mode)
                f = self.cm.__enter__()
                f.write(b"FAMC partial")
                return self

            def write(self, data):
                raise KeyboardInterrupt

            def __exit__(self, *exc):
                return self.cm.__exit__(*exc)
        return Ctx()

    monkeypatch.setattr(fileio, "atomic_write", failing)
    assert cli.main(["--sample", "single_triangle", "-b", str(out), "-q"]) == 130
    assert list(tmp_path.iterdir()) == []


def test_huge_but_valid_options_are_handled():
    # The largest segment the syntax allows, longer than the animation: clipped, not refused.
    r = encode_animation(_frames(F=6), TRI, EncoderConfig(segment_frames=1024, position_bits=18, qp=60))
    assert isinstance(r.data, bytes) and r.reconstruction.shape == (6, 3, 3)


def test_every_encoder_error_is_a_famc_error():
    assert issubclass(InputError, FamcError) and issubclass(OptionError, FamcError)
