"""The encoder's rate–distortion search (``effort``) and the continued segmentation it uses."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from famc.decoder import decode
from famc.encoder.config import EncoderConfig, from_options, residual_step_rel, segmentation_bound
from famc.encoder.errors import OptionError
from famc.encoder.pipeline import encode_animation
from famc.encoder.segment_coding import RD_EXPONENT
from famc.encoder.rdsearch import EFFORTS, Candidate, evaluation_frames, search
from famc.encoder.samples import make_sample
from famc.encoder.segmentation import iter_segmentations, segment, segment_bounds


@pytest.fixture(scope="module")
def wave():
    return make_sample("elastic_wave", nx=16, ny=8, frames=40)


def _point(frames: np.ndarray, result) -> tuple[float, float]:
    return 8 * len(result.data), float(np.square(result.reconstruction - frames).sum())


def _criterion(frames: np.ndarray, result, slope: float = RD_EXPONENT) -> float:
    bits, sse = _point(frames, result)
    return bits * sse ** slope


def test_effort_0_is_the_fixed_rules(wave):
    cfg = EncoderConfig(qp=30, effort=0)
    r = encode_animation(wave.frames, wave.faces, cfg)
    delta = residual_step_rel(30)
    assert r.config.max_error == segmentation_bound(delta)
    assert r.config.position_bits == int(np.ceil(np.log2(4.0 / delta)))
    assert r.config.linear_bits == r.config.position_bits - 5
    labels = segment(wave.frames, wave.faces, segmentation_bound(delta)).labels
    explicit = replace(cfg, max_error=r.config.max_error, position_bits=r.config.position_bits,
                       residual_qstep=r.config.residual_qstep)
    assert encode_animation(wave.frames, wave.faces, explicit, labels=labels).data == r.data
    choice = search(wave.frames, wave.faces, cfg)
    assert choice.config == cfg and choice.candidate == Candidate() and not choice.costs


@pytest.mark.parametrize("effort", [1, 2])
def test_search_never_worse_than_the_rules(wave, effort):
    choice = search(wave.frames, wave.faces, EncoderConfig(effort=effort))
    assert Candidate() in choice.costs
    assert choice.costs[choice.candidate] == min(choice.costs.values())
    assert choice.costs[choice.candidate] <= choice.costs[Candidate()]
    # The whole animation was the evaluation: its cost is the real encode's criterion.
    assert choice.result is not None and choice.result.config.effort == effort
    assert _criterion(wave.frames, choice.result, choice.slope) == pytest.approx(
        choice.costs[choice.candidate], rel=1e-9)
    again = encode_animation(wave.frames, wave.faces, replace(choice.config, effort=0), labels=choice.labels)
    assert again.data == choice.result.data
    assert choice.costs[choice.candidate] <= _criterion(
        wave.frames, encode_animation(wave.frames, wave.faces, EncoderConfig(effort=0)), choice.slope)


def test_slope_is_the_rules_own(wave):
    """γ is the secant of the fixed rules' curve between qp − 3 and qp (effort 1)."""
    choice = search(wave.frames, wave.faces, EncoderConfig(qp=30, effort=1))
    (r0, d0), (r1, d1) = choice.points[Candidate(qp=-3)], choice.points[Candidate()]
    assert choice.slope == pytest.approx(float(np.clip(-np.log(r0 / r1) / np.log(d0 / d1), 0.1, 1.0)))
    # The qp − 3 point is the fixed rules of qp 27, on the partition continued from qp 30's own.
    b30, b27 = (EncoderConfig(qp=qp).resolved().max_error for qp in (30, 27))
    labels = segment_bounds(wave.frames, wave.faces, [b30, b27])[1].labels
    rules27 = encode_animation(wave.frames, wave.faces, EncoderConfig(qp=27, effort=0), labels=labels)
    assert _point(wave.frames, rules27) == pytest.approx((r0, d0), rel=1e-12)


def test_the_rules_are_coded_on_effort_0s_partition(wave):
    # The rules' candidate is effort 0's own encode, not a partition continued from a finer
    # bound (whose one part more made effort 1 cost 1.2 % more than effort 0 on chicken; on
    # this sample at qp 30 the continued partition differs too), so where the rules win the
    # stream is effort 0's; the finer bounds come from a second segmentation, made only when
    # the search walks to them.
    s = wave
    b = EncoderConfig(qp=30).resolved().max_error
    assert not np.array_equal(segment(s.frames, s.faces, b).labels,
                              segment_bounds(s.frames, s.faces, [0.7 * b, b])[1].labels)
    choice = search(s.frames, s.faces, EncoderConfig(qp=30, effort=1))
    rules = encode_animation(s.frames, s.faces, EncoderConfig(qp=30, effort=0))
    assert _point(s.frames, rules) == pytest.approx(choice.points[Candidate()], rel=1e-12)
    finer = any(c.bound < 1.0 for c in choice.points)
    assert finer == (not any(c.bound > 1.0 and choice.costs[c] < choice.costs[Candidate()]
                             for c in choice.costs))


def test_effort_1_stream_decodes_to_the_reconstruction(wave):
    r = encode_animation(wave.frames, wave.faces, EncoderConfig(effort=1))
    assert np.array_equal(decode(r.data).frames, r.reconstruction)


def test_search_on_a_sub_sequence():
    s = make_sample("articulated_chain", frames=80)
    cfg = EncoderConfig(effort=1, segment_frames=16)
    effort = replace(EFFORTS[1], samples=32 * s.frames.shape[1])      # two windows of 16 frames
    choice = search(s.frames, s.faces, cfg, effort=effort)
    assert choice.result is None and choice.labels is not None and choice.labels.shape == (s.frames.shape[1],)
    assert Candidate() in choice.points and Candidate(qp=-3) in choice.points
    assert choice.costs[choice.candidate] == min(choice.costs.values())
    assert choice.config.max_error is not None and choice.config.position_bits is not None
    r = encode_animation(s.frames, s.faces, replace(choice.config, effort=0), labels=choice.labels)
    assert np.array_equal(decode(r.data).frames, r.reconstruction)


def test_explicit_values_are_not_searched(wave):
    cfg = EncoderConfig(effort=2, max_error=2e-3, position_bits=11, residual_qstep=90)
    choice = search(wave.frames, wave.faces, cfg)
    assert not choice.points and choice.config == cfg
    assert (choice.config.max_error, choice.config.position_bits, choice.config.residual_qstep) == (2e-3, 11, 90)
    fixed = encode_animation(wave.frames, wave.faces, replace(cfg, effort=0))
    assert encode_animation(wave.frames, wave.faces, cfg).data == fixed.data


def test_imposed_labels_are_kept(wave):
    labels = (np.arange(wave.frames.shape[1]) * 3) // wave.frames.shape[1]
    choice = search(wave.frames, wave.faces, EncoderConfig(effort=2), labels=labels)
    assert all(c.bound == 1.0 for c in choice.costs) and choice.labels is labels
    assert choice.result.num_parts == 3
    # Effort 1 searches the bound only: with a partition imposed it is effort 0.
    assert not search(wave.frames, wave.faces, EncoderConfig(effort=1), labels=labels).points
    assert (encode_animation(wave.frames, wave.faces, EncoderConfig(effort=1), labels=labels).data
            == encode_animation(wave.frames, wave.faces, EncoderConfig(effort=0), labels=labels).data)


def test_one_frame_needs_no_segmentation(wave):
    r = encode_animation(wave.frames[:1], wave.faces, EncoderConfig(effort=1))
    assert r.num_parts == 1 and np.array_equal(decode(r.data).frames, r.reconstruction)


@pytest.mark.parametrize("F, seg, budget, pieces, expect, length", [
    (40, 64, 64, 2, list(range(40)), 64),                  # the budget covers it: all, real segments
    (400, 64, None, 1, list(range(400)), 64),              # no budget: everything
    (400, 64, 64, 1, list(range(192, 256)), 64),           # the middle of 6 full segments
    (400, 64, 64, 2, [*range(96, 128), *range(288, 320)], 32),
    (100, 16, 32, 1, [*range(16, 32), *range(64, 80)], 16),  # windows never longer than a segment
    (130, 64, 64, 1, list(range(64, 128)), 64),            # of 2 full segments (the third is short), the second
])
def test_evaluation_frames(F, seg, budget, pieces, expect, length):
    sub, got = evaluation_frames(F, seg, budget, pieces)
    assert sub.tolist() == expect and got == length
    assert np.all(sub[::length] % length == 0)             # windows aligned to their length


def test_effort_option_range():
    assert EncoderConfig().effort == 0          # the fixed rules: the default fits the time budget
    assert from_options(effort=2).effort == 2
    with pytest.raises(OptionError, match="effort"):
        from_options(effort=3)


def test_continued_segmentation_respects_each_bound():
    s = make_sample("elastic_wave", nx=20, ny=10, frames=30)
    bounds = [4e-3, 5e-4, 1e-3, 2e-3]
    segs = segment_bounds(s.frames, s.faces, bounds)
    assert [g.max_error for g in segs] == bounds
    for g in segs:
        assert g.error_sq <= g.bound_sq * (1 + 1e-9) and g.error <= g.max_error * (1 + 1e-9)
        assert np.array_equal(np.unique(g.labels), np.arange(g.num_parts))
    parts = [g.num_parts for g in sorted(segs, key=lambda g: g.max_error)]
    assert parts == sorted(parts, reverse=True) and parts[0] > parts[-1]
    # The finest is a plain segmentation at its bound.
    assert np.array_equal(segs[1].labels, segment(s.frames, s.faces, 5e-4).labels)


def test_continued_segmentation_rejects_bad_bounds(wave):
    with pytest.raises(OptionError):
        segment_bounds(wave.frames, wave.faces, [])
    with pytest.raises(OptionError, match="max_error"):
        segment_bounds(wave.frames, wave.faces, [1e-3, -1.0])
    with pytest.raises(OptionError, match="increase"):
        next(iter_segmentations(wave.frames, wave.faces, [2e-3, 1e-3]))
    twice = segment_bounds(wave.frames, wave.faces, [1e-3, 1e-3])
    assert np.array_equal(twice[0].labels, twice[1].labels)
