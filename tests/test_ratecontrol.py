"""Rate control (encoder/ratecontrol.py, rc_landing.py): the target met within 5 %, or said missed."""
import math

import pytest

from famc.encoder.cli import EXIT_TARGET_MISSED, main
from famc.encoder.config import EncoderConfig
from famc.encoder.errors import OptionError
from famc.encoder.metrics import kg_error, rmse_rel
from famc.encoder.rc_landing import MAX_CANDIDATES, MAX_FULL, band_edge, next_q, Point
from famc.encoder.ratecontrol import TOLERANCE, Stats, TargetMissed, encode_to_target
from famc.encoder.samples import make_sample


@pytest.fixture(scope="module")
def chain():
    return make_sample("articulated_chain", frames=24)


@pytest.mark.parametrize("kind,target", [("kg", 0.2), ("rmse", 1e-3)])
def test_the_landing_meets_the_target_within_five_percent_at_a_counted_cost(chain, kind, target):
    stats = Stats()
    result, reached = encode_to_target(chain.frames, chain.faces, EncoderConfig(jobs=1, rate_landing=True),
                                       kind=kind, target=target, stats=stats)
    measured = (kg_error if kind == "kg" else rmse_rel)(chain.frames, result.reconstruction)
    assert measured == pytest.approx(reached)
    assert abs(reached / target - 1) <= TOLERANCE
    assert 1 <= stats.full_encodes <= MAX_FULL and stats.segmentations == 1
    assert 1 <= stats.model_builds <= MAX_CANDIDATES + 1
    assert (result.config.residual_qstep, reached, True) in [p[1:] for p in stats.points]


@pytest.mark.parametrize("landing", [False, True])
@pytest.mark.parametrize("target", [0.05, 0.12, 0.3])
def test_a_miss_is_never_silent(target, landing):
    # The small wave's error jumps by about 2x between grids: some targets are out of reach.
    wave = make_sample("elastic_wave", frames=24)
    try:
        result, reached = encode_to_target(wave.frames, wave.faces, EncoderConfig(jobs=1, rate_landing=landing), kind="kg",
                                           target=target)
    except TargetMissed as missed:
        result, reached = missed.result, missed.reached
        assert abs(reached / target - 1) > TOLERANCE and "not met within 5%" in str(missed)
    else:
        assert abs(reached / target - 1) <= TOLERANCE
    assert kg_error(wave.frames, result.reconstruction) == pytest.approx(reached)


def test_the_curve_steps_interpolate_inside_a_bracket_and_cross_a_grid_change():
    goal = 1.0
    q = next_q([Point(30.0, 2.0, True), Point(36.0, 0.5, True)], goal)
    assert q == pytest.approx(33.0)
    assert next_q([Point(30.0, 2.0, False)], goal) == pytest.approx(36.0)
    # qp 30 is the first of the 12-bit grid: the grid changes between 29.6 and 29.7.
    assert 29.6 < band_edge(31.0, finer=False) < 29.64 < band_edge(28.0, finer=True) < 29.7


def test_a_target_finer_than_the_finest_setting_is_refused_with_the_closest_encode():
    s = make_sample("single_triangle")
    with pytest.raises(TargetMissed, match="finer than famc's finest") as missed:
        encode_to_target(s.frames, s.faces, EncoderConfig(), kind="rmse", target=1e-12)
    closest = missed.value
    assert closest.result.config.qp == 60 and closest.reached > 1e-12
    assert closest.reached == pytest.approx(rmse_rel(s.frames, closest.result.reconstruction))


@pytest.mark.parametrize("target", [0.0, -1.0, math.nan, math.inf, "0.2", True])
def test_a_target_that_is_not_a_positive_number_is_refused(chain, target):
    with pytest.raises(OptionError, match="positive number"):
        encode_to_target(chain.frames, chain.faces, EncoderConfig(), kind="kg", target=target)


def test_the_api_raises_target_missed_with_the_closest_stream():
    from famc.encoder import encode
    s = make_sample("single_triangle")
    with pytest.raises(TargetMissed) as missed:
        encode(s.frames, s.faces, target_rmse=1e-12)
    assert missed.value.result.data[:4] and missed.value.kind == "rmse" and missed.value.target == 1e-12
    with pytest.raises(OptionError, match="beyond the coarsest setting"):
        encode(s.frames, s.faces, target_kg=1000.0)


def test_the_cli_writes_the_closest_stream_and_exits_3_when_the_target_is_missed(tmp_path, capsys):
    out = tmp_path / "t.famc"
    code = main(["--sample", "single_triangle", "-b", str(out), "--target-rmse", "1e-12", "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_TARGET_MISSED == 3
    assert len(err) == 1 and "target missed" in err[0] and "give a target of at least" in err[0]
    assert out.stat().st_size > 0


def test_the_cli_exits_0_when_the_target_is_met(tmp_path, capsys):
    out = tmp_path / "c.famc"
    code = main(["--sample", "articulated_chain", "-b", str(out), "--target-rmse", "1e-3", "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 0 and "rate control: rmse target 0.001, reached" in err and out.stat().st_size > 0


def test_the_secant_codes_the_qp_between_a_coarse_and_a_fine_reading():
    # Chicken KG 0.5 (session 18): qp 30 read 0.19 of the target, 16 read 1.24, 18 read 0.82;
    # from 18 the secant called for 16 again and the search stopped without coding 17.
    from famc.encoder.ratecontrol import next_qp
    errors = {30: 0.192, 16: 1.238}
    assert next_qp({30: 0.192}, 30, 1.0) == 16
    assert next_qp({**errors, 18: 0.816}, 18, 1.0) == 17
    assert next_qp({**errors, 18: 0.816, 17: 1.10}, 18, 1.0) is None     # nothing left between
    assert next_qp({24: 0.5, 26: 0.3}, 26, 1.0) == 16                    # no bracket: the secant
    assert next_qp({16: 0.5, 10: 0.6}, 16, 1.0) is None                  # 10 again, every reading below


def test_the_fine_step_follows_the_measured_exponent():
    # error ∝ step^0.31 (chicken qp 18): the first move assumes α = 1 (the smallest), the
    # second reads α from the two passes and lands on the target.
    from famc.encoder.ratecontrol import ALPHA_RANGE, next_step
    first = next_step([(171, 0.816)], 1.0)
    assert first == round(171 / 0.816)
    e1 = 0.816 * (first / 171) ** 0.31
    second = next_step([(171, 0.816), (first, e1)], 1.0)
    assert 0.99 < e1 * (second / first) ** 0.31 < 1.01
    # A flat reading (α below its range) moves by the clipped exponent, not to QSTEP_MAX.
    flat = next_step([(100, 0.90), (200, 0.9001)], 1.0)
    assert flat == round(200 * (1 / 0.9001) ** (1 / ALPHA_RANGE[0]))
    # Horse-gallop KG 0.15 at qp 32: 117 read 1.061, 110 read 0.919 (α 2.3, past the range):
    # the step between them, not one beyond the reading above (the old rule's 120, α = 1).
    assert next_step([(117, 1.061), (110, 0.919)], 1.0) == 114


def test_the_fine_tuning_coarsens_the_step_of_the_coarsest_qp_below_the_target():
    from famc.encoder.ratecontrol import tuned_qp
    # Chicken KG 0.5: 17 read 1.21 (nearer in log than 18's 0.82), but refining 17's step
    # cost 1.8x the bytes; 18 is coarsened instead.
    assert tuned_qp({30: 0.192, 16: 1.238, 18: 0.816, 17: 1.208, 19: 0.728}, 1.0) == 18
    assert tuned_qp({30: 0.6, 26: 1.03}, 1.0) == 26           # landed at its rules: kept
    assert tuned_qp({30: 1.3, 32: 1.1}, 1.0) == 32            # every reading above: the nearest


def test_a_qp_above_is_refined_too_only_when_the_rules_curve_allows_fewer_bytes():
    from famc.encoder.ratecontrol import refinable_qp
    # Cow RMSE 2e-4: qp 42 (0.864) coarsened landed in 399411 B; qp 41's rules read 1.079 in
    # about 350 kB, which the rules' curve carries to about 372 kB at the target: refine 41.
    errors = {30: 3.157, 40: 1.168, 41: 1.079, 42: 0.864}
    sizes = {30: 100_000, 40: 320_000, 41: 350_000, 42: 420_000}
    assert refinable_qp(errors, sizes, 42, (399_411, 0.996), 1.0) == 41
    # Chicken KG 0.5: qp 18 (0.816) coarsened landed in 50617 B; qp 17 read 1.208 in 45 kB,
    # at least 52 kB at the target: not worth its passes.
    errors = {30: 0.192, 16: 1.238, 18: 0.816, 17: 1.208, 19: 0.728}
    sizes = {30: 150_000, 16: 40_000, 18: 53_000, 17: 45_000, 19: 60_000}
    assert refinable_qp(errors, sizes, 18, (50_617, 1.016), 1.0) is None
    # Landed at its rules, or tuned from above: nothing to weigh.
    assert refinable_qp({26: 1.03, 30: 0.6}, {26: 1, 30: 2}, 26, (1, 1.03), 1.0) is None
    assert refinable_qp({29: 1.2, 30: 0.97}, {29: 1, 30: 9}, 30, (9, 0.97), 1.0) is None
