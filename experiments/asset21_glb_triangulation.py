"""Why Blender's arm GLB costs 1.32x its BEAUTY twin without seams (issue 11, session 17).

    python experiments/asset21_glb_triangulation.py [/tmp/asset18] [--assets arm suzanne]

experiments/asset18_breakdown.py found the copies cheap (146 B) and the first frame
four times dearer in the GLB.  This separates the GLB's vertex numbering from its
triangulation: the glTF's welded vertices matched to the OBJ's (glTF is Y-up: x, z, -y),
then encoded (qp 30) as the twin, the twin's frames over the GLB's triangles, the GLB
welded, and the GLB's frames in the OBJ's numbering over the OBJ's triangles; and the
first frame's prediction error (8.1.2's recipe at 12 bits, |q - pred| summed over xyz)
over either triangulation.

Measured 2026-12-22 on arm: 4544 / 5904 / 5902 / 4544 B, first frame 588 / 2165 / 2165 /
588 B; the GLB takes the other diagonal of 3100 of its 3132 triangles, and its
parallelogram terms then run across the cylinder's curvature (median error 9.0 grid units
against 0.5).  So it is the triangulation, not the numbering nor the seams; famc keeps a
triangle input's triangles, and the constrained multi-parallelogram that would pick the
good terms pays nowhere else (experiments/asset21_first_frame_subsets.py).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
from asset18_breakdown import welded  # noqa: E402

from famc.bitstream import mesh_kernels as mk  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.geometry import quantise_first_frame  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def prediction_errors(q1: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """|q1[v] - prediction| summed over xyz, for every vertex (8.1.2's recipe, in index order)."""
    rec = mk.prediction_recipe(np.ascontiguousarray(faces, dtype=np.int64), q1.shape[0])
    err = np.zeros(q1.shape[0])
    for v in range(q1.shape[0]):
        r = rec.refs[rec.ptr[v]:rec.ptr[v + 1]]
        if rec.kind[v] == mk.KIND_PARA:
            p = (q1[r[0::3]] + q1[r[1::3]] - q1[r[2::3]]).mean(axis=0)
        elif rec.kind[v] == mk.KIND_MEAN:
            p = q1[r].mean(axis=0)
        elif rec.kind[v] == mk.KIND_PREV:
            p = q1[v - 1]
        else:
            continue
        err[v] = np.abs(q1[v] - p).sum()
    return err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", nargs="?", default="/tmp/asset18")
    ap.add_argument("--assets", nargs="+", default=["arm"])
    args = ap.parse_args()
    for name in args.assets:
        t = read_animation(Path(args.dir) / f"{name}_tri.obj", Path(args.dir) / f"{name}.pc2")
        g = read_animation(Path(args.dir) / f"{name}.glb")
        wf, wt = welded(g.frames, g.faces)
        twin = np.ascontiguousarray(np.stack([t.frames[..., 0], t.frames[..., 2], -t.frames[..., 1]], axis=-1))
        dist, idx = cKDTree(twin[0]).query(wf[0])
        if dist.max() > 1e-6 or np.unique(idx).size != idx.size:
            raise SystemExit(f"{name}: the GLB's welded vertices do not match the OBJ's one to one")
        inv = np.empty_like(idx)
        inv[idx] = np.arange(idx.size)
        cases = {"twin": (twin, t.faces), "twin frames, GLB triangles": (twin, idx[wt]),
                 "GLB welded": (wf, wt), "GLB frames, twin numbering and triangles": (wf[:, inv], t.faces)}
        same = np.sort(t.faces, axis=1)
        other = np.sort(idx[wt], axis=1)
        shared = len(set(map(tuple, same)) & set(map(tuple, other)))
        print(f"{name}: V {idx.size}, T {len(t.faces)}, triangles in common {shared}")
        for label, (frames, faces) in cases.items():
            r = encode_animation(frames, np.ascontiguousarray(faces), EncoderConfig(qp=30, jobs=1))
            b = {k: v / 8 for k, v in r.block_bits.items()}
            print(f"  {label:<42} {len(r.data):>6} B  first frame {b['mesh_first_frame']:>6.0f}  faces "
                  f"{b['mesh_faces']:>5.0f}  residuals {b.get('segment_residuals', 0):>5.0f}", flush=True)
        _, _, q1 = quantise_first_frame(twin[0].astype(np.float64), 12)
        q1 = np.asarray(q1, dtype=np.int64)
        for label, faces in (("twin", t.faces), ("GLB", idx[wt])):
            e = prediction_errors(q1, faces)
            print(f"  first-frame prediction error over the {label} triangles: median {np.median(e):.1f}, "
                  f"mean {e.mean():.1f} grid units")


if __name__ == "__main__":
    main()
