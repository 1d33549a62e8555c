"""An exporter-style asset for experiments/blender_check.py: UV seams, quads, UVs and two materials.

    python experiments/blender_asset.py ../shared/data/horse-gallop.obj ../shared/data/horse-gallop.pc2 OUT

writes ``OUT.obj`` (quads and triangles, one ``vt`` per corner, ``usemtl``
groups ``Body`` and ``Legs``) and ``OUT.pc2`` (every frame, seam copies
coinciding), built by :mod:`famc.conformance.evaluation.variants` as
benchmarks/assets.py builds its "uvs" case (100 charts, seed 0).  Encoded
with ``famc-encode -i OUT.obj --cache OUT.pc2``, the stream is an Asset-profile
one, so the USD and GLB that famc-decode writes carry polygons, UVs and
materials for Blender's importers to read.
"""
from __future__ import annotations

import sys

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import corner_uvs, grow_charts, merge_quads, split_seams
from famc.decoder.formats import write_obj, write_pc2
from famc.encoder.formats import read_animation


def main() -> int:
    obj, cache, out = sys.argv[1:4]
    a = read_animation(obj, cache)
    v = split_seams(a.frames, a.faces, grow_charts(a.faces, 100, seed=100))
    quads = merge_quads(v.faces, seed=0)
    polygons = Polygons.from_lists(quads)
    uv = np.zeros((v.frames.shape[1], 2))
    uv[polygons.corners] = np.array([c for q in corner_uvs(v, quads, seed=0) for c in q])
    # Two materials: the faces above and below the first frame's median height.
    centre = np.array([v.frames[0][q, 1].mean() for q in quads])
    materials = (centre < np.median(centre)).astype(np.int64)
    surface = Surface(polygons, uv.astype(np.float32), polygons.corners.copy(), ["Body", "Legs"],
                      materials)
    frames = v.frames.astype(np.float32)
    write_obj(out + ".obj", frames[0], polygons.fans()[0], surface=surface)
    write_pc2(out + ".pc2", frames)
    print(f"{out}.obj: {frames.shape[1]} vertices (from {a.n_vertices}), {polygons.count} polygons, "
          f"{int(polygons.corners.size)} UV corners; {out}.pc2: {frames.shape[0]} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
