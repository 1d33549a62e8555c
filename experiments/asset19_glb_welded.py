"""Welded faces + a per-corner copy choice on Blender's own glTF exports (issue 11; an estimate).

    python experiments/asset19_glb_welded.py /tmp/asset18/suzanne.glb [...]

For each GLB (asset18's, made by Blender 5.0.1) it groups the vertices that
coincide in every frame (what famc's encoder welds), and prints in bytes:

* split: ``mesh_faces( )`` of the file's triangles over the split vertices in
  the encoder's face order (what is coded today, ``vertex_copies( )`` aside);
* welded: ``mesh_faces( )`` of the welded triangles, the welded vertices
  numbered by their first copy in the file (what a decoder knows once
  ``vertex_copies( )`` is decoded first);
* copy choice: quad18_welded_faces.copy_choice_bits over the welded order
  (ideal adaptive code length of the per-corner choice of the copy).

Not normative and not a coder: how far a "faces on the welded vertices"
syntax could go on real exports.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from quad18_welded_faces import copy_choice_bits  # noqa: E402

from famc.bitstream.surface import Polygons  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.mesh_order import faces_cost, order_faces, order_polygons  # noqa: E402


def groups(frames: np.ndarray) -> np.ndarray:
    """(V,) the group of each vertex: vertices equal in every frame share one (first-copy order)."""
    flat = np.ascontiguousarray(frames.transpose(1, 0, 2).reshape(frames.shape[1], -1))
    _, first, inverse = np.unique(flat, axis=0, return_index=True, return_inverse=True)
    rank = np.empty(first.size, np.int64)
    rank[np.argsort(first)] = np.arange(first.size)       # groups numbered by their first member
    return rank[inverse.ravel()]


def main() -> None:
    for path in sys.argv[1:]:
        a = read_animation(Path(path))
        faces = np.asarray(a.faces, np.int64)
        Vout = a.frames.shape[1]
        source = groups(a.frames)
        V = int(source.max()) + 1
        split_bits = faces_cost(order_faces(faces, Vout), Vout)
        o = order_polygons(Polygons.from_triangles(source[faces]), V, polygons_flag=False)
        q = np.arange(3)[None, :]
        split_in_order = faces[o.order[:, None], (o.rotation[:, None] + q) % 3]
        welded_bits = faces_cost(o.triangles, V)
        flag, ranks, n = copy_choice_bits(split_in_order, source)
        print(f"{Path(path).stem}: Vout {Vout} V {V} split {split_bits / 8:.0f} B, welded {welded_bits / 8:.0f} B, "
              f"copy choice {(flag + ranks) / 8:.0f} B ({n} corners)", flush=True)


if __name__ == "__main__":
    main()
