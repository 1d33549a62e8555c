"""Where polygon_diagonals( ) spends its bits, by diagCtx (issue 11, session 14).

    python experiments/asset14_diagonal_contexts.py [horse-gallop 300 vertex] [dance 300 chart]

Encodes benchmarks/assets.py's quads variant, traces its diagonal_flag elements
(famc-trace --elements) and prints per diagCtx = 4·m + 2·s + r (8.1.4.2) the zeros,
ones and bytes.

Measured 2026-12-21 on 8ddc622 (qp 30, seed 0)::

    horse-gallop 300 vertex (1386 B, 1.3 bits a quad): ctx 1 (m 0, s 0, r 1: the twin is
        the previous, still unpaired triangle) 3283 zeros / 3684 ones, 881 B; ctx 0 (another
        unpaired twin) 1052 / 3569, 458 B; every other context under 20 B.
    dance 300 chart (1108 B): ctx 1 3592 / 2189, 682 B; ctx 0 783 / 3901, 391 B.

So two thirds of the diagonals' bits say whether the previous triangle, unpaired, is
the partner: the greedy face order (mesh_order, priced by mesh_faces( ) alone) follows
the surface, not the quads, and codes a non-partner next about half the time.  Leads:
price diagonal_flag in the greedy step (the partner known to the encoder), or a context
telling the two cases apart (a normative change).  Not built.

Two quick probes (session 14, scripts not kept): pulling each triangle's partner forward
in the coded order (within 4 / 16 / 64 places, or always) cuts the diagonals (dance 300
chart 1107 -> 1088 / 611 / 464 / 450 B) but the faces cost far more (9937 -> 12466 /
18020 / 18676 / 18730 B: the new vertices no longer come in index order), so a partner
preference must live inside the greedy step's price, not after it.  And whether the
flagged edge is the triangle's longest in the first frame does not tell partners apart
on these variants (ctx 1: 1652 zeros / 768 ones when it is, 1940 / 1421 when not):
variants.merge_quads pairs neighbouring triangles at random, so the benchmark's quads
have no geometric diagonal; an exporter's quads do, and a context from the first frame
(decoded before the diagonals) should be measured on real quad meshes first.
"""
from __future__ import annotations

import collections
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import assets as A  # noqa: E402

from famc.encoder.formats import read_animation  # noqa: E402

_FLAG = re.compile(r"diagonal_flag\[\d+\]\[\d+\]\[\d+\]\s+- = (\d)\s+\(ctx (\d+), ([\d.]+) bits")
CTX_DIAG = 681


def main() -> None:
    seq, charts, numbering = (sys.argv[1:4] + ["horse-gallop", "300", "vertex"][len(sys.argv[1:4]):])[:3]
    a = read_animation(A.DATA / f"{seq}.obj", A.DATA / f"{seq}.pc2")
    v, _, cases, _ = A._variants(a.frames, a.faces, int(charts), 0, numbering)
    _, faces, surface = next(c for c in cases if c[0] == "quads")
    r = A._coded(v.frames, faces, 30, surface)[0]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "quads.famc"
        path.write_bytes(r.data)
        trace = subprocess.run([sys.executable, "-m", "famc.conformance.trace", "--elements", str(path)],
                               capture_output=True, text=True, check=True).stdout
    counts = collections.defaultdict(lambda: [0, 0, 0.0])
    for value, ctx, bits in _FLAG.findall(trace):
        c = counts[int(ctx) - CTX_DIAG]
        c[int(value)] += 1
        c[2] += float(bits)
    print(f"{seq} {charts} {numbering}: polygon_diagonals {sum(c[2] for c in counts.values()) / 8:.0f} B")
    for k in sorted(counts):
        z, o, b = counts[k]
        print(f"  diagCtx {k} (m {k >> 2}, s {(k >> 1) & 1}, r {k & 1}): zeros {z:6d} ones {o:6d} {b / 8:8.1f} B")


if __name__ == "__main__":
    main()
