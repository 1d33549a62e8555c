"""Issue 12: the command lines under hostile input — nothing destroyed, nothing left behind,
one line and a consistent exit code for every failure (1 data, 2 usage, 130/143 signals)."""
from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import numpy as np
import pytest

from famc.bitstream import tool
from famc.conformance.check import check_stream
from famc.bitstream.errors import BitstreamError
from famc.bitstream.stream import build_stream
from famc.bitstream.units import UnitType, split_units
from famc.conformance.metrics import main as metrics_main
from famc.decoder import decode
from famc.decoder.cli import main as decode_main
from famc.decoder.formats import write_obj_sequence, write_pc2
from famc.encoder.cli import main as encode_main
from famc.encoder.samples import make_sample

STREAMS = Path(__file__).resolve().parent.parent / "conformance" / "streams"


@pytest.fixture(scope="module")
def chain_stream(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("chain") / "chain.famc"
    assert encode_main(["--sample", "articulated_chain", "-b", str(path), "-q"]) == 0
    return path


def _one_error_line(err: str, prog: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), err
    assert "Traceback" not in err


# ---- severe 2: no output may be an input or another output -------------------------------

def test_an_encoder_output_inside_an_input_sequence_is_refused(tmp_path, capsys):
    s = make_sample("single_triangle")
    frames_dir = tmp_path / "frames"
    write_obj_sequence(str(frames_dir) + "/", s.frames[:3], s.faces)
    victim = sorted(frames_dir.iterdir())[0]
    before = victim.read_bytes()
    assert encode_main(["-i", str(frames_dir), "-b", str(victim), "-q"]) == 1
    _one_error_line(capsys.readouterr().err, "famc-encode")
    assert victim.read_bytes() == before
    pattern = str(frames_dir / "frame_%04d.obj")
    assert encode_main(["-i", pattern, "-b", str(frames_dir / "frame_0002.obj"), "-q"]) == 1
    assert "same file as input" in capsys.readouterr().err


def test_the_config_file_is_never_the_output(tmp_path, capsys):
    cfg = tmp_path / "my.cfg"
    cfg.write_text("qp = 30\n")
    assert encode_main(["--sample", "single_triangle", "-c", str(cfg), "-b", str(cfg), "-q"]) == 1
    assert "same file as input" in capsys.readouterr().err
    assert cfg.read_text() == "qp = 30\n"


@pytest.mark.parametrize("kind", ["hard", "soft"])
def test_links_to_an_input_are_the_input(tmp_path, chain_stream, kind, capsys):
    src = tmp_path / "s.famc"
    src.write_bytes(chain_stream.read_bytes())
    link = tmp_path / "out.pc2"
    os.link(src, link) if kind == "hard" else link.symlink_to(src)
    assert decode_main(["-b", str(src), "-o", str(link)]) == 1
    assert "same file as input" in capsys.readouterr().err
    assert src.read_bytes() == chain_stream.read_bytes()


def test_two_outputs_may_not_be_one_file(tmp_path, chain_stream, capsys):
    out = tmp_path / "x.pc2"
    assert decode_main(["-b", str(chain_stream), "-o", str(out), "--mesh", str(out)]) == 1
    _one_error_line(capsys.readouterr().err, "famc-decode")
    assert not out.exists()


def test_a_bad_second_output_is_found_before_the_first_is_written(tmp_path, chain_stream, capsys):
    ok = tmp_path / "ok.pc2"
    assert decode_main(["-b", str(chain_stream), "-o", str(ok), "--mesh", str(tmp_path / "no" / "m.obj")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert not ok.exists()


def test_the_encoder_checks_its_output_before_encoding(tmp_path, monkeypatch, capsys):
    import famc.encoder.pipeline as pipeline

    def never(*args, **kwargs):
        raise AssertionError("the encode ran although the output cannot be written")
    monkeypatch.setattr(pipeline, "encode_animation", never)
    assert encode_main(["--sample", "single_triangle", "-b", str(tmp_path / "no" / "x.famc"), "-q"]) == 1
    assert "does not exist" in capsys.readouterr().err


# ---- severe 3: special files are written in place or refused, never replaced ----------------

def test_a_fifo_is_written_into_not_replaced(tmp_path, chain_stream):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    assert encode_main(["--sample", "articulated_chain", "-b", str(fifo), "-q"]) == 0
    reader.join(timeout=30)
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert got == [chain_stream.read_bytes()]


def test_dev_null_stays_a_device():
    assert encode_main(["--sample", "single_triangle", "-b", os.devnull, "-q"]) == 0
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_dash_writes_the_stream_to_standard_output(tmp_path, chain_stream):
    run = subprocess.run([sys.executable, "-m", "famc.encoder.cli", "--sample", "articulated_chain",
                          "-b", "-", "-q", "--md5"], capture_output=True, timeout=300)
    assert run.returncode == 0
    assert run.stdout == chain_stream.read_bytes()
    assert run.stderr.startswith(b"MD5 ")            # the MD5 line moves out of the stream's way
    dec = subprocess.run([sys.executable, "-m", "famc.decoder.cli", "-b", "-", "-o",
                          str(tmp_path / "d.pc2")], input=run.stdout, capture_output=True, timeout=300)
    assert dec.returncode == 0 and (tmp_path / "d.pc2").stat().st_size > 0


# ---- one-line errors instead of tracebacks ------------------------------------------------

@pytest.mark.parametrize("make_output", [
    lambda tmp: "/proc/famc-test.famc",
    lambda tmp: str(tmp / ("a" * 260 + ".famc")),
    lambda tmp: str(tmp / "missing" / "x.famc"),
    lambda tmp: str(tmp),
], ids=["proc", "name_too_long", "no_directory", "directory"])
def test_unwritable_outputs_are_one_line_errors_naming_the_output(tmp_path, make_output, capsys):
    out = make_output(tmp_path)
    assert encode_main(["--sample", "single_triangle", "-b", out, "-q"]) == 1
    err = capsys.readouterr().err
    _one_error_line(err, "famc-encode")
    assert out[:40] in err and ".tmp" not in err


def test_a_long_but_legal_output_name_works(tmp_path):
    out = tmp_path / ("b" * 245 + ".famc")            # 250 characters: the temporary must fit too
    assert encode_main(["--sample", "single_triangle", "-b", str(out), "-q"]) == 0
    assert out.stat().st_size > 0


@pytest.mark.parametrize("make_input", [
    lambda tmp: (tmp / "loop.obj").symlink_to(tmp / "loop.obj") or str(tmp / "loop.obj"),
    lambda tmp: str(tmp / ("c" * 300 + ".obj")),
], ids=["symlink_loop", "name_too_long"])
def test_unreadable_inputs_are_one_line_errors(tmp_path, make_input, capsys):
    assert encode_main(["-i", make_input(tmp_path), "-b", str(tmp_path / "x.famc"), "-q"]) == 1
    _one_error_line(capsys.readouterr().err, "famc-encode")


def test_a_binary_config_file_is_a_one_line_error(tmp_path, capsys):
    cfg = tmp_path / "bin.cfg"
    cfg.write_bytes(bytes(range(256)))
    assert encode_main(["--sample", "single_triangle", "-c", str(cfg), "-b", str(tmp_path / "x"), "-q"]) == 1
    _one_error_line(capsys.readouterr().err, "famc-encode")


def test_an_interrupt_in_compiled_code_is_an_interrupt(capsys):
    # numba reports a KeyboardInterrupt raised inside compiled code as a SystemError.
    def body() -> int:
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:
            raise SystemError("returned a result with an exception set") from None
        return 0
    assert tool.run("famc-x", body) == 130
    assert "interrupted" in capsys.readouterr().err
    with pytest.raises(SystemError):           # without a signal it is a bug, not an interrupt
        tool.run("famc-x", lambda: (_ for _ in ()).throw(SystemError("bug")))


_SLOW_DECODE = textwrap.dedent("""
    import sys, time
    import famc.decoder.api as api
    blocks = api._blocks
    def slow(*args):
        for block in blocks(*args):
            open(sys.argv[3], "w").close()         # a block has been written: signal now
            time.sleep(0.3)
            yield block
    api._blocks = slow
    from famc.decoder.cli import main
    sys.exit(main(["-b", sys.argv[1], "-o", sys.argv[2]]))
""")


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_during_decoding_leaves_the_old_output_and_no_temporary(tmp_path, signum, code):
    import time
    s = make_sample("articulated_chain")
    data = encode_main(["--sample", "articulated_chain", "-b", str(tmp_path / "c.famc"), "-q",
                        "--segment-frames", "8"])
    assert data == 0
    out, marker = tmp_path / "old.pc2", tmp_path / "started"
    write_pc2(out, s.frames[:2])
    before = out.read_bytes()
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_DECODE, str(tmp_path / "c.famc"), str(out),
                             str(marker)], stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not marker.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert b"Traceback" not in err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.famc", "old.pc2", "started"]


# ---- smaller ones ----------------------------------------------------------------------------

def test_a_numbered_pattern_must_be_obj(tmp_path, chain_stream, capsys):
    assert decode_main(["-b", str(chain_stream), "-o", str(tmp_path / "%04d.pc2")]) == 1
    assert "numbered sequence must be of .obj" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_frame_ranges_open_at_either_end(tmp_path, chain_stream, capsys):
    assert decode_main(["-b", str(chain_stream), "-o", str(tmp_path / "a.pc2"), "--frames", "35:"]) == 0
    assert "frames 35:40 of 40" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        decode_main(["-b", str(chain_stream), "--frames", "x"])
    assert exc.value.code == 2


@pytest.mark.parametrize("frames", ["0:5", (0.5, 3), (True, 3), 7, (0, 1, 2)])
def test_decode_with_a_wrong_frame_range_type_is_an_option_error(chain_stream, frames):
    from famc.decoder.errors import DecodeOptionError
    with pytest.raises(DecodeOptionError, match="frames"):
        decode(chain_stream.read_bytes(), frames=frames)


def test_decode_accepts_numpy_frame_numbers(chain_stream):
    assert decode(chain_stream.read_bytes(), frames=(np.int64(2), np.int32(5))).frames.shape[0] == 3


def test_trace_check_reports_the_decoded_value_not_an_error_code():
    data = (STREAMS / "famc_c01_single_triangle.famc").read_bytes()
    units = split_units(data)
    payloads = [(u.unit_type, u.payload) for u in units]
    k = next(i for i, u in enumerate(units) if u.unit_type == UnitType.MESH)
    corrupt = bytearray(payloads[k][1])
    corrupt[16] ^= 1 << 5                      # a first-frame residual now leaves the grid
    payloads[k] = (UnitType.MESH, bytes(corrupt))
    report = check_stream(build_stream(payloads))
    message = next(str(v) for v in report.violations if "mesh_first_frame" in str(v))
    assert "value 324, allowed 0..255" in message
    with pytest.raises(BitstreamError, match="first-frame grid coordinate out of range"):
        decode(build_stream(payloads))


def test_metrics_of_a_decoded_nan_is_an_error(tmp_path, capsys):
    s = make_sample("single_triangle")
    from famc.decoder.formats import write_obj
    write_obj(tmp_path / "m.obj", s.frames[0], s.faces)
    write_pc2(tmp_path / "orig.pc2", s.frames)
    bad = s.frames.astype(np.float32).copy()
    bad[1, 2, 0] = np.nan
    write_pc2(tmp_path / "dec.pc2", bad)
    code = metrics_main(["-i", str(tmp_path / "m.obj"), "--cache", str(tmp_path / "orig.pc2"),
                         "-d", str(tmp_path / "dec.pc2")])
    err = capsys.readouterr().err
    assert code == 1 and "frame 2, vertex 3" in err
    _one_error_line(err, "famc-metrics")


def test_a_kg_target_beyond_the_coarsest_setting_says_so(tmp_path, capsys):
    assert encode_main(["--sample", "single_triangle", "-b", str(tmp_path / "x.famc"), "-q",
                        "--target-kg", "1000"]) == 1
    err = capsys.readouterr().err
    _one_error_line(err, "famc-encode")
    assert "beyond the coarsest setting" in err and not (tmp_path / "x.famc").exists()
