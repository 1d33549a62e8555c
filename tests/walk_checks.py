"""Checks shared by the tests of the bulk-syntax walks (issue 13).

* :func:`check_trace_complete`: on a conformance stream, the fields of every unit of
  one type rebuilt from the traced element values alone (``famc-trace --elements``)
  equal the decoded ones, and the unit re-encodes from them to its own bytes: the
  trace holds every element;
* :func:`element`: one trace line parsed (name, indices, value, ctxIdx, bits);
* :func:`assert_prices_match`: the counting sink's bits against the coder's.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from famc.bitstream import payloads  # noqa: F401  (registers every unit syntax)
from famc.bitstream.stream import DecodingContext, parse_payload, parse_stream, write_payload
from famc.bitstream.syntax import SyntaxTracer, TraceLine
from famc.bitstream.units import UnitType

STREAMS = Path(__file__).resolve().parent.parent / "conformance" / "streams"

_NAME = re.compile(r"(\w+)((?:\[-?\d+\])*)$")
_VALUE = re.compile(r"(-?\d+)  \((?:ctx (\d+)\+?, )?([\d.]+) bits\)$")


@dataclass(frozen=True)
class Element:
    """One traced bulk element: ``name[idx...] = value`` (ctxIdx of its first bin, -1 for
    bypass only or several contexts; its cost in bits)."""
    name: str
    idx: tuple[int, ...]
    value: int
    ctx: int
    bits: float


def element(line: TraceLine) -> Element | None:
    """The bulk element a trace line shows, or None (a header element, a block summary)."""
    name = _NAME.match(line.element)
    value = _VALUE.match(str(line.value))
    if name is None or value is None:
        return None
    idx = tuple(int(i) for i in re.findall(r"-?\d+", name.group(2)))
    v, ctx, bits = value.groups()
    return Element(name.group(1), idx, int(v), -1 if ctx is None else int(ctx), float(bits))


def elements(lines: Iterable[TraceLine], names: Iterable[str]) -> list[Element]:
    """The elements among ``lines`` whose name is one of ``names``."""
    wanted = set(names)
    return [e for e in map(element, lines) if e is not None and e.name in wanted]


def traced_units(name: str, unit_type: UnitType) -> Iterator[tuple[Any, Any, list[TraceLine]]]:
    """``(unit, payload, trace lines)`` of every unit of ``unit_type`` in the conformance
    stream ``name``, parsed with the element trace in the context of the units before it."""
    data = (STREAMS / f"{name}.famc").read_bytes()
    stream = parse_stream(data)
    ctx = DecodingContext()
    for unit, payload in zip(stream.units, stream.payloads):
        if unit.unit_type != unit_type:
            if payload is not None:
                ctx.remember(unit.unit_type, payload)
            continue
        obj, rw = parse_payload(data, unit, ctx, lambda r: SyntaxTracer(r, elements=True))
        yield unit, obj, rw.lines


def check_trace_complete(name: str, unit_type: UnitType, names: Iterable[str],
                         rebuild: Callable[[Any, list[Element]], dict[str, np.ndarray]]) -> list[Element]:
    """Every ``unit_type`` unit of stream ``name`` rebuilt from its traced elements alone.

    ``rebuild(payload, elements)`` returns the payload's fields (name -> array) computed
    from the elements named ``names`` (and the derivations of the clause, never from the
    decoded payload's own fields); each must equal the decoded field, and the payload
    with them must re-encode to the unit's bytes.  Returns the elements of all the units.
    """
    names = tuple(names)
    seen: list[Element] = []
    units = 0
    for unit, obj, lines in traced_units(name, unit_type):
        mine = elements(lines, names)
        for field, value in rebuild(obj, mine).items():
            assert np.array_equal(value, getattr(obj, field)), f"{name}: {field} differs"
            setattr(obj, field, value)
        assert write_payload(unit_type, obj) == unit.payload, f"{name}: re-encoded bytes differ"
        seen += mine
        units += 1
    assert units > 0, f"{name} has no {unit_type.name} unit"
    return seen


def assert_prices_match(estimate: float, real: int) -> None:
    """The counting sink's ideal code length against the coder's bytes: the arithmetic
    coder's output differs from the sum by up to 2 % (its quantised ranges) plus a fixed
    end of block: the terminate bin the walk does not price (about 7 bits), EncodeFlush's
    10 bits (9.4.5) and up to 7 bits of byte alignment, 24 bits in all."""
    assert abs(estimate - real) <= 0.02 * real + 24, (estimate, real)
