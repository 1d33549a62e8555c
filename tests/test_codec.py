"""End to end: famc.encoder.encode -> famc.decoder.decode on synthetic animations."""
from __future__ import annotations

import random

import numpy as np
import pytest

from face_sets import same_faces
from famc.bitstream import FamcError
from famc.conformance.metrics import kg_error, rmse_rel
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.errors import InputError
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import make_sample

SAMPLES = ["rigid_parts", "affine_parts", "articulated_chain", "elastic_wave", "components", "single_triangle"]


@pytest.fixture(scope="module")
def encoded():
    out = {}
    for name in SAMPLES:
        s = make_sample(name)
        out[name] = (s, encode_animation(s.frames, s.faces, EncoderConfig(segment_frames=16)))
    return out


@pytest.mark.parametrize("name", SAMPLES)
def test_round_trip_matches_the_encoder_reconstruction(encoded, name):
    s, result = encoded[name]
    anim = decode(result.data)
    assert anim.frames.shape == s.frames.shape and anim.frames.dtype == np.float32
    assert same_faces(anim.faces, s.faces)
    assert np.array_equal(anim.frames, result.reconstruction)          # bit for bit
    assert kg_error(s.frames, anim.frames) < 1.0
    assert rmse_rel(s.frames, anim.frames) < 2e-3


def test_quality_knob_orders_rate_and_error():
    s = make_sample("articulated_chain")
    sizes, errors = [], []
    for qp in (18, 30, 42):
        r = encode_animation(s.frames, s.faces, EncoderConfig(qp=qp))
        sizes.append(len(r.data))
        errors.append(rmse_rel(s.frames, r.reconstruction))
    assert sizes[0] < sizes[1] < sizes[2]
    assert errors[0] > errors[1] > errors[2]


@pytest.mark.parametrize("frames", [1, 2, 37])
def test_frame_counts_and_segments_that_do_not_divide(frames):
    s = make_sample("affine_parts", frames=max(frames, 2))
    f = s.frames[:frames]
    r = encode_animation(f, s.faces, EncoderConfig(segment_frames=16))
    anim = decode(r.data)
    assert np.array_equal(anim.frames, r.reconstruction)


def test_partial_decode_equals_the_slice():
    s = make_sample("articulated_chain", frames=40)
    r = encode_animation(s.frames, s.faces, EncoderConfig(segment_frames=16))
    part = decode(r.data, (10, 35))
    assert part.first_frame == 10
    assert np.array_equal(part.frames, r.reconstruction[10:35])


def test_one_hot_skinning_and_no_hash_units():
    s = make_sample("rigid_parts")
    r = encode_animation(s.frames, s.faces, EncoderConfig(weight_bits=0, hashes=False, crc=False))
    assert np.array_equal(decode(r.data).frames, r.reconstruction)


def test_corruption_never_raises_anything_but_famc_error():
    s = make_sample("components", frames=12)
    data = encode_animation(s.frames, s.faces, EncoderConfig(segment_frames=8, crc=False, hashes=False)).data
    rng = random.Random(99)
    outcomes = {"decoded": 0, "rejected": 0}
    for _ in range(150):
        buf = bytearray(data)
        for _ in range(rng.randint(1, 3)):
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        try:
            decode(bytes(buf))
            outcomes["decoded"] += 1
        except FamcError:
            outcomes["rejected"] += 1
    assert outcomes["rejected"] > 0
    for n in range(0, len(data), max(1, len(data) // 60)):
        with pytest.raises(FamcError):
            decode(data[:n])


def test_bad_input_messages():
    s = make_sample("single_triangle")
    bad = s.frames.copy()
    bad[1, 0, 0] = np.nan
    with pytest.raises(InputError, match="NaN|finite"):
        encode_animation(bad, s.faces)
    with pytest.raises(InputError):
        encode_animation(s.frames, np.array([[0, 1, 7]]))


def test_segment_payload_write_read_write_is_identity():
    from famc.bitstream.payloads import AnimationSegmentPayload
    from famc.bitstream.stream import parse_stream, write_payload
    from famc.bitstream.units import UnitType
    s = make_sample("articulated_chain", frames=20)
    data = encode_animation(s.frames, s.faces, EncoderConfig(segment_frames=8)).data
    parsed = parse_stream(data)
    segs = parsed.of_type(UnitType.ANIMATION_SEGMENT)
    assert len(segs) == 3 and all(isinstance(p, AnimationSegmentPayload) for p in segs)
    units = [u for u in parsed.units if u.unit_type == UnitType.ANIMATION_SEGMENT]
    for unit, payload in zip(units, segs):
        assert write_payload(UnitType.ANIMATION_SEGMENT, payload) == unit.payload


@pytest.mark.parametrize("kind,target", [("kg", 0.2), ("rmse", 1e-3)])
def test_rate_control_lands_near_its_target(kind, target):
    from famc.encoder.ratecontrol import TOLERANCE, TargetMissed, encode_to_target
    s = make_sample("articulated_chain", frames=24)
    try:
        result, reached = encode_to_target(s.frames, s.faces, EncoderConfig(), kind=kind, target=target)
    except TargetMissed as missed:       # outside 5 %: said so, with the closest encode
        result, reached = missed.result, missed.reached
        assert abs(reached / target - 1) > TOLERANCE
    measured = kg_error(s.frames, result.reconstruction) if kind == "kg" else rmse_rel(s.frames, result.reconstruction)
    assert measured == pytest.approx(reached)
    assert abs(reached / target - 1) < 0.15
