"""The container (clause 6): a signature, then self-delimiting units.

Every unit starts with its type and its payload size, like NAL units or ISO
boxes, so a decoder can skip a unit it does not know, find the animation
segments without decoding what lies before them, and tell a truncated stream
from a complete one.  A unit may carry a CRC-32 of its header and payload.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from enum import IntEnum

from famc.bitstream.bitio import BitReader, BitWriter
from famc.bitstream.errors import BitstreamError, ChecksumError, TruncatedError
from famc.bitstream.syntax import SyntaxEngine, SyntaxReader, SyntaxWriter, syntax_structure

#: ``famc_signature``: the bytes "FAMC".
FAMC_SIGNATURE = 0x46414D43
FAMC_VERSION = 1
UNIT_HEADER_BYTES = 6
UNIT_CRC_BYTES = 4


class UnitType(IntEnum):
    """``unit_type`` wire values (Table 6-1, frozen)."""
    SEQUENCE_HEADER = 0x01
    MESH = 0x02
    SKINNING_MODEL = 0x03
    ANIMATION_SEGMENT = 0x04
    DECODED_HASH = 0x05
    END_OF_STREAM = 0x0F


@dataclass
class StreamHeader:
    famc_version: int = FAMC_VERSION


@syntax_structure("famc_stream_header")
def famc_stream_header(rw: SyntaxEngine, s: StreamHeader) -> None:
    """6.2: the first 5 bytes of every stream."""
    rw.f("famc_signature", 32, FAMC_SIGNATURE)
    rw.u(s, "famc_version", 8, FAMC_VERSION, FAMC_VERSION)


@dataclass
class UnitHeader:
    unit_type: int = 0
    unit_crc_present_flag: bool = False
    unit_payload_size: int = 0


@syntax_structure("unit_header")
def unit_header(rw: SyntaxEngine, h: UnitHeader) -> None:
    """6.3: type, CRC flag and payload size (bytes) of the unit that follows."""
    rw.u(h, "unit_type", 8, 0x01, 0xFF)
    rw.flag(h, "unit_crc_present_flag")
    rw.f("unit_reserved_zero_7bits", 7, 0)
    rw.u(h, "unit_payload_size", 32)


@dataclass
class Unit:
    """One unit as found in a stream: its header, its payload bytes and where they start."""
    unit_type: int
    payload: bytes
    crc_present: bool = True
    bitpos: int = 0                      # absolute bit position of the unit header
    crc: int | None = field(default=None, repr=False)

    @property
    def payload_bitpos(self) -> int:
        return self.bitpos + 8 * UNIT_HEADER_BYTES

    @property
    def size(self) -> int:
        """Bytes the unit occupies in the stream."""
        return UNIT_HEADER_BYTES + len(self.payload) + (UNIT_CRC_BYTES if self.crc_present else 0)


def unit_crc(header: bytes, payload: bytes) -> int:
    """6.4: CRC-32 (ISO 3309 / ITU-T V.42 polynomial 0x04C11DB7, reflected, as zlib) of header+payload."""
    return zlib.crc32(payload, zlib.crc32(header)) & 0xFFFFFFFF


def serialize_unit(unit_type: int, payload: bytes, crc_present: bool = True) -> bytes:
    """The bytes of one unit (header, payload, optional CRC)."""
    w = SyntaxWriter(BitWriter())
    unit_header(w, UnitHeader(int(unit_type), crc_present, len(payload)))
    header = w.w.to_bytes()
    tail = unit_crc(header, payload).to_bytes(4, "big") if crc_present else b""
    return header + bytes(payload) + tail


def serialize_stream(units: list[tuple[int, bytes, bool]]) -> bytes:
    """A whole stream: the stream header, then each ``(unit_type, payload, crc_present)``."""
    w = SyntaxWriter(BitWriter())
    famc_stream_header(w, StreamHeader())
    return w.w.to_bytes() + b"".join(serialize_unit(t, p, c) for t, p, c in units)


def split_units(data: bytes) -> list[Unit]:
    """Check the stream header and cut the stream into units, verifying sizes and CRCs.

    Stops after the ``END_OF_STREAM`` unit; a stream without one is truncated
    (6.5), and bytes after it are an error.
    """
    reader = BitReader(data)
    famc_stream_header(SyntaxReader(reader), StreamHeader())
    units: list[Unit] = []
    while True:
        if reader.remaining == 0:
            raise TruncatedError("stream ends without an end_of_stream unit",
                                 element="unit_header", bitpos=reader.pos)
        unit = _read_unit(data, reader)
        units.append(unit)
        if unit.unit_type == UnitType.END_OF_STREAM:
            break
    if reader.remaining:
        raise BitstreamError("data after the end_of_stream unit", bitpos=reader.pos,
                             value=f"{reader.remaining // 8} bytes")
    return units


def _read_unit(data: bytes, reader: BitReader) -> Unit:
    start = reader.pos
    h = UnitHeader()
    unit_header(SyntaxReader(reader), h)
    tail = UNIT_CRC_BYTES if h.unit_crc_present_flag else 0
    need = 8 * (h.unit_payload_size + tail)
    if need > reader.remaining:
        raise TruncatedError("unit payload runs past the end of the stream", element="unit_payload_size",
                             bitpos=start + 16, value=h.unit_payload_size,
                             allowed=f"<= {max(reader.remaining // 8 - tail, 0)} bytes left")
    payload = reader.bytes(h.unit_payload_size, "unit_payload_byte")
    crc = None
    if h.unit_crc_present_flag:
        crc_pos = reader.pos
        crc = reader.u(32, "unit_crc")
        expected = unit_crc(data[start // 8: start // 8 + UNIT_HEADER_BYTES], payload)
        if crc != expected:
            raise ChecksumError("unit CRC mismatch", element="unit_crc", bitpos=crc_pos,
                                value=f"{crc:08x}", allowed=f"{expected:08x}")
    return Unit(h.unit_type, payload, h.unit_crc_present_flag, start, crc)
