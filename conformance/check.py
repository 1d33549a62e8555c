"""The syntax and semantics checker behind ``famc-trace --check`` (clauses 6, 7 and 10).

Unlike the decoder, which stops at the first error, the checker walks the
whole stream and reports *every* violation it can find, each with its bit
position, without reconstructing the animation:

* container (6.2-6.5): signature and version, each unit header's fields, payload
  sizes that fit the stream, CRCs (a mismatch is reported and the payload is
  still checked), the end_of_stream unit, bytes after it;
* unit order and counts (Table 6-1): one sequence header first, one MESH,
  then one SKINNING_MODEL, then ``num_segments`` ANIMATION_SEGMENT units whose
  ``segment_index`` counts 0, 1, ...; decoded-hash units naming an existing
  segment, and no two of one scope with different values;
* every payload parsed with its syntax, which checks each element's range and
  the constraints of the bulk CABAC structures (a payload that fails is
  reported and the next unit is checked; units whose syntax depends on a
  payload that failed are listed as not checked);
* the level (clause 10): the stream's size, and every size the sequence header
  and the skinning model state (checked while parsing them).
"""
from __future__ import annotations

from dataclasses import dataclass

from famc.bitstream import payloads  # noqa: F401  (registers every unit payload)
from famc.bitstream.errors import BitstreamError, FamcError
from famc.bitstream.headers import HashScope
from famc.bitstream.levels import LEVELS
from famc.bitstream.stream import PAYLOAD_SYNTAX, DecodingContext, parse_payload
from famc.bitstream.units import (FAMC_SIGNATURE, FAMC_VERSION, UNIT_CRC_BYTES, UNIT_HEADER_BYTES, Unit,
                                  UnitType, unit_crc)

#: Unit types whose payload syntax depends on the units before them.
_NEEDS = {UnitType.MESH: (UnitType.SEQUENCE_HEADER,),
          UnitType.SKINNING_MODEL: (UnitType.SEQUENCE_HEADER, UnitType.MESH),
          UnitType.ANIMATION_SEGMENT: (UnitType.SEQUENCE_HEADER, UnitType.MESH, UnitType.SKINNING_MODEL),
          UnitType.DECODED_HASH: (UnitType.SEQUENCE_HEADER,)}


@dataclass(frozen=True)
class Violation:
    """One constraint a stream breaks: where, which element, and the decoder's message."""
    bitpos: int | None
    element: str | None
    message: str
    unit: int | None = None          # index of the unit it was found in (None: the stream)

    def __str__(self) -> str:
        where = "bit ?" if self.bitpos is None else f"bit {self.bitpos}"
        unit = "" if self.unit is None else f" unit {self.unit}:"
        return f"{where}:{unit} {self.message}"


@dataclass
class CheckReport:
    """Violations in stream order, units found, and units that could not be checked."""
    violations: list[Violation]
    units: list[Unit]
    not_checked: list[str]
    nbytes: int

    @property
    def ok(self) -> bool:
        return not self.violations


def _from_error(exc: FamcError, unit: int | None) -> Violation:
    return Violation(getattr(exc, "bitpos", None), getattr(exc, "element", None), str(exc), unit)


def _v(out: list[Violation], bitpos: int | None, element: str, message: str, unit: int | None = None,
       **detail: object) -> None:
    out.append(_from_error(BitstreamError(message, element=element, bitpos=bitpos, **detail), unit))


def _walk_units(data: bytes, out: list[Violation]) -> list[Unit]:
    """6.2-6.5 without stopping at the first error: every unit the sizes let us find."""
    if len(data) < 5:
        _v(out, 0, "famc_stream_header", "stream shorter than its 5-byte header", value=f"{len(data)} bytes")
        return []
    if int.from_bytes(data[:4], "big") != FAMC_SIGNATURE:
        _v(out, 0, "famc_signature", "not a famc stream", value=data[:4].hex(), allowed="46414d43 ('FAMC')")
    if data[4] != FAMC_VERSION:
        _v(out, 32, "famc_version", "unsupported version", value=data[4], allowed=str(FAMC_VERSION))
    units: list[Unit] = []
    pos = 5
    while True:
        if pos == len(data):
            _v(out, 8 * pos, "unit_header", "stream ends without an end_of_stream unit (truncated)")
            return units
        if len(data) - pos < UNIT_HEADER_BYTES:
            _v(out, 8 * pos, "unit_header", "stream ends inside a unit header (truncated)",
               value=f"{len(data) - pos} bytes left")
            return units
        i, bit = len(units), 8 * pos
        utype, flags, size = data[pos], data[pos + 1], int.from_bytes(data[pos + 2:pos + 6], "big")
        if utype == 0:
            _v(out, bit, "unit_type", "unit_type 0 is forbidden", i, value=0, allowed="1..255")
        if flags & 0x7F:
            _v(out, bit + 9, "unit_reserved_zero_7bits", "reserved bits not zero", i, value=flags & 0x7F,
               allowed="0")
        crc_present = bool(flags & 0x80)
        tail = UNIT_CRC_BYTES if crc_present else 0
        start = pos + UNIT_HEADER_BYTES
        if size + tail > len(data) - start:
            _v(out, bit + 16, "unit_payload_size", "unit payload runs past the end of the stream", i,
               value=size, allowed=f"<= {max(len(data) - start - tail, 0)} bytes left")
            return units
        payload = data[start:start + size]
        crc = None
        if crc_present:
            crc = int.from_bytes(data[start + size:start + size + 4], "big")
            expected = unit_crc(data[pos:start], payload)
            if crc != expected:
                _v(out, 8 * (start + size), "unit_crc", "unit CRC mismatch", i, value=f"{crc:08x}",
                   allowed=f"{expected:08x}")
        units.append(Unit(utype, payload, crc_present, bit, crc))
        pos = start + size + tail
        if utype == UnitType.END_OF_STREAM:
            if pos != len(data):
                _v(out, 8 * pos, "end_of_stream", "data after the end_of_stream unit",
                   value=f"{len(data) - pos} bytes")
            return units


def _check_order(units: list[Unit], out: list[Violation]) -> None:
    """Table 6-1: which units, how many, in which order (counts of segments: :func:`_check_semantics`)."""
    if not units:
        return
    if units[0].unit_type != UnitType.SEQUENCE_HEADER:
        _v(out, units[0].bitpos, "unit_type", "a stream starts with a sequence_header unit", 0,
           value=units[0].unit_type, allowed=str(int(UnitType.SEQUENCE_HEADER)))
    first_segment = next((i for i, u in enumerate(units) if u.unit_type == UnitType.ANIMATION_SEGMENT), None)
    seen: dict[int, int] = {}
    for i, u in enumerate(units):
        t = u.unit_type
        if t in (UnitType.SEQUENCE_HEADER, UnitType.MESH, UnitType.SKINNING_MODEL):
            if t in seen:
                _v(out, u.bitpos, "unit_type", f"a second {UnitType(t).name} unit", i,
                   allowed=f"exactly one, first at unit {seen[t]}")
            seen.setdefault(t, i)
            if t != UnitType.SEQUENCE_HEADER and first_segment is not None and i > first_segment:
                _v(out, u.bitpos, "unit_type", f"{UnitType(t).name} after an ANIMATION_SEGMENT unit", i)
        if t == UnitType.SKINNING_MODEL and UnitType.MESH not in seen:
            _v(out, u.bitpos, "unit_type", "SKINNING_MODEL before the MESH unit", i)
    for t in (UnitType.MESH, UnitType.SKINNING_MODEL):
        if t not in seen:
            _v(out, units[-1].bitpos, "unit_type", f"no {UnitType(t).name} unit", None,
               allowed="exactly one")


def _parse_units(data: bytes, units: list[Unit], out: list[Violation],
                 not_checked: list[str]) -> list[tuple[int, object]]:
    """Parse every known payload with its syntax; returns ``(unit index, payload)`` of those that parse."""
    ctx = DecodingContext()
    failed: set[int] = set()
    parsed: list[tuple[int, object]] = []
    for i, unit in enumerate(units):
        t = unit.unit_type
        if t not in PAYLOAD_SYNTAX:
            continue
        missing = [n for n in _NEEDS.get(t, ()) if ctx.get(n) is None or n in failed]
        if t == UnitType.SEQUENCE_HEADER and ctx.seq is not None:
            continue                       # a second one: reported by _check_order
        if missing:
            not_checked.append(f"unit {i} ({UnitType(t).name}) at bit {unit.bitpos}: needs "
                               + ", ".join(UnitType(n).name for n in missing) + " (absent or invalid)")
            continue
        try:
            obj, _ = parse_payload(data, unit, ctx)
        except FamcError as exc:
            out.append(_from_error(exc, i))
            if t in (UnitType.SEQUENCE_HEADER, UnitType.MESH, UnitType.SKINNING_MODEL):
                failed.add(t)
                ctx.by_type.setdefault(int(t), None)
            continue
        if ctx.get(t) is None:
            ctx.remember(t, obj)
        parsed.append((i, obj))
    return parsed


def _check_semantics(data: bytes, units: list[Unit], parsed: list[tuple[int, object]],
                     out: list[Violation]) -> None:
    """Constraints between units: segment indices and count, hash scopes, the level's stream size."""
    seq = next((obj for i, obj in parsed if units[i].unit_type == UnitType.SEQUENCE_HEADER), None)
    if seq is None:
        return
    level = LEVELS[seq.level_idc]
    if len(data) > level.max_stream_bytes:
        _v(out, 8 * len(data), "level_idc", "stream larger than its level allows", None,
           value=f"{len(data)} bytes", allowed=f"<= {level.max_stream_bytes} bytes at level {seq.level_idc}")
    segments = [i for i, u in enumerate(units) if u.unit_type == UnitType.ANIMATION_SEGMENT]
    if len(segments) != seq.num_segments:
        _v(out, units[-1].bitpos, "unit_type", "wrong number of ANIMATION_SEGMENT units", None,
           value=len(segments), allowed=f"num_segments = {seq.num_segments}")
    order = {i: n for n, i in enumerate(segments)}
    hashes: dict[object, tuple[bytes, int]] = {}
    for i, obj in parsed:
        unit = units[i]
        if unit.unit_type == UnitType.ANIMATION_SEGMENT and obj.segment_index != order[i]:
            _v(out, unit.payload_bitpos, "segment_index", "segment out of order: the i-th segment has index i",
               i, value=obj.segment_index, allowed=str(order[i]))
        if unit.unit_type == UnitType.DECODED_HASH:
            key = obj.segment_index if obj.hash_scope == HashScope.SEGMENT else None
            if key is not None and key >= seq.num_segments:
                _v(out, unit.payload_bitpos + 16, "segment_index", "decoded hash of a segment that does not exist",
                   i, value=key, allowed=f"0..{seq.num_segments - 1}")
            if key in hashes and hashes[key][0] != obj.hash_value:
                _v(out, unit.payload_bitpos, "hash_value", "two decoded hashes of the same scope differ", i,
                   value=obj.hash_value.hex(), allowed=f"{hashes[key][0].hex()} (unit {hashes[key][1]})")
            hashes.setdefault(key, (obj.hash_value, i))


def check_stream(data: bytes) -> CheckReport:
    """Every violation of clauses 6, 7 and 10 that ``data`` holds, in stream order."""
    out: list[Violation] = []
    not_checked: list[str] = []
    units = _walk_units(data, out)
    _check_order(units, out)
    parsed = _parse_units(data, units, out, not_checked)
    _check_semantics(data, units, parsed, out)
    out.sort(key=lambda v: (v.bitpos is None, v.bitpos or 0))
    return CheckReport(out, units, not_checked, len(data))


__all__ = ["CheckReport", "Violation", "check_stream"]
