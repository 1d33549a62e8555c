"""RDOQ of the residual coefficients (encoder/rdoq.py): objective, rate, limits, closed loop."""
from __future__ import annotations

import types

import numpy as np
import pytest

from famc.bitstream import process
from famc.bitstream.cabac.coder import CabacEncoder
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.residual_coding import ResidualCodec, count_levels, lower_neighbours
from famc.bitstream.residual_kernels import MAX_LEVEL
from famc.bitstream.units import UnitType
from famc.conformance.evaluation.ratio import rate_ratio
from famc.decoder import decode
from famc.encoder import rdoq
from famc.encoder.config import EncoderConfig, from_options
from famc.encoder.pipeline import build_model, encode_animation
from famc.encoder.residuals import choose_levels, forward_dct, quantise, reconstruct
from famc.encoder.samples import make_sample

CODEC = ResidualCodec(0)


def _segment(N: int, V: int, faces: np.ndarray) -> types.SimpleNamespace:
    seq = SequenceHeader(num_vertices=V, num_frames=N, segment_frames=N)
    mesh = types.SimpleNamespace(faces=faces, coded_faces=faces)   # no vertex copies
    ctx = types.SimpleNamespace(seq=seq, get=lambda t: mesh if t == UnitType.MESH else None)
    return types.SimpleNamespace(ctx=ctx, segment_index=0)


def coded_bits(levels: np.ndarray, faces: np.ndarray) -> int:
    """Bits of the levels coded by the normative residual codec (its own CABAC block)."""
    enc = CabacEncoder(CODEC.pre_ctx_state)
    CODEC.encode(enc, _segment(levels.shape[0], levels.shape[1], faces), levels)
    return 8 * len(enc.finish())


def synthetic(seed: int, N: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Laplacian coefficients over a sheet mesh, decaying with frequency, spatially correlated."""
    s = make_sample("elastic_wave", nx=12, ny=8, frames=4)
    V = s.frames.shape[1]
    rng = np.random.default_rng(seed)
    smooth = np.cumsum(rng.laplace(0.0, 1.0, (N, V, 3)), axis=1) / np.sqrt(np.arange(1, V + 1))[None, :, None]
    noise = rng.laplace(0.0, 1.0, (N, V, 3))
    scale = 40.0 * np.exp(-np.arange(N) / 5.0)[:, None, None]
    return scale * (smooth + noise), s.faces


def real_cost(coeffs: np.ndarray, qstep: int, levels: np.ndarray, faces: np.ndarray, kappa: float) -> float:
    """J / Δ² with the true CABAC bits: distortion in the coefficient domain + κ · bits."""
    x = np.abs(coeffs) * (16.0 / qstep)
    return float(np.square(x - np.abs(levels)).sum()) + kappa * coded_bits(levels, faces)


@pytest.mark.parametrize("seed,qstep", [(0, 64), (1, 160), (2, 400), (3, 1000)])
def test_rdoq_never_increases_the_cost_of_the_dead_zone_start(seed, qstep):
    c, faces = synthetic(seed)
    start = quantise(c, qstep)
    k = rdoq.LAMBDA_SCALE
    levels = rdoq.rdoq_levels(c, qstep, faces)                # priced by the coder's adaptive states
    assert not np.array_equal(levels, start)                  # it did decide something
    assert real_cost(c, qstep, levels, faces, k) < real_cost(c, qstep, start, faces, k)


def test_its_rate_is_the_residual_walks_counting_sink():
    # The bits RDOQ charged its decisions are exactly what the walk's counting sink charges
    # the levels it chose from the block's initial states (no second model of the syntax),
    # and the coder spends them (up to the arithmetic coder's few bits).
    c, faces = synthetic(4)
    for qstep in (48, 300):
        levels, bits = rdoq.decide(c, qstep, faces)
        ctx = np.array(CabacEncoder(CODEC.pre_ctx_state).ctx)
        assert count_levels(ctx, levels, lower_neighbours(faces, c.shape[1])) == pytest.approx(bits, abs=1e-9)
        real = coded_bits(levels, faces)
        assert abs(bits - real) <= 0.02 * real + 16


def elastic_residual() -> tuple[np.ndarray, np.ndarray, int]:
    """The residual the encoder leaves on the elastic wave (its own prediction, qp 30):
    (residual (N, V, 3) grid units, faces, the qp's residual_qstep)."""
    s = make_sample("elastic_wave")
    model, tq, cfg = build_model(s.frames, s.faces, EncoderConfig().resolved(), None)
    first, end = model.ctx.seq.segment_range(0)
    skin = model.skin
    P = process.predict(tq[first:end], model.mesh.q1, model.centroids, skin.influences, skin.weights,
                        skin.weight_bits, cfg.linear_bits, cfg.translation_bits)
    return model.grid[first:end] - P, model.mesh.faces, cfg.residual_qstep


def test_rate_strictly_lower_at_matched_distortion_on_an_elastic_animation():
    """Residual bits against the reconstruction's true squared error (normative inverse),
    over steps from 1/4 to 2 times the default: RDOQ needs fewer bits for the same error."""
    resid, faces, q0 = elastic_residual()
    coeffs = forward_dct(resid)
    curves: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
    for qstep in np.unique(np.round(q0 * np.geomspace(0.25, 2.0, 7)).astype(int)):
        for on in (False, True):
            levels = choose_levels(coeffs, int(qstep), faces=faces, rdoq=on)
            sse = float(np.square(resid - reconstruct(levels, int(qstep))).sum())
            curves[on].append((coded_bits(levels, faces), sse))
    ratio = rate_ratio(curves[True], curves[False])
    assert ratio is not None and ratio < 0.95                 # measured 0.79


def test_zero_lambda_is_plain_rounding():
    c, faces = synthetic(5)
    for qstep in (16, 100, 777):
        rounded = quantise(c, qstep, deadzone=0.5)
        assert np.array_equal(rdoq.rdoq_levels(c, qstep, faces, kappa=0.0), rounded)


def test_levels_stay_within_the_syntax_range():
    c, faces = synthetic(6, N=8)
    c[0, :4] = [[1e12, -1e12, 3e9]] * 4
    c[1, 7] = [-5e11, 0.0, 2.0]
    levels = choose_levels(c, 1, faces=faces, rdoq=True)
    assert levels.dtype == np.int64 and int(np.abs(levels).max()) == MAX_LEVEL
    assert np.all(np.sign(levels) * np.sign(c) >= 0)          # never a flipped sign
    coded_bits(levels, faces)                                 # the codec accepts them


def test_no_faces_and_tiny_segments():
    for N, V in ((1, 1), (1, 3), (5, 1)):
        c = np.random.default_rng(N * 10 + V).normal(0, 50, (N, V, 3))
        levels = choose_levels(c, 32, faces=None, rdoq=True)
        assert levels.shape == (N, V, 3)
        coded_bits(levels, np.zeros((0, 3), dtype=np.int64))


@pytest.mark.parametrize("name,options", [("elastic_wave", dict(qp=42, weight_bits=0)),
                                          ("articulated_chain", dict(qp=42)), ("components", {})])
def test_round_trip_bit_exact(name, options):
    s = make_sample(name)
    bits = {}
    for on in (False, True):
        r = encode_animation(s.frames, s.faces, EncoderConfig(segment_frames=16, rdoq=on, effort=0, **options))
        anim = decode(r.data)
        assert np.array_equal(anim.frames, r.reconstruction)  # encoder loop == decoder, bit for bit
        bits[on] = r.block_bits["segment_residuals"]
    assert bits[True] <= bits[False]
    if name == "elastic_wave":                                # a residual worth deciding on
        assert bits[True] < bits[False]


def test_option_and_config_file(tmp_path):
    assert EncoderConfig().rdoq is True
    assert from_options(rdoq=False).rdoq is False
    f = tmp_path / "enc.cfg"
    f.write_text("rdoq = off\n", encoding="utf-8")
    assert from_options(f).rdoq is False
    from famc.encoder.cli import _config, build_parser
    assert _config(build_parser().parse_args(["--no-rdoq", "-b", "x"])).rdoq is False
    assert _config(build_parser().parse_args(["-b", "x"])).rdoq is True


def test_bad_lambda_is_refused():
    c, faces = synthetic(7, N=2)
    for kappa in (-1.0, float("nan")):
        with pytest.raises(ValueError):
            rdoq.rdoq_levels(c, 16, faces, kappa=kappa)
