"""Transform bytes of one partition under vertex renumberings: parts numbered by first vertex
against encoder.part_order's numbering (issue 11's numbering-dependent rows, issue 14's rate).

    python experiments/part_order.py [chicken] [--perms 3]

The segmentation is canonical (encoder/segmentation/canonical.py): every vertex order
gives the same partition.  But the part tree of 7.4.3.1 follows the part numbers, and
numbered by first vertex those follow the vertex order.  For each sequence this encodes
the OBJ's vertex order and ``--perms`` random ones (qp 30) with the parts numbered by
first vertex (``part_order`` replaced by the identity) and by ``part_order``, and prints
the stream and ``segment_transforms( )`` bytes.

Measured 2026-12-21 (chicken, 60 parts in every order; stream / transforms bytes)::

    numbering      OBJ order          random orders 0, 1, 2
    first vertex   106898 / 83821     119563 / 90007, 117652 / 88062, 117789 / 88174
    part_order     102408 / 79323     109071 / 79550, 108912 / 79323, 109077 / 79550

(The encoder before part_order gave 106989 / 83926 on the OBJ order: its vertex-order
twin renumbered the parts by first vertex again.  part_order without the choice of each
component's first part, 8b1fc01, gave 105790 / 82711.)  The random orders' streams stay larger (their first frame and faces code worse in a
random numbering); their transforms no longer do.  Imposing the numbering one random
order gave on the OBJ order's encode reproduced its transforms (86.7 kB against 83.7):
the tree, not the fit, is what moved.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import assets as A  # noqa: E402

from famc.encoder import pipeline  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.part_order import part_order  # noqa: E402


def _first_vertex(faces, labels, K, tq, ident, centroids):
    """The numbering the segmentation leaves (parts by first vertex)."""
    return np.arange(K)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sequences", nargs="*", default=["chicken"])
    p.add_argument("--perms", type=int, default=3)
    args = p.parse_args()
    for seq in args.sequences:
        a = read_animation(A.DATA / f"{seq}.obj", A.DATA / f"{seq}.pc2")
        V = a.frames.shape[1]
        orders = [("OBJ", np.arange(V))] + [(f"random {s}", np.random.default_rng(s).permutation(V))
                                           for s in range(args.perms)]
        for name, rule in (("first vertex", _first_vertex), ("part_order", part_order)):
            pipeline.part_order = rule
            cells = []
            for _, perm in orders:
                inv = np.empty_like(perm)
                inv[perm] = np.arange(V)
                r = pipeline.encode_animation(a.frames[:, perm], inv[a.faces], EncoderConfig(qp=30, jobs=1))
                cells.append(f"{len(r.data)} / {r.block_bits['segment_transforms'] // 8}")
            print(f"{seq:<13} {name:<13} " + ", ".join(f"{o}: {c}" for (o, _), c in zip(orders, cells)),
                  flush=True)
        pipeline.part_order = part_order


if __name__ == "__main__":
    main()
