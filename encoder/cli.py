"""``famc-encode``: animation in, famc bitstream out (MPEG reference-software style options).

The option set is the one the codec will take (``-i``, ``--cache``, ``-b``,
``--qp``, ``--segment-frames``, ``-c``, ``--md5``); the coding tools behind it
(mesh, skinning model and segment coding) are not in this version yet, so the
command reads and validates its input and then says so.
"""
from __future__ import annotations

import argparse
import sys

from famc.bitstream.errors import FamcError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="famc-encode", description="Encode an animated mesh into a famc bitstream.")
    src = p.add_argument_group("input")
    src.add_argument("-i", "--input", help="OBJ (frame 1 + connectivity), an OBJ sequence "
                     "('frames/%%04d.obj') or a directory of OBJ files")
    src.add_argument("--cache", help="PC2 or MDD point cache holding every frame")
    src.add_argument("--sample", help="encode a built-in procedural animation instead of a file")
    p.add_argument("-b", "--bitstream", help="output famc bitstream")
    p.add_argument("--qp", type=int, help="quality: higher means higher quality and more bits")
    p.add_argument("--segment-frames", type=int, help="frames per independently decodable segment")
    p.add_argument("-c", "--config", help="configuration file (key = value lines)")
    p.add_argument("--md5", action="store_true", help="print the MD5 of the reconstruction")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not (args.input or args.sample) or not args.bitstream:
        build_parser().error("give an input (-i, or --sample) and an output bitstream (-b)")
    try:
        if args.input:
            from famc.encoder.formats import read_animation
            anim = read_animation(args.input, args.cache)
            print(f"famc-encode: read {args.input}: {anim.frames.shape[0]} frames, "
                  f"{anim.frames.shape[1]} vertices, {len(anim.faces)} triangles", file=sys.stderr)
    except FamcError as exc:
        print(f"famc-encode: error: {exc}", file=sys.stderr)
        return 1
    print("famc-encode: error: this version has no coder for the mesh, skinning-model and "
          "segment units yet (the end-to-end codec issue); nothing was written. "
          "famc-segment runs the motion segmentation on the same inputs.", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
