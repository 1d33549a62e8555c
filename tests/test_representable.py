"""Issue 12, severe case 1: finite outliers are represented within the reported error, or refused.

A spike in one frame (a capture glitch, a bad export) used to decode thousands
of diagonals off in every frame with exit code 0: the residual levels were
clipped to their range and the decoded hash hashed the clipped result.
"""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream.residual_kernels import MAX_LEVEL
from famc.decoder import decode
from famc.encoder import cli
from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.encoder.representable import (ERROR_STEPS, Grid, UnrepresentableError, check_coefficients,
                                        check_reach, check_reconstruction, error_bound)
from famc.encoder.residuals import REFINE_STEPS, forward_dct, refine_levels
from famc.encoder.samples import make_sample


@pytest.fixture(scope="module")
def chain():
    s = make_sample("articulated_chain")
    frames = s.frames.astype(np.float64)
    return frames, s.faces, float(np.linalg.norm(frames[0].max(0) - frames[0].min(0)))


def _spiked(frames: np.ndarray, diagonal: float, size: float) -> np.ndarray:
    out = frames.copy()
    out[7, 5, 0] += size * diagonal           # frame 8, vertex 6 (1-based)
    return out


@pytest.mark.parametrize("size", [1e3, 1e4])
def test_a_spike_within_reach_decodes_within_the_reported_error(chain, size):
    frames, faces, diagonal = chain
    spiked = _spiked(frames, diagonal, size)
    result = encode_animation(spiked, faces, EncoderConfig())
    decoded = decode(result.data).frames.astype(np.float64)
    err = np.linalg.norm(decoded - spiked, axis=2)
    g = result.geometry
    # The spike itself is represented: within a few residual steps, not diagonals.
    assert err[7, 5] < 8 * g.delta * g.step
    assert err.max() / diagonal == pytest.approx(result.max_error[0], rel=1e-6)
    assert err.max() <= error_bound(g, spiked)


def test_a_spike_beyond_reach_is_refused_naming_frame_vertex_and_qp(chain):
    frames, faces, diagonal = chain
    with pytest.raises(UnrepresentableError) as info:
        encode_animation(_spiked(frames, diagonal, 3e4), faces, EncoderConfig())
    message = str(info.value)
    assert "\n" not in message
    assert "frame 8, vertex 6" in message and "--qp 18 or lower" in message
    # ... and the advice works.
    result = encode_animation(_spiked(frames, diagonal, 3e4), faces, EncoderConfig(qp=18))
    assert np.isfinite(decode(result.data).frames).all()


def test_no_quality_setting_carries_1e35_diagonals(chain):
    frames, faces, diagonal = chain
    with pytest.raises(UnrepresentableError, match="frame 8, vertex 6.*no quality setting"):
        encode_animation(_spiked(frames, diagonal, 1e35), faces, EncoderConfig())


def test_an_obj_sequence_with_1e300_in_a_later_frame_is_a_one_line_error(tmp_path, capsys):
    s = make_sample("single_triangle")
    for t, frame in enumerate(s.frames[:4]):
        rows = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in frame]
        if t == 2:
            rows[1] = "v 1e300 0 0"
        faces = [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in s.faces]
        (tmp_path / f"f{t + 1:04d}.obj").write_text("\n".join(rows + faces) + "\n")
    code = cli.main(["-i", str(tmp_path / "f%04d.obj"), "-b", str(tmp_path / "out.famc"), "-q"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "frame 3" in err and "vertex 2" in err
    assert not (tmp_path / "out.famc").exists()


def _grid(qstep: int = 160, qp: int = 30) -> Grid:
    return Grid(np.zeros(3), 1.0, 1000.0, qp, qstep, False)


def test_refinement_follows_a_residual_far_beyond_the_basis_precision():
    rng = np.random.default_rng(1)
    residual = rng.normal(scale=3.0, size=(40, 5, 3))
    residual[7, 2, 0] = 5e6                  # 5e5 steps: the 2^-14 basis alone misses by ~100
    qstep = 160
    delta = qstep / 16
    levels = np.rint(forward_dct(residual) / delta).astype(np.int64)
    levels, decoded = refine_levels(levels, residual, qstep)
    assert np.abs(decoded - residual).max() <= REFINE_STEPS * delta
    untouched = np.rint(forward_dct(residual[:, :2]) / delta).astype(np.int64)
    assert np.array_equal(levels[:, :2], untouched)      # ordinary vertices keep their levels


def test_coefficients_beyond_the_level_range_are_refused():
    g = _grid()
    coeffs = np.zeros((4, 3, 3))
    coeffs[1, 2, 1] = (MAX_LEVEL + 1) * g.delta
    residual = np.zeros((4, 3, 3))
    residual[3, 2, 1] = 1.0
    with pytest.raises(UnrepresentableError, match=r"frame 14, vertex 3: .*±1048575"):
        check_coefficients(coeffs, residual, g, first_frame=10)
    coeffs[1, 2, 1] = (MAX_LEVEL - 1) * g.delta
    check_coefficients(coeffs, residual, g, first_frame=10)


def test_reach_is_an_upper_bound_of_prediction_plus_residual():
    g = _grid()
    q1 = np.full((2, 3), 100, dtype=np.int64)
    grid = np.zeros((3, 2, 3))
    grid[1, 1, 2] = 1e9                       # beyond 2^20 + 24·100 + MAX_LEVEL·10·√3
    with pytest.raises(UnrepresentableError, match="frame 2, vertex 2"):
        check_reach(grid, q1, g, segment_frames=3)
    grid[1, 1, 2] = 1e7
    check_reach(grid, q1, g, segment_frames=3)


def test_the_reconstruction_check_is_the_safety_net():
    g = _grid()
    frames = np.zeros((3, 4, 3))
    recon = frames.astype(np.float32)
    recon[2, 3, 0] = (ERROR_STEPS + 2) * g.delta * g.step * 2
    with pytest.raises(UnrepresentableError, match="frame 3, vertex 4: the stream would decode"):
        check_reconstruction(frames, recon, g)
    recon[2, 3, 0] = g.delta
    error, frame, vertex = check_reconstruction(frames, recon, g)
    assert (frame, vertex) == (3, 4) and error == pytest.approx(g.delta / g.diagonal)


def test_the_summary_reports_the_largest_vertex_error(tmp_path, capsys):
    assert cli.main(["--sample", "articulated_chain", "-b", str(tmp_path / "c.famc")]) == 0
    assert "largest vertex error" in capsys.readouterr().err
