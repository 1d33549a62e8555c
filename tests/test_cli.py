"""The console scripts parse their options and fail with a message, not a traceback."""
from __future__ import annotations

import pytest

from face_sets import same_faces

from famc.bitstream.headers import DecodedHash, EndOfStream, SequenceHeader
from famc.bitstream.stream import build_stream
from famc.conformance.trace import main as trace_main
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
    # Table 6-1: a stream without mesh, skinning model and segments does not conform.
    assert trace_main(["--check", "-b", str(stream)]) == 1
    assert "MESH" in capsys.readouterr().err


def test_trace_check_accepts_an_encoded_stream(tmp_path, capsys):
    out = tmp_path / "c.famc"
    assert encode_main(["--sample", "components", "-b", str(out), "-q"]) == 0
    assert trace_main(["--check", str(out)]) == 0
    assert "syntax OK" in capsys.readouterr().out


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


def test_decode_rejects_a_stream_without_mesh(stream, capsys):
    assert decode_main(["-b", str(stream), "-o", str(stream.with_suffix(".pc2"))]) == 1
    assert "exactly one MESH unit" in capsys.readouterr().err
    assert not stream.with_suffix(".pc2").exists()


def test_encode_decode_round_trip_with_md5(tmp_path, capsys):
    out = tmp_path / "chain.famc"
    assert encode_main(["--sample", "articulated_chain", "-b", str(out), "--md5", "-q"]) == 0
    enc_md5 = capsys.readouterr().out.split()[-1]
    pc2 = tmp_path / "dec.pc2"
    assert decode_main(["-b", str(out), "-o", str(pc2), "--mesh", str(tmp_path / "m.obj"), "--md5"]) == 0
    assert capsys.readouterr().out.split()[-1] == enc_md5
    from famc.encoder.formats import read_animation
    anim = read_animation(tmp_path / "m.obj", pc2)
    from famc.encoder.samples import make_sample
    s = make_sample("articulated_chain")
    assert anim.frames.shape == s.frames.shape and same_faces(anim.faces, s.faces)


def test_decode_a_frame_range_to_an_obj_sequence(tmp_path, capsys):
    out = tmp_path / "w.famc"
    assert encode_main(["--sample", "elastic_wave", "-b", str(out), "--segment-frames", "16", "-q"]) == 0
    pattern = str(tmp_path / "dec" / "f%03d.obj")
    assert decode_main(["-b", str(out), "-o", pattern, "--frames", "5:20"]) == 0
    assert len(list((tmp_path / "dec").glob("*.obj"))) == 15


def test_encode_summary_and_refusals(tmp_path, capsys):
    out = tmp_path / "o.famc"
    assert encode_main(["--sample", "rigid_parts", "-b", str(out)]) == 0
    err = capsys.readouterr().err
    assert "bpvf" in err and "without the first frame" in err and "mesh_faces" in err
    assert encode_main(["--sample", "nope", "-b", str(out)]) == 1
    assert "unknown sample" in capsys.readouterr().err
    assert encode_main(["--sample", "rigid_parts", "-b", str(out), "--qp", "99"]) == 1
    assert "qp" in capsys.readouterr().err


def _mains():
    from famc.conformance.trace import main as trace
    from famc.conformance.evaluation.cli import main as evaluate
    from famc.conformance.metrics import main as metrics
    from famc.conformance.runner import main as conformance
    from famc.encoder.segmentation.cli import main as segment
    from famc.encoder.batch.cli import main as batch
    from famc.conformance.view.cli import main as view
    return {"famc-encode": encode_main, "famc-decode": decode_main, "famc-trace": trace,
            "famc-segment": segment, "famc-metrics": metrics, "famc-conformance": conformance,
            "famc-eval": evaluate, "famc-batch": batch, "famc-view": view}


@pytest.mark.parametrize("prog", sorted(_mains()))
def test_every_tool_has_version(prog, capsys):
    import famc.encoder
    with pytest.raises(SystemExit) as exc:
        _mains()[prog](["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"{prog} {famc.encoder.__version__}"


def test_every_tool_of_the_package_is_covered_and_every_package_has_the_version():
    """The scripts pyproject.toml installs are the tools above; famc.<pkg>.__version__ is one."""
    import re
    from pathlib import Path
    import famc.bitstream
    import famc.conformance
    import famc.decoder
    import famc.encoder
    text = (Path(__file__).resolve().parent.parent / "pyproject.toml").read_text()
    scripts = text.split("[project.scripts]")[1].split("\n[")[0]
    assert set(re.findall(r"^(famc-[a-z]+) =", scripts, re.M)) == set(_mains())
    versions = {m.__version__ for m in (famc.bitstream, famc.encoder, famc.decoder, famc.conformance)}
    assert versions == {re.search(r'^version = "(.*)"', text, re.M).group(1)}


def test_decode_quiet_prints_nothing(tmp_path, capsys):
    stream = tmp_path / "c.famc"
    assert encode_main(["--sample", "single_triangle", "-b", str(stream), "-q"]) == 0
    capsys.readouterr()
    assert decode_main(["-b", str(stream), "-o", str(tmp_path / "d.pc2"), "-q"]) == 0
    assert capsys.readouterr() == ("", "")


def test_the_encoder_summary_reports_its_distortion(tmp_path, capsys):
    assert encode_main(["--sample", "articulated_chain", "-b", str(tmp_path / "c.famc")]) == 0
    err = capsys.readouterr().err
    assert "distortion: KG " in err and "RMSE " in err and "largest vertex error" in err
