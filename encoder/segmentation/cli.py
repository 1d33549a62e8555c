"""``famc-segment``: segment an animation by motion, print the figures, draw it.

::

    famc-segment (-i BASE.obj --cache BASE.pc2 | --sample NAME) [--max-error X]
                 [--criterion increase|paper] [--png OUT.png] [--labels OUT.npy]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from famc.encoder.errors import OptionError
from famc.encoder.segmentation.decimation import Criterion
from famc.encoder.segmentation.api import DEFAULT_CRITERION, segment


def _parser() -> argparse.ArgumentParser:
    from famc.encoder.samples import SAMPLES
    p = argparse.ArgumentParser(
        prog="famc-segment",
        description="Motion-based segmentation of an animated mesh (FAMC encoder, paper §3).")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("-i", "--input", help="mesh (.obj), OBJ sequence, or mesh with --cache")
    src.add_argument("--sample", choices=sorted(SAMPLES), help="a built-in procedural animation")
    p.add_argument("--cache", help="point cache (.pc2/.mdd) holding the frames of --input")
    p.add_argument("--max-error", type=float, default=3e-3,
                   help="bound on the motion-compensation RMS error, relative to the first "
                        "frame's bounding-box diagonal (default 0.003)")
    p.add_argument("--criterion", choices=[c.value for c in Criterion], default=DEFAULT_CRITERION.value,
                   help=f"collapse order (default {DEFAULT_CRITERION.value})")
    p.add_argument("--png", help="write a picture of the first frame, one colour per part")
    p.add_argument("--labels", help="write the (V,) part labels as a .npy file")
    from famc.bitstream.tool import add_version
    return add_version(p)


def _load(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray, str]:
    if args.sample:
        if args.cache:
            raise OptionError("--cache goes with --input, not with --sample")
        from famc.encoder.samples import make_sample
        s = make_sample(args.sample)
        return s.frames, s.faces, args.sample
    from famc.encoder.formats import read_animation
    anim = read_animation(args.input, cache=args.cache)
    return anim.frames, anim.faces, args.input


def _labels_name(name: str) -> str:
    """``np.save``'s convention: the ``.npy`` extension is added when missing."""
    return name if name.endswith(".npy") else name + ".npy"


def _segment(args: argparse.Namespace) -> int:
    from famc.bitstream.fileio import atomic_write, check_paths
    labels_out = _labels_name(args.labels) if args.labels else None
    check_paths([labels_out, args.png], [args.input, args.cache])
    frames, faces, name = _load(args)
    start = time.perf_counter()
    seg = segment(frames, faces, args.max_error, criterion=args.criterion)
    elapsed = time.perf_counter() - start
    F, V, _ = frames.shape
    print(f"{name}: V={V} F={F} components={seg.num_components} criterion={seg.criterion.value}")
    print(f"parts={seg.num_parts} (after decimation {seg.decimated_parts})  "
          f"error={seg.error:.3e} of the diagonal (bound {seg.max_error:.3e})  "
          f"time={elapsed:.2f}s")
    if labels_out:
        with atomic_write(labels_out) as fh:
            np.save(fh, seg.labels)
    if args.png:
        from famc.encoder.segmentation.picture import render_segmentation
        render_segmentation(frames[0], faces, seg.labels, args.png,
                            title=f"{os.path.basename(name)}: {seg.num_parts} parts, RMS {seg.error:.2%} of diagonal")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from famc.bitstream.tool import run
    return run("famc-segment", lambda: _segment(args))


if __name__ == "__main__":
    sys.exit(main())
