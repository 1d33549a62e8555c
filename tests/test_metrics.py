"""famc.conformance.metrics against the formulas of BRIEF §4 written out directly."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from famc.conformance import metrics
from famc.conformance.metrics import (bbox_diagonal, bpvf, compare, kg_error, main, max_error,
                                      rmse, rmse_rel)
from famc.decoder.formats import write_mdd, write_obj, write_pc2
from famc.encoder.errors import InputError


def _direct(a: np.ndarray, b: np.ndarray) -> dict:
    """The BRIEF §4 definitions, loop-free but with no shared code with the module."""
    a, b = a.astype(np.float64), b.astype(np.float64)
    centroid = a.mean(axis=1, keepdims=True)
    per_vertex = np.sqrt(((a - b) ** 2).sum(axis=2))
    diag = np.linalg.norm(a[0].max(axis=0) - a[0].min(axis=0))
    r = math.sqrt((per_vertex ** 2).mean())
    return {"kg_error": 100 * np.linalg.norm((a - b).ravel()) / np.linalg.norm((a - centroid).ravel()),
            "rmse": r, "rmse_rel": r / diag, "max_error": per_vertex.max()}


@settings(max_examples=30, deadline=None)
@given(f=st.integers(1, 12), v=st.integers(2, 50), seed=st.integers(0, 2**32 - 1),
       noise=st.floats(1e-6, 1.0))
def test_metrics_match_direct_formulas(f, v, seed, noise):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(f, v, 3)) * rng.uniform(0.1, 10, size=3)
    b = (a + noise * rng.normal(size=a.shape)).astype(np.float32)
    want = _direct(a, b)
    got = compare(a, b)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-9), key
    assert kg_error(a, b) == got["kg_error"] and rmse(a, b) == got["rmse"]
    assert rmse_rel(a, b) == got["rmse_rel"] and max_error(a, b) == got["max_error"]


def test_blocks_do_not_change_results(monkeypatch):
    rng = np.random.default_rng(5)
    a = rng.normal(size=(37, 11, 3))
    b = a + rng.normal(scale=0.01, size=a.shape)
    whole = compare(a, b)
    from famc.encoder import metrics as encoder_metrics     # where the functions live
    monkeypatch.setattr(encoder_metrics, "_BLOCK_VALUES", 40)     # 1 frame per block
    for key, value in compare(a, b).items():
        assert value == pytest.approx(whole[key], rel=1e-12), key


def test_identical_inputs_have_zero_error():
    a = np.random.default_rng(0).normal(size=(4, 9, 3)).astype(np.float32)
    m = compare(a, a.copy())
    assert m["kg_error"] == m["rmse"] == m["rmse_rel"] == m["max_error"] == 0.0


def test_known_values():
    # Two vertices 2 apart in x, one frame; decoded shifts vertex 0 by (3, 4, 0).
    a = np.array([[[0.0, 0, 0], [2, 0, 0]]])
    b = np.array([[[3.0, 4, 0], [2, 0, 0]]])
    m = compare(a, b, nbytes=10, nbytes_without_mesh=4)
    assert m["max_error"] == 5.0 and m["rmse"] == pytest.approx(math.sqrt(12.5))
    assert m["kg_error"] == pytest.approx(100 * 5 / math.sqrt(2))   # ||A-E(A)|| = sqrt(1 + 1)
    assert m["bbox_diagonal"] == 2.0 and m["rmse_rel"] == pytest.approx(math.sqrt(12.5) / 2)
    assert m["bpvf"] == 40.0 and m["bpvf_without_mesh"] == 16.0 and m["bytes"] == 10
    assert bpvf(1200, 3030, 400) == pytest.approx(8 * 1200 / (3030 * 400))


def test_rmse_rel_uses_first_frame_only():
    a = np.zeros((2, 2, 3))
    a[0, 1] = [1, 1, 1]            # first frame: diagonal sqrt(3)
    a[1, 1] = [10, 0, 0]           # later frames do not count
    assert bbox_diagonal(a) == pytest.approx(math.sqrt(3))


def test_degenerate_and_bad_inputs():
    still = np.ones((3, 4, 3))
    assert kg_error(still, still) == 0.0 and kg_error(still, still + 1) == math.inf
    with pytest.raises(InputError, match=r"decoded animation has shape \(2, 4, 3\).*\(3, 4, 3\)"):
        compare(still, still[:2])
    with pytest.raises(InputError, match=r"non-empty \(F, V, 3\)"):
        compare(np.zeros((3, 4)), np.zeros((3, 4)))
    with pytest.raises(InputError, match="V > 0 and F > 0"):
        bpvf(10, 0, 5)


@pytest.fixture
def files(tmp_path):
    rng = np.random.default_rng(3)
    frames = rng.normal(size=(6, 4, 3)).astype(np.float32)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    write_obj(tmp_path / "m.obj", frames[0], faces)
    write_pc2(tmp_path / "orig.pc2", frames)
    decoded = frames + np.float32(0.01) * rng.normal(size=frames.shape).astype(np.float32)
    write_mdd(tmp_path / "dec.mdd", decoded)
    (tmp_path / "s.famc").write_bytes(b"\0" * 48)
    return tmp_path, frames, decoded


def test_cli_json(files, capsys):
    tmp, frames, decoded = files
    rc = main(["-i", str(tmp / "m.obj"), "--cache", str(tmp / "orig.pc2"), "-d",
               str(tmp / "dec.mdd"), "-b", str(tmp / "s.famc"), "--mesh-bytes", "12", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kg_error"] == pytest.approx(_direct(frames, decoded)["kg_error"], rel=1e-12)
    assert out["bpvf"] == 8 * 48 / 24 and out["bpvf_without_mesh"] == 8 * 36 / 24


def test_cli_text_and_errors(files, capsys):
    tmp, _, _ = files
    assert main(["-i", str(tmp / "m.obj"), "--cache", str(tmp / "orig.pc2"),
                 "-d", str(tmp / "orig.pc2")]) == 0
    text = capsys.readouterr().out
    assert "KG error           0.000000 %" in text and "bpvf" not in text
    assert main(["-i", str(tmp / "m.obj"), "--cache", str(tmp / "orig.pc2"),
                 "-d", str(tmp / "absent.pc2")]) == 1
    assert "famc-metrics: error:" in capsys.readouterr().err
    assert main(["-i", str(tmp / "m.obj"), "--cache", str(tmp / "orig.pc2"),
                 "-d", str(tmp / "orig.pc2"), "--mesh-bytes", "3"]) == 1
    assert "needs the stream" in capsys.readouterr().err
