"""``famc-trace``: print every syntax element of a stream, or check its syntax (clause 6-7).

Each line is ``bitpos element nbits = value`` so that two streams can be
compared with ``diff``.  ``--check`` parses the whole stream, checking every
range and constraint of the specification (:mod:`famc.conformance.check`), and
reports every violation it finds with its bit position; it does not
reconstruct the animation.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from famc.bitstream.bitio import BitReader
from famc.bitstream import payloads  # noqa: F401  (registers every unit payload)
from famc.bitstream.stream import PAYLOAD_SYNTAX, DecodingContext, parse_payload
from famc.bitstream.syntax import SyntaxTracer
from famc.bitstream.units import StreamHeader, UnitHeader, UnitType, famc_stream_header, split_units, unit_header


def _type_name(value: int) -> str:
    try:
        return UnitType(value).name
    except ValueError:
        return "RESERVED"


def trace_stream(data: bytes, show_bits: bool = False, out: TextIO | None = None,
                 elements: bool = False) -> int:
    """Print the trace of ``data``; returns the number of units.  Raises FamcError on bad syntax.

    With ``elements``, the bulk CABAC structures written as sink walks print every
    syntax element too (indices, value, context and cost), not only their summary.
    """
    out = out if out is not None else sys.stdout
    head = SyntaxTracer(BitReader(data), show_bits)
    famc_stream_header(head, StreamHeader())
    for line in head.lines:
        print(line, file=out)
    ctx = DecodingContext()
    units = split_units(data)
    for i, unit in enumerate(units):
        crc = "crc present" if unit.crc_present else "no crc"
        print(f"# unit {i}: {_type_name(unit.unit_type)} (0x{unit.unit_type:02x}), "
              f"{len(unit.payload)} payload bytes, {crc}", file=out)
        tracer = SyntaxTracer(BitReader(data, unit.bitpos), show_bits)
        unit_header(tracer, UnitHeader())
        for line in tracer.lines:
            print(line, file=out)
        if unit.unit_type not in PAYLOAD_SYNTAX:
            print(f"{unit.payload_bitpos:10d} (payload of a reserved unit type skipped)", file=out)
            continue
        obj, rw = parse_payload(data, unit, ctx, lambda r: SyntaxTracer(r, show_bits, elements))
        for line in rw.lines:
            print(line, file=out)
        ctx.remember(unit.unit_type, obj)
    return len(units)


def _check(path: Path, data: bytes) -> int:
    """``--check``: every violation and a verdict (stderr; "syntax OK" on stdout); 1 when not conforming."""
    from famc.conformance.check import check_stream
    report = check_stream(data)
    for v in report.violations:
        print(f"{path}: error: {v}", file=sys.stderr)
    for note in report.not_checked:
        print(f"{path}: not checked: {note}", file=sys.stderr)
    if report.ok and not report.not_checked:
        print(f"{path}: syntax OK ({len(report.units)} units, {len(data)} bytes)")
        return 0
    print(f"{path}: {len(report.violations)} violation(s) in {len(report.units)} units, {len(data)} bytes",
          file=sys.stderr)
    return 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="famc-trace", description="Trace the syntax elements of a famc stream, or check its syntax.")
    parser.add_argument("stream", type=Path, nargs="?", help="famc bitstream (.famc)")
    parser.add_argument("-b", "--bitstream", dest="stream_opt", type=Path,
                        help="the bitstream, as an option (MPEG reference-software style)")
    parser.add_argument("--bits", action="store_true", help="show each fixed-length element's bits")
    parser.add_argument("--elements", action="store_true",
                        help="also print every element of the bulk CABAC data (residual levels: "
                             "indices, value, context, bits), one line each")
    parser.add_argument("--check", action="store_true",
                        help="only check the syntax and semantics; report every violation")
    from famc.bitstream.tool import add_version
    add_version(parser)
    args = parser.parse_args(argv)
    if (args.stream is None) == (args.stream_opt is None):
        parser.error("name one bitstream, as an argument or with -b")
    args.stream = args.stream or args.stream_opt
    from famc.bitstream.tool import run
    return run("famc-trace", lambda: _trace(args))


def _trace(args: argparse.Namespace) -> int:
    data = args.stream.read_bytes()
    try:
        if args.check:
            return _check(args.stream, data)
        trace_stream(data, args.bits, elements=args.elements)
    except BrokenPipeError:          # `famc-trace s.famc | head`: the reader has what it wanted
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
