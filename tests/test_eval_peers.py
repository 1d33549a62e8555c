"""The peers of famc-eval: PCA coder, famc without motion, k-means parts, Draco (when installed)."""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream.errors import BitstreamError
from famc.conformance.evaluation.methods import kmeans_labels
from famc.conformance.evaluation.motionless import encode_motionless
from famc.conformance.evaluation.pca import choose_components, decode_pca, encode_pca
from famc.conformance.metrics import kg_error
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.samples import make_sample


@pytest.fixture(scope="module")
def wave():
    return make_sample("elastic_wave", nx=12, ny=8, frames=16)


def test_pca_round_trip_and_quality_knob(wave):
    kg = []
    for qp in (24, 42):
        r = encode_pca(wave.frames, wave.faces, EncoderConfig(qp=qp))
        frames, faces = decode_pca(r.data)
        assert np.array_equal(frames, r.reconstruction)
        assert np.array_equal(faces, wave.faces)
        kg.append(kg_error(wave.frames, frames))
    assert kg[1] < kg[0] < 5


def test_pca_with_all_components_is_close(wave):
    F = wave.frames.shape[0]
    r = encode_pca(wave.frames, wave.faces, EncoderConfig(qp=48), num_components=F)
    assert r.num_components == F
    assert kg_error(wave.frames, r.reconstruction) < 0.1


def test_choose_components():
    s = np.array([10.0, 1.0, 0.1, 0.0])
    # delta²/12 = 0.0025: dropping s[2:] leaves 0.01 (too much), dropping s[3:] leaves 0.
    assert choose_components(s, 1, delta=np.sqrt(12) * 0.05) == 3
    assert choose_components(s, 1, delta=100.0) == 1


def test_pca_rejects_other_data():
    with pytest.raises(BitstreamError):
        decode_pca(b"famc" + bytes(40))


@pytest.mark.parametrize("segment_frames", [64, 6])
def test_motionless_stream_is_a_famc_stream(wave, segment_frames):
    cfg = EncoderConfig(qp=30, segment_frames=segment_frames)
    data, recon, mesh_bytes = encode_motionless(wave.frames, wave.faces, cfg)
    anim = decode(data)
    assert np.array_equal(anim.frames, recon)
    assert 0 < mesh_bytes < len(data)
    assert kg_error(wave.frames, recon) < 2.0


def test_motionless_of_a_still_animation_is_cheap():
    s = make_sample("rigid_parts", parts=2, resolution=6, frames=10, seed=1)
    still = np.repeat(s.frames[:1], 10, axis=0)
    moving, _, _ = encode_motionless(s.frames, s.faces, EncoderConfig(qp=30))
    static, recon, _ = encode_motionless(still, s.faces, EncoderConfig(qp=30))
    assert len(static) < len(moving)
    assert np.allclose(recon, still, atol=1e-3)


def test_kmeans_labels_cluster_trajectories():
    rng = np.random.default_rng(5)
    F = 15
    path = np.cumsum(rng.normal(size=(F, 1, 3)), axis=0)
    # Two groups of vertices: one follows ``path``, the other its mirror image.
    frames = np.concatenate([path + rng.normal(0, 0.01, (F, 20, 3)),
                             -path + rng.normal(0, 0.01, (F, 30, 3))], axis=1)
    labels = kmeans_labels(frames, 2)
    assert labels.shape == (50,)
    assert len(set(labels[:20])) == 1 and len(set(labels[20:])) == 1 and labels[0] != labels[-1]
    s = make_sample("rigid_parts", parts=3, resolution=6, frames=20, seed=2)
    assert np.array_equal(kmeans_labels(s.frames, 4), kmeans_labels(s.frames, 4))     # seeded
    assert len(np.unique(kmeans_labels(s.frames, 4))) <= 4


def test_draco_order_is_recovered():
    pytest.importorskip("DracoPy")
    from famc.conformance.evaluation.draco import encode_decode_draco
    s = make_sample("rigid_parts", parts=2, resolution=8, frames=4, seed=0)
    r = encode_decode_draco(s.frames, s.faces, 14)
    extent = float(np.ptp(s.frames[0], axis=0).max())
    # 14 bits: each coordinate within half a step of a (2^14 - 1)-level grid over the frame.
    assert np.abs(r.decoded - s.frames).max() <= extent / (2 ** 14 - 1)
    assert r.nbytes > 0


def test_sweep_skips_draco_without_dracopy(monkeypatch, capsys):
    from famc.conformance.evaluation import draco, sweep
    monkeypatch.setattr(draco, "available", lambda: False)
    s = make_sample("single_triangle", frames=4)
    rows = sweep.sweep([sweep.Sequence("tri", s.frames, s.faces)], ["famc", "draco"],
                       {"famc": [30]}, progress=False, log=None)
    assert [r.method for r in rows] == ["famc"]
