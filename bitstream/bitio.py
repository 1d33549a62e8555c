"""Bit I/O for the descriptors of clause 5.2 (``f(n)``, ``u(n)``, ``ue(v)``, ``se(v)``, ``b(8)``).

This is the only module of famc that imports :mod:`bitstring` (BRIEF §6): the
rest of the codec sees :class:`BitReader` and :class:`BitWriter`, which speak
in syntax elements, bit positions and ranges, and raise
:class:`~famc.bitstream.errors.BitstreamError` instead of bitstring's errors.

Bits are most-significant first (clause 5.1).  ``ue(v)`` is the Exp-Golomb code
of H.264 9.1; its prefix is limited to :data:`MAX_UE_PREFIX` zeros so that a run
of zero bits in a corrupt stream is rejected at once rather than read to the end.
"""
from __future__ import annotations

from bitstring import Bits, BitArray, Reader

from famc.bitstream.errors import BitstreamError, TruncatedError

#: Longest Exp-Golomb prefix accepted: values up to 2**32 - 2 (clause 5.2).
MAX_UE_PREFIX = 31
MAX_UE = (1 << (MAX_UE_PREFIX + 1)) - 2


class BitReader:
    """Reads syntax elements from ``data[start_bit:end_bit]`` (positions are absolute)."""

    def __init__(self, data: bytes, start_bit: int = 0, end_bit: int | None = None) -> None:
        self._data = bytes(data)
        total = 8 * len(self._data)
        self.end_bit = total if end_bit is None else end_bit
        if not 0 <= start_bit <= self.end_bit <= total:
            raise ValueError(f"bit range {start_bit}..{end_bit} outside a {total}-bit buffer")
        self._reader = Reader(Bits.from_bytes(self._data[: (self.end_bit + 7) // 8])[: self.end_bit],
                              start_bit)

    @property
    def data(self) -> bytes:
        """The whole buffer the reader works on (positions are absolute in it)."""
        return self._data

    @property
    def pos(self) -> int:
        """Absolute bit position of the next bit to read."""
        return self._reader.pos

    @property
    def remaining(self) -> int:
        return self.end_bit - self._reader.pos

    def _need(self, nbits: int, element: str) -> None:
        if nbits > self.remaining:
            raise TruncatedError(f"stream ends {nbits - self.remaining} bit(s) inside a syntax element",
                                 element=element, bitpos=self.pos, allowed=f"{self.remaining} bits left")

    def u(self, nbits: int, element: str) -> int:
        """``u(n)``: unsigned integer, ``nbits`` bits, MSB first."""
        if nbits == 0:
            return 0
        self._need(nbits, element)
        return self._reader.read_value(f"u{nbits}")

    def ue(self, element: str) -> int:
        """``ue(v)``: unsigned Exp-Golomb (clause 5.2), prefix bounded by MAX_UE_PREFIX."""
        start = self.pos
        zeros = 0
        while True:
            self._need(1, element)
            if self._reader.read_value("u1"):
                break
            zeros += 1
            if zeros > MAX_UE_PREFIX:
                raise BitstreamError("Exp-Golomb prefix too long", element=element, bitpos=start,
                                     allowed=f"at most {MAX_UE_PREFIX} leading zero bits")
        if zeros == 0:
            return 0
        self._need(zeros, element)
        return (1 << zeros) - 1 + self._reader.read_value(f"u{zeros}")

    def se(self, element: str) -> int:
        """``se(v)``: signed Exp-Golomb, k -> (-1)^(k+1) * ceil(k / 2) (clause 5.2)."""
        k = self.ue(element)
        return (k + 1) // 2 if k & 1 else -(k // 2)

    def bytes(self, nbytes: int, element: str) -> bytes:
        """``b(8)`` repeated: ``nbytes`` whole bytes; the reader must be byte aligned."""
        if self.pos % 8:
            raise BitstreamError("byte string not byte aligned", element=element, bitpos=self.pos)
        self._need(8 * nbytes, element)
        start = self.pos // 8
        self._reader.pos = self.pos + 8 * nbytes
        return self._data[start: start + nbytes]

    def peek_at(self, bitpos: int, nbits: int) -> int:
        """The ``nbits`` bits at absolute ``bitpos`` as an integer, without moving."""
        if not 0 <= bitpos <= bitpos + nbits <= self.end_bit:
            raise ValueError(f"bits {bitpos}..{bitpos + nbits} outside the reader")
        return self._reader.bits[bitpos: bitpos + nbits].u if nbits else 0

    def skip_to(self, bitpos: int, element: str) -> None:
        """Move to ``bitpos`` (used to skip a unit's payload without parsing it)."""
        if not self.pos <= bitpos <= self.end_bit:
            raise TruncatedError("cannot skip past the end of the stream", element=element,
                                 bitpos=self.pos, value=bitpos, allowed=f"<= {self.end_bit}")
        self._reader.pos = bitpos


class BitWriter:
    """Accumulates syntax elements; :meth:`to_bytes` requires byte alignment."""

    def __init__(self) -> None:
        self._bits = BitArray()

    @property
    def pos(self) -> int:
        return len(self._bits)

    def u(self, value: int, nbits: int) -> None:
        if nbits == 0:
            return
        self._bits.append(Bits.from_dtype(f"u{nbits}", value))

    def ue(self, value: int) -> None:
        if not 0 <= value <= MAX_UE:
            raise ValueError(f"ue(v) value {value} outside 0..{MAX_UE}")
        self._bits.append(Bits.from_dtype("ue", value))

    def se(self, value: int) -> None:
        self.ue(2 * value - 1 if value > 0 else -2 * value)

    def bytes(self, data: bytes) -> None:
        if self.pos % 8:
            raise ValueError("byte string written at an unaligned position")
        self._bits.append(Bits.from_bytes(bytes(data)))

    def to_bytes(self) -> bytes:
        if self.pos % 8:
            raise ValueError(f"writer holds {self.pos} bits, not a whole number of bytes")
        return self._bits.to_bytes()


def bit_string(value: int, nbits: int) -> str:
    """The bits of ``value`` as a '0'/'1' string (for traces)."""
    return format(value, f"0{nbits}b") if nbits else ""


__all__ = ["BitReader", "BitWriter", "MAX_UE", "MAX_UE_PREFIX", "bit_string"]
