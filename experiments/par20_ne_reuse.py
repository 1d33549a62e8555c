"""Reusing prune_influences' normal equations in sparsify: what it saves and what it changes.

    python experiments/par20_ne_reuse.py [--sequences chicken cow dance horse-gallop] [--qp 30]

``skinning.prune_influences`` accumulates eq. 7's normal equations over every
candidate influence, keeps the best ``keep`` per vertex, and ``skinning.sparsify``
accumulates them again over the kept ones.  The kept system is a sub-matrix of
the full one, so it could be gathered instead of summed again — but the sums
are not the same floats: ``skinning_fit.frame_chunks`` sizes the frame chunks
by the influence count L, and BLAS blocks the products by their shape, so the
order of the additions changes.  This script encodes each sequence twice,
``--jobs 1``, as the encoder does and with the gathered sub-system (patched
here), and prints the stream bytes, the KG error and the CPU seconds of
``_skinning`` for both.  The reuse is not landed unless the streams are equal.

Measured (2026-12-21 10:10-10:15 UTC, load 7-10, qp 30, one run each; CPU seconds of
``_skinning`` alone, so about ±10 %)::

    sequence       bytes now     reuse   ratio   KG now KG reuse skin CPU now  reuse
    chicken           106989    106989  1.0000   0.0957   0.0957         1.31   1.39
    cow               162392    162392  1.0000   0.1839   0.1839         1.43   1.11
    dance              81182     81182  1.0000   0.1658   0.1658         2.58   1.99
    horse-gallop       65392     65392  1.0000   0.1878   0.1878         2.00   1.72

The streams have the same bytes here (chicken never prunes: its influence sets are
small enough), but the gathered system is not the same floats: on dance and cow ``G``
is equal, ``b`` differs in 36-60 % of its entries and ``c`` in 68-72 %, by at most
3e-16 relative (comparing both systems inside the encode).  The quantised weights
absorbed it on these four; another input may not, so the reuse is not landed
(issue 15: byte-identical to main).  It would save 0.3-0.6 s of CPU per encode.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"


def _install_reuse() -> None:
    """prune_influences keeps its full system; sparsify gathers the kept rows from it."""
    from famc.encoder import skinning, skinning_fit
    from famc.encoder.skinning_fit import NormalEquations
    saved: dict = {}
    real_ne = skinning.normal_equations

    def prune(frames, X1, transforms, influences, keep):
        frames, X1, transforms, indices, valid = skinning.check_inputs(frames, X1, transforms, influences)
        if indices.shape[1] - 1 <= keep:
            return indices, valid
        ne = real_ne(frames, X1, transforms, indices, valid)
        g = np.einsum("vii->vi", ne.G)
        gain = np.where(valid[:, 1:] & (g > 0.0), ne.b ** 2 / np.where(g > 0.0, g, 1.0), -1.0)
        best = np.argsort(-gain, axis=1, kind="stable")[:, :keep]
        kept = np.zeros_like(valid)
        kept[:, 0] = True
        np.put_along_axis(kept[:, 1:], best, np.take_along_axis(valid[:, 1:], best, axis=1), axis=1)
        order = np.argsort(~kept, axis=1, kind="stable")
        L = int(kept.sum(axis=1).max(initial=1))
        take = order[:, :L]
        idx, val, _ = skinning._compact(indices, kept, np.zeros(valid.shape))
        col = take[:, 1:] - 1                                   # variables of the kept influences
        m = val[:, 1:]
        G = np.take_along_axis(np.take_along_axis(ne.G, col[:, :, None], axis=1), col[:, None, :], axis=2)
        G = np.where(m[:, :, None] & m[:, None, :], G, 0.0)
        b = np.where(m, np.take_along_axis(ne.b, col, axis=1), 0.0)
        saved["key"] = (idx.tobytes(), val.tobytes())
        saved["ne"] = NormalEquations(G, b, ne.c.copy())
        return idx, val

    def ne_reused(frames, X1, transforms, indices, valid):
        if saved.get("key") == (indices.tobytes(), valid.tobytes()):
            return saved.pop("ne")
        return real_ne(frames, X1, transforms, indices, valid)

    skinning.prune_influences = prune
    skinning.normal_equations = ne_reused
    del skinning_fit


def _encode(seq: str, qp: int) -> tuple[int, float, float]:
    from famc.encoder import pipeline
    from famc.encoder.config import EncoderConfig
    from famc.encoder.formats import read_animation
    from famc.encoder.metrics import compare
    anim = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
    spent = [0.0]
    real = pipeline._skinning

    def timed(*a, **k):
        c = time.process_time()
        try:
            return real(*a, **k)
        finally:
            spent[0] += time.process_time() - c
    pipeline._skinning = timed
    try:
        res = pipeline.encode_animation(anim.frames, anim.faces, EncoderConfig(qp=qp, jobs=1),
                                        surface=getattr(anim, "surface", None))
    finally:
        pipeline._skinning = real
    return len(res.data), compare(anim.frames, res.reconstruction)["kg_error"], spent[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    ap.add_argument("--qp", type=int, default=30)
    args = ap.parse_args()
    now = {s: _encode(s, args.qp) for s in args.sequences}
    _install_reuse()
    reuse = {s: _encode(s, args.qp) for s in args.sequences}
    print(f"{'sequence':14s} {'bytes now':>9s} {'reuse':>9s} {'ratio':>7s} {'KG now':>8s} {'KG reuse':>8s}"
          f" {'skin CPU now':>12s} {'reuse':>6s}")
    for s in args.sequences:
        (b0, k0, c0), (b1, k1, c1) = now[s], reuse[s]
        print(f"{s:14s} {b0:9d} {b1:9d} {b1 / b0:7.4f} {k0:8.4f} {k1:8.4f} {c0:12.2f} {c1:6.2f}")


if __name__ == "__main__":
    main()
