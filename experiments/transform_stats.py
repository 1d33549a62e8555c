"""Statistics of the per-part transforms and what their coding could exploit (docs/transforms.md).

    python experiments/transform_stats.py [--qps 24 30 36] [--sequences chicken cow ...]

For each sequence and qp, the quantised transforms of the encoder
(``build_model``: the fit at the configured precision, 64-frame segments) are
measured under today's temporal prediction (7.4.3.2):

* bits: the transform coder of 7.4.3 against its predecessor (contexts from the
  previous frame's residual only, bypass signs), per class, and the share of
  the segments' first two frames;
* correlations at frames n >= 2 of a residual with its neighbour parts' mean
  residual at the same frame, with the mean over all other parts, and between
  entries of the same part;
* what other choices would give, in bits coded by a generic version of the
  same binarisation (ratios to the predecessor): finer temporal modes, a
  per-frame global component sent as side information, prediction from the
  neighbours at the same frame (ruled out: it makes the encoder's closed loop
  sequential over parts), and context variants.
"""
from __future__ import annotations

import argparse
import sys
import types
from pathlib import Path

import numpy as np
from numba import njit

from famc.bitstream import transform_kernels as tk
from famc.bitstream.cabac import binarization as bz
from famc.bitstream.cabac import engine as en
from famc.bitstream.cabac.coder import CabacEncoder
from famc.bitstream.transform_coding import PRE_CTX_STATE, TransformCodec, _identity, part_parents, segment_sizes
from famc.encoder.transforms import ENTRY_CLASS, choose_modes, transform_residuals
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import build_model

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
CLASSES = (np.array([0, 4, 8]), np.array([1, 2, 3, 5, 6, 7]), np.arange(9, 12))
CTX_SPACE = 4096            # contexts of the generic coder (prefix sets first, signs at the top)
SIGN_BASE = CTX_SPACE - 512


# ---- the generic coder: the binarisation of 7.4.3.3 with any contexts ---------------------

@njit(cache=True)
def _code(es, out, ctx, r, krice, pbase, sctx):
    """UEG0 prefix of |r| >> kR on ``pbase``, kR bypass bits, sign on ``sctx`` (bypass if < 0)."""
    for i in range(r.shape[0]):
        mag, k = abs(r[i]), krice[i]
        bz.enc_uegk(es, out, ctx, mag >> k, pbase[i], tk.CTX_PER_SET, 0, tk.PREFIX_UCOFF, False)
        if k > 0:
            bz.enc_fl(es, out, mag & ((1 << k) - 1), k)
        if r[i] != 0:
            if sctx[i] < 0:
                en.enc_bypass(es, out, 1 if r[i] < 0 else 0)
            else:
                en.enc_decision(es, out, ctx, sctx[i], 1 if r[i] < 0 else 0)


def bit_length(a: np.ndarray) -> np.ndarray:
    """Bits of each a >= 0 (0 for 0), exact for int64."""
    a = np.asarray(a, dtype=np.int64)
    b = np.zeros(a.shape, dtype=np.int64)
    for s in range(63):
        b += (a >> s) > 0
    return b


def generic_bits(r: np.ndarray, a: np.ndarray, sets: np.ndarray | None = None,
                 sign: np.ndarray | None = None, pre0: int = 64) -> int:
    """Bits of residuals ``r`` (N, K, 12) with context magnitudes ``a``.

    kR = Max(0, BitLength(a) - 2); the prefix set is (class, Min(BitLength(a), 5))
    refined by ``sets`` (extra index, 0..2); ``sign`` holds sign context indices
    (None: bypass signs).
    """
    b = bit_length(a)
    krice = np.maximum(0, b - tk.RICE_OFFSET)
    cset = ENTRY_CLASS * tk.NUM_MAG_SETS + np.minimum(b, tk.NUM_MAG_SETS - 1)
    cset = cset * 3 + (1 if sets is None else sets)
    sctx = np.full(r.shape, -1, np.int64) if sign is None else SIGN_BASE + sign
    pre = np.full(CTX_SPACE, 64, np.uint8)
    pre[(np.arange(3) * tk.NUM_MAG_SETS * 3 + 1) * tk.CTX_PER_SET] = pre0
    enc = CabacEncoder(pre)
    flat = [np.ascontiguousarray(x, dtype=np.int64).ravel() for x in
            (r, krice, cset * tk.CTX_PER_SET, np.broadcast_to(sctx, r.shape))]
    enc.run(_code, *flat)
    return 8 * len(enc.finish())


def previous_magnitude(r: np.ndarray) -> np.ndarray:
    """The predecessor's context magnitude: |r[n-1][k][e]|, at n = 0 |r[0][k-1][e]|."""
    a = np.zeros_like(r)
    a[1:] = np.abs(r[:-1])
    a[0, 1:] = np.abs(r[0, :-1])
    return a


def predecessor_bits(r: np.ndarray) -> int:
    """Bits of the transform coder before the parent contexts (its residuals ``r``)."""
    return generic_bits(r, previous_magnitude(r), pre0=40)


# ---- the predecessor inside real streams (for the whole-stream comparison) ------------------

@njit(cache=True)
def _code_predecessor(es, out, ctx, modes, mode_base, r, krice, pbase, sctx):
    for c in range(tk.NUM_CLASSES):
        bz.enc_tu(es, out, ctx, modes[c], mode_base + c * tk.MODE_CTX_PER_CLASS, tk.MODE_CTX_PER_CLASS,
                  tk.MAX_MODE)
    _code(es, out, ctx, r, krice, pbase, sctx)


def _predecessor_encode(self, enc, s, tq) -> None:
    """TransformCodec.encode as it was before the parent contexts (its 78 contexts at ctx_base)."""
    N, K = segment_sizes(s)
    tq = self._checked(tq, N, K, int(s.transform_linear_bits), int(s.transform_translation_bits))
    ident = _identity(s, K)
    modes = choose_modes(tq, ident)
    r = transform_residuals(tq, ident, modes)
    b = bit_length(previous_magnitude(r))
    krice = np.maximum(0, b - tk.RICE_OFFSET)
    pbase = self.ctx_base + (ENTRY_CLASS * tk.NUM_MAG_SETS + np.minimum(b, tk.NUM_MAG_SETS - 1)) * 4
    flat = [np.ascontiguousarray(x, dtype=np.int64).ravel() for x in (r, krice, pbase)]
    enc.run(_code_predecessor, modes, np.int64(self.ctx_base + 72), *flat,
            np.full(r.size, -1, np.int64), element="segment_transforms")


def stream_ratios(sequences: list[str]) -> None:
    """Whole-stream rate ratio, shipped / predecessor transform coding, at equal KG (qp 24, 30, 36)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import ablation as ab
    from famc.bitstream import segment
    from famc.conformance.evaluation.ratio import rate_ratio
    pre = segment.SEGMENT_PRE_CTX_STATE
    keep = pre.copy()
    for seq in sequences:
        a = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
        new = ab.curve(a.frames, a.faces)
        pre[:78] = 64                         # the predecessor's preCtxState (7.4.3.3 of its time)
        pre[[0, 24, 48]] = 40
        pre[72:78] = 64
        TransformCodec.encode, shipped = _predecessor_encode, TransformCodec.encode
        try:
            old = ab.curve(a.frames, a.faces)
        finally:
            TransformCodec.encode = shipped
            pre[:] = keep
        print(f"{seq}: bpvf/KG shipped {[(round(b, 3), round(k, 4)) for b, k in new]}, predecessor "
              f"{[(round(b, 3), round(k, 4)) for b, k in old]}; rate ratio at equal KG "
              f"{rate_ratio(new, old):.3f}", flush=True)


# ---- sequences ---------------------------------------------------------------------------

def segments(seq: str, qp: int) -> tuple[np.ndarray, list]:
    """(parent, [(s, tq, residuals)]) of ``seq`` at ``qp``; ``s`` stands in for the payload."""
    a = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
    model, tq, cfg = build_model(a.frames, a.faces, EncoderConfig(qp=qp).resolved(), fps=None)
    K = model.skin.num_parts
    out = []
    for i in range(model.ctx.seq.num_segments):
        first, end = model.ctx.seq.segment_range(i)
        s = types.SimpleNamespace(ctx=model.ctx, segment_index=i, transform_linear_bits=cfg.linear_bits,
                                  transform_translation_bits=cfg.translation_bits)
        ident = _identity(s, K)
        t = tq[first:end]
        s.transform_pred_mode = modes = choose_modes(t, ident)
        r = transform_residuals(t, ident, modes)
        out.append((s, t, r))
    parent = part_parents(model.mesh.faces, model.skin.labels, K)
    return parent, _adjacency(model.mesh.faces, model.skin.labels, K), out


def _adjacency(faces: np.ndarray, labels: np.ndarray, K: int) -> np.ndarray:
    """(K, K) bool: parts sharing a mesh edge."""
    lf = np.asarray(labels)[faces]
    adj = np.zeros((K, K), dtype=bool)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        adj[lf[:, i], lf[:, j]] = adj[lf[:, j], lf[:, i]] = True
    np.fill_diagonal(adj, False)
    return adj


def codec_bits(s, tq) -> int:
    """Bits of ``segment_transforms()`` coded by the shipped codec."""
    enc = CabacEncoder(PRE_CTX_STATE)
    TransformCodec().encode(enc, s, tq)
    return 8 * len(enc.finish())


# ---- measurements ------------------------------------------------------------------------

def only(r: np.ndarray, cols: np.ndarray) -> np.ndarray:
    out = np.zeros_like(r)
    out[..., cols] = r[..., cols]
    return out


def correlations(R: list, adj: np.ndarray) -> list[str]:
    """Residual correlations at frames n >= 2 (pooled over segments)."""
    r = np.concatenate([x[2:] for x in R]).astype(np.float64)
    K = r.shape[1]
    nb = np.einsum("kj,nje->nke", adj.astype(float), r) / np.maximum(adj.sum(1), 1)[None, :, None]
    glob = (r.sum(1, keepdims=True) - r) / max(K - 1, 1)
    corr = lambda x, y: np.corrcoef(x.ravel(), y.ravel())[0, 1]
    lines = []
    for c, cols in enumerate(CLASSES):
        x = r[..., cols]
        kept = ((x - nb[..., cols]) ** 2).sum() / (x ** 2).sum()
        med = np.median(r, axis=1, keepdims=True)[..., cols]
        lines.append(f"class {c}: corr with neighbours' mean {corr(x, nb[..., cols]):.2f} "
                     f"(energy left after subtracting it {kept:.2f}), with all others' mean "
                     f"{corr(x, glob[..., cols]):.2f} (left after the median {((x - med) ** 2).sum() / (x ** 2).sum():.2f})")
    C = np.corrcoef(r.reshape(-1, 12).T)
    lines.append("same part: corr T x-y %.2f x-z %.2f y-z %.2f; L00-L22 %.2f; L01-L10 %.2f L02-L20 %.2f "
                 "L12-L21 %.2f" % (C[9, 10], C[9, 11], C[10, 11], C[0, 8], C[1, 3], C[2, 6], C[5, 7]))
    lm = np.log2(1 + np.abs(r))
    prev = np.log2(1 + np.abs(np.concatenate([x[1:-1] for x in R])))
    lines.append(f"log2(1+|r|): corr with the previous frame {corr(lm, prev):.2f}, with the neighbours' "
                 f"mean magnitude {corr(lm, np.log2(1 + np.abs(nb))):.2f}")
    return lines


def _quarter_prediction(tq, ident, m):
    """x1 + (m (x1 - x2)) >> 2, m = 0..4 per (part, entry): finer modes than 7.4.3.2's halves."""
    p = np.empty_like(tq)
    p[0] = ident
    p[1:2] = tq[:1]
    p[2:] = tq[1:-1] + ((m * (tq[1:-1] - tq[:-2])) >> 2)
    return p


def variants(s, tq, r, parent, adj) -> dict[str, int]:
    """Bits of the alternatives (generic coder) for one segment."""
    ident = _identity(s, tq.shape[1])
    out = {}
    # temporal predictors: per (part, entry) mode in quarter steps (side information not counted)
    cost = np.stack([np.log2(1 + np.abs(tq - _quarter_prediction(tq, ident, m))).sum(0) for m in range(5)])
    rq = tq - _quarter_prediction(tq, ident, np.argmin(cost, axis=0))
    out["modes per part and entry, quarter steps (no side cost)"] = predecessor_bits(rq)
    p3 = _quarter_prediction(tq, ident, np.full((1, 12), 4))
    p3[3:] = 3 * tq[2:-1] - 3 * tq[1:-2] + tq[:-3]
    out["quadratic extrapolation 3x1-3x2+x3"] = predecessor_bits(tq - p3)
    # per-frame global component: the median over parts, sent as one extra 'part'
    g = np.rint(np.median(r, axis=1, keepdims=True)).astype(np.int64)
    g[:1] = 0
    out["global median per frame and entry (+ its cost)"] = (predecessor_bits(r - g)
                                                             + predecessor_bits(g))
    # same-frame prediction from the decoded neighbours (j < k): ruled out by the closed loop
    low = np.tril(adj, -1).astype(float)
    cnt = low.sum(1)
    nbm = np.rint(np.einsum("kj,nje->nke", low, r) / np.maximum(cnt, 1)[None, :, None]).astype(np.int64)
    out["same-frame prediction from decoded neighbours' mean"] = predecessor_bits(r - nbm)
    # context variants around the shipped one: parent = part_parents
    q = np.where(parent[None, :, None] >= 0, r[:, np.maximum(parent, 0)], 0)
    t = np.zeros_like(r)
    t[1:] = r[:-1]
    both = (np.arange(r.shape[0])[:, None, None] > 0) & (parent[None, :, None] >= 0)
    a = np.where(both, (np.abs(t) + np.abs(q) + 1) >> 1, np.abs(t) + np.abs(q))
    sq, st = np.sign(q) + 1, np.sign(t) + 1
    sign9 = ENTRY_CLASS * 9 + 3 * sq + st
    direction = np.where(both, np.clip(bit_length(np.abs(q)) - bit_length(np.abs(t)), -1, 1) + 1, 1)
    out["magnitude from the parent only"] = generic_bits(r, np.where(parent[None, :, None] >= 0,
                                                                     np.abs(q), np.abs(t)), pre0=40)
    out["mean magnitude (previous, parent)"] = generic_bits(r, a, pre0=40)
    out["  + sign context (parent's sign)"] = generic_bits(r, a, sign=ENTRY_CLASS * 3 + sq, pre0=40)
    out["  + sign context (parent's x previous sign)"] = generic_bits(r, a, sign=sign9, pre0=40)
    out["  + direction sets: shipped (7.4.3.3)"] = generic_bits(r, a, sets=direction, sign=sign9, pre0=40)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--qps", nargs="+", type=int, default=[30])
    p.add_argument("--brief", action="store_true", help="bits only (no correlations or variants)")
    p.add_argument("--stream", action="store_true",
                   help="whole-stream rate ratio at equal KG against the predecessor (slow)")
    args = p.parse_args(argv)
    if args.stream:
        stream_ratios(args.sequences)
        return 0
    for qp in args.qps:
        for seq in args.sequences:
            parent, adj, segs = segments(seq, qp)
            old = sum(predecessor_bits(r) for _, _, r in segs)
            new = sum(codec_bits(s, t) for s, t, _ in segs)
            K = parent.shape[0]
            print(f"{seq} qp {qp}: K = {K}, transforms {old / 8000:.1f} KB before -> {new / 8000:.1f} KB "
                  f"now ({new / old:.3f})")
            if args.brief:
                continue
            share = [sum(predecessor_bits(only(r, cols)) for _, _, r in segs) / old for cols in CLASSES]
            first = sum(predecessor_bits(np.where(np.arange(len(r))[:, None, None] < 2, r, 0))
                        for _, _, r in segs) / old
            print(f"  before: class shares {share[0]:.2f} / {share[1]:.2f} / {share[2]:.2f} "
                  f"(diagonal / off-diagonal / translation), frames 0-1 of the segments {first:.2f}; "
                  f"parts with a lower neighbour {np.tril(adj, -1).any(1).mean():.2f}")
            for line in correlations([r for _, _, r in segs], adj):
                print("  " + line)
            total: dict[str, int] = {}
            for s, t, r in segs:
                for name, bits in variants(s, t, r, parent, adj).items():
                    total[name] = total.get(name, 0) + bits
            for name, bits in total.items():
                print(f"  {name:<58} {bits / old:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
