"""The precision of the transforms the skinning weights are fitted against (issue 14, rate21)."""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream.process import part_centroids
from famc.encoder import pipeline
from famc.encoder.config import EncoderConfig
from famc.encoder.framesource import as_source
from famc.encoder.pipeline import SKIN_FIT_SHARE, encode_animation, skin_fit_bits
from famc.encoder.samples import make_sample
from famc.encoder.transforms import dequantise_transforms, fit_part_transforms, quantise_transforms, rounding_share


def _problem(seed: int, noise: float):
    """Three parts of random points moving by random affine maps, plus ``noise`` per vertex."""
    rng = np.random.default_rng(seed)
    V, N, K = 60, 7, 3
    q1 = rng.integers(-200, 200, size=(V, 3)).astype(np.int64)
    labels = np.sort(rng.integers(0, K, size=V))
    labels[:K] = np.arange(K)
    c = part_centroids(q1, labels, K)
    L = np.eye(3) + rng.normal(scale=0.2, size=(N, K, 3, 3))
    T = rng.normal(scale=50.0, size=(N, K, 3))
    y = np.einsum("nvij,vj->nvi", L[:, labels], q1 - c[labels]) + T[:, labels]
    y += rng.normal(scale=noise, size=y.shape)
    return y, q1, labels, K, c


@pytest.mark.parametrize("seed,noise", [(0, 0.5), (1, 3.0), (2, 20.0)])
def test_rounding_share_is_the_direct_ratio(seed, noise):
    y, q1, labels, K, c = _problem(seed, noise)
    A = fit_part_transforms(y, q1, labels, K, c)
    bl, bt = 5, 0
    Aq = dequantise_transforms(quantise_transforms(A, bl, bt), bl, bt)
    x = (q1 - c[labels]).astype(np.float64)

    def moved(B):
        return np.einsum("nvij,vj->nvi", B[:, labels, :9].reshape(len(B), -1, 3, 3), x) + B[:, labels, 9:]
    direct = np.square(moved(Aq) - moved(A)).sum() / np.square(y - moved(A)).sum()
    assert rounding_share(y, q1, labels, c, A, bl, bt) == pytest.approx(direct, rel=1e-9)
    # Read through a frame source block by block, the same value.
    assert rounding_share(as_source(y), q1, labels, c, A, bl, bt) == pytest.approx(direct, rel=1e-9)


def test_rounding_share_of_an_exact_fit():
    y, q1, labels, K, c = _problem(3, 0.0)
    A = fit_part_transforms(y, q1, labels, K, c)
    share = rounding_share(y, q1, labels, c, A, 4, 0)
    assert share > 1e3          # the fit error is rounding noise of float64, the rounding is not


def test_skin_fit_bits_rule():
    assert skin_fit_bits(7, 0.0, 28) == 6
    assert skin_fit_bits(7, SKIN_FIT_SHARE * 0.99, 28) == 6
    assert skin_fit_bits(7, SKIN_FIT_SHARE, 28) == 7
    assert skin_fit_bits(0, 0.0, 28) == 0              # never below 0
    # The bound follows qp: 9 qp finer halves it.
    assert skin_fit_bits(8, SKIN_FIT_SHARE * 0.6, 37) == 8
    assert skin_fit_bits(8, SKIN_FIT_SHARE * 0.4, 37) == 7
    assert skin_fit_bits(5, SKIN_FIT_SHARE * 1.9, 19) == 4


def test_the_rule_reaches_the_encoder(monkeypatch):
    """A share below the bound changes the stream (the coarser fit), above it does not."""
    s = make_sample("elastic_wave", nx=12, ny=6, frames=12)
    cfg = EncoderConfig(qp=28, jobs=1)
    monkeypatch.setattr(pipeline, "SKIN_FIT_SHARE", 0.0)
    at_linear_bits = encode_animation(s.frames, s.faces, cfg)
    monkeypatch.setattr(pipeline, "SKIN_FIT_OFFSET", 0)
    monkeypatch.setattr(pipeline, "SKIN_FIT_SHARE", np.inf)
    offset_zero = encode_animation(s.frames, s.faces, cfg)
    assert offset_zero.data == at_linear_bits.data
    monkeypatch.setattr(pipeline, "SKIN_FIT_OFFSET", -1)
    coarser = encode_animation(s.frames, s.faces, cfg)
    assert coarser.num_parts > 1 and coarser.data != at_linear_bits.data
