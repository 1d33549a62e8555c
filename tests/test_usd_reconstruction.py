"""``famc-encode -o REC.usdc``: the encoder's reconstruction as USD (issue 16).

It must be the file ``famc-decode -o DEC.usdc`` writes for the same stream,
byte for byte, as ``-o REC.pc2`` / ``REC.mdd`` are: checked for binary crate
and text layers, on an Asset-profile stream (the USD test stage of
tests/test_usd.py: quads and triangles, UVs, two materials, 24 fps from time
code 101) and on a Main-profile one (triangles only, no rate recorded).
The file's positions are the stream's reconstruction and its rate the
stream's.  Needs Pixar's usd-core (``famc[usd]``).
"""
from __future__ import annotations

import sys

import numpy as np
import pytest

pytest.importorskip("pxr", reason="usd-core is not installed (pip install 'famc[usd]')")

from pxr import Usd, UsdGeom  # noqa: E402
from test_usd import FRAMES, make_stage  # noqa: E402

from famc.decoder import decode  # noqa: E402
from famc.decoder.cli import main as decode_main  # noqa: E402
from famc.encoder.cli import main as encode_main  # noqa: E402


@pytest.mark.parametrize("ext", [".usdc", ".usda"])
def test_asset_reconstruction_is_famc_decode_output_byte_for_byte(tmp_path, ext):
    src = make_stage(tmp_path / "in.usda")
    rec, dec, stream = tmp_path / f"rec{ext}", tmp_path / f"dec{ext}", tmp_path / "s.famc"
    assert encode_main(["-q", "-i", str(src), "-b", str(stream), "-o", str(rec)]) == 0
    assert decode_main(["-q", "-b", str(stream), "-o", str(dec)]) == 0
    assert rec.read_bytes() == dec.read_bytes()
    stage = Usd.Stage.Open(str(rec))
    assert stage.GetTimeCodesPerSecond() == 24
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/famc/mesh")).GetPointsAttr()
    got = np.stack([np.asarray(points.Get(t)) for t in range(FRAMES)])
    assert np.array_equal(got, decode(stream.read_bytes()).frames)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["in.usda", rec.name, dec.name, "s.famc"])


def test_main_profile_reconstruction_and_the_default_rate(tmp_path):
    rec, dec, stream = tmp_path / "rec.usd", tmp_path / "dec.usd", tmp_path / "s.famc"
    assert encode_main(["-q", "--sample", "single_triangle", "-b", str(stream), "-o", str(rec)]) == 0
    assert decode_main(["-q", "-b", str(stream), "-o", str(dec)]) == 0
    assert rec.read_bytes() == dec.read_bytes()
    stage = Usd.Stage.Open(str(rec))
    assert stage.GetTimeCodesPerSecond() == 25            # the stream records no rate
    assert list(UsdGeom.Mesh(stage.GetPrimAtPath("/famc/mesh")).GetFaceVertexCountsAttr().Get()) == [3]


def test_without_usd_core_nothing_is_encoded(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pxr", None)          # import pxr now raises ImportError
    monkeypatch.setitem(sys.modules, "pxr.Usd", None)
    argv = ["--sample", "single_triangle", "-b", str(tmp_path / "s.famc"), "-o", str(tmp_path / "r.usdc")]
    assert encode_main(argv) == 1
    assert "pip install 'famc[usd]'" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())                    # refused before the encode
