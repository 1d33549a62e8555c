"""``famc-decode``: famc bitstream in, frames out (PC2, MDD, OBJ sequence, GLB).

Every output carries the stream's frame rate (25 fps when it records none)
and keeps the original frame numbers of ``--frames A:B``
(:mod:`famc.decoder.formats`: PC2 ``startFrame`` A, MDD and glTF times from
``A / fps``, OBJ files numbered from ``A + 1``).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from famc.bitstream.fileio import STDIO


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="famc-decode", description="Decode a famc bitstream into frames.",
        epilog="Timing: MDD frame times and glTF keys use the stream's frame rate, 25 fps when the "
               "stream records none; PC2 counts frames (sampleRate 1.0) and records no rate.")
    p.add_argument("-b", "--bitstream", required=True, help="input famc bitstream ('-' for standard input)")
    p.add_argument("-o", "--output", help="decoded frames: DEC.pc2, DEC.mdd, 'dec/%%04d.obj', DEC.glb "
                                           "(glTF 2.0 with morph-target animation, for viewers), or "
                                           "DEC.usdc / DEC.usda (USD, needs famc[usd])")
    p.add_argument("--mesh", help="also write the first decoded frame and the connectivity as OBJ")
    p.add_argument("--frames", help="decode only frames A:B (0-based, B excluded; A: to the end, :B from "
                                    "the start; the segments covering them are decoded). The outputs keep "
                                    "the frame numbers: PC2 startFrame A, MDD and glTF times from A/fps, "
                                    "OBJ files numbered from A+1")
    p.add_argument("--md5", action="store_true", help="print the MD5 of the decoded positions")
    p.add_argument("--gltf-float", action="store_true",
                   help="GLB: raw float32 morph targets, core glTF only (about twice the size of the default "
                        "KHR_mesh_quantization targets, which stay within half the stream's grid step)")
    p.add_argument("--gltf-meshopt", action="store_true",
                   help="GLB: also EXT_meshopt_compression (lossless, about half the size again; viewers need "
                        "its decoder, e.g. three.js GLTFLoader.setMeshoptDecoder)")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line on standard error")
    from famc.bitstream.tool import add_version
    return add_version(p)


def _frames(text: str | None, parser: argparse.ArgumentParser) -> tuple[int, int | None] | None:
    """``--frames A:B`` (either side may be left out: ``:B`` from 0, ``A:`` to the end)."""
    if text is None:
        return None
    a, sep, b = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return int(a or 0), (int(b) if b else None)
    except ValueError:
        parser.error(f"--frames expects A:B, A: or :B (0-based, B excluded), got {text!r}")


def _read_stream(name: str) -> bytes:
    if name == STDIO:
        return sys.stdin.buffer.read()
    return Path(name).read_bytes()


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
    write_pc2_segments(path, count, info.num_vertices, tapped(), start_frame=info.first_frame)
    return info, md5.hexdigest(), first[0], count


def _decode(args: argparse.Namespace, frame_range: tuple[int, int | None] | None) -> int:
    from famc.bitstream.fileio import check_paths
    from famc.decoder.api import iter_frames
    from famc.decoder.formats import output_files
    data = _read_stream(args.bitstream)
    info, _ = iter_frames(data, frame_range)         # the headers: how many frames, before any work
    count = info.frames.shape[0]
    frames_out = output_files(args.output, count, info.first_frame) if args.output else []
    mesh_out = output_files(args.mesh, 1) if args.mesh else []
    # An OBJ sequence makes its folder, which may also receive the --mesh file.
    made = {os.path.dirname(f) for f in frames_out} if frames_out != [args.output] else set()
    check_paths(frames_out + mesh_out, [args.bitstream],
                create_dirs={f for f in frames_out + mesh_out if os.path.dirname(f) in made})
    if args.output and args.output.lower().endswith(".pc2"):
        info, digest, first, count = _stream_to_pc2(data, frame_range, args.output)
        faces, V = info.faces, info.num_vertices
    else:
        from famc.bitstream.headers import decoded_md5
        from famc.decoder.api import decode
        info = decode(data, frame_range)
        if args.output and args.output.lower().endswith(".glb"):
            from famc.decoder.formats.gltf import stream_max_error, write_glb
            write_glb(args.output, info.frames, info.faces, info.fps, quantize=not args.gltf_float,
                      max_error=stream_max_error(data), meshopt=args.gltf_meshopt, surface=info.surface,
                      first_frame=info.first_frame)
        elif args.output:
            from famc.decoder.formats import write_animation
            write_animation(args.output, info.frames, info.faces, fps=info.fps, surface=info.surface,
                            first_frame=info.first_frame)
        digest, first, faces = decoded_md5(info.frames).hex(), info.frames[0], info.faces
        count, V = info.frames.shape[0], info.frames.shape[1]
    if args.mesh:
        from famc.decoder.formats import write_obj
        write_obj(args.mesh, first, faces, surface=info.surface)
    if not args.quiet:
        shape = (f"{len(faces)} triangles" if info.surface is None
                 else f"{info.surface.polygons.count} polygons")
        from famc.decoder.formats import DEFAULT_FPS
        rate = f"{info.fps:g} fps" if info.fps else f"{DEFAULT_FPS:g} fps (the stream records no rate)"
        print(f"famc-decode: {args.bitstream}: frames {info.first_frame}:{info.first_frame + count} of "
              f"{info.num_frames_total} at {rate}, {V} vertices, {shape}", file=sys.stderr)
    if args.md5:
        print("MD5 " + digest)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    frame_range = _frames(args.frames, parser)
    glb_only = [o for o, on in (("--gltf-float", args.gltf_float), ("--gltf-meshopt", args.gltf_meshopt)) if on]
    if glb_only and not (args.output or "").lower().endswith(".glb"):
        parser.error(f"{' and '.join(glb_only)} shape{'s' if len(glb_only) == 1 else ''} a GLB output; "
                     f"give -o DEC.glb (the output is {args.output or 'none'})")
    from famc.bitstream.tool import run
    return run("famc-decode", lambda: _decode(args, frame_range))


if __name__ == "__main__":
    sys.exit(main())
