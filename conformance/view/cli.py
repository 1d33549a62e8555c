"""``famc-view``: a famc stream as a web page that plays it (three.js), beside its original.

``famc-view STREAM -o page.html`` writes one self-contained HTML file that
plays the decoded animation; with ``-i ORIGINAL.obj --cache ORIGINAL.pc2``
(any input ``famc-encode`` reads) the page shows the original and the
decoded animation side by side, the decoded vertices coloured by their error,
with the rate and the distortion in a caption (docs/viewer.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from famc.bitstream.fileio import STDIO

__all__ = ["main"]


def build_parser() -> argparse.ArgumentParser:
    from famc.conformance.view.build import AXES
    from famc.conformance.view.page import THREE_URL
    p = argparse.ArgumentParser(
        prog="famc-view",
        description="Write a self-contained web page that plays a famc stream (three.js, WebGL), "
                    "side by side with its original and a per-vertex error heat map when one is given.")
    p.add_argument("stream", nargs="?", help="famc bitstream ('-' for standard input)")
    p.add_argument("-b", "--bitstream", dest="stream_opt", help="the bitstream, as an option")
    p.add_argument("-i", "--input", help="original: mesh .obj (with --cache), an OBJ pattern or directory")
    p.add_argument("--cache", help="original's point cache (.pc2 or .mdd) for the -i mesh")
    p.add_argument("-o", "--output", required=True, help="the page to write (.html)")
    p.add_argument("--three-url", default=THREE_URL,
                   help="root of the three.js npm package the page imports (build/three.module.js, "
                        "examples/jsm/), e.g. a local node_modules/three for offline use "
                        "(default: %(default)s)")
    p.add_argument("--error-max", type=float, metavar="E",
                   help="error (scene units) of the heat map's top colour, larger ones saturate; to compare "
                        "pages at one scale (default: the largest error of the animation)")
    p.add_argument("--up", choices=sorted(AXES), default="y", help="the axis pointing up (default: y)")
    p.add_argument("--title", help="name shown in the caption and the title (default: the stream's file name)")
    from famc.bitstream.tool import add_version
    return add_version(p)


def _stream_name(args: argparse.Namespace, parser: argparse.ArgumentParser) -> str:
    if (args.stream is None) == (args.stream_opt is None):
        parser.error("give the stream once: famc-view STREAM -o page.html (or -b STREAM)")
    if args.cache is not None and args.input is None:
        parser.error("--cache needs the original's mesh (-i ORIGINAL.obj --cache ORIGINAL.pc2)")
    if args.error_max is not None and args.input is None:
        parser.error("--error-max sets the heat map's scale: it needs the original (-i)")
    return args.stream if args.stream is not None else args.stream_opt


def _view(args: argparse.Namespace, stream: str) -> int:
    from famc.bitstream.fileio import atomic_write, check_paths
    from famc.conformance.view.build import build_page
    check_paths([args.output], [stream, args.input, args.cache])
    data = sys.stdin.buffer.read() if stream == STDIO else Path(stream).read_bytes()
    original = None
    if args.input is not None:
        from famc.encoder.formats import read_animation
        original = read_animation(args.input, args.cache).frames
    name = args.title or ("stdin" if stream == STDIO else Path(stream).name)
    page = build_page(data, original, name=name, three_url=args.three_url, up=args.up,
                      error_max=args.error_max)
    with atomic_write(args.output, "w") as out:
        out.write(page)
    print(f"famc-view: {args.output}: {len(page.encode())} bytes", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``famc-view``; returns the exit status (1 on a famc error, 2 on usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    stream = _stream_name(args, parser)
    from famc.bitstream.tool import run
    return run("famc-view", lambda: _view(args, stream))


if __name__ == "__main__":
    sys.exit(main())
