"""famc-eval: rate ratio, the sweep's files, plots and pictures, the command line (small animations)."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from famc.conformance.evaluation.ratio import pareto, rate_ratio
from famc.conformance.evaluation.sweep import (COLUMNS, Row, Sequence, ratio_table, read_csv, sweep,
                                               write_csv, write_markdown)
from famc.encoder.samples import make_sample


def test_rate_ratio_of_a_scaled_curve_is_the_scale():
    ours = [(1.0, 1.0), (2.0, 0.5), (4.0, 0.25)]
    theirs = [(3 * r, d) for r, d in ours]
    assert rate_ratio(ours, theirs) == pytest.approx(1 / 3)
    assert rate_ratio(theirs, ours) == pytest.approx(3.0)


def test_rate_ratio_needs_overlap_and_two_points():
    assert rate_ratio([(1, 1), (2, 0.5)], [(1, 0.1), (2, 0.05)]) is None
    assert rate_ratio([(1, 1)], [(1, 1), (2, 0.5)]) is None


def test_rate_ratio_averages_over_the_overlap_only():
    # theirs only covers KG 0.5..1: there ours is exactly half theirs.
    ours = [(1.0, 1.0), (2.0, 0.5), (100.0, 0.01)]
    theirs = [(2.0, 1.0), (4.0, 0.5)]
    assert rate_ratio(ours, theirs) == pytest.approx(0.5)


def test_pareto_drops_dominated_points():
    assert pareto([(1, 1.0), (2, 1.5), (3, 0.5)]) == [(1.0, 1.0), (3.0, 0.5)]


@given(st.floats(0.1, 10), st.floats(0.2, 2.0))
def test_rate_ratio_of_power_law_curves(scale, slope):
    # Power laws are straight in log-log: the interpolation is exact, the ratio is the scale.
    d = np.geomspace(0.01, 1, 5)
    ours = list(zip(d ** -slope, d))
    theirs = list(zip(scale * d ** -slope, d))
    assert rate_ratio(ours, theirs) == pytest.approx(1 / scale, rel=1e-9)


@pytest.fixture(scope="module")
def small_sequence() -> Sequence:
    s = make_sample("rigid_parts", parts=3, resolution=6, frames=12, seed=3)
    return Sequence("rigid", s.frames, s.faces)


@pytest.fixture(scope="module")
def rows(small_sequence) -> list[Row]:
    settings = {"famc": [24, 36], "kmeans": [24, 36], "dct": [24, 36], "pca": [30, 42]}
    return sweep([small_sequence], ["famc", "kmeans", "dct", "pca"], settings, progress=False)


def test_sweep_measures_every_run(rows, small_sequence):
    assert [(r.method, r.setting) for r in rows] == [
        ("famc", 24), ("famc", 36), ("kmeans", 24), ("kmeans", 36), ("dct", 24), ("dct", 36),
        ("pca", 30), ("pca", 42)]
    F, V, _ = small_sequence.frames.shape
    for r in rows:
        assert r.bpvf == pytest.approx(8 * r.bytes / (V * F))
        assert 0 < r.kg < 100 and r.rmse_rel > 0 and r.encode_s > 0 and r.decode_s > 0
        assert r.exact is True                     # each decoder reproduces its encoder
    famc = {r.setting: r for r in rows if r.method == "famc"}
    kmeans = {r.setting: r for r in rows if r.method == "kmeans"}
    assert all(kmeans[q].parts <= famc[q].parts for q in famc)     # same K (k-means may empty a cluster)
    assert famc[36].kg < famc[24].kg and famc[36].bytes > famc[24].bytes
    assert all(r.parts == 1 for r in rows if r.method == "dct")


def test_motion_compensation_beats_raw_dct_on_rigid_parts(rows):
    table = ratio_table(rows)
    assert set(table["rigid"]) == {"kmeans", "dct", "pca"}
    famc = [(r.bpvf, r.kg) for r in rows if r.method == "famc"]
    dct = [(r.bpvf, r.kg) for r in rows if r.method == "dct"]
    # At the same qp the raw DCT needs more bits: there is no motion model to predict with.
    assert all(d[0] > f[0] for f, d in zip(famc, dct))


def test_csv_and_markdown(rows, tmp_path):
    write_csv(rows, tmp_path / "results.csv")
    with open(tmp_path / "results.csv", newline="") as fh:
        recs = list(csv.DictReader(fh))
    assert len(recs) == len(rows)
    for col in ("sequence", "method", "setting", "bpvf", "kg", "rmse_rel", "encode_s", "decode_s"):
        assert col in recs[0]
    back = read_csv(tmp_path / "results.csv")
    assert [(r.method, r.setting, r.bytes, r.exact) for r in back] == \
           [(r.method, r.setting, r.bytes, r.exact) for r in rows]
    assert math.isclose(back[0].kg, rows[0].kg, rel_tol=1e-12)
    text = write_markdown(rows, tmp_path / "results.md")
    assert "| sequence | kmeans | dct | pca |" in text
    lines = text.splitlines()
    assert sum(line.startswith("| rigid | ") for line in lines) == 1 + len(rows)   # ratio row + runs
    assert lines[-1].count("|") == len(COLUMNS) + 1


def test_plots_are_pngs(rows, tmp_path):
    from famc.conformance.evaluation.plots import plot_rd, plot_times
    for name, fn in (("kg.png", lambda p: plot_rd(rows, p, "kg")),
                     ("rmse.png", lambda p: plot_rd(rows, p, "rmse_rel")),
                     ("times.png", lambda p: plot_times(rows, p))):
        fn(tmp_path / name)
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_pictures(small_sequence, tmp_path):
    from famc.conformance.evaluation.pictures import frame_errors, make_pictures, vertex_errors
    paths = make_pictures("rigid", small_sequence.frames, small_sequence.faces, 30, tmp_path)
    assert len(paths) == 3 and all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)
    a = small_sequence.frames
    b = a + 0.01
    diag = np.linalg.norm(a[0].max(0) - a[0].min(0))
    assert np.allclose(vertex_errors(a, b), 0.01 * math.sqrt(3) / diag)
    rms, peak = frame_errors(a, b)
    assert rms.shape == (a.shape[0],) and np.allclose(rms, peak)


def test_cli_writes_results_and_plots(tmp_path, small_sequence):
    from famc.conformance.evaluation.cli import main
    from famc.decoder.formats import write_obj, write_pc2
    write_obj(tmp_path / "rigid.obj", small_sequence.frames[0], small_sequence.faces)
    write_pc2(tmp_path / "rigid.pc2", small_sequence.frames)
    out = tmp_path / "out"
    status = main(["-i", str(tmp_path / "rigid.obj"), "--cache", str(tmp_path / "rigid.pc2"),
                   "--out", str(out), "--methods", "famc", "dct", "--qp", "24", "36", "-q",
                   "--surface", "2"])
    assert status == 0
    for name in ("results.csv", "results.md", "rd-kg.png", "rd-rmse.png", "times.png"):
        assert (out / name).stat().st_size > 0
    back = read_csv(out / "results.csv")
    assert len(back) == 4
    for r in back:       # the surface distance is at most the vertex max error, and positive
        assert 0 < r.surface_rms_rel <= r.hausdorff_rel <= r.max_rel * (1 + 1e-9)


def test_cli_errors(tmp_path, capsys):
    from famc.conformance.evaluation.cli import main
    assert main(["-i", str(tmp_path / "missing.obj"), "--out", str(tmp_path / "o")]) == 1
    assert main(["-i", "a.obj", "-i", "b.obj", "--cache", "a.pc2", "--out", str(tmp_path)]) == 1
    assert "one --cache per -i" in capsys.readouterr().err
    assert main(["-i", "a.obj", "--out", str(tmp_path), "--qp", "99"]) == 1


def test_cli_without_dracopy_warns_first_and_notes_the_missing_column(tmp_path, small_sequence,
                                                                       monkeypatch, capsys):
    from famc.conformance.evaluation import draco
    from famc.conformance.evaluation.cli import main
    from famc.decoder.formats import write_obj, write_pc2
    monkeypatch.setattr(draco, "available", lambda: False)
    write_obj(tmp_path / "rigid.obj", small_sequence.frames[0], small_sequence.faces)
    write_pc2(tmp_path / "rigid.pc2", small_sequence.frames)
    inputs = ["-i", str(tmp_path / "rigid.obj"), "--cache", str(tmp_path / "rigid.pc2")]
    capsys.readouterr()
    assert main([*inputs, "--out", str(tmp_path / "out"), "--methods", "dct", "draco", "--qp", "36",
                 "-q"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("famc-eval: WARNING: DracoPy is not installed, so the Draco column is missing")
    assert "pip install 'famc[bench]'" in err[0]
    assert any(line.startswith("**Not run: draco.**") for line in err[1:])     # the printed summary
    md = (tmp_path / "out" / "results.md").read_text()
    assert "**Not run: draco.** DracoPy is not installed" in md and "pip install 'famc[bench]'" in md
    assert {r.method for r in read_csv(tmp_path / "out" / "results.csv")} == {"dct"}
    assert main([*inputs, "--out", str(tmp_path / "o2"), "--methods", "draco"]) == 1
    assert "none of the methods asked for can run here" in capsys.readouterr().err


@pytest.mark.parametrize("values", [[0.41, 0.55], [0.003, 40.0], [2.0], [1e-4, 1.2e-4]])
def test_time_axis_has_several_labelled_ticks_around_the_data(values):
    from famc.conformance.evaluation.plots import _log_limits, _log_ticks
    lo, hi = _log_limits(values)
    assert lo < min(values) and max(values) < hi and hi / lo >= 10
    ticks = _log_ticks(lo, hi)
    assert len(ticks) >= 4 and all(lo <= t <= hi for t in ticks)
