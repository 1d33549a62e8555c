"""famc-segment and the segmentation picture."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import shared_sequence
from famc.encoder.samples import make_sample
from famc.encoder.segmentation.cli import main
from famc.encoder.segmentation.picture import part_colours, render_segmentation, view_basis


def test_sample_run_writes_labels_and_png(tmp_path, capsys):
    png, npy = tmp_path / "chain.png", tmp_path / "chain.npy"
    assert main(["--sample", "articulated_chain", "--max-error", "1e-3",
                 "--png", str(png), "--labels", str(npy)]) == 0
    out = capsys.readouterr().out
    assert "V=332 F=40" in out and "parts=4" in out and "error=" in out and "time=" in out
    labels = np.load(npy)
    assert labels.shape == (332,) and labels.max() == 3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_criterion_option(capsys):
    assert main(["--sample", "components", "--criterion", "paper"]) == 0
    assert "criterion=paper" in capsys.readouterr().out


def test_data_errors_exit_with_status_1(tmp_path, capsys):
    # Exit codes shared by every famc-* tool (famc.bitstream.tool): 1 data, 2 usage.
    assert main(["-i", str(tmp_path / "missing.obj"), "--cache", str(tmp_path / "missing.pc2")]) == 1
    assert "famc-segment: error:" in capsys.readouterr().err
    assert main(["--sample", "single_triangle", "--max-error", "-1"]) == 1
    assert "max_error" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--sample", "teapot"])


def test_real_files(tmp_path, capsys):
    obj, pc2 = shared_sequence("horse-gallop")
    if not hasattr(pytest.importorskip("famc.encoder.formats"), "read_animation"):
        pytest.skip("famc.encoder.formats.read_animation is not available yet")
    assert main(["-i", str(obj), "--cache", str(pc2), "--max-error", "0.01",
                 "--labels", str(tmp_path / "l.npy")]) == 0
    assert "V=8431 F=48" in capsys.readouterr().out
    assert np.load(tmp_path / "l.npy").shape == (8431,)


def test_render_colours_and_view(tmp_path):
    s = make_sample("rigid_parts")
    render_segmentation(s.frames[0], s.faces, s.labels, tmp_path / "a.png", title="t")
    assert (tmp_path / "a.png").stat().st_size > 1000
    c = part_colours(60)
    assert c.shape == (60, 3) and np.unique(np.round(c, 3), axis=0).shape[0] == 60
    basis = view_basis(s.frames[0])
    np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-12)
    render_segmentation(np.zeros((1, 3)), np.zeros((0, 3), dtype=int), np.zeros(1, int), tmp_path / "b.png")


def test_touching_parts_get_clearly_different_colours():
    """64 parts on a grid (each touching up to 6 others): no colour repeats, and every pair of
    touching parts differs by at least SEPARATED in CIELAB (part numbers run along the rows,
    so colouring by number alone would put similar colours side by side)."""
    from famc.encoder.samples import _grid_faces
    from famc.encoder.segmentation.picture import SEPARATED, _lab, neighbour_colours, part_adjacency
    n = 40
    faces = _grid_faces(n, n)
    row, col = np.divmod(np.arange(n * n), n)
    labels = (row // 5) * 8 + col // 5
    colours = neighbour_colours(faces, labels)
    near = part_adjacency(faces, labels)
    assert sum(len(s) for s in near) == 2 * (2 * 7 * 8 + 7 * 7)   # sides, and corners along the diagonals
    lab = _lab(colours)
    assert min(np.linalg.norm(lab[a] - lab[b]) for a in range(64) for b in near[a]) >= SEPARATED
    assert np.unique(np.round(colours, 4), axis=0).shape[0] == 64
    palette = _lab(part_colours(200))
    gaps = np.linalg.norm(palette[:, None] - palette[None], axis=2) + 1e9 * np.eye(200)
    assert gaps.min() > 5.0                                           # many parts: still distinct
