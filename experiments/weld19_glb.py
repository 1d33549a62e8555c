"""welded_faces_flag on Blender's own exports (issue 11, weld19): real encodes, both forms.

    python experiments/weld19_glb.py [/tmp/asset18] [--assets suzanne arm blob globe]

For each asset of experiments/asset18_blender.py: the welded BEAUTY-triangulated
twin (``tri``, the baseline) and the GLB as read (UVs, materials), the GLB
without UVs (``glb-seams``) and the OBJ quads over glTF's split vertices
(``split-quads``), each encoded with ``welded_faces`` off (today's split form
only) and on (the encoder's choice by price).  Prints bytes, bytes x and KG x
against the twin, the CPU seconds of the encode (process_time; the kernels are
compiled by a first encode of the twin beforehand), the flag chosen, and
whether the decoded output kept every copy bit-identical (crack 0).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from asset18_measure import split_quads  # noqa: E402

from famc.bitstream.copies import coded_index  # noqa: E402
from famc.bitstream.stream import parse_stream  # noqa: E402
from famc.bitstream.surface import Surface  # noqa: E402
from famc.bitstream.units import UnitType  # noqa: E402
from famc.decoder import decode  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.metrics import kg_error  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def _coded(frames, faces, qp, surface=None, welded=True):
    start = time.process_time()
    r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1, welded_faces=welded), surface=surface)
    return r, time.process_time() - start, decode(r.data)


def _cracks(r, dec) -> float:
    mesh = parse_stream(r.data).of_type(UnitType.MESH)
    first = getattr(mesh[0], "first", None) if mesh else None
    if first is None:
        return 0.0
    f = np.asarray(first)
    return float(np.abs(dec.frames - dec.frames[:, f]).max())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dir", nargs="?", default="/tmp/asset18")
    p.add_argument("--assets", nargs="+", default=["suzanne", "arm", "blob", "globe"])
    p.add_argument("--qp", type=int, default=30)
    args = p.parse_args()
    d = Path(args.dir)
    print(f"{'asset':<8} {'case':<11} {'welded':<6} {'flag':>4} {'bytes':>6} {'bytes x':>7} {'KG x':>6} "
          f"{'CPU s':>6} {'crack':>5}")
    for name in args.assets:
        t = read_animation(d / f"{name}_tri.obj", d / f"{name}.pc2")
        _coded(t.frames, t.faces, args.qp)                      # compiles
        r0, c0, d0 = _coded(t.frames, t.faces, args.qp)
        kg0 = kg_error(t.frames, d0.frames)
        print(f"{name:<8} {'tri':<11} {'-':<6} {'-':>4} {len(r0.data):>6} {1:>7.3f} {1:>6.3f} {c0:>6.1f}", flush=True)
        g = read_animation(d / f"{name}.glb")
        o = read_animation(d / f"{name}.obj", d / f"{name}.pc2")
        sf, ss = split_quads(o)
        for label, frames, faces, surface in (("glb", g.frames, g.faces, g.surface),
                                               ("glb-seams", g.frames, g.faces, None),
                                               ("split-quads", sf, ss.polygons.fans()[0], ss)):
            for welded in (False, True):
                r, c, dec = _coded(frames, faces, args.qp, surface, welded)
                flag = int(parse_stream(r.data).of_type(UnitType.MESH)[0].welded_faces_flag)
                print(f"{name:<8} {label:<11} {str(welded):<6} {flag:>4} {len(r.data):>6} "
                      f"{len(r.data) / len(r0.data):>7.3f} {kg_error(frames, dec.frames) / kg0:>6.3f} "
                      f"{c:>6.1f} {_cracks(r, dec):>5.0e}", flush=True)


if __name__ == "__main__":
    main()
