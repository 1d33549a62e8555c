"""The per-segment choice of transform_linear_bits (encoder/segment_coding.py best_segment, issue 14)."""
from __future__ import annotations

import dataclasses

import numpy as np

from famc.bitstream.headers import decoded_md5
from famc.bitstream.stream import write_payload
from famc.bitstream.units import UnitType
from famc.decoder import decode
from famc.encoder import pipeline, segment_coding
from famc.encoder.config import EncoderConfig
from famc.encoder.samples import make_sample


WALK = 3


def _cost(model, index: int, payload, recon) -> float:
    first, end = model.ctx.seq.segment_range(index)
    bits = 8 * len(write_payload(UnitType.ANIMATION_SEGMENT, payload))
    return bits * max(float(np.square(model.grid[first:end] - recon).sum()), 1e-12) ** segment_coding.RD_EXPONENT


def _coded(model, cfg: EncoderConfig, bl: int):
    """Segment 0 coded at precision ``bl`` the way best_segment codes each candidate."""
    tq, modes, weights = segment_coding.quantised_transforms(model, model.transforms[slice(*model.ctx.seq.segment_range(0))],
                                              bl, cfg)
    return segment_coding.encode_segment(model, tq, 0, cfg, bl, modes, weights)


def test_a_far_too_coarse_precision_walks_past_the_window_and_beats_it(monkeypatch):
    """linear_bits 2 on rigid parts (the rule would give 7): the winner lies beyond 2 ± 1,
    within the walk's reach, and costs less than every precision of the window."""
    s = make_sample("rigid_parts")
    cfg = EncoderConfig(linear_bits=2, linear_bits_walk=WALK, jobs=1).resolved()
    model, _, cfg = pipeline.build_model(s.frames, s.faces, cfg, None)
    seen: list[int] = []
    real = segment_coding.encode_segment

    def recording(model_, tq, index, cfg_, bl=None, modes=None, weights=None):
        seen.append(bl)
        return real(model_, tq, index, cfg_, bl, modes, weights)
    monkeypatch.setattr(segment_coding, "encode_segment", recording)
    payload, recon = segment_coding.best_segment(model, model.transforms, 0, cfg)
    chosen = payload.transform_linear_bits
    assert 3 < chosen <= 3 + WALK
    assert sorted(seen) == list(range(1, max(seen) + 1)) and len(seen) == len(set(seen))  # each coded once
    monkeypatch.setattr(segment_coding, "encode_segment", real)
    window = [_cost(model, 0, *_coded(model, cfg, bl)) for bl in (1, 2, 3)]
    assert _cost(model, 0, payload, recon) < min(window)


def test_the_walked_stream_decodes_to_the_encoders_reconstruction():
    s = make_sample("rigid_parts")
    r = pipeline.encode_animation(s.frames, s.faces, EncoderConfig(linear_bits=2, linear_bits_walk=WALK, jobs=1))
    assert decoded_md5(decode(r.data).frames) == decoded_md5(r.reconstruction)


def test_without_the_walk_only_the_window_is_coded():
    s = make_sample("rigid_parts")
    model, _, cfg = pipeline.build_model(s.frames, s.faces, EncoderConfig(linear_bits=2, jobs=1).resolved(), None)
    payload, _ = segment_coding.best_segment(model, model.transforms, 0, cfg)
    assert payload.transform_linear_bits in (1, 2, 3)


def test_the_precisions_share_the_translations_a_fresh_choice_makes():
    # best_segment's precisions reuse one choice of the translations (they do not depend on
    # linear_bits): every precision's (tq, modes, weights) equals a call that chooses all
    # classes itself, also after the residual step (hence λ) changed on the same model.
    s = make_sample("articulated_chain")
    model, _, cfg = pipeline.build_model(s.frames, s.faces, EncoderConfig(jobs=1).resolved(), None)
    A = model.transforms[slice(*model.ctx.seq.segment_range(0))]
    for qstep in (cfg.residual_qstep, 3 * cfg.residual_qstep):
        step_cfg = dataclasses.replace(cfg, residual_qstep=qstep)
        for bl in (cfg.linear_bits - 1, cfg.linear_bits, cfg.linear_bits + 1):
            shared = segment_coding.quantised_transforms(model, A, bl, step_cfg, 0)
            fresh = segment_coding.quantised_transforms(model, A, bl, step_cfg)
            assert all(np.array_equal(a, b) for a, b in zip(shared, fresh))
    assert 0 < len(model.translations) <= segment_coding.KEPT_TRANSLATIONS
