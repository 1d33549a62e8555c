"""Where the seam bytes of Blender's exports go (issue 11): per-structure bytes of tri, glb-welded, glb-seams, split-quads, obj-quads.

    python experiments/asset18_breakdown.py [DIR] [--assets suzanne arm] [--qp 30]

``glb-welded`` is the glTF's own triangles and vertex order with every seam
copy replaced by its first occurrence (unused vertices dropped, the others in
order): the glTF minus its seams.  So glb-seams − glb-welded is what the seam
copies cost, glb-welded − tri what Blender's glTF triangulation and vertex
numbering cost against the OBJ order and the BEAUTY twin.  Prints the stream
bytes and, per unit and per bulk CABAC structure (block_bits), the bytes of
each case (structures under 20 B in every case left out).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from asset18_measure import _copy_groups, split_quads  # noqa: E402

from famc.bitstream.surface import Surface  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def welded(frames: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``frames``/``faces`` with each copy mapped to its first occurrence, vertices renumbered in order."""
    rep = np.arange(frames.shape[1])
    pairs = _copy_groups(frames)
    rep[pairs[:, 0]] = pairs[:, 1]
    keep = np.unique(rep)
    new = np.full(frames.shape[1], -1)
    new[keep] = np.arange(len(keep))
    return frames[:, keep], new[rep][faces]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dir", nargs="?", default="/tmp/asset18")
    p.add_argument("--assets", nargs="+", default=["suzanne", "arm"])
    p.add_argument("--qp", type=int, default=30)
    args = p.parse_args()
    d = Path(args.dir)
    for name in args.assets:
        t = read_animation(d / f"{name}_tri.obj", d / f"{name}.pc2")
        g = read_animation(d / f"{name}.glb")
        o = read_animation(d / f"{name}.obj", d / f"{name}.pc2")
        wf, wt = welded(g.frames, g.faces)
        sf, ss = split_quads(o)
        cases = {"tri": (t.frames, t.faces, None), "glb-welded": (wf, wt, None),
                 "glb-seams": (g.frames, g.faces, None),
                 "obj-quads": (o.frames, o.faces, Surface(o.surface.polygons)),
                 "split-quads": (sf, ss.polygons.fans()[0], ss)}
        res = {k: encode_animation(f, fc, EncoderConfig(qp=args.qp, jobs=1), surface=s)
               for k, (f, fc, s) in cases.items()}
        rows: dict[str, dict[str, float]] = {}
        for k, r in res.items():
            rows.setdefault("STREAM", {})[k] = len(r.data)
            for u, b in r.unit_bytes.items():
                rows.setdefault(f"unit {u}", {})[k] = b
            for s, b in r.block_bits.items():
                rows.setdefault(s, {})[k] = b / 8
        print(f"\n{name}: V " + ", ".join(f"{k} {c[0].shape[1]}" for k, c in cases.items()))
        print(f"{'':<28}" + "".join(f"{k:>12}" for k in cases))
        for row, vals in rows.items():
            if max(vals.values()) >= 20:
                print(f"{row:<28}" + "".join(f"{vals.get(k, 0):>12.0f}" for k in cases), flush=True)


if __name__ == "__main__":
    main()
