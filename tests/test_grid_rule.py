"""The per-animation first-frame grid and transform precision (encoder/grid_rule.py, issue 14)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from famc.bitstream.headers import decoded_md5
from famc.bitstream.stream import parse_stream
from famc.bitstream.units import UnitType
from famc.decoder import decode
from famc.encoder import grid_rule
from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import make_sample


@pytest.fixture(scope="module")
def wave():
    return make_sample("elastic_wave", nx=16, ny=8, frames=100)   # long enough for a trial


def test_trial_frames_are_a_few_increasing_frames_inside_the_animation():
    for F in (100, 204, 400, 5000):
        sub, length = grid_rule.trial_frames(F, 64)
        assert 0 < sub.size <= grid_rule.TRIAL_SHARE * F + 1 and np.all(np.diff(sub) > 0)
        assert 0 <= sub[0] and sub[-1] < F and sub.size % length == 0 and length <= 64
    assert grid_rule.trial_frames(48, 64) is None           # horse-gallop's length: the rules


def test_the_choice_is_deterministic_in_range_and_lands_in_the_headers(wave):
    cfg = EncoderConfig(qp=30, grid_trial=True, jobs=1)
    rule = cfg.resolved()
    a = encode_animation(wave.frames, wave.faces, cfg)
    b = encode_animation(wave.frames, wave.faces, cfg)
    assert a.data == b.data
    allowed = {(rule.position_bits, rule.linear_bits)} | {
        (c.position_bits, c.linear_bits) for c in
        (grid_rule.candidate_config(rule, o) for o in grid_rule.CANDIDATES)}
    assert (a.config.position_bits, a.config.linear_bits) in allowed
    parsed = parse_stream(a.data)
    assert parsed.of_type(UnitType.MESH)[0].position_bits == a.config.position_bits
    for seg in parsed.of_type(UnitType.ANIMATION_SEGMENT):   # best_segment's window around the choice
        assert abs(seg.transform_linear_bits - a.config.linear_bits) <= 1
    assert decoded_md5(decode(a.data).frames) == decoded_md5(a.reconstruction)


def test_the_chosen_values_given_explicitly_give_the_same_stream(wave):
    cfg = EncoderConfig(qp=30, grid_trial=True, jobs=1)
    chosen, labels = grid_rule.choose_grid(wave.frames, wave.faces, cfg)
    assert chosen.position_bits is not None and chosen.linear_bits is not None
    a = encode_animation(wave.frames, wave.faces, cfg)
    # The trial's partition is the encode's own: without it the same stream comes out.
    b = encode_animation(wave.frames, wave.faces, replace(chosen, grid_trial=False))
    assert a.data == b.data
    assert encode_animation(wave.frames, wave.faces, replace(chosen, grid_trial=False), labels=labels).data == a.data


@pytest.mark.parametrize("given", [dict(position_bits=12), dict(linear_bits=6), dict(grid_trial=False)])
def test_explicit_values_or_the_trial_off_keep_the_configuration(wave, given):
    cfg = replace(EncoderConfig(qp=30, grid_trial=True, jobs=1), **given)
    assert grid_rule.choose_grid(wave.frames, wave.faces, cfg) == (cfg, None)


def test_too_short_an_animation_keeps_the_rules():
    s = make_sample("rigid_parts", frames=50)
    cfg = EncoderConfig(grid_trial=True, jobs=1)
    assert grid_rule.choose_grid(s.frames, s.faces, cfg) == (cfg, None)
