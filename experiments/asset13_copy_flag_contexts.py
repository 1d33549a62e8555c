"""How much welded_vertex_copies( )' copy_flag would gain from contexts read off the welded faces (issue 11).

    python experiments/asset13_copy_flag_contexts.py [dance horse-gallop ...] [--charts 300] [--seed 0]

With welded_faces_flag 1 (docs/copies.md 7.2.5.1, 8.1.8) the groups are coded before the
faces, so copy_flag[v] has only wFlagCtx = 2·(v − 1 a copy) + (latest group > 1 member).
On Blender-numbered assets (each welded vertex's copies side by side, benchmarks/assets.py
--numbering vertex) copy_flag[v] says whether group(v − 1) has one more member, i.e.
whether that welded vertex lies on a UV seam.  Were the welded faces decoded first
(V = num_vertices is known from the sequence header), the flag could be predicted from
the welded neighbours of group(v − 1) whose seam status is already known (groups of
smaller rank, complete in this numbering): seams are paths, so a vertex with one or two
seam neighbours is likely on the seam.  This prints the adaptive code length of the flags
(a count-based estimator per context, the same for every model: a relative measure, not
CABAC's bits) under the shipped context and under the candidates, and the real bytes of
welded_vertex_copies( ) + corner_copies( ) from an encode.

Measured 2026-12-21 (main e5cf519+, qp 30, seed 0, 300 charts)::

    horse-gallop: welded_vertex_copies 1344 B, corner_copies 1335 B (stream 69205 B)
        shipped wFlagCtx                               1314 B  x 1.000
        seam neighbours known (0..3)                   1319 B  x 1.004
        seam nbrs + boundary + prev copy               1206 B  x 0.918
        seam fraction bins + boundary + prev copy      1194 B  x 0.909
    dance: welded_vertex_copies 1178 B, corner_copies 1176 B (stream 83775 B)
        shipped wFlagCtx                               1149 B  x 1.000
        seam nbrs + boundary + prev copy                986 B  x 0.858

So faces first and the flag predicted from the welded neighbours would save 110-160 B
(0.15-0.2 % of the stream): the charts' borders are irregular, a third of the output
vertices are copies, and half a vertex's neighbours are still unknown when it is coded.
Not worth reordering the block's normative syntax; not built.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from assets import DATA, _coded, _variants  # noqa: E402


def adaptive_bits(flags: np.ndarray, ctx: np.ndarray) -> float:
    """Code length of ``flags`` with a KT estimator per context value (in order)."""
    n = {}
    bits = 0.0
    for f, c in zip(flags.tolist(), ctx.tolist()):
        n0, n1 = n.get(c, (0.5, 0.5))
        p = (n1 if f else n0) / (n0 + n1)
        bits -= np.log2(p)
        n[c] = (n0 + (not f), n1 + f)
    return bits


def models(first: np.ndarray, polygons) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(flags, contexts) of copy_flag[v], v ≥ 1, under each model."""
    from famc.bitstream.copies import coded_index
    Vout = first.size
    rank = coded_index(first)                       # group of every output vertex, heads in order
    V = int(rank.max()) + 1
    size = np.bincount(rank, minlength=V)
    c = np.asarray(polygons.corners)
    o = np.asarray(polygons.offsets)
    nxt = np.arange(1, c.size + 1)
    nxt[o[1:] - 1] = o[:-1]
    a, b = rank[c], rank[c[nxt]]
    keep = a != b
    e = np.unique(np.stack([np.r_[a[keep], b[keep]], np.r_[b[keep], a[keep]]], 1), axis=0)
    start = np.searchsorted(e[:, 0], np.arange(V + 1))
    # boundary edges of the welded mesh: used by one polygon side only
    und = np.sort(np.stack([a[keep], b[keep]], 1), axis=1)
    key, cnt = np.unique(und[:, 0] * V + und[:, 1], return_counts=True)
    boundary = np.zeros(V, bool)
    bk = key[cnt == 1]
    boundary[bk // V] = True
    boundary[bk % V] = True
    flags = (first[1:] != np.arange(1, Vout)).astype(np.int64)
    prev_copy = np.r_[0, flags[:-1]]
    latest_multi = np.zeros(Vout - 1, np.int64)
    seam_known = np.zeros(Vout - 1, np.int64)
    nbr_known = np.zeros(Vout - 1, np.int64)
    seen_members = np.zeros(V, np.int64)
    latest = -1
    for v in range(1, Vout):
        g = rank[v - 1]
        seen_members[g] += 1
        if first[v - 1] == v - 1:
            latest = g
        latest_multi[v - 1] = seen_members[latest] > 1
        nb = e[start[g]:start[g + 1], 1]
        # known seam status: a group whose every member precedes v (vertex-major: rank < g)
        done = nb[nb < g]
        nbr_known[v - 1] = done.size
        seam_known[v - 1] = int(np.count_nonzero(size[done] > 1))
    g_prev = rank[:-1]
    shipped = 2 * prev_copy + latest_multi
    # the group of v - 1 already has a second member: the next one is the third
    out = {"shipped wFlagCtx": (flags, shipped)}
    s = np.minimum(seam_known, 3)
    out["seam neighbours known (0..3)"] = (flags, s)
    out["seam nbrs + boundary"] = (flags, 4 * boundary[g_prev] + s)
    out["seam nbrs + boundary + prev copy"] = (flags, 8 * prev_copy + 4 * boundary[g_prev] + s)
    frac = np.where(nbr_known > 0, seam_known / np.maximum(nbr_known, 1), -1)
    q = np.digitize(frac, [-0.5, 0.01, 0.26, 0.51])
    out["seam fraction bins + boundary + prev copy"] = (flags, 10 * prev_copy + 5 * boundary[g_prev] + q)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sequences", nargs="*", default=["dance", "horse-gallop", "chicken", "cow"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    from famc.encoder.formats import read_animation
    from famc.encoder.layout import plan
    from famc.bitstream.surface import Surface
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in args.charts:
            v, quads, cases, _ = _variants(a.frames, a.faces, charts, args.seed, "vertex")
            _, faces, surface = cases[1]
            layout = plan(v.frames, faces, surface)
            r, _, _ = _coded(v.frames, faces, 30, surface)
            real = {k: r.block_bits.get(k, 0) / 8 for k in ("welded_vertex_copies", "corner_copies")}
            print(f"{name} {charts} charts, vertex numbering: Vout {layout.num_output_vertices}, V "
                  f"{layout.num_coded_vertices}; stream {len(r.data)} B, welded_vertex_copies "
                  f"{real['welded_vertex_copies']:.0f} B, corner_copies {real['corner_copies']:.0f} B")
            base = None
            for label, (flags, ctx) in models(layout.first, surface.polygons).items():
                bits = adaptive_bits(flags, ctx)
                base = base or bits
                print(f"    {label:<44} {bits / 8:8.0f} B  x {bits / base:.3f}")


if __name__ == "__main__":
    main()
