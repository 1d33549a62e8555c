"""The rate control's reuse (issue 15 item 1): a model coded again at another residual step
writes the stream a plain encode writes; the patch trial's vertices and settings."""
from dataclasses import replace

import numpy as np
import pytest

from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.encoder.rc_models import ModelCache
from famc.encoder.rc_onemodel import MAX_MODELS
from famc.encoder.rc_trial import PatchTrial, patch_vertices
from famc.encoder.ratecontrol import Stats, TargetMissed, encode_to_target
from famc.encoder.samples import make_sample


@pytest.fixture(scope="module")
def chain():
    return make_sample("articulated_chain", frames=24)


def test_a_cached_model_coded_at_another_step_is_the_plain_encode(chain):
    cache = ModelCache()
    rule = encode_animation(chain.frames, chain.faces, EncoderConfig(jobs=1), model_builder=cache)
    for factor in (0.7, 1.4):
        cfg = replace(rule.config, residual_qstep=max(1, round(rule.config.residual_qstep * factor)))
        again = encode_animation(chain.frames, chain.faces, cfg, model_builder=cache)
        plain = encode_animation(chain.frames, chain.faces, cfg)
        assert again.data == plain.data and again.config == plain.config
        assert np.array_equal(again.reconstruction, plain.reconstruction)
    assert cache.builds == 1 and cache.reused == 2


def test_a_cached_model_prices_the_vertex_order_again_with_copies():
    from famc.conformance.evaluation.variants import grow_charts, split_seams
    s = make_sample("articulated_chain", frames=16)
    v = split_seams(s.frames.astype(np.float64), s.faces, grow_charts(s.faces, 10, seed=5))
    frames, faces = v.frames, v.faces
    cache = ModelCache()
    rule = encode_animation(frames, faces, EncoderConfig(jobs=1), model_builder=cache)
    cfg = replace(rule.config, residual_qstep=rule.config.residual_qstep * 2)
    again = encode_animation(frames, faces, cfg, model_builder=cache)
    assert again.data == encode_animation(frames, faces, cfg).data
    # One build: the output-order twin is the traversal's model renumbered (vertex_order_choice).
    assert cache.reused >= 1 and cache.builds == 1


def test_another_qp_is_another_model(chain):
    cache = ModelCache()
    a = encode_animation(chain.frames, chain.faces, EncoderConfig(jobs=1, qp=24), model_builder=cache)
    b = encode_animation(chain.frames, chain.faces, EncoderConfig(jobs=1, qp=30), model_builder=cache)
    assert cache.builds == 2 and cache.reused == 0
    assert b.data == encode_animation(chain.frames, chain.faces, EncoderConfig(jobs=1, qp=30)).data != a.data


def test_the_patches_take_about_the_share_asked():
    s = make_sample("articulated_chain", frames=4)
    V = s.frames.shape[1]
    count = V // 5
    picked = patch_vertices(s.frames[0].astype(np.float64), s.faces, count)
    # Whole patches of count / 4 vertices until count are taken: at most one patch more.
    assert count <= picked.size <= count + count // 4 and np.all(np.diff(picked) > 0)
    assert patch_vertices(s.frames[0].astype(np.float64), s.faces, V + 1).size == V


def test_a_mesh_of_small_pieces_gets_a_patch_on_several_of_them():
    s = make_sample("components", pieces=16, groups=4, resolution=4, frames=4)
    V = s.frames.shape[1]
    picked = patch_vertices(s.frames[0].astype(np.float64), s.faces, V // 4)
    assert picked.size >= V // 4
    piece = V // 16
    assert len(set((picked // piece).tolist())) >= 4


def test_the_trial_keeps_the_wholes_absolute_residual_step_and_bound(chain):
    from famc.encoder.rc_landing import rule_at
    first = chain.frames[0].astype(np.float64)
    whole = rule_at(EncoderConfig(jobs=1), 30.0, first)
    trial = PatchTrial(chain.frames, chain.faces, EncoderConfig(jobs=1))
    sub = trial.setting(whole)
    from famc.encoder.rc_trial import _diagonal, _step
    delta = whole.residual_qstep * _step(first, whole.position_bits)
    sub_delta = sub.residual_qstep * _step(trial.sub_first, sub.position_bits)
    assert sub_delta == pytest.approx(delta, rel=0.02)
    assert sub.max_error * _diagonal(trial.sub_first) == pytest.approx(whole.max_error * _diagonal(first))
    assert sub.linear_bits == whole.linear_bits and sub.weld is False and sub.hashes is False
    assert 0.0 < trial.error(whole) < 1.0


@pytest.mark.parametrize("kind,target,trial", [("kg", 0.2, False), ("rmse", 1e-3, False), ("kg", 0.2, True)])
def test_the_rate_control_returns_a_stream_its_config_re_encodes(chain, kind, target, trial):
    stats = Stats()
    try:
        result, reached = encode_to_target(chain.frames, chain.faces, EncoderConfig(jobs=1, rate_trial=trial),
                                           kind=kind, target=target, stats=stats)
    except TargetMissed as missed:
        result = missed.result
    assert stats.trials == int(trial) and stats.model_builds >= 1
    assert encode_animation(chain.frames, chain.faces, result.config).data == result.data


def test_one_model_codes_one_model_and_takes_the_probed_segments_into_the_stream(chain):
    s = chain
    stats = Stats()
    try:
        result, _ = encode_to_target(s.frames, s.faces, EncoderConfig(jobs=1), kind="rmse",
                                     target=1e-3, stats=stats, one_model=True)
    except TargetMissed as missed:
        result = missed.result
    assert 1 <= stats.model_builds <= MAX_MODELS and stats.probed_segments >= 1 and stats.reused_segments >= 1
    assert encode_animation(s.frames, s.faces, result.config).data == result.data


def test_the_first_qp_of_a_grid():
    from famc.encoder.rc_landing import grid_bits
    from famc.encoder.rc_staircase import band_first
    for q in range(12, 50):
        first = band_first(q)
        assert grid_bits(first) == grid_bits(q) and q - 5 <= first <= q
        assert first == q - 5 or grid_bits(first - 1) != grid_bits(q)
    assert band_first(30) == 30 and band_first(35) == 30 and band_first(29) == 24


def test_one_model_with_welded_copies_writes_the_plain_encode_of_its_config():
    from famc.conformance.evaluation.variants import grow_charts, split_seams
    s = make_sample("articulated_chain", frames=16)
    v = split_seams(s.frames.astype(np.float64), s.faces, grow_charts(s.faces, 10, seed=5))
    stats = Stats()
    try:
        result, _ = encode_to_target(v.frames, v.faces, EncoderConfig(jobs=1), kind="kg",
                                     target=0.2, stats=stats, one_model=True)
    except TargetMissed as missed:
        result = missed.result
    # At most MAX_MODELS models, each at its own qp's rules (rc_onemodel.land).
    assert 1 <= stats.model_builds <= MAX_MODELS and stats.reused_segments >= 1
    assert encode_animation(v.frames, v.faces, result.config).data == result.data


def test_the_step_search_drops_the_trials_point_after_two_probes_and_keeps_a_useless_finer_step_out():
    from famc.encoder.rc_onemodel import OneModel
    one = object.__new__(OneModel)          # the search alone: probes given, no model
    one.rule_step, one.expected, one.probed = 172, 0.977e-3, {208: 1.139e-3}
    assert one.step_for(1.02e-3) == 181     # the trial's point at the rule's step gives alpha
    one.probed[181] = 1.095e-3
    assert one.step_for(1.02e-3) == 141     # two probes: their own alpha, the trial's point dropped
    one.probed = {78: 1.21, 36: 1.197, 20: 1.176}
    assert one.nearest(1.02) == 78          # 4x finer for 3 % nearer is not kept
    one.probed = {78: 1.21, 36: 1.10}
    assert one.nearest(1.02) == 36


def test_the_staircase_puts_the_model_at_the_coarsest_qp_expected_within_the_aim():
    from famc.encoder.rc_staircase import GRID_JUMP, IN_GRID_DECAY, coarsest_within, expected_error
    assert expected_error(31, 30, 1.0) == pytest.approx(IN_GRID_DECAY)
    assert expected_error(30, 29, 1.0) == pytest.approx(GRID_JUMP)        # 29 -> 30 changes the grid
    assert expected_error(28, 30, 1.0) == pytest.approx(1.0 / (GRID_JUMP * IN_GRID_DECAY))
    assert coarsest_within({30: 1.0}, 1.0) == 30
    assert coarsest_within({30: 1.1}, 1.0) == 32        # 1.1 * 0.955^2 = 1.003 <= 1.02
    assert coarsest_within({30: 0.8}, 1.0) == 30        # qp 29 is across a jump: 1.23


def test_the_next_model_is_another_rule_qp_or_none_when_the_step_must_land_it():
    from famc.encoder.rc_staircase import next_model_qp
    window = (0.955, 1.045)
    assert next_model_qp({27: 1.1}, 1.0, window) == 29
    assert next_model_qp({27: 1.1, 28: 0.9}, 1.0, window) is None     # adjacent qps bracket the goal
    # Across a grid change the jump is read, not trusted: 29 -> 30 is 0.65 on chicken, 0.85 on cow.
    assert next_model_qp({29: 1.2}, 1.0, window) == 30
    assert next_model_qp({42: 0.879}, 1.0, window) == 41
    assert next_model_qp({29: 1.2, 30: 0.8}, 1.0, window) is None
    assert next_model_qp({30: 0.5}, 1.0, window) == 24     # 0.5 / 0.65 / 0.955^5 = 0.97
