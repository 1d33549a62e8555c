"""``famc-decode``: famc bitstream in, frames out (PC2, MDD, OBJ sequence)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from famc.bitstream.errors import FamcError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="famc-decode", description="Decode a famc bitstream into frames.")
    p.add_argument("-b", "--bitstream", required=True, help="input famc bitstream")
    p.add_argument("-o", "--output", help="decoded frames: DEC.pc2, DEC.mdd or 'dec/%%04d.obj'")
    p.add_argument("--mesh", help="also write the first decoded frame and the connectivity as OBJ")
    p.add_argument("--frames", help="decode only frames A:B (0-based, B excluded; the segments covering them)")
    p.add_argument("--md5", action="store_true", help="print the MD5 of the decoded positions")
    return p


def _frames(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    a, sep, b = text.partition(":")
    try:
        return int(a or 0), int(b)
    except ValueError:
        raise SystemExit(f"famc-decode: error: --frames expects A:B, got {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    frame_range = _frames(args.frames)
    try:
        from famc.bitstream.fileio import refuse_overwrite_input
        for out in (args.output, args.mesh):
            if out:
                refuse_overwrite_input(out, args.bitstream)
        data = Path(args.bitstream).read_bytes()
        from famc.decoder.api import decode
        anim = decode(data, frame_range)
        if args.output:
            from famc.decoder.formats import write_animation
            write_animation(args.output, anim.frames, anim.faces, fps=anim.fps)
        if args.mesh:
            from famc.decoder.formats import write_obj
            write_obj(args.mesh, anim.frames[0], anim.faces)
    except OSError as exc:
        print(f"famc-decode: error: {exc.filename or args.bitstream}: {exc.strerror}", file=sys.stderr)
        return 1
    except FamcError as exc:
        print(f"famc-decode: error: {args.bitstream}: {exc}", file=sys.stderr)
        return 1
    F, V, _ = anim.frames.shape
    print(f"famc-decode: {args.bitstream}: frames {anim.first_frame}:{anim.first_frame + F} of "
          f"{anim.num_frames_total}, {V} vertices, {len(anim.faces)} triangles", file=sys.stderr)
    if args.md5:
        from famc.bitstream.headers import decoded_md5
        print("MD5 " + decoded_md5(anim.frames).hex())
    return 0


if __name__ == "__main__":
    sys.exit(main())
