"""``famc-decode``: famc bitstream in, frames out (PC2, MDD, OBJ sequence)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from famc.bitstream.errors import FamcError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="famc-decode", description="Decode a famc bitstream into frames.")
    p.add_argument("-b", "--bitstream", required=True, help="input famc bitstream")
    p.add_argument("-o", "--output", help="decoded frames: DEC.pc2, DEC.mdd, 'dec/%%04d.obj', or DEC.glb "
                                           "(glTF 2.0 with morph-target animation, for viewers)")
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


def _stream_to_pc2(data: bytes, frame_range: tuple[int, int] | None, path: str):
    """Decode segment by segment straight into a PC2 file (memory: one segment).

    Returns the animation's description, the MD5 of the decoded positions, the
    first decoded frame and the number of frames written.
    """
    import hashlib

    from famc.decoder.api import iter_frames
    from famc.decoder.formats.pc2 import write_pc2_segments
    info, blocks = iter_frames(data, frame_range)
    md5, first = hashlib.md5(), []

    def tapped():
        # The MD5 of 7.5 over the stream of blocks, and the first frame for --mesh.
        for block in blocks:
            md5.update(block.astype("<f4").tobytes())
            first[:1] = first[:1] or [block[0].copy()]
            yield block
    count = info.frames.shape[0]
    write_pc2_segments(path, count, info.num_vertices, tapped())
    return info, md5.hexdigest(), first[0], count


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    frame_range = _frames(args.frames)
    try:
        from famc.bitstream.fileio import refuse_overwrite_input
        for out in (args.output, args.mesh):
            if out:
                refuse_overwrite_input(out, args.bitstream)
        data = Path(args.bitstream).read_bytes()
        if args.output and args.output.lower().endswith(".pc2"):
            info, digest, first, count = _stream_to_pc2(data, frame_range, args.output)
            faces, V = info.faces, info.num_vertices
        else:
            from famc.bitstream.headers import decoded_md5
            from famc.decoder.api import decode
            info = decode(data, frame_range)
            if args.output:
                from famc.decoder.formats import write_animation
                write_animation(args.output, info.frames, info.faces, fps=info.fps)
            digest, first, faces = decoded_md5(info.frames).hex(), info.frames[0], info.faces
            count, V = info.frames.shape[0], info.frames.shape[1]
        if args.mesh:
            from famc.decoder.formats import write_obj
            write_obj(args.mesh, first, faces)
    except OSError as exc:
        print(f"famc-decode: error: {exc.filename or args.bitstream}: {exc.strerror}", file=sys.stderr)
        return 1
    except FamcError as exc:
        print(f"famc-decode: error: {args.bitstream}: {exc}", file=sys.stderr)
        return 1
    print(f"famc-decode: {args.bitstream}: frames {info.first_frame}:{info.first_frame + count} of "
          f"{info.num_frames_total}, {V} vertices, {len(faces)} triangles", file=sys.stderr)
    if args.md5:
        print("MD5 " + digest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
