"""famc on the assets Blender modelled and exported (experiments/asset18_blender.py), against their welded triangle twins (issue 11).

    python experiments/asset18_measure.py [DIR] [--assets suzanne arm blob globe] [--qp 30]

For every asset, encoded in this process at qp 30 (jobs 1, default settings)
and decoded:

* ``tri``: NAME_tri.obj + NAME.pc2, Blender's BEAUTY triangulation, no UVs: the baseline;
* ``glb``: NAME.glb as famc reads it (triangles, vertices split at UV seams and at
  the material border, UVs, materials, skin or morph targets sampled by famc);
* ``glb-seams``: the same split vertices and triangles, no UVs and no materials;
* ``obj``: NAME.obj + NAME.pc2 (Blender's polygons, UVs, materials);
* ``obj-quads``: its polygons only (``vt`` and ``usemtl`` dropped);
* ``split-quads``: the OBJ's polygons over vertices split per (vertex, UV, material)
  as the glTF exporter splits them, no UVs (:func:`split_quads`).

Printed per case: V, bytes, bpvf (bits per input vertex and frame), bytes x,
KG x and CPU x (process_time of a second encode, the first compiling) against ``tri``; crack: the largest gap, over all frames and
relative to the diagonal, between decoded copies of a vertex the input has
coincident in every frame (must be 0); poly: decoded polygons equal to the
input's (corners and orientation); uv err: largest texture-coordinate error;
uv B/c: bytes of corner_texcoords( ) per corner.  The glTF's frames are also
checked against the PC2 Blender wrote from its depsgraph (glTF is Y up: the
PC2 is mapped (x, y, z) -> (x, z, -y); vertices matched at frame 0).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from famc.bitstream.surface import Polygons, Surface
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.pipeline import encode_animation


def _coded(frames, faces, qp, surface=None):
    # A first, untimed encode compiles the numba kernels this case uses (polygons, UVs, ...).
    encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1), surface=surface)
    start = time.process_time()
    r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1), surface=surface)
    return r, time.process_time() - start, decode(r.data)


def _copy_groups(frames: np.ndarray) -> np.ndarray:
    """(vertex, first vertex equal to it in every frame) pairs, vertex != first."""
    flat = np.ascontiguousarray(frames.transpose(1, 0, 2).reshape(frames.shape[1], -1))
    _, first, inverse = np.unique(flat, axis=0, return_index=True, return_inverse=True)
    rep = first[inverse.ravel()]
    v = np.nonzero(rep != np.arange(len(rep)))[0]
    return np.stack([v, rep[v]], 1)


def _crack(decoded: np.ndarray, pairs: np.ndarray, diagonal: float) -> float:
    if not len(pairs):
        return 0.0
    d = decoded.astype(np.float64)
    return float(np.linalg.norm(d[:, pairs[:, 0]] - d[:, pairs[:, 1]], axis=2).max()) / diagonal


def _cyclic(p):
    i = p.index(min(p))
    return tuple(p[i:] + p[:i])


def _gltf_vs_pc2(glb: np.ndarray, pc2: np.ndarray) -> tuple[float, float]:
    """(largest frame-0 match distance, largest later-frame distance) of the glTF against the PC2, / diagonal."""
    mapped = np.stack([pc2[..., 0], pc2[..., 2], -pc2[..., 1]], -1)
    dist, idx = cKDTree(mapped[0]).query(glb[0])
    diag = float(np.linalg.norm(mapped[0].max(0) - mapped[0].min(0)))
    later = np.linalg.norm(glb - mapped[:, idx], axis=2).max()
    return float(dist.max()) / diag, float(later) / diag


def split_quads(o) -> tuple[np.ndarray, Surface]:
    """The OBJ's polygons over vertices split as glTF splits them: one per (vertex, UV, material).

    Blender's exporters never write this combination (glTF splits but
    triangulates, OBJ keeps polygons but stays welded); it is issue 11's
    "seams + quads" case built from a real unwrap and real quads.
    """
    s = o.surface
    corners = s.polygons.corners
    material = np.repeat(s.face_materials, np.diff(s.polygons.offsets))
    uv = s.texcoords[s.corner_texcoords]
    keys = np.column_stack([corners, uv.view(np.int32).reshape(-1, 2), material])
    _, first, new = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    polygons = Polygons(offsets=s.polygons.offsets.copy(), corners=new.ravel().astype(np.int64))
    return o.frames[:, corners[first]], Surface(polygons)


def _cases(d: Path, name: str):
    g = read_animation(d / f"{name}.glb")
    o = read_animation(d / f"{name}.obj", d / f"{name}.pc2")
    sf, ss = split_quads(o)
    return g, o, [("glb", g.frames, g.faces, g.surface),
                  ("glb-seams", g.frames, g.faces, None),
                  ("obj", o.frames, o.faces, o.surface),
                  ("obj-quads", o.frames, o.faces, Surface(o.surface.polygons)),
                  ("split-quads", sf, ss.polygons.fans()[0], ss)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dir", nargs="?", default="/tmp/asset18")
    p.add_argument("--assets", nargs="+", default=["suzanne", "arm", "blob", "globe"])
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--cases", nargs="+", default=["glb", "glb-seams", "obj", "obj-quads", "split-quads"])
    args = p.parse_args()
    d = Path(args.dir)
    print(f"{'asset':<8} {'case':<11} {'V':>5} {'bytes':>6} {'bpvf':>5} {'bytes x':>7} {'KG x':>6} {'CPU x':>6} "
          f"{'crack':>6} {'poly':>5} {'uv err':>8} {'uv B/c':>6}")
    for name in args.assets:
        t = read_animation(d / f"{name}_tri.obj", d / f"{name}.pc2")
        F = t.frames.shape[0]
        diagonal = float(np.linalg.norm(t.frames[0].max(0) - t.frames[0].min(0)))
        r0, c0, d0 = _coded(t.frames, t.faces, args.qp)
        kg0 = kg_error(t.frames, d0.frames)
        print(f"{name:<8} {'tri':<11} {t.n_vertices:>5} {len(r0.data):>6} {8 * len(r0.data) / t.n_vertices / F:>5.2f} "
              f"{1:>7.3f} {1:>6.3f} {1:>6.2f}   (KG {kg0:.4f} %, CPU {c0:.1f} s)", flush=True)
        g, o, cases = _cases(d, name)
        m0, mk = _gltf_vs_pc2(g.frames, o.frames)
        print(f"{name:<8} glTF frames vs Blender's PC2: frame-0 match {m0:.1e}, all frames {mk:.1e} of the diagonal")
        for label, frames, faces, surface in cases:
            if label not in args.cases:
                continue
            r, c, dec = _coded(frames, faces, args.qp, surface)
            crack = _crack(dec.frames, _copy_groups(frames), diagonal)
            poly = uv_err = uv_bytes = "-"
            if surface is not None:
                same = sorted(map(_cyclic, dec.surface.polygons.to_lists())) == \
                    sorted(map(_cyclic, surface.polygons.to_lists()))
                poly = "same" if same else "DIFF"
            if surface is not None and surface.texcoords is not None:
                got = dec.surface
                want = surface.texcoords[surface.corner_texcoords].astype(np.float64)
                have = got.texcoords[got.corner_texcoords].astype(np.float64)
                # Decoded corners follow the decoded polygons: compare per (polygon, corner vertex).
                key = lambda s: {(tuple(sorted(pl)), v): i for i, (pl, v) in enumerate(  # noqa: E731
                    (tuple(pl), v) for pl in s.polygons.to_lists() for v in pl)}
                kw, kh = key(surface), key(got)
                order = np.array([kh[k] for k in kw])
                uv_err = f"{np.abs(have[order] - want[list(kw.values())]).max():.1e}"
                uv_bytes = f"{r.block_bits.get('corner_texcoords', 0) / 8 / len(want):.3f}"
            print(f"{name:<8} {label:<11} {frames.shape[1]:>5} {len(r.data):>6} "
                  f"{8 * len(r.data) / t.n_vertices / F:>5.2f} {len(r.data) / len(r0.data):>7.3f} "
                  f"{kg_error(frames, dec.frames) / kg0:>6.3f} {c / c0:>6.2f} {crack:>6.0e} {poly:>5} "
                  f"{uv_err:>8} {uv_bytes:>6}", flush=True)


if __name__ == "__main__":
    main()
