"""The welded form's copies coded as seam edges over the welded faces: an entropy estimate (issue 11; built since as
seam_edges( ), bitstream/seam_kernels.py, docs/copies.md 7.2.9).

    python experiments/asset16_seam_edges.py horse-gallop:300:vertex dance:300:vertex ...

The welded form (welded_faces_flag 1) codes the seams twice over: welded_vertex_copies( )
says, before the faces, which output vertices are copies (copy_flag: about one bit per
welded vertex next to a seam, since the faces are not known yet), and corner_copies( )
then says which copy every corner takes.  Both are the cut of the surface into charts.
Coded once, after mesh_faces( ), as a flag per welded edge (seam: its two triangles lie
in different charts), the cut gives every welded vertex's wedges, hence its number of
copies; with the Blender (vertex by vertex) numbering, where a vertex's copies follow it,
the output numbering is then implied but for which wedge is which copy (at most
log2(w!) bits per vertex of w wedges, before any prediction).

This codes the seam flags of benchmarks/assets.py's seams variant in the greedy face
order of the welded triangles with an adaptive (KT) estimator per context.  Contexts:
per end of the edge, the seams already known there (0, 1, 2+), whether this is the end's
last uncoded edge (a chart border is a closed loop: an interior vertex never has exactly
one seam edge) and whether the end is on the mesh border.

Measured 2026-12-21 (qp 30, seed 0; the current structures from EncodeResult.block_bits
of the seams variant's encode):

    row                       now: welded_vertex_copies + corner_copies   seam flags + wedge order (bound)
    horse-gallop 300 vertex   1344 + 1348 = 2692 B                        1214 + 527 = 1741 B  (-951 B, 1.4 %)
    horse-gallop 100 vertex    947 +  696 = 1643 B                         729 + 276 = 1005 B  (-638 B)
    dance 300 vertex          1178 + 1174 = 2352 B                         988 + 481 = 1469 B  (-883 B, 1.1 %)
    cow 300 vertex             620 +  877 = 1497 B                         633 + 342 =  975 B  (-522 B)
    chicken 100 vertex         308 +  244 =  552 B                         244 +  94 =  338 B  (-214 B)

The wedges are the copies but where one chart meets a vertex twice (two wedges, one
output vertex): 0 of 8431 welded vertices on horse-gallop 300 vertex, 2 of 7061 on
dance, 4 of 3030 on chicken 100 (a structure would need a flag joining two wedges).
Simpler contexts (seams at the ends only) give 1436 / 868 / 1156 / 729 / 280 B of flags.
On horse-gallop 300 vertex quads (1.062 x the welded original) the saving would bring
the row to about 1.047 x (measured with the structure built: 1.047).
"""
import sys, math, numpy as np
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'benchmarks'))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from assets import DATA, _variants
from famc.encoder.formats import read_animation
from famc.encoder import mesh_order as mo

def kt_bits(events):
    """events: list of (ctx, bit) -> adaptive KT code length in bits."""
    cnt = {}
    bits = 0.0
    for c, b in events:
        n0, n1 = cnt.get(c, (0, 0))
        p = ((n1 if b else n0) + 0.5) / (n0 + n1 + 1)
        bits -= math.log2(p)
        cnt[c] = (n0 + (b == 0), n1 + (b == 1))
    return bits

for seq, charts, numbering in [(a, int(b), c) for a, b, c in (x.split(':') for x in sys.argv[1:])]:
    anim = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
    v, _, cases, _ = _variants(anim.frames, anim.faces, charts, 0, numbering)
    W = v.source[v.faces]                      # welded triangles
    Vw = int(v.source.max()) + 1
    # code in a coherent order: the greedy face order of the welded triangles
    order_faces = mo.order_faces(W, Vw)
    # map ordered faces back to triangle ids (sorted rotation-invariant keys)
    def key(f):
        r = np.argmin(f, axis=1); f2 = np.take_along_axis(f, (r[:, None] + np.arange(3)) % 3, axis=1)
        return f2[:, 0] * Vw * Vw + f2[:, 1] * Vw + f2[:, 2]
    k_all, k_ord = key(W), key(order_faces)
    idx = np.argsort(k_all); pos = idx[np.searchsorted(k_all[idx], k_ord)]
    chart = v.charts[pos]; Wo = W[pos]
    edge_tris = {}
    for t, f in enumerate(Wo.tolist()):
        for j in range(3):
            a, b = f[j], f[(j + 1) % 3]
            edge_tris.setdefault((min(a, b), max(a, b)), []).append(t)
    seam_at = np.zeros(Vw, np.int64); known_at = np.zeros(Vw, np.int64)
    degree = np.zeros(Vw, np.int64); border = np.zeros(Vw, bool)
    for (a, b), ts in edge_tris.items():
        if len(ts) == 2:
            degree[a] += 1; degree[b] += 1
        else:
            border[a] = border[b] = True
    events3 = []
    done = set(); events = []; events2 = []; nseam = 0
    for t, f in enumerate(Wo.tolist()):
        for j in range(3):
            a, b = f[j], f[(j + 1) % 3]
            e = (min(a, b), max(a, b))
            ts = edge_tris[e]
            if e in done or len(ts) != 2:
                continue
            done.add(e)
            s = int(chart[ts[0]] != chart[ts[1]])
            nseam += s
            ca, cb = min(seam_at[a], 2), min(seam_at[b], 2)
            c = (min(ca, cb), max(ca, cb))
            events.append((c, s))
            # richer: also how many edges at each end are already known
            ka, kb = min(known_at[a], 3), min(known_at[b], 3)
            events2.append((c, (ca == 1) + (cb == 1), min(ka, kb) > 0, s))
            def end(x):
                last = known_at[x] + 1 == degree[x]
                return (min(seam_at[x], 2), bool(last), bool(border[x]))
            ea, eb = sorted([end(a), end(b)])
            events3.append(((ea, eb), s))
            seam_at[a] += s; seam_at[b] += s; known_at[a] += 1; known_at[b] += 1
    b1 = kt_bits(events) / 8
    b2 = kt_bits([(e[:3], e[3]) for e in events2]) / 8
    b3 = kt_bits(events3) / 8
    # wedges per welded vertex: the copies it has + 1; their order: log2(w!) bits at most
    members = np.bincount(v.source, minlength=Vw)
    order_bits = sum(math.log2(math.factorial(int(w))) for w in members if w > 1) / 8
    copies = v.frames.shape[1] - Vw
    print(f"{seq} {charts} {numbering}: welded edges {len(events)}, seam edges {nseam}, copies {copies}: "
          f"seam flags {b1:.0f} B (ctx seams at ends), {b2:.0f} B (+ ends on one seam, known), {b3:.0f} B (ends: seams, last edge, border); wedge order <= {order_bits:.0f} B")
