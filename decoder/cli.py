"""``famc-decode``: famc bitstream in, frames out (PC2, MDD, OBJ sequence).

Parses the container and the sequence-level units with ``famc.bitstream``;
reconstruction of MESH, SKINNING_MODEL and ANIMATION_SEGMENT units comes with
the coding tools and is not in this version, which says so.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from famc.bitstream.errors import FamcError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="famc-decode", description="Decode a famc bitstream into frames.")
    p.add_argument("-b", "--bitstream", required=True, help="input famc bitstream")
    p.add_argument("-o", "--output", help="decoded frames: DEC.pc2, DEC.mdd or 'dec/%%04d.obj'")
    p.add_argument("--mesh", help="also write the first frame and connectivity as OBJ")
    p.add_argument("--frames", help="decode only frames A:B (the segments that cover them)")
    p.add_argument("--md5", action="store_true", help="print the MD5 of the decoded positions")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.units import UnitType
    try:
        data = Path(args.bitstream).read_bytes()
        parsed = parse_stream(data)
    except OSError as exc:
        print(f"famc-decode: error: cannot read {args.bitstream}: {exc.strerror}", file=sys.stderr)
        return 1
    except FamcError as exc:
        print(f"famc-decode: error: {args.bitstream}: {exc}", file=sys.stderr)
        return 1
    seq = parsed.sequence_header
    print(f"famc-decode: {args.bitstream}: {seq.num_frames} frames, {seq.num_vertices} vertices, "
          f"{seq.num_faces} triangles, {seq.num_segments} segment(s)", file=sys.stderr)
    coded = {UnitType.MESH, UnitType.SKINNING_MODEL, UnitType.ANIMATION_SEGMENT}
    if any(u.unit_type in coded for u in parsed.units) or args.output:
        print("famc-decode: error: this version cannot reconstruct MESH, SKINNING_MODEL or "
              "ANIMATION_SEGMENT units yet (the end-to-end codec issue); nothing was written.",
              file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
