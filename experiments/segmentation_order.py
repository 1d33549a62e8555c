"""Why the transforms change with the vertex order (issue 11): the segmentation of one welded mesh
under two vertex numberings.

    python experiments/segmentation_order.py dance 100

Segments the welded original in its own order and in the seams variant's coded
order (``vertex_order.py``'s ``seams``), maps both partitions to the original
vertex ids and prints the part counts, the errors and how many vertices lie in
a part that is not the same vertex set in both.
"""
from __future__ import annotations

import sys

import numpy as np

from famc.encoder.config import EncoderConfig
from famc.encoder.segmentation import segment

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from vertex_order import DATA, bfs, renumber  # noqa: E402
from famc.conformance.evaluation.variants import grow_charts, split_seams  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.welding import coincident_groups  # noqa: E402


def parts(labels: np.ndarray) -> set[frozenset[int]]:
    order = np.argsort(labels, kind="stable")
    cuts = np.flatnonzero(np.diff(labels[order])) + 1
    return {frozenset(p.tolist()) for p in np.split(order, cuts)}


name, charts = sys.argv[1], int(sys.argv[2])
a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
faces = np.asarray(a.faces, np.int64)
V = a.frames.shape[1]
v = split_seams(a.frames, faces, grow_charts(faces, charts, seed=charts))
first = coincident_groups(v.frames, 0.0)
seams = v.source[np.flatnonzero(first == np.arange(first.size))]
_, f_seams = renumber(a.frames, faces, seams)
orders = {"input": np.arange(V), "seams": seams, "bfs_seams": seams[bfs(f_seams, V)]}
cfg = EncoderConfig(qp=30).resolved(diagonal_steps=1.0)
ref = None
for label, order in orders.items():
    fr, fa = renumber(a.frames, faces, order)
    s = segment(fr, fa, cfg.max_error, criterion=cfg.criterion)
    lab = np.empty(V, np.int64)
    lab[order] = s.labels                                # back to the original vertex ids
    P = parts(lab)
    if ref is None:
        ref = P
    same = sum(len(p) for p in P & ref)
    print(f"{name} {charts} {label:<10} K {s.num_parts:>4} decimated {s.decimated_parts:>5} "
          f"error {s.error:.6e}  vertices in parts identical to input's {same}/{V}")
