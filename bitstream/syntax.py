"""Syntax structures written once, run by a reader, a writer and a tracer (clause 5.3).

A syntax structure is a plain function ``fn(rw, s)`` that calls the engine
``rw`` once per syntax element, in bitstream order, naming the element, its
descriptor and its legal range (the pattern of FFmpeg's coded-bitstream
templates).  The same function therefore

* reads (:class:`SyntaxReader`): bits -> values stored into the dataclass ``s``;
* writes (:class:`SyntaxWriter`): values taken from ``s``, checked against the
  same ranges, -> bits;
* traces (:class:`SyntaxTracer`): a reader that also records
  ``bitpos element nbits = value`` for every element.

Elements are addressed as ``(obj, key)``: an attribute of a dataclass (``key``
a string), or an entry of a list (``key`` an int, with ``name=`` giving the
element's name).  ``docs/bitstream.md``'s syntax tables are generated from these
functions by :mod:`famc.conformance.spec`, so code and specification cannot drift.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol, TypeVar

import numpy as np

from famc.bitstream.ae import Binarization
from famc.bitstream.bitio import MAX_UE, BitReader, BitWriter, bit_string
from famc.bitstream.errors import BitstreamError, LevelError

T = TypeVar("T")


class BlockCodec(Protocol):
    """Codes one bulk ``ae(v)`` structure inside a CABAC block with compiled kernels.

    A codec whose structure is written as a walk over bin sinks also has
    ``decode_elements(dec, s) -> (value, [TraceLine])``: the value and one line
    per syntax element, for ``famc-trace --elements``.
    """

    def encode(self, enc: Any, s: Any, value: Any) -> None: ...
    def decode(self, dec: Any, s: Any) -> Any: ...
    def summary(self, value: Any) -> str: ...
StructureFn = Callable[["SyntaxEngine", Any], None]

#: Every syntax structure of the specification, by name (filled by the decorator).
STRUCTURES: dict[str, StructureFn] = {}


def syntax_structure(name: str) -> Callable[[StructureFn], StructureFn]:
    """Register ``fn`` as the syntax structure ``name`` (its syntax table's title)."""
    def register(fn: StructureFn) -> StructureFn:
        if name in STRUCTURES:
            raise ValueError(f"syntax structure {name!r} defined twice")
        STRUCTURES[name] = fn
        fn.syntax_name = name  # type: ignore[attr-defined]
        return fn
    return register


@dataclass(frozen=True)
class TraceLine:
    """One traced syntax element: where it starts, its name, its size and value."""
    bitpos: int
    element: str
    nbits: int | None
    value: Any
    bits: str = ""

    def __str__(self) -> str:
        size = "  -" if self.nbits is None else f"{self.nbits:3d}"
        shown = self.value.hex() if isinstance(self.value, (bytes, bytearray)) else self.value
        if isinstance(shown, str) and len(shown) > 64:
            shown = shown[:64] + f"... ({len(self.value)} bytes)"
        bits = f" [{self.bits}]" if self.bits else ""
        return f"{self.bitpos:10d} {self.element:<36} {size} = {shown}{bits}"


def _name(key: str | int, name: str | None) -> str:
    if name is not None:
        return name if isinstance(key, str) else f"{name}[{key}]"
    if not isinstance(key, str):
        raise TypeError("a list element needs name=")
    return key


def _get(obj: Any, key: str | int) -> Any:
    return obj[key] if isinstance(key, int) else getattr(obj, key)


def _set(obj: Any, key: str | int, value: Any) -> None:
    if isinstance(key, int):
        obj[key] = value
    else:
        setattr(obj, key, value)


def _range(lo: int, hi: int | None) -> str:
    return f"{lo}..{hi}" if hi is not None else f">= {lo}"


class SyntaxEngine:
    """The operations a syntax structure may call (clause 5.2 descriptors)."""

    reading: bool = False

    # Subclasses implement _element(kind, nbits, obj, key, name, lo, hi).
    def u(self, obj: Any, key: str | int, nbits: int, lo: int = 0, hi: int | None = None,
          *, name: str | None = None) -> int:
        """``u(n)``; the legal range defaults to the full n-bit range."""
        top = (1 << nbits) - 1
        return self._element("u", nbits, obj, key, name, lo, top if hi is None else min(hi, top))

    def flag(self, obj: Any, key: str | int, *, name: str | None = None) -> bool:
        """``u(1)`` interpreted as a boolean."""
        return bool(self._element("u", 1, obj, key, name, 0, 1, as_bool=True))

    def ue(self, obj: Any, key: str | int, lo: int = 0, hi: int = MAX_UE,
           *, name: str | None = None) -> int:
        return self._element("ue", None, obj, key, name, lo, hi)

    def se(self, obj: Any, key: str | int, lo: int, hi: int, *, name: str | None = None) -> int:
        return self._element("se", None, obj, key, name, lo, hi)

    def f(self, name: str, nbits: int, value: int) -> None:
        """``f(n)``: a fixed bit pattern (signatures, reserved bits)."""
        holder = _Fixed(value)
        self._element("f", nbits, holder, "value", name, value, value)

    def infer(self, obj: Any, key: str | int, value: Any, *, name: str | None = None) -> None:
        """An element absent from the stream: inferred when reading, checked when writing."""
        if self.reading:
            _set(obj, key, value)
        elif _get(obj, key) != value:
            raise BitstreamError("inferred element does not hold its inferred value",
                                 element=_name(key, name), value=_get(obj, key), allowed=repr(value))


@dataclass
class _Fixed:
    value: int


class SyntaxReader(SyntaxEngine):
    """Parses elements from a :class:`BitReader` into the structure's dataclass."""

    reading = True
    tracing = False     # the tracer records every element; the reader only parses
    elements = False    # the tracer with elements=True also records the bulk structures' elements

    def __init__(self, reader: BitReader) -> None:
        self.r = reader

    @property
    def pos(self) -> int:
        return self.r.pos

    def _trace(self, line: TraceLine) -> None:  # overridden by the tracer
        pass

    def _element(self, kind: str, nbits: int | None, obj: Any, key: str | int, name: str | None,
                 lo: int, hi: int, as_bool: bool = False) -> int:
        element = _name(key, name)
        start = self.r.pos
        if kind == "ue":
            value = self.r.ue(element)
        elif kind == "se":
            value = self.r.se(element)
        else:
            value = self.r.u(nbits, element)
        if not lo <= value <= hi:
            raise BitstreamError("syntax element out of range", element=element, bitpos=start,
                                 value=value, allowed=_range(lo, hi))
        _set(obj, key, bool(value) if as_bool else value)
        self._trace(TraceLine(start, element, self.r.pos - start, value))
        return value

    def bytes(self, obj: Any, key: str | int, nbytes: int, *, name: str | None = None) -> bytes:
        element = _name(key, name)
        start = self.r.pos
        data = self.r.bytes(nbytes, element)
        _set(obj, key, data)
        self._trace(TraceLine(start, element, 8 * nbytes, data))
        return data

    def array(self, obj: Any, key: str, count: int, min_bits: int = 1) -> range:
        """Allocate ``obj.key`` for ``count`` elements, refusing counts the stream cannot hold."""
        if count * min_bits > self.r.remaining:
            raise LevelError("element count exceeds what the rest of the stream can hold",
                             element=key, bitpos=self.r.pos, value=count,
                             allowed=f"<= {self.r.remaining // max(min_bits, 1)}")
        _set(obj, key, [None] * count)
        return range(count)

    def byte_alignment(self) -> None:
        """Zero bits up to the next byte boundary (``alignment_zero_bit f(1)``)."""
        while self.r.pos % 8:
            self.f("alignment_zero_bit", 1, 0)

    def cabac_begin(self, name: str, pre_ctx_state: np.ndarray) -> None:
        """Open a CABAC block: byte aligned, it runs to the end of the unit payload (9.1)."""
        from famc.bitstream.cabac.coder import CabacDecoder
        self.byte_alignment()
        self._cabac_pos = self.r.pos
        self._cabac = CabacDecoder(self.r.data, start_byte=self.r.pos // 8,
                                   end_byte=self.r.end_bit // 8, pre_ctx_state=pre_ctx_state)
        self._trace(TraceLine(self.r.pos, name, None, f"CABAC block of {self.r.remaining // 8} bytes"))

    def ae(self, obj: Any, key: str | int, binarization: Binarization, lo: int, hi: int,
           *, name: str | None = None) -> int:
        """``ae(v)``: an element decoded by the open CABAC block with ``binarization``."""
        element = _name(key, name)
        value = binarization.decode(self._cabac, element)
        if not lo <= value <= hi:
            raise BitstreamError("syntax element out of range", element=element,
                                 bitpos=self._cabac.bitpos, value=value, allowed=_range(lo, hi))
        _set(obj, key, value)
        self._trace(TraceLine(self._cabac_pos, element, None, value))
        return value

    def ae_block(self, obj: Any, key: str, codec: BlockCodec, *, name: str | None = None) -> Any:
        """Bulk ``ae(v)`` data decoded by a compiled kernel (e.g. residual coefficients).

        ``codec.decode(dec, obj)`` reads from the open CABAC block, using the
        elements of ``obj`` parsed so far for its sizes; its syntax is the
        codec's own table in the specification.
        """
        start = self._cabac.bitpos
        traced = self.tracing and self.elements and hasattr(codec, "decode_elements")
        if traced:
            value, lines = codec.decode_elements(self._cabac, obj)
        else:
            value, lines = codec.decode(self._cabac, obj), []
        _set(obj, key, value)
        if self.tracing:
            self._trace(TraceLine(start, _name(key, name), self._cabac.bitpos - start,
                                  codec.summary(value)))
            for line in lines:
                self._trace(line)
        return value

    def cabac_end(self, name: str) -> None:
        """Close the block: its terminating bin and padding must match what was written (9.3.6)."""
        self._cabac.finish()
        self.r.skip_to(self.r.end_bit, name)
        self._cabac = None

    def sub(self, obj: Any, key: str | int, fn: StructureFn, cls: type[T]) -> T:
        """A nested structure ``fn`` whose value is an instance of ``cls``."""
        inner = cls()
        _set(obj, key, inner)
        fn(self, inner)
        return inner


class SyntaxTracer(SyntaxReader):
    """A reader that records every element it parses (``famc-trace``)."""

    tracing = True

    def __init__(self, reader: BitReader, show_bits: bool = False, elements: bool = False) -> None:
        super().__init__(reader)
        self.lines: list[TraceLine] = []
        self.show_bits = show_bits
        #: Also trace every element of the bulk CABAC structures (their codecs' decode_elements).
        self.elements = elements

    def _trace(self, line: TraceLine) -> None:
        if self.show_bits and line.nbits and line.nbits <= 64 and isinstance(line.value, int):
            line = TraceLine(line.bitpos, line.element, line.nbits, line.value,
                             self._bits_at(line.bitpos, line.nbits))
        self.lines.append(line)

    def _bits_at(self, bitpos: int, nbits: int) -> str:
        return bit_string(self.r.peek_at(bitpos, nbits), nbits)


class SyntaxWriter(SyntaxEngine):
    """Serialises a structure's dataclass, enforcing every element's legal range."""

    reading = False

    def __init__(self, writer: BitWriter | None = None) -> None:
        self.w = writer if writer is not None else BitWriter()
        #: Bits each bulk ``ae_block`` took (for the encoder's per-component summary).
        self.block_bits: dict[str, int] = {}

    @property
    def pos(self) -> int:
        return self.w.pos

    def _element(self, kind: str, nbits: int | None, obj: Any, key: str | int, name: str | None,
                 lo: int, hi: int, as_bool: bool = False) -> int:
        element = _name(key, name)
        raw = _get(obj, key)
        try:
            value = int(raw)
        except (TypeError, ValueError):
            raise BitstreamError("syntax element is not an integer", element=element,
                                 bitpos=self.w.pos, value=raw) from None
        if value != raw and not isinstance(raw, bool):
            raise BitstreamError("syntax element is not an integer", element=element,
                                 bitpos=self.w.pos, value=raw)
        if not lo <= value <= hi:
            raise BitstreamError("syntax element out of range", element=element, bitpos=self.w.pos,
                                 value=value, allowed=_range(lo, hi))
        if kind == "ue":
            self.w.ue(value)
        elif kind == "se":
            self.w.se(value)
        else:
            self.w.u(value, nbits)
        return value

    def bytes(self, obj: Any, key: str | int, nbytes: int, *, name: str | None = None) -> bytes:
        data = _get(obj, key)
        if not isinstance(data, (bytes, bytearray)) or len(data) != nbytes:
            raise BitstreamError("byte string has the wrong length", element=_name(key, name),
                                 bitpos=self.w.pos, value=len(data) if data is not None else None,
                                 allowed=f"{nbytes} bytes")
        self.w.bytes(bytes(data))
        return bytes(data)

    def array(self, obj: Any, key: str, count: int, min_bits: int = 1) -> range:
        items = _get(obj, key)
        if items is None or len(items) != count:
            raise BitstreamError("list length does not match its count element", element=key,
                                 value=None if items is None else len(items), allowed=str(count))
        return range(count)

    def byte_alignment(self) -> None:
        while self.w.pos % 8:
            self.f("alignment_zero_bit", 1, 0)

    def cabac_begin(self, name: str, pre_ctx_state: np.ndarray) -> None:
        from famc.bitstream.cabac.coder import CabacEncoder
        self.byte_alignment()
        self._cabac = CabacEncoder(pre_ctx_state)

    def ae(self, obj: Any, key: str | int, binarization: Binarization, lo: int, hi: int,
           *, name: str | None = None) -> int:
        element = _name(key, name)
        value = _get(obj, key)
        if not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
            raise BitstreamError("syntax element out of range", element=element, bitpos=self.w.pos,
                                 value=value, allowed=_range(lo, hi))
        binarization.encode(self._cabac, int(value), element)
        return int(value)

    def ae_block(self, obj: Any, key: str, codec: BlockCodec, *, name: str | None = None) -> Any:
        value = _get(obj, key)
        before = self._cabac.bitpos
        codec.encode(self._cabac, obj, value)
        label = _name(key, name)
        self.block_bits[label] = self.block_bits.get(label, 0) + self._cabac.bitpos - before
        return value

    def cabac_end(self, name: str) -> None:
        self.w.bytes(self._cabac.finish())
        self._cabac = None

    def sub(self, obj: Any, key: str | int, fn: StructureFn, cls: type[T]) -> T:
        inner = _get(obj, key)
        if not isinstance(inner, cls):
            raise BitstreamError(f"expected a {cls.__name__}", element=str(key),
                                 value=type(inner).__name__)
        fn(self, inner)
        return inner


def read_structure(fn: StructureFn, target: type[T] | T, reader: BitReader) -> T:
    """Parse one structure ``fn`` into a new instance of ``target`` (a class), or into
    ``target`` itself when it is an instance already holding the context the
    structure depends on (e.g. the active sequence header)."""
    s = target() if isinstance(target, type) else target
    fn(SyntaxReader(reader), s)
    return s


__all__ = ["STRUCTURES", "SyntaxEngine", "SyntaxReader", "SyntaxTracer", "SyntaxWriter",
           "TraceLine", "read_structure", "syntax_structure"]
