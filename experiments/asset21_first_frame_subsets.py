"""A constrained multi-parallelogram for mesh_first_frame( ), estimated before building it (issue 11/14, session 17).

    python experiments/asset21_first_frame_subsets.py [/tmp/asset18]

8.1.2 predicts a vertex by the mean of all its parallelogram terms.  Draco's
constrained multi-parallelogram lets the encoder pick a subset per vertex and codes
which.  Here the oracle: for every vertex with 2-8 terms the subset of least L1
error, the first frame counted by the coder's own walk over the counting sink with
that recipe, plus the subsets' flags at their ideal cost (one flag per term, its
entropy per term count: a lower bound for any context model of them).  At 12 bits.

Measured 2026-12-22 (first frame bytes, all terms → oracle subsets + flags):
chicken 8413 → 8655 (1.029), cow 7250 → 7355 (1.014), dance 11410 → 11354 (0.995),
horse-gallop 17899 → 17419 (0.973); Blender's arm (a cylinder) 587 → 546 as the
BEAUTY twin and 2163 → 1032 as its glTF triangulation, suzanne 1.008 / 1.013.
Only a smooth CAD-like surface under an unlucky triangulation gains; not built.
"""
import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np
from famc.bitstream import mesh_kernels as mk
from famc.bitstream.mesh import count_first_frame
from famc.bitstream.diagonals import initial_states
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.formats import read_animation

def recipe_from(kind, terms_of, V, rec):
    ptr = np.zeros(V + 1, np.int64); refs = []
    for v in range(V):
        if kind[v] == mk.KIND_PARA:
            t = terms_of[v]; refs.extend(t.reshape(-1).tolist()); ptr[v + 1] = ptr[v] + t.size
        else:
            r = rec.refs[rec.ptr[v]:rec.ptr[v + 1]]; refs.extend(r.tolist()); ptr[v + 1] = ptr[v] + r.size
    return mk.Recipe(kind, ptr, np.asarray(refs, np.int64))

def H(p):
    p = np.clip(p, 1e-9, 1 - 1e-9); return -(p * np.log2(p) + (1 - p) * np.log2(1 - p))

def study(tag, faces, X, bits):
    _, _, q1 = quantise_first_frame(X.astype(np.float64), bits)
    q1 = np.asarray(q1, np.int64); V = q1.shape[0]
    rec = mk.prediction_recipe(np.ascontiguousarray(faces, np.int64), V)
    base = count_first_frame(initial_states(), q1, rec, bits)
    terms_of = {}; flags = {}  # n -> list of used flags
    for v in range(V):
        if rec.kind[v] != mk.KIND_PARA: continue
        t = rec.refs[rec.ptr[v]:rec.ptr[v + 1]].reshape(-1, 3)
        n = t.shape[0]
        pred_each = q1[t[:, 0]] + q1[t[:, 1]] - q1[t[:, 2]]
        if n == 1 or n > 8:
            terms_of[v] = t; continue
        best, bs = None, None
        for m in range(1, 1 << n):
            sel = [(m >> i) & 1 for i in range(n)]
            idx = np.flatnonzero(sel)
            p = (2 * pred_each[idx].sum(0) + idx.size) // (2 * idx.size)
            e = np.abs(q1[v] - p).sum()
            if best is None or e < best: best, bs = e, sel
        terms_of[v] = t[np.flatnonzero(bs)]
        flags.setdefault(n, []).extend(bs)
    new = recipe_from(rec.kind, terms_of, V, rec)
    cons = count_first_frame(initial_states(), q1, new, bits)
    flag_bits = sum(len(f) * H(np.mean(f)) for f in flags.values())
    nterms = np.bincount([len(terms_of[v]) for v in terms_of])
    print(f"{tag:<14} V {V} bits {bits}: all terms {base/8:.0f} B ({base/V:.2f} b/v) | oracle subset {cons/8:.0f} B + flags {flag_bits/8:.0f} B = {(cons+flag_bits)/8:.0f} B ({(cons+flag_bits)/base:.3f})", flush=True)

D = str(Path(__file__).resolve().parents[2] / "shared" / "data") + "/"
for name in ["chicken", "cow", "dance", "horse-gallop"]:
    a = read_animation(D + name + ".obj", D + name + ".pc2")
    study(name, a.faces, a.frames[0], 12)
from asset18_breakdown import welded
ASSETS = sys.argv[1] if len(sys.argv) > 1 else "/tmp/asset18"
for name in ["arm", "suzanne"]:
    t = read_animation(f"{ASSETS}/{name}_tri.obj", f"{ASSETS}/{name}.pc2")
    study(name + " tri", t.faces, t.frames[0], 12)
    g = read_animation(f"{ASSETS}/{name}.glb")
    wf, wt = welded(g.frames, g.faces)
    study(name + " glb", wt, wf[0], 12)
