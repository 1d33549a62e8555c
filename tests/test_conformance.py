"""Issue 5: the conformance suite, its runner and the syntax checker (famc-trace --check)."""
from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys

import pytest

from famc.bitstream import levels
from famc.bitstream.levels import Profile
from famc.conformance.check import check_stream
from famc.bitstream.headers import DecodedHash, HashScope
from famc.bitstream.stream import write_payload
from famc.conformance.trace import main as trace_main
from famc.bitstream.units import UnitType, serialize_stream, split_units
from famc.conformance import runner
from famc.conformance.coverage import REQUIRED, stream_features
from famc.conformance.generate import MD5_LIST, SUITE, read_md5_list, regenerate
from famc.conformance.output_hash import output_md5
from famc.decoder import decode

#: Elements of mesh_payload( ) that only an Asset-profile stream codes (docs/mesh.md 7.2.1).
ASSET_ONLY_ELEMENTS = {"polygons_flag", "polygon_diagonals_flag", "vertex_copies_flag", "texcoords_flag",
                       "materials_flag", "num_output_vertices"}

FOLDER = runner.package_streams()
RECORDED = read_md5_list(FOLDER)
REGENERATE = "python -m famc.conformance --regenerate conformance/streams"


def _stream(name: str) -> bytes:
    return (FOLDER / f"{name}.famc").read_bytes()


def test_suite_is_complete_and_small():
    assert len(SUITE) >= 12
    assert sorted(RECORDED) == sorted(f"{s.name}.famc" for s in SUITE), f"md5 list out of date: {REGENERATE}"
    for spec in SUITE:
        size = (FOLDER / f"{spec.name}.famc").stat().st_size
        assert size < 4096, (spec.name, size)


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_stream_decodes_to_its_recorded_md5(name):
    decoded = decode((FOLDER / name).read_bytes())
    md5 = output_md5(decoded.frames, decoded.surface)
    assert md5 == RECORDED[name], (f"{name} now decodes to {md5}, recorded {RECORDED[name]}: the decoder "
                                   f"changed its output. If the change is intended, {REGENERATE}")


@pytest.mark.parametrize("spec", SUITE, ids=[s.name for s in SUITE])
def test_description_file(spec):
    text = (FOLDER / f"{spec.name}.txt").read_text(encoding="utf-8")
    from famc.bitstream.stream import parse_stream
    profile = Profile(parse_stream(_stream(spec.name)).sequence_header.profile_idc).name.title()
    for key in ("Bitstream file name:", "Features exercised:", f"Profile: {profile}", "Level:", "Produced by:",
                "Regenerate:", RECORDED[f"{spec.name}.famc"]):
        assert key in text, (spec.name, key)
    assert all(f in text for f in spec.features)


def test_suite_covers_every_required_feature():
    covered = set().union(*(stream_features(_stream(s.name)) for s in SUITE))
    assert REQUIRED <= covered, f"not exercised by any stream: {sorted(REQUIRED - covered)}"


def test_suite_covers_every_payload_syntax_element():
    """Every element of every payload syntax table appears in the traces of the suite."""
    from famc.conformance.spec import elements
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.syntax import STRUCTURES
    seen, profiles = set(), set()
    for spec in SUITE:
        parsed = parse_stream(_stream(spec.name), trace=True)
        profiles.add(parsed.sequence_header.profile_idc)
        for lines in parsed.traces:
            seen |= {line.element.split("[")[0] for line in lines}
    names = ("sequence_header", "mesh_payload", "skinning_model", "animation_segment", "decoded_hash")
    declared = {e for name in names for e in elements(STRUCTURES[name])}
    assert len(declared) > 20
    # Bulk CABAC blocks are traced under their structure's name; the terminate bin closes each block.
    missing = declared - seen - {"end_of_cabac_block_bin"}
    if int(Profile.ASSET) not in profiles:
        # Until the suite has Asset-profile streams, the elements only that profile codes (10.1).
        missing -= ASSET_ONLY_ELEMENTS
    assert not missing, missing


def test_runner_passes_on_the_package_and_fails_loudly(tmp_path, capsys):
    assert runner.main([]) == 0
    assert f"{len(SUITE)} of {len(SUITE)} conformance bitstreams pass" in capsys.readouterr().out
    for p in FOLDER.iterdir():
        shutil.copy(p, tmp_path / p.name)
    # A wrong MD5, a corrupt stream and a listed-but-missing stream: three failures.
    md5s = read_md5_list(tmp_path)
    md5s["famc_c01_single_triangle.famc"] = "0" * 32
    (tmp_path / MD5_LIST).write_text("".join(f"{v}  {k}\n" for k, v in md5s.items()))
    bad = bytearray((tmp_path / "famc_c02_rigid_segments.famc").read_bytes())
    bad[300] ^= 0x40
    (tmp_path / "famc_c02_rigid_segments.famc").write_bytes(bytes(bad))
    (tmp_path / "famc_c03_affine_influences.famc").unlink()
    assert runner.main([str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert out.count("FAIL") == 3 and "differs from the recorded" in out and "missing" in out


def test_module_entry_point_runs():
    done = subprocess.run([sys.executable, "-m", "famc.conformance", "--only", "famc_c01_single_triangle"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "PASS" in done.stdout


def test_regeneration_is_explicit_and_reproduces_the_recorded_output(tmp_path, capsys):
    assert runner.main(["--regenerate", str(tmp_path), "--only", "famc_c10_reserved_units"]) == 0
    assert read_md5_list(tmp_path) == {"famc_c10_reserved_units.famc": RECORDED["famc_c10_reserved_units.famc"]}
    assert regenerate(tmp_path / "x", ["famc_c05_single_frame"])[0].name == "famc_c05_single_frame.famc"
    # The generator still writes the committed bytes (cheap streams only: an encoder change that
    # alters what --regenerate writes shows here, not only when the suite is next regenerated).
    # c11, c13 and c15 were regenerated once their drift was traced to two intended encoder
    # changes (5c29714's RDOQ, 8f158fb's transform RD quantiser).
    later = ["famc_c01_single_triangle", "famc_c11_mixed_crc", "famc_c13_coarse_grid", "famc_c15_no_faces"]
    regenerate(tmp_path / "x", later)
    for folder, name in ((tmp_path, "famc_c10_reserved_units"), (tmp_path / "x", "famc_c05_single_frame"),
                         *((tmp_path / "x", n) for n in later)):
        assert (folder / f"{name}.famc").read_bytes() == _stream(name), f"{name} no longer regenerates to its bytes"


def test_corner_streams_are_their_builders_output():
    """The streams written element by element (famc.conformance.corners) depend on no encoder
    decision: their builders reproduce them byte for byte."""
    from famc.conformance.generate import build
    corner = [s for s in SUITE if not s.sample]
    assert len(corner) >= 3
    for spec in corner:
        assert build(spec) == _stream(spec.name), f"{spec.name} differs from its builder: {REGENERATE}"


def test_corner_streams_reach_the_corners():
    """What the corner streams were built for, read back from the committed streams."""
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.transform_coding import part_parents
    from famc.conformance.corners import _cache_after, mesh_corner_faces, part_corner_model
    tags = {s.name: stream_features(_stream(s.name)) for s in SUITE if not s.sample}
    assert {"vertices>256", "vertex_degree>8", "degenerate_face", "repeated_face"} <= tags["famc_c17_mesh_corners"]
    assert "neighbour_labels>8" in tags["famc_c18_part_corners"]
    faces, V, marks = mesh_corner_faces()
    assert V > 256 and _cache_after([tuple(f) for f in faces[:-1]])[255] == marks["cache_255"][0]
    faces, labels, K, _, _ = part_corner_model()
    assert part_parents(faces, labels, K)[13:].tolist() == [11, 11, 12]
    (segment,) = parse_stream(_stream("famc_c18_part_corners")).of_type(UnitType.ANIMATION_SEGMENT)
    assert (segment.tq[:, 11:] != segment.tq[:, 11:12]).any()    # the candidate parents differ


# ----------------------------------------------------------------------------- the checker

@pytest.mark.parametrize("spec", SUITE, ids=[s.name for s in SUITE])
def test_checker_accepts_every_conformance_stream(spec):
    report = check_stream(_stream(spec.name))
    assert report.ok and not report.not_checked, [str(v) for v in report.violations]


def _units(name: str = "famc_c02_rigid_segments") -> list[tuple[int, bytes, bool]]:
    return [(u.unit_type, u.payload, u.crc_present) for u in split_units(_stream(name))]


def test_checker_reports_every_violation_with_its_position():
    units = _units()
    seg_at = [i for i, u in enumerate(units) if u[0] == UnitType.ANIMATION_SEGMENT]
    units[seg_at[0]], units[seg_at[1]] = units[seg_at[1]], units[seg_at[0]]      # segments swapped
    hash_unit = write_payload(UnitType.DECODED_HASH, DecodedHash(hash_scope=int(HashScope.SEGMENT),
                                                                 segment_index=7, hash_value=bytes(16)))
    units.insert(-1, (UnitType.DECODED_HASH, hash_unit, True))                   # segment 7 does not exist
    data = bytearray(serialize_stream(units))
    data[5 + 1] |= 0x01                                                          # reserved bit of unit 0
    data += b"\x00\x01"                                                          # bytes after the end
    report = check_stream(bytes(data))
    messages = [str(v) for v in report.violations]
    for expected in ("reserved bits not zero", "unit CRC mismatch", "segment out of order",
                     "decoded hash of a segment that does not exist", "data after the end_of_stream unit"):
        assert any(expected in m for m in messages), (expected, messages)
    assert sum("segment out of order" in m for m in messages) == 2
    assert all(v.bitpos is not None for v in report.violations)
    assert [v.bitpos for v in report.violations] == sorted(v.bitpos for v in report.violations)


def test_checker_continues_after_a_corrupt_payload():
    units = _units("famc_c09_no_crc_no_hash")
    seg_at = [i for i, u in enumerate(units) if u[0] == UnitType.ANIMATION_SEGMENT]
    for i in seg_at[:2]:
        t, p, c = units[i]
        units[i] = (t, p[:-1], c)              # two truncated CABAC blocks
    report = check_stream(serialize_stream(units))
    assert len(report.violations) == 2
    assert {v.unit for v in report.violations} == set(seg_at[:2])


def test_checker_lists_units_it_cannot_check_and_missing_units():
    units = [u for u in _units() if u[0] != UnitType.MESH]
    report = check_stream(serialize_stream(units))
    assert any("no MESH unit" in str(v) for v in report.violations)
    assert any("SKINNING_MODEL" in n for n in report.not_checked)
    assert any("ANIMATION_SEGMENT" in n for n in report.not_checked)


def test_checker_truncated_and_level_size(monkeypatch):
    data = _stream("famc_c02_rigid_segments")
    assert "truncated" in str(check_stream(data[:-6]).violations[-1])
    assert "runs past the end" in str(check_stream(data[:-1]).violations[-1])
    monkeypatch.setitem(levels.LEVELS, 10, dataclasses.replace(levels.LEVELS[10], max_stream_bytes=100))
    assert any("larger than its level" in str(v) for v in check_stream(data).violations)


def test_checker_differing_hashes_and_forbidden_unit_type():
    units = _units()
    anim = next(i for i, u in enumerate(units) if u[0] == UnitType.DECODED_HASH
                and u[1][1] == HashScope.ANIMATION)
    units.insert(anim, (UnitType.DECODED_HASH, write_payload(UnitType.DECODED_HASH, DecodedHash()), True))
    units.insert(1, (0x80, b"", False))
    data = bytearray(serialize_stream(units))
    data[5 + 6 + len(units[0][1]) + 4 * units[0][2]] = 0          # that unit's type becomes 0
    messages = [str(v) for v in check_stream(bytes(data)).violations]
    assert any("two decoded hashes of the same scope differ" in m for m in messages), messages
    assert any("unit_type 0 is forbidden" in m for m in messages), messages


def test_trace_check_cli(tmp_path, capsys):
    good = tmp_path / "good.famc"
    good.write_bytes(_stream("famc_c10_reserved_units"))
    assert trace_main(["--check", str(good)]) == 0
    assert "syntax OK" in capsys.readouterr().out
    bad = bytearray(good.read_bytes())
    bad[5 + 1] |= 0x02
    bad[-12] ^= 0xFF
    (tmp_path / "bad.famc").write_bytes(bytes(bad))
    assert trace_main(["--check", str(tmp_path / "bad.famc")]) == 1
    err = capsys.readouterr().err
    assert "violation(s)" in err and err.count("error: bit ") >= 2
