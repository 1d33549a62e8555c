"""Readings of the skinning model the codec does not ship (paper §4.1), measured (docs/skinning.md).

For each sequence: segment at ``max_error`` (default 0.003), then print the
relative RMS error (segmentation unit, x1e-3) of the partition-only
prediction and of the skinned prediction for every influence-set reading
(the part graph the encoder uses, n-ring sets) and constraint (the affine
one the stream codes, and the unconstrained fit, which codes one weight more
per vertex and depends on the origin), the error after sparsifying to 1..L
influences, the error vs. weight precision, and the wall time of each fit.
The n-ring sets and the unconstrained fit live here only: the bitstream
cannot code them (vertex_influences( ) codes part-graph candidates and
implies the own weight, 7.3.3, 8.2.5).

    python experiments/skinning_readings.py [--max-error 0.003] [names...]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from scipy import sparse

from famc.encoder.formats import read_animation
from famc.encoder.segmentation import segment
from famc.encoder.skinning import (_adjacency, _padded, fit_weights, influence_sets,
                                   partition_influences, predict, prediction_error,
                                   quantise_weights, sparsify)
from famc.encoder.skinning_fit import applied, check_inputs, frame_chunks, homogeneous, solve

DATA = Path(os.environ.get("FAMC_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
SETS = [("graph", 0), ("ring1", 1), ("ring2", 2), ("ring4", 4)]   # (label, rings; 0: the part graph)
GAINS = (0.0, 1e-4, 3e-4, 1e-3, 3e-3)


def ring_sets(faces: np.ndarray, labels: np.ndarray, K: int, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """θ(v) read as the parts of the vertices within ``rings`` edges of v (padded as influence_sets)."""
    labels = np.asarray(labels, dtype=np.int64)
    V = labels.size
    adj = _adjacency(np.asarray(faces, dtype=np.int64).reshape(-1, 3), V)
    member = sparse.csr_matrix((np.ones(V, dtype=bool), (np.arange(V), labels)), shape=(V, K))
    reach = sparse.identity(V, dtype=bool, format="csr")
    for _ in range(rings):
        reach = (reach + reach @ adj).astype(bool)
    return _padded(sparse.csr_matrix(reach @ member), labels)


def candidate_sets(faces: np.ndarray, labels: np.ndarray, K: int, rings: int) -> tuple[np.ndarray, np.ndarray]:
    return influence_sets(faces, labels, K) if rings == 0 else ring_sets(faces, labels, K, rings)


def free_weights(frames: np.ndarray, X1: np.ndarray, transforms: np.ndarray,
                 influences: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Eq. 7 without the affine constraint: every weight of θ(v) a free variable (own one included)."""
    frames, X1, transforms, indices, valid = check_inputs(frames, X1, transforms, influences)
    F, V, _ = frames.shape
    L = indices.shape[1]
    G, b = np.zeros((V, L, L)), np.zeros((V, L))
    xh = homogeneous(X1)
    for sl in frame_chunks(F, V, L):
        P = applied(transforms[:, sl], indices, xh) * valid[None, :, :, None]
        r = np.ascontiguousarray(frames[sl].transpose(1, 0, 2)).reshape(V, -1)
        D = np.ascontiguousarray(P.transpose(1, 2, 0, 3)).reshape(V, L, -1)
        G += np.matmul(D, D.transpose(0, 2, 1))
        b += np.einsum("vnk,vk->vn", D, r)
    return np.where(valid, solve(G, b, valid), 0.0)


def _timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def bench(name: str, max_error: float, max_l: int) -> None:
    anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    frames, faces = anim.frames.astype(np.float64), anim.faces
    F, V, _ = frames.shape
    seg, t_seg = _timed(segment, frames, faces, max_error)
    A, X1 = seg.transforms, frames[0]
    idx, _, w = partition_influences(seg.labels)
    base = prediction_error(frames, predict(A, X1, idx, w))
    print(f"\n## {name}: F={F} V={V} K={seg.num_parts} segment {t_seg:.1f} s, "
          f"partition-only error {1e3 * base:.4f}e-3")
    print("set     L  mean|θ|  affine: err(e-3)  fit s | free: err(e-3)  fit s")
    for label, rings in SETS:
        inf = candidate_sets(faces, seg.labels, seg.num_parts, rings)
        row = f"{label:6s} {inf[0].shape[1]:2d}  {inf[1].sum(1).mean():6.2f}"
        for aff in (True, False):
            wt, t = _timed(fit_weights if aff else free_weights, frames, X1, A, inf)
            err = prediction_error(frames, predict(A, X1, inf[0], wt))
            row += f"  {'|' if not aff else ''}{1e3 * err:10.4f} {t:6.2f}"
        print(row)
    print("sparsified (affine) to at most m influences: m: err(e-3) [coded weights/vertex, s]")
    for label, rings in SETS:
        inf = candidate_sets(faces, seg.labels, seg.num_parts, rings)
        row = f"{label:6s}"
        for m in range(2, min(max_l, inf[0].shape[1]) + 1):
            (i, v, wt), t = _timed(sparsify, frames, X1, A, inf, m)
            err = prediction_error(frames, predict(A, X1, i, wt))
            row += f"  {m}: {1e3 * err:.4f} [{v.sum(1).mean() - 1:.2f}, {t:.1f}]"
        print(row)
    print(f"thinned by min_gain (affine, m={max_l}): g: err(e-3) [coded weights/vertex]")
    for label, rings in SETS:
        inf = candidate_sets(faces, seg.labels, seg.num_parts, rings)
        row = f"{label:6s}"
        for g in GAINS:
            i, v, wt = sparsify(frames, X1, A, inf, max_l, min_gain=g)
            err = prediction_error(frames, predict(A, X1, i, wt))
            row += f"  {g:g}: {1e3 * err:.4f} [{v.sum(1).mean() - 1:.2f}]"
        print(row)
    inf = influence_sets(faces, seg.labels, seg.num_parts)
    i, v, wt = sparsify(frames, X1, A, inf, 3, min_gain=max_error / 10)
    full = prediction_error(frames, predict(A, X1, i, wt))
    off = wt[:, 1:][v[:, 1:]]
    print(f"weights graph/m=3/min_gain={max_error / 10:g}: non-own range [{off.min():.3f}, "
          f"{off.max():.3f}], own [{wt[:, 0].min():.3f}, {wt[:, 0].max():.3f}]; "
          f"unquantised {1e3 * full:.4f}e-3")
    row = "weight bits -> err(e-3):"
    for bits in (3, 4, 5, 6, 8, 10, 12):
        q = quantise_weights(wt, v, bits)
        row += f"  {bits}: {1e3 * prediction_error(frames, predict(A, X1, i, q)):.4f}"
    print(row)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=["chicken", "cow", "dance", "horse-gallop"])
    ap.add_argument("--max-error", type=float, default=0.003)
    ap.add_argument("--max-influences", type=int, default=4)
    args = ap.parse_args(argv)
    for name in args.names:
        bench(name, args.max_error, args.max_influences)
    return 0


if __name__ == "__main__":
    sys.exit(main())
