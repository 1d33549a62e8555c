"""Issue 5 robustness: no input makes the decoder fail other than with a FamcError.

Every truncation point and 12 000 seeded mutations of the (CRC-less) conformance
streams; each decode is timed (a generous 5 s bound, counted), and a sample of
cases runs under tracemalloc against the memory the stream's claimed sizes need.
"""
from __future__ import annotations

import random
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from famc.bitstream import levels
from famc.bitstream.errors import FamcError
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.stream import write_payload
from famc.bitstream.units import UnitType, serialize_stream, split_units
from famc.conformance.fuzz import MUTATIONS, FuzzReport, mutate, mutations, truncations, without_crc
from famc.conformance.generate import MD5_LIST
from famc.conformance.runner import package_streams
from famc.decoder import decode

SLOW_SECONDS = 5.0
MUTATION_COUNT = 12_000


def _streams(keep_hashes: bool = True) -> dict[str, bytes]:
    folder = package_streams()
    paths = sorted(folder.glob("*.famc"))
    if len(paths) < 12:
        pytest.fail(f"conformance streams missing in {folder} (found {len(paths)}); "
                    "regenerate with: python -m famc.conformance --regenerate conformance/streams")
    return {p.stem: without_crc(p.read_bytes(), keep_hashes) for p in paths}


def _assert_clean(report: FuzzReport) -> None:
    if report.bugs:
        case, tb, _ = report.bugs[0]
        pytest.fail(f"{len(report.bugs)} decode(s) raised a non-FamcError; first: {case}\n{tb}")
    assert not report.slow, f"{len(report.slow)} decode(s) took more than {SLOW_SECONDS} s: {report.slow[:5]}"


def test_every_truncation_is_rejected():
    report = truncations(decode, _streams(), FuzzReport(), SLOW_SECONDS)
    print("truncations:", report.summary())
    _assert_clean(report)
    assert report.outcomes["decoded"] == 0, "a proper prefix of a stream decoded"
    assert report.tried == sum(len(d) for d in _streams().values())


@pytest.mark.parametrize("keep_hashes", [True, False], ids=["with_hashes", "without_hashes"])
def test_seeded_mutations_decode_or_raise_famc_error(keep_hashes):
    # Without the hash units a mutated payload that still parses is decoded (its
    # reconstruction path runs); with them, the hash check runs too.
    count = MUTATION_COUNT // 2
    report = mutations(decode, _streams(keep_hashes), count, seed=5 + keep_hashes, report=FuzzReport(),
                       slow_seconds=SLOW_SECONDS)
    print("mutations:", report.summary(), dict(report.by_kind))
    _assert_clean(report)
    assert report.tried == count
    assert set(report.by_kind) == set(MUTATIONS)
    assert report.outcomes["rejected"] > count // 2     # the mutations do reach the checks


def _claimed_bytes(data: bytes) -> int | None:
    """Memory the sizes a (mutated) stream claims justify: one segment's working arrays,
    the mesh and model arrays, and the whole output (float32)."""
    try:
        from famc.bitstream.stream import DecodingContext, parse_payload
        unit = split_units(data)[0]
        seq, _ = parse_payload(data, unit, DecodingContext())
    except (FamcError, KeyError, AttributeError):
        return None
    if not isinstance(seq, SequenceHeader):
        return None
    level = levels.LEVELS[seq.level_idc]
    V, T, F, N = seq.num_vertices, seq.num_faces, seq.num_frames, seq.segment_frames
    per_segment = 8 * 3 * V * N * 8                  # levels, prediction, residual, DCT temporaries
    model = 8 * (16 * T + 3 * V * 2 * level.max_influences + 8 * V)   # faces, adjacency, weights
    return per_segment + model + 12 * V * F + (16 << 20)


def test_memory_stays_within_claimed_sizes_and_level():
    streams = _streams(keep_hashes=False)
    fields = {n: [u.bitpos // 8 + 2 for u in split_units(d)] for n, d in streams.items()}
    rng = random.Random(11)
    names = sorted(streams)
    checked = 0
    for i in range(150):
        name = names[i % len(names)]
        data = mutate(streams[name], rng, MUTATIONS[i % len(MUTATIONS)], fields[name])
        bound = _claimed_bytes(data)
        tracemalloc.start()
        try:
            decode(data)
        except FamcError:
            pass
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        level_budget = 48 * levels.LEVELS[10].max_segment_samples * 8
        assert peak <= (bound if bound is not None else 16 << 20), (name, i, peak, bound)
        assert peak <= level_budget
        checked += 1
    assert checked == 150


# ----------------------------------------------------------------------------- hostile headers

def _base() -> bytes:
    return (package_streams() / "famc_c02_rigid_segments.famc").read_bytes()


def _with_sequence_header(seq: SequenceHeader, segments: int | None = None) -> bytes:
    """The base stream's units under another sequence header (CRC-less), ``segments`` copies of
    its first segment (default: as many as the header's num_segments, at most 64)."""
    units = split_units(_base())
    seg = next(u for u in units if u.unit_type == UnitType.ANIMATION_SEGMENT)
    out = [(int(UnitType.SEQUENCE_HEADER), write_payload(UnitType.SEQUENCE_HEADER, seq), False)]
    for u in units[1:]:
        if u.unit_type in (UnitType.ANIMATION_SEGMENT, UnitType.DECODED_HASH):
            continue
        if u.unit_type == UnitType.END_OF_STREAM:
            n = min(seq.num_segments, 64) if segments is None else segments
            out += [(int(UnitType.ANIMATION_SEGMENT), seg.payload, False)] * n
        out.append((u.unit_type, u.payload, False))
    return serialize_stream(out)


def _raw_sequence_header(fields: list[tuple[str, int]]) -> bytes:
    """A sequence_header payload written bit by bit, bypassing the writer's range checks."""
    from famc.bitstream.bitio import BitWriter
    w = BitWriter()
    for kind, value in fields:
        if kind == "ue":
            w.ue(value)
        else:
            w.u(value, int(kind))
    while w.pos % 8:
        w.u(0, 1)
    return w.to_bytes()


def _stream_with_raw_header(payload: bytes) -> bytes:
    units = split_units(_base())
    return serialize_stream([(int(UnitType.SEQUENCE_HEADER), payload, False)]
                            + [(u.unit_type, u.payload, False) for u in units[1:]])


L10 = levels.LEVELS[10]
HEADER_CASES = {
    # (profile, level, V, T, F, segment_frames, frame_rate flag) -> the element the error names
    "vertices_near_2^32": ([("8", 1), ("8", 10), ("ue", (1 << 32) - 2), ("ue", 1), ("ue", 1), ("ue", 1), ("1", 0)],
                           "num_vertices"),
    "vertices_above_level": ([("8", 1), ("8", 10), ("ue", L10.max_vertices + 1), ("ue", 1), ("ue", 1), ("ue", 1),
                              ("1", 0)], "num_vertices"),
    "zero_vertices": ([("8", 1), ("8", 10), ("ue", 0), ("ue", 1), ("ue", 1), ("ue", 1), ("1", 0)], "num_vertices"),
    "zero_frames": ([("8", 1), ("8", 10), ("ue", 34), ("ue", 64), ("ue", 0), ("ue", 1), ("1", 0)], "num_frames"),
    "zero_segment_frames": ([("8", 1), ("8", 10), ("ue", 34), ("ue", 64), ("ue", 12), ("ue", 0), ("1", 0)],
                            "segment_frames"),
    "faces_near_2^32": ([("8", 1), ("8", 10), ("ue", 34), ("ue", (1 << 32) - 2), ("ue", 12), ("ue", 5), ("1", 0)],
                        "num_faces"),
    "frames_above_level": ([("8", 1), ("8", 10), ("ue", 34), ("ue", 64), ("ue", L10.max_frames + 1), ("ue", 5),
                            ("1", 0)], "num_frames"),
    "segment_samples_above_level": ([("8", 1), ("8", 10), ("ue", L10.max_vertices), ("ue", 64), ("ue", 4096),
                                     ("ue", 257), ("1", 0)], "segment_frames"),
    "segment_longer_than_animation": ([("8", 1), ("8", 10), ("ue", 34), ("ue", 64), ("ue", 12), ("ue", 13),
                                       ("1", 0)], "segment_frames"),
    "unknown_level": ([("8", 1), ("8", 11), ("ue", 34), ("ue", 64), ("ue", 12), ("ue", 5), ("1", 0)], "level_idc"),
    "unknown_profile": ([("8", 3), ("8", 10), ("ue", 34), ("ue", 64), ("ue", 12), ("ue", 5), ("1", 0)],
                        "profile_idc"),
    "zero_time_scale": ([("8", 1), ("8", 10), ("ue", 34), ("ue", 64), ("ue", 12), ("ue", 5), ("1", 1), ("32", 0),
                         ("32", 1)], "time_scale"),
}


@pytest.mark.parametrize("case", sorted(HEADER_CASES))
def test_hostile_sequence_header_is_rejected_naming_the_element(case):
    fields, element = HEADER_CASES[case]
    with pytest.raises(FamcError) as info:
        decode(_stream_with_raw_header(_raw_sequence_header(fields)))
    assert info.value.element == element, str(info.value)
    assert info.value.bitpos is not None


def test_exp_golomb_prefix_of_zeros_is_rejected():
    payload = bytes([1, 10]) + bytes(8)          # num_vertices: 64 zero bits
    with pytest.raises(FamcError, match="Exp-Golomb prefix too long"):
        decode(_stream_with_raw_header(payload))


@pytest.mark.parametrize("sizes", [
    dict(num_vertices=L10.max_vertices, num_faces=L10.max_faces, num_frames=L10.max_frames, segment_frames=256),
    dict(num_vertices=L10.max_vertices, num_faces=0, num_frames=256, segment_frames=256),
    dict(num_vertices=34, num_faces=64, num_frames=L10.max_frames, segment_frames=256),
    dict(num_vertices=34, num_faces=L10.max_faces, num_frames=12, segment_frames=5),
], ids=["all_at_level_max", "vertices_max_no_faces", "frames_max", "faces_max"])
def test_sizes_at_the_level_limit_with_a_tiny_payload_fail_fast_and_small(sizes):
    """Counts that the remaining bytes cannot hold: rejected without allocating for them."""
    data = _with_sequence_header(SequenceHeader(level_idc=10, **sizes))
    tracemalloc.start()
    with pytest.raises(FamcError):
        decode(data)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    # The level would allow ~100 MB for one segment; the stream pays for none of it.
    assert peak < 64 << 20, peak


def test_segment_count_that_does_not_match_is_rejected():
    data = _with_sequence_header(SequenceHeader(level_idc=10, num_vertices=34, num_faces=64, num_frames=4096,
                                                segment_frames=1), segments=3)
    with pytest.raises(FamcError, match="wrong number of ANIMATION_SEGMENT units"):
        decode(data)


@pytest.mark.parametrize("size", [0xFFFFFFFF, 0x7FFFFFFF, 1 << 20])
def test_payload_size_beyond_the_stream_is_rejected(size):
    data = bytearray(_base())
    data[5 + 2:5 + 6] = size.to_bytes(4, "big")
    with pytest.raises(FamcError, match="runs past the end of the stream"):
        decode(bytes(data))


def test_many_empty_reserved_units_terminate():
    units = split_units(_base())
    junk = [(0x80, b"", False)] * 20_000
    data = serialize_stream([(u.unit_type, u.payload, u.crc_present) for u in units[:-1]] + junk
                            + [(units[-1].unit_type, b"", True)])
    assert decode(data).frames.shape[0] == 12


def test_stream_larger_than_its_level_is_rejected(monkeypatch):
    """Regression (decoder/api.py): max_stream_bytes of Table 10-1 was never checked."""
    import dataclasses
    data = _base()
    monkeypatch.setitem(levels.LEVELS, 10, dataclasses.replace(L10, max_stream_bytes=len(data) - 1))
    with pytest.raises(levels.LevelError, match="stream larger than its level allows"):
        decode(data)


def test_output_too_large_for_memory_is_a_famc_error(monkeypatch):
    """Regression (decoder/api.py): V·F is not bounded by a level; a MemoryError became a FamcError."""
    import famc.decoder.api as api
    from famc.decoder.errors import DecodeOptionError

    class NoMemory:
        def __getattr__(self, name):
            return getattr(np, name)

        @staticmethod
        def empty(*args, **kwargs):
            raise MemoryError

    monkeypatch.setattr(api, "np", NoMemory())
    with pytest.raises(DecodeOptionError, match="do not fit in memory"):
        decode(_base())


def test_md5_list_is_shipped():
    assert (Path(package_streams()) / MD5_LIST).is_file()
