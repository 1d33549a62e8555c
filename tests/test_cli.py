"""The console scripts parse their options and fail with a message, not a traceback."""
from __future__ import annotations

import pytest

from famc.bitstream.headers import DecodedHash, EndOfStream, SequenceHeader
from famc.bitstream.stream import build_stream
from famc.bitstream.trace import main as trace_main
from famc.bitstream.units import UnitType
from famc.decoder.cli import main as decode_main
from famc.encoder.cli import main as encode_main


@pytest.fixture
def stream(tmp_path):
    path = tmp_path / "s.famc"
    path.write_bytes(build_stream([(UnitType.SEQUENCE_HEADER, SequenceHeader(num_vertices=8, num_frames=4,
                                                                             segment_frames=2)),
                                   (UnitType.DECODED_HASH, DecodedHash()),
                                   (UnitType.END_OF_STREAM, EndOfStream())]))
    return path


@pytest.mark.parametrize("main", [encode_main, decode_main, trace_main])
def test_help(main, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_trace_prints_elements(stream, capsys):
    assert trace_main([str(stream)]) == 0
    out = capsys.readouterr().out
    assert "num_vertices" in out and "hash_value" in out and "# unit 2: END_OF_STREAM" in out
    assert trace_main(["--check", "-b", str(stream)]) == 0


def test_trace_reports_corruption(stream, capsys):
    data = stream.read_bytes()
    stream.write_bytes(data[:-3])
    assert trace_main(["--check", str(stream)]) == 1
    assert "error:" in capsys.readouterr().err


def test_decode_reports_corrupt_stream(tmp_path, capsys):
    bad = tmp_path / "bad.famc"
    bad.write_bytes(b"FAMC\x01garbage")
    assert decode_main(["-b", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err


def test_decode_without_output_reads_the_header(stream, capsys):
    assert decode_main(["-b", str(stream)]) == 0
    assert "4 frames, 8 vertices" in capsys.readouterr().err


def test_encode_says_what_is_missing(tmp_path, capsys):
    out = tmp_path / "o.famc"
    assert encode_main(["--sample", "articulated_chain", "-b", str(out)]) == 2
    assert "nothing was written" in capsys.readouterr().err
    assert not out.exists()
