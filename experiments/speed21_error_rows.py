"""The part removal's error rows: the previous kernel form against the current one.

    python experiments/speed21_error_rows.py [--vertices 7061] [--frames 201] [--parts 2 3 8] [--rounds 15]

``table_kernels.error_rows_direct`` is ~75 % of ``remove_parts`` (cProfile, dance).
Until speed21 it summed 64 vertices side by side one coordinate at a time
(:func:`_previous`, copied here): every (frame, coordinate) term reloaded the
lanes' sums and x̃.  Now a frame's three coordinates are one pass over 128
lanes.  Both add the same terms in the same order (frame, then coordinate; no
fused multiply-add), so the rows must be equal bit for bit: this script checks
that on random inputs (whole range, a thread's sub-range, one part) and prints
the best CPU milliseconds per call of each form out of ``--rounds`` (interleaved).

Measured 2026-12-21 12:35-12:50 UTC, load 7-10 (free cores ~0), 7061 x 201 (dance's
shape), best of 15: 2 parts 6.4 -> 3.7 ms, 3 parts 7.1-12 -> 4.7-7.7 ms, 8 parts
14.6-15.4 -> 10.1-10.7 ms (1.4-1.7x); chicken's shape 3030 x 400, 3 parts 4.9 -> 3.8 ms,
horse-gallop's 8431 x 48 1.7 -> 1.1 ms; equal bits everywhere.  Variants tried and
dropped: the parts innermost (2.5x slower: not vectorised), two parts per pass
(no gain), two frames per pass (no gain), eight scalar lanes with the frames
innermost (not vectorised by numba, 3x slower), 256 lanes (as 128).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from famc.encoder.segmentation.table_kernels import error_rows_direct


@njit(nogil=True)
def _previous(x: np.ndarray, yt: np.ndarray, A: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """error_rows_direct as it was at a76d0e4 (64 lanes, one coordinate per pass)."""
    F, K, lanes = yt.shape[0], A.shape[0], 64
    out = np.empty((K, hi - lo))
    acc = np.empty(lanes)
    for v0 in range(lo, hi, lanes):
        w = min(lanes, hi - v0)
        x0, x1, x2 = x[v0:v0 + w, 0].copy(), x[v0:v0 + w, 1].copy(), x[v0:v0 + w, 2].copy()
        a = acc[:w]
        for k in range(K):
            a[:] = 0.0
            for t in range(F):
                for i in range(3):
                    m0, m1, m2, m3 = A[k, t, i, 0], A[k, t, i, 1], A[k, t, i, 2], A[k, t, i, 3]
                    y = yt[t, i, v0:v0 + w]
                    for j in range(w):
                        r = m0 * x0[j] + m1 * x1[j] + m2 * x2[j] + m3 - y[j]
                        a[j] += r * r
            out[k, v0 - lo:v0 - lo + w] = a
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vertices", type=int, default=7061)
    ap.add_argument("--frames", type=int, default=201)
    ap.add_argument("--parts", type=int, nargs="+", default=[2, 3, 8])
    ap.add_argument("--rounds", type=int, default=15)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    V, F = args.vertices, args.frames
    x, yt = rng.standard_normal((V, 3)), rng.standard_normal((F, 3, V))
    for K in args.parts:
        A = rng.standard_normal((K, F, 3, 4))
        ref = _previous(x, yt, A, 0, V)
        equal = (np.array_equal(error_rows_direct(x, yt, A, 0, V), ref)
                 and np.array_equal(error_rows_direct(x, yt, A, V // 3, V), ref[:, V // 3:])
                 and np.array_equal(error_rows_direct(x, yt, A[:1], 0, V), ref[:1]))
        best = {"previous": np.inf, "current": np.inf}
        for _ in range(args.rounds):
            for name, fn in (("previous", _previous), ("current", error_rows_direct)):
                t = time.process_time()
                fn(x, yt, A, 0, V)
                best[name] = min(best[name], time.process_time() - t)
        print(f"{V} x {F}, {K} parts: previous {best['previous'] * 1e3:6.2f} ms, current "
              f"{best['current'] * 1e3:6.2f} ms ({best['previous'] / best['current']:.2f}x), "
              f"bit-identical: {equal}")


if __name__ == "__main__":
    main()
