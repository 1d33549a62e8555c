"""The prototype of ``seam_edges( )``: the welded form's copies coded as seam flags, priced by CABAC (issue 11; built as
bitstream/seam_kernels.py in 2e9317f, docs/copies.md 7.2.9 / 8.1.9).

    python experiments/asset16_seam_walk.py horse-gallop:300:vertex dance:100:vertex ...

experiments/asset16_seam_edges.py estimated, with an ideal adaptive code, that the
welded form's two descriptions of the seams (welded_vertex_copies( ) before the
faces, corner_copies( ) after) cost 35-40 % more than one seam flag per welded edge.
This script is the structure a normative version would have, in plain Python, every
bin priced by the coder's own tables (famc.bitstream.cabac.sink.BIN_COST, contexts
advanced as the counting sink advances them), and the decoding side run on the coded
values to check that they rebuild the input's grouping and output triangles:

* **Edges.** The welded triangles in the welded fans form's coding order
  (mesh_order.order_faces over the welded vertices); a half-edge a -> b of triangle
  f has a *twin* when exactly one half-edge b -> a exists and no other a -> b (an
  interior, consistently oriented edge).  Each twinned edge has one ``seam_flag``,
  at its first half-edge in (f, j) order.
* **Contexts.** Per end x of the edge, e(x) = 0 / 1: no seam at x yet, this is not /
  is x's last twinned edge; 2 / 3: one seam, idem; 4: two or more; a vertex on a
  non-twinned edge (the border, where a seam may end) 5 / 6 / 7 by its seams so
  far.  A chart border is a closed loop, so an interior vertex never has exactly
  one seam edge: states 1 and 3 are nearly certain.  ctxIdx = hi·(hi + 1)/2 + lo
  of the two states lo <= hi (36 contexts).
* **Wedges.** The corners of a welded vertex joined across its non-seam edges;
  wedges ordered by their first corner.  A vertex of w >= 2 wedges has
  ``wedge_members_flag`` (1: its members are its wedges, one each); 0 (a chart
  meeting the vertex twice) codes the member count and each wedge's member
  explicitly (bypass).  With the flag 1, which wedge is which member: for w = 2
  one context-coded ``wedge_swap_flag``, for w > 2 TB(w - i) bypass per wedge.
  swapCtx: 1 + whether a decoded neighbour in the triangle of the wedge's first corner
  (on a vertex of two or more wedges) took a copy there, 0 if there is none: the
  chart that holds the head along a seam tends to hold it all along.
* **Output numbering.** A group's members follow their head (the vertex by
  vertex numbering of Blender's exporter), heads in welded order: the grouping
  and the output triangles are implied.  Other numberings keep today's form.

Measured 2026-12-21 (qp 30, seed 0, benchmarks/assets.py's seams variant, vertex
numbering; "now" = welded_vertex_copies( ) + corner_copies( ) of its encode,
experiments/asset16_seam_edges.py's table):

    row                        seam_flag  wedge flags + bypass  total   now (B)              saving
    horse-gallop 300 vertex    1283       13 + 221 + 189        1706    1344 + 1348 = 2692   -986 B (1.5 % of 66322)
    horse-gallop 100 vertex     790        9 + 120 +  60         979     947 +  696 = 1643   -664 B (1.0 %)
    dance 300 vertex           1041       14 + 170 + 189        1414    1178 + 1174 = 2352   -938 B (1.1 %)
    dance 100 vertex            614        8 + 100 +  59         781     844 +  635 = 1479   -698 B (0.9 %)
    cow 300 vertex              656        8 + 108 + 186         959     620 +  877 = 1497   -538 B (0.3 %)
    cow 100 vertex              402        6 +  65 +  62         535     454 +  422 =  876   -341 B (0.2 %)
    chicken 300 vertex          563        9 +  93 + 130         796     560 +  692 = 1252   -456 B (0.4 %)
    chicken 100 vertex          270        7 +  37 +  26         341     308 +  244 =  552   -211 B (0.2 %)

Every row decodes back to the input's grouping and output triangles (dance's and
chicken's charts meeting a vertex twice through the escape).  The swap flag's
context took horse's 342 B to 221 B.  The normative structure follows this one but
codes wedge_member_idx as TB bypass bins and prices every bin with the coder's walk.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from assets import DATA, _variants  # noqa: E402

from famc.bitstream.cabac.engine import init_contexts  # noqa: E402
from famc.bitstream.cabac.sink import BIN_COST, ONE_BIT  # noqa: E402
from famc.bitstream.cabac.tables import PACKED_NEXT_LPS, PACKED_NEXT_MPS  # noqa: E402
from famc.encoder import mesh_order  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402

NUM_CTX = 40          # 36 seam contexts, wedge_swap_flag (3), wedge_members_flag
CTX_SWAP = 36
CTX_MEMBERS = 39


class Meter:
    """Context-coded bins priced and advanced as the counting sink does; bypass bins 1 bit."""

    def __init__(self) -> None:
        self.ctx = init_contexts(np.full(NUM_CTX + 1, 64, dtype=np.uint8)).astype(np.int64)
        self.bits = {"seam_flag": 0.0, "wedge_members_flag": 0.0, "wedge_swap_flag": 0.0, "bypass": 0.0}

    def bin(self, c: int, b: int, name: str) -> None:
        s = int(self.ctx[c])
        self.bits[name] += BIN_COST[(s << 1) | (1 if b != (s & 1) else 0)] / ONE_BIT
        self.ctx[c] = PACKED_NEXT_MPS[s] if b == (s & 1) else PACKED_NEXT_LPS[s]

    def bypass(self, n: float) -> None:
        self.bits["bypass"] += n


def twins(W: np.ndarray) -> np.ndarray:
    """(T, 3) the twin half-edge 3u + k of every half-edge (f, j), -1 if none."""
    T = W.shape[0]
    a, b = W.reshape(-1), np.roll(W, -1, axis=1).reshape(-1)
    V = int(W.max()) + 1
    key = a * V + b
    order = np.argsort(key, kind="stable")
    sk = key[order]
    uniq, start, count = np.unique(sk, return_index=True, return_counts=True)
    single = dict(zip(uniq[count == 1].tolist(), order[start[count == 1]].tolist()))
    out = np.full(3 * T, -1, dtype=np.int64)
    for h in range(3 * T):
        if key[h] in single:
            r = single.get(int(b[h] * V + a[h]))
            if r is not None and r // 3 != h // 3:
                out[h] = r
    return out.reshape(T, 3)


def code(W: np.ndarray, out_faces: np.ndarray, first: np.ndarray, meter: Meter) -> tuple[np.ndarray, np.ndarray]:
    """Price the seams of output triangles ``out_faces`` over welded ``W`` and return what decoding
    rebuilds from the coded values: (first, output triangles)."""
    T = W.shape[0]
    V = int(W.max()) + 1
    tw = twins(W)
    degree = np.zeros(V, np.int64)
    border = np.zeros(V, bool)
    for f in range(T):
        for j in range(3):
            x = W[f, j]
            if tw[f, j] >= 0:
                degree[x] += 1           # a twinned edge {a, b}: its half-edges start at a and at b
            else:
                border[x] = border[W[f, (j + 1) % 3]] = True
    seams_at, known_at = np.zeros(V, np.int64), np.zeros(V, np.int64)
    seam = np.zeros((T, 3), bool)
    parent = np.arange(3 * T)

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    def state(x: int) -> int:
        s = min(int(seams_at[x]), 2)
        if border[x]:
            return 5 + s
        last = known_at[x] + 1 == degree[x]
        return 4 if s == 2 else 2 * s + (1 if last else 0)

    for f in range(T):
        for j in range(3):
            h = tw[f, j]
            if h < 0 or h // 3 < f:
                continue
            u, k = h // 3, h % 3
            a, b = W[f, j], W[f, (j + 1) % 3]
            # the encoder's value: the members differ at either end
            s = int(out_faces[f, j] != out_faces[u, (k + 1) % 3] or out_faces[f, (j + 1) % 3] != out_faces[u, k])
            ea, eb = state(a), state(b)
            lo, hi = min(ea, eb), max(ea, eb)
            meter.bin(hi * (hi + 1) // 2 + lo, s, "seam_flag")
            seam[f, j] = seam[u, k] = bool(s)
            seams_at[a] += s
            seams_at[b] += s
            known_at[a] += 1
            known_at[b] += 1
            if not s:          # join the corners at a and at b across the edge
                for c1, c2 in ((3 * f + j, 3 * u + (k + 1) % 3), (3 * f + (j + 1) % 3, 3 * u + k)):
                    r1, r2 = find(c1), find(c2)
                    if r1 != r2:
                        parent[max(r1, r2)] = min(r1, r2)       # the earlier corner represents
    # wedges per welded vertex, in order of their first corner
    wedges: dict[int, list[int]] = {}
    for c in range(3 * T):
        r = find(c)
        if r == c:
            wedges.setdefault(int(W[c // 3, c % 3]), []).append(c)
    welded_of = np.empty(first.size, np.int64)
    heads = np.flatnonzero(first == np.arange(first.size))
    welded_of[heads] = np.arange(heads.size)
    welded_of = welded_of[first]
    member = np.arange(first.size) - first                     # rank in the group (contiguous groups)
    k_of = np.bincount(welded_of, minlength=V)
    got_k = np.ones(V, np.int64)
    wedge_member: dict[int, int] = {}

    def hint(c: int, g: int) -> int:
        """swapCtx of the wedge of corner c at g: 1 + whether a decoded neighbour's corner in the
        same triangle, on a vertex of two or more wedges, took a copy (0 when none)."""
        f = c // 3
        for i in range(3):
            x = int(W[f, i])
            if x < g and len(wedges.get(x, [])) >= 2:
                return 1 + int(wedge_member[find(3 * f + i)] != 0)
        return 0

    for g in range(V):
        ws = wedges.get(g, [])
        mem = [int(member[out_faces[c // 3, c % 3]]) for c in ws]
        if len(ws) < 2:
            if k_of[g] != 1:
                raise ValueError(f"welded vertex {g}: {k_of[g]} members on {len(ws)} wedge(s)")
            for c in ws:
                wedge_member[c] = 0
            continue
        bijective = sorted(mem) == list(range(len(ws))) and k_of[g] == len(ws)
        meter.bin(CTX_MEMBERS, int(bijective), "wedge_members_flag")
        if bijective:
            if len(ws) == 2:
                meter.bin(CTX_SWAP + hint(ws[0], g), int(mem[0] != 0), "wedge_swap_flag")
            else:
                meter.bypass(sum(np.log2(len(ws) - i) for i in range(len(ws) - 1)))
        else:
            meter.bypass(2 * np.log2(max(k_of[g], 2)) + 1 + len(ws) * np.log2(max(k_of[g], 2)))
        got_k[g] = k_of[g]
        for c, m in zip(ws, mem):
            wedge_member[c] = m
    # decoding's outputs: heads in welded order, each followed by its members
    off = np.zeros(V + 1, np.int64)
    np.cumsum(got_k, out=off[1:])
    first_dec = np.repeat(off[:-1], got_k)
    faces_dec = np.empty_like(out_faces)
    for c in range(3 * T):
        g = int(W[c // 3, c % 3])
        faces_dec[c // 3, c % 3] = off[g] + wedge_member[find(c)]
    return first_dec, faces_dec


def main() -> None:
    for arg in sys.argv[1:] or ["horse-gallop:300:vertex"]:
        seq, charts, numbering = arg.split(":")
        anim = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
        v, _, _, _ = _variants(anim.frames, anim.faces, int(charts), 0, numbering)
        first = np.empty(v.source.size, np.int64)
        _, head_of = np.unique(v.source, return_index=True)
        first[:] = head_of[v.source]
        if not np.all(np.diff(first) >= 0) or not np.all((first == np.arange(first.size)) | (np.r_[-1, first[:-1]] == first)):
            print(f"{arg}: the copies do not follow their heads: not this form")
            continue
        W0 = v.source[v.faces]
        V = int(v.source.max()) + 1
        W = mesh_order.order_faces(W0, V)
        # the output triangles in that order and rotation
        key = lambda f: np.sort(f, axis=1) @ np.array([V * V, V, 1])      # noqa: E731
        order = np.argsort(key(W0), kind="stable")
        pos = order[np.searchsorted(key(W0)[order], key(W))]
        rot = np.argmax(W0[pos] == W[:, :1], axis=1)
        out_faces = np.take_along_axis(v.faces[pos], (rot[:, None] + np.arange(3)) % 3, axis=1)
        assert np.array_equal(v.source[out_faces], W)
        meter = Meter()
        first_dec, faces_dec = code(W, out_faces, first, meter)
        ok = np.array_equal(first_dec, first) and np.array_equal(faces_dec, out_faces)
        b = {k: x / 8 for k, x in meter.bits.items()}
        print(f"{arg}: seam_flag {b['seam_flag']:.0f} B, wedge_members_flag {b['wedge_members_flag']:.0f} B, "
              f"wedge_swap_flag {b['wedge_swap_flag']:.0f} B, bypass {b['bypass']:.0f} B, "
              f"total {sum(b.values()):.0f} B; decodes to the input: {ok}", flush=True)


if __name__ == "__main__":
    main()
