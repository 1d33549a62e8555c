"""Parsing and writing whole streams: units, their payload syntax, their order (clause 6.5).

``PAYLOAD_SYNTAX`` maps each known unit type to its payload's syntax structure
and dataclass.  Payloads whose syntax depends on earlier units (the sequence
header, the mesh, the skinning model) receive a :class:`DecodingContext`
through a ``ctx`` attribute of their dataclass, set before parsing (like the
"active parameter sets" of H.264).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from famc.bitstream.bitio import BitReader, BitWriter
from famc.bitstream.errors import BitstreamError
from famc.bitstream.headers import (DecodedHash, EndOfStream, SequenceHeader, decoded_hash,
                                    end_of_stream, sequence_header)
from famc.bitstream.syntax import (StructureFn, SyntaxEngine, SyntaxReader, SyntaxTracer,
                                   SyntaxWriter, TraceLine)
from famc.bitstream.units import Unit, UnitType, serialize_stream, split_units

PAYLOAD_SYNTAX: dict[int, tuple[StructureFn, type]] = {
    UnitType.SEQUENCE_HEADER: (sequence_header, SequenceHeader),
    UnitType.DECODED_HASH: (decoded_hash, DecodedHash),
    UnitType.END_OF_STREAM: (end_of_stream, EndOfStream),
}


def register_payload(unit_type: UnitType, fn: StructureFn, cls: type) -> None:
    """Declare the payload syntax of ``unit_type`` (called by the modules defining them)."""
    PAYLOAD_SYNTAX[int(unit_type)] = (fn, cls)


def payload_syntax(unit_type: int) -> tuple[StructureFn, type] | None:
    """``unit_type``'s payload syntax, None for a unit type this decoder does not know (6.3).

    The MESH, SKINNING_MODEL and ANIMATION_SEGMENT payloads register themselves
    when their modules are imported, and those modules import this one, so it
    cannot import them at the top.  Importing them here makes the table complete
    whatever the caller imported: a known unit must never be skipped as unknown.
    """
    import famc.bitstream.payloads  # noqa: F401  (registers the remaining payloads)
    return PAYLOAD_SYNTAX.get(int(unit_type))


@dataclass
class DecodingContext:
    """What the payload of a later unit depends on: the units decoded before it.

    A payload dataclass with a ``ctx`` attribute receives the context before it
    is parsed (and must hold it when it is written); the parsed payloads of the
    sequence header, mesh and skinning model are kept here by unit type.
    """
    seq: SequenceHeader | None = None
    by_type: dict[int, Any] = field(default_factory=dict)
    derived_cache: dict[str, tuple[tuple, Any]] = field(default_factory=dict)

    def get(self, unit_type: UnitType) -> Any:
        return self.by_type.get(int(unit_type))

    def remember(self, unit_type: int, payload: Any) -> None:
        """Keep the payloads later units depend on (not the per-segment ones)."""
        if unit_type == UnitType.SEQUENCE_HEADER:
            self.seq = payload
        if unit_type in (UnitType.SEQUENCE_HEADER, UnitType.MESH, UnitType.SKINNING_MODEL):
            self.by_type[int(unit_type)] = payload


def _new_payload(cls: type, ctx: DecodingContext) -> Any:
    obj = cls()
    if hasattr(obj, "ctx"):
        obj.ctx = ctx
    return obj


def parse_payload(data: bytes, unit: Unit, ctx: DecodingContext,
                  engine: type[SyntaxReader] = SyntaxReader) -> tuple[Any, SyntaxReader]:
    """Parse ``unit``'s payload; positions in errors are absolute in ``data``."""
    start = unit.payload_bitpos
    return _parse(unit.unit_type, BitReader(data, start, start + 8 * len(unit.payload)), ctx, engine)


def read_payload(unit_type: UnitType, payload: bytes, ctx: Any) -> Any:
    """Parse a payload given alone (positions relative to its start): the inverse of :func:`write_payload`."""
    return _parse(int(unit_type), BitReader(payload), ctx, SyntaxReader)[0]


def _parse(unit_type: int, reader: BitReader, ctx: Any,
           engine: type[SyntaxReader]) -> tuple[Any, SyntaxReader]:
    """Run ``unit_type``'s payload syntax over ``reader``, which it must consume exactly:
    leftover bytes mean the unit's size and its content disagree, which a
    corrupt stream would otherwise hide."""
    fn, cls = payload_syntax(unit_type)
    rw = engine(reader)
    obj = _new_payload(cls, ctx)
    fn(rw, obj)
    rw.byte_alignment()
    if reader.remaining:
        raise BitstreamError("unit payload longer than its syntax", element=fn.syntax_name,
                             bitpos=reader.pos, value=f"{reader.remaining // 8} bytes left over")
    return obj, rw


def write_payload(unit_type: UnitType, obj: Any, block_bits: dict[str, int] | None = None) -> bytes:
    """Serialise a payload dataclass with its unit type's syntax, byte aligned.

    ``block_bits``, if given, accumulates the bits of each bulk CABAC structure.
    """
    fn, _ = payload_syntax(unit_type)
    rw = SyntaxWriter(BitWriter())
    fn(rw, obj)
    rw.byte_alignment()
    if block_bits is not None:
        for name, bits in rw.block_bits.items():
            block_bits[name] = block_bits.get(name, 0) + bits
    return rw.w.to_bytes()


@dataclass
class ParsedStream:
    """A stream cut into units, with the payloads of the known ones parsed."""
    units: list[Unit]
    payloads: list[Any]
    traces: list[list[TraceLine]] = field(default_factory=list)

    @property
    def sequence_header(self) -> SequenceHeader:
        return self.payloads[0]

    def of_type(self, unit_type: UnitType) -> list[Any]:
        return [p for u, p in zip(self.units, self.payloads) if u.unit_type == unit_type]


def parse_stream(data: bytes, trace: bool = False) -> ParsedStream:
    """Split ``data`` into units and parse every known payload (unknown ones are skipped, 6.3)."""
    units = split_units(data)
    if units[0].unit_type != UnitType.SEQUENCE_HEADER:
        raise BitstreamError("a stream starts with a sequence_header unit", element="unit_type",
                             bitpos=units[0].bitpos, value=units[0].unit_type,
                             allowed=f"{int(UnitType.SEQUENCE_HEADER)}")
    engine = SyntaxTracer if trace else SyntaxReader
    ctx = DecodingContext()
    payloads: list[Any] = []
    traces: list[list[TraceLine]] = []
    for i, unit in enumerate(units):
        if unit.unit_type == UnitType.SEQUENCE_HEADER and i > 0:
            raise BitstreamError("a second sequence_header unit", element="unit_type", bitpos=unit.bitpos)
        if payload_syntax(unit.unit_type) is None:
            payloads.append(None)
            traces.append([])
            continue
        obj, rw = parse_payload(data, unit, ctx, engine)
        ctx.remember(unit.unit_type, obj)
        payloads.append(obj)
        traces.append(rw.lines if trace else [])
    return ParsedStream(units, payloads, traces)


def build_stream(payloads: list[tuple[UnitType | int, Any]], crc: bool = True) -> bytes:
    """Serialise ``(unit_type, payload)`` pairs; a payload given as bytes is taken as is
    (for unit types this decoder does not know)."""
    raw = []
    for unit_type, obj in payloads:
        body = obj if isinstance(obj, (bytes, bytearray)) else write_payload(unit_type, obj)
        raw.append((int(unit_type), bytes(body), crc))
    return serialize_stream(raw)


__all__ = ["DecodingContext", "PAYLOAD_SYNTAX", "ParsedStream", "build_stream", "parse_payload", "parse_stream", "payload_syntax",
           "read_payload", "register_payload", "write_payload", "SyntaxEngine"]


def check_unit_order(units: list[Unit], seq: SequenceHeader) -> list[Unit]:
    """6.5 and Table 6-1: one MESH, then one SKINNING_MODEL, then ``num_segments`` segments.

    Returns the ANIMATION_SEGMENT units in order (the i-th is segment i).
    """
    mesh = [i for i, u in enumerate(units) if u.unit_type == UnitType.MESH]
    skin = [i for i, u in enumerate(units) if u.unit_type == UnitType.SKINNING_MODEL]
    segs = [i for i, u in enumerate(units) if u.unit_type == UnitType.ANIMATION_SEGMENT]
    for name, found in (("MESH", mesh), ("SKINNING_MODEL", skin)):
        if len(found) != 1:
            at = units[found[1]].bitpos if len(found) > 1 else units[-1].bitpos
            raise BitstreamError(f"a stream holds exactly one {name} unit", element="unit_type",
                                 bitpos=at, value=f"{len(found)} found")
    if not mesh[0] < skin[0] < (segs[0] if segs else len(units)):
        raise BitstreamError("units out of order: MESH, then SKINNING_MODEL, then the segments",
                             element="unit_type", bitpos=units[skin[0]].bitpos)
    if len(segs) != seq.num_segments:
        raise BitstreamError("wrong number of ANIMATION_SEGMENT units", element="unit_type",
                             bitpos=units[-1].bitpos, value=len(segs), allowed=str(seq.num_segments))
    return [units[i] for i in segs]
