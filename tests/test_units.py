"""The container (clause 6) and the sequence-level payloads (clause 7.1, 7.5, 7.6)."""
from __future__ import annotations

import random

import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import BitstreamError, ChecksumError, FamcError, LevelError, TruncatedError
from famc.bitstream.bitio import BitReader
from famc.bitstream.headers import DecodedHash, EndOfStream, HashScope, SequenceHeader, sequence_header
from famc.bitstream.levels import LEVELS
from famc.bitstream.stream import PAYLOAD_SYNTAX, build_stream, parse_stream, write_payload
from famc.bitstream.syntax import SyntaxReader, read_structure
from famc.bitstream.units import UnitType, split_units
from famc.encoder.levels import level_for


@st.composite
def sequence_headers(draw):
    level = draw(st.sampled_from(sorted(LEVELS)))
    lv = LEVELS[level]
    frames = draw(st.integers(1, lv.max_frames))
    fr = draw(st.booleans())
    vertices = draw(st.integers(1, lv.max_vertices))
    return SequenceHeader(
        level_idc=level,
        num_vertices=vertices,
        num_faces=draw(st.integers(0, lv.max_faces)),
        num_frames=frames,
        segment_frames=draw(st.integers(1, min(frames, lv.max_segment_frames,
                                               lv.max_segment_samples // vertices))),
        frame_rate_present_flag=fr,
        time_scale=draw(st.integers(1, 2**32 - 1)) if fr else 0,
        num_units_in_frame=draw(st.integers(1, 2**32 - 1)) if fr else 0)


decoded_hashes = st.builds(
    lambda scope, idx, h: DecodedHash(hash_scope=scope, segment_index=idx if scope else 0, hash_value=h),
    st.sampled_from([int(s) for s in HashScope]), st.integers(0, 10**6), st.binary(min_size=16, max_size=16))

PAYLOAD_STRATEGIES = {
    UnitType.SEQUENCE_HEADER: sequence_headers(),
    UnitType.DECODED_HASH: decoded_hashes,
    UnitType.END_OF_STREAM: st.just(EndOfStream()),
}


def test_every_sequence_level_payload_has_a_strategy():
    # The coded units (mesh, skinning model, segments) have round trips of their own.
    headers = {t for t, (fn, _) in PAYLOAD_SYNTAX.items() if fn.__module__ == "famc.bitstream.headers"}
    assert set(PAYLOAD_STRATEGIES) == headers


@pytest.mark.parametrize("unit_type", sorted(PAYLOAD_STRATEGIES))
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_payload_round_trips(unit_type, data):
    obj = data.draw(PAYLOAD_STRATEGIES[unit_type])
    payload = write_payload(unit_type, obj)
    fn, cls = PAYLOAD_SYNTAX[unit_type]
    back = read_structure(fn, cls, BitReader(payload))
    assert back == obj                                   # reader(writer(x)) == x
    assert write_payload(unit_type, back) == payload      # write(read(bits)) == bits


def sample_stream(crc: bool = True) -> bytes:
    seq = SequenceHeader(num_vertices=300, num_faces=590, num_frames=40, segment_frames=16,
                         frame_rate_present_flag=True, time_scale=30000, num_units_in_frame=1001)
    return build_stream([(UnitType.SEQUENCE_HEADER, seq),
                         (0x80, b"private payload a decoder must skip"),
                         (UnitType.DECODED_HASH, DecodedHash(hash_value=bytes(range(16)))),
                         (UnitType.END_OF_STREAM, EndOfStream())], crc=crc)


@pytest.mark.parametrize("crc", [True, False])
def test_stream_round_trip_and_skip(crc):
    data = sample_stream(crc)
    parsed = parse_stream(data)
    assert [u.unit_type for u in parsed.units] == [1, 0x80, 5, 0x0F]
    assert parsed.payloads[1] is None                     # unknown type skipped
    assert parsed.sequence_header.num_segments == 3
    assert parsed.sequence_header.segment_range(2) == (32, 40)
    assert parsed.sequence_header.fps == pytest.approx(29.97, rel=1e-3)


@pytest.mark.parametrize("crc", [True, False])
def test_every_truncation_raises_bitstream_error(crc):
    data = sample_stream(crc)
    for n in range(len(data)):
        with pytest.raises(BitstreamError):
            parse_stream(data[:n])


def test_random_mutations_never_raise_anything_else():
    data = sample_stream(crc=False)
    rng = random.Random(1234)
    outcomes = {"parsed": 0, "rejected": 0}
    for _ in range(2000):
        buf = bytearray(data)
        op = rng.randrange(3)
        pos = rng.randrange(len(buf))
        if op == 0:
            buf[pos] ^= 1 << rng.randrange(8)
        elif op == 1:
            buf.insert(pos, rng.randrange(256))
        else:
            del buf[pos]
        try:
            parse_stream(bytes(buf))
            outcomes["parsed"] += 1
        except FamcError:
            outcomes["rejected"] += 1
    assert outcomes["rejected"] > 0


def test_crc_mismatch_is_detected():
    data = bytearray(sample_stream(crc=True))
    data[14] ^= 0x01          # inside the sequence header's payload
    with pytest.raises(ChecksumError, match="CRC"):
        parse_stream(bytes(data))


def test_container_errors():
    data = sample_stream()
    with pytest.raises(BitstreamError, match="famc_signature"):
        parse_stream(b"FAMX" + data[4:])
    with pytest.raises(BitstreamError, match="after the end_of_stream"):
        parse_stream(data + b"\x00")
    no_seq = build_stream([(UnitType.END_OF_STREAM, EndOfStream())])
    with pytest.raises(BitstreamError, match="starts with a sequence_header"):
        parse_stream(no_seq)
    two = build_stream([(UnitType.SEQUENCE_HEADER, SequenceHeader()),
                        (UnitType.SEQUENCE_HEADER, SequenceHeader()),
                        (UnitType.END_OF_STREAM, EndOfStream())])
    with pytest.raises(BitstreamError, match="second sequence_header"):
        parse_stream(two)


def test_huge_payload_size_is_refused_before_reading():
    data = bytearray(sample_stream(crc=False))
    data[7:11] = (2**32 - 1).to_bytes(4, "big")   # unit 0's payload size
    with pytest.raises(TruncatedError, match="unit_payload_size"):
        split_units(bytes(data))


def test_payload_longer_than_its_syntax():
    good = write_payload(UnitType.DECODED_HASH, DecodedHash())
    data = build_stream([(UnitType.SEQUENCE_HEADER, SequenceHeader()),
                         (UnitType.DECODED_HASH, good + b"\x00"),
                         (UnitType.END_OF_STREAM, EndOfStream())])
    with pytest.raises(BitstreamError, match="longer than its syntax"):
        parse_stream(data)


def test_level_limits_checked_while_parsing():
    seq = SequenceHeader(level_idc=10, num_vertices=LEVELS[10].max_vertices)
    payload = write_payload(UnitType.SEQUENCE_HEADER, seq)
    big = SequenceHeader(level_idc=20, num_vertices=LEVELS[10].max_vertices + 1)
    raw = bytearray(write_payload(UnitType.SEQUENCE_HEADER, big))
    raw[1] = 10                                          # claim level 1.0 for a level-2.0 size
    with pytest.raises(BitstreamError, match="num_vertices") as exc:
        read_structure(sequence_header, SequenceHeader, BitReader(bytes(raw)))
    assert exc.value.allowed == f"1..{LEVELS[10].max_vertices}"
    raw[1] = 99
    with pytest.raises(LevelError, match="level_idc"):
        read_structure(sequence_header, SequenceHeader, BitReader(bytes(raw)))
    assert read_structure(sequence_header, SequenceHeader, BitReader(payload)) == seq


def test_writer_enforces_the_reader_ranges():
    bad = SequenceHeader(num_frames=10, segment_frames=11)
    with pytest.raises(BitstreamError, match="segment_frames"):
        write_payload(UnitType.SEQUENCE_HEADER, bad)
    with pytest.raises(BitstreamError, match="time_scale"):
        write_payload(UnitType.SEQUENCE_HEADER, SequenceHeader(time_scale=5))   # inferred 0
    with pytest.raises(BitstreamError, match="not an integer"):
        write_payload(UnitType.SEQUENCE_HEADER, SequenceHeader(num_vertices=2.5))


def test_level_for_picks_the_lowest_admitting_level():
    assert level_for(3030, 5664, 400).level_idc == 10
    assert level_for(50_000, 99_000, 200).level_idc == 20
    with pytest.raises(LevelError):
        level_for(10**8, 1, 1)


def test_parse_stream_knows_every_payload_whatever_was_imported():
    """A known unit is parsed even if only famc.bitstream.stream was imported.

    The MESH, SKINNING_MODEL and ANIMATION_SEGMENT payloads register themselves
    from their own modules; parse_stream once skipped them as unknown (6.3) and
    returned None for their payloads when nothing else had imported them.  A
    fresh interpreter is the only place where they are not yet imported.
    """
    import subprocess
    import sys
    from pathlib import Path

    stream = Path(__file__).resolve().parents[1] / "conformance" / "streams" / "famc_c02_rigid_segments.famc"
    code = ("import sys, famc.bitstream.stream as s\n"
            f"p = s.parse_stream(open({str(stream)!r}, 'rb').read())\n"
            "print(' '.join(type(x).__name__ for x in p.payloads))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[:3] == ["SequenceHeader", "MeshPayload", "SkinningModelPayload"]
    assert "NoneType" not in out and "AnimationSegmentPayload" in out
