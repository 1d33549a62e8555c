"""Do --jobs' threads scale?  The part removal's error rows (``few_error_rows``) on dance-sized
data with 1 and 2 threads, interleaved, wall and CPU (process_time covers every thread).

    python experiments/par18_threads.py [--rounds 5] [--parts 4]

On a loaded machine CFS shares the cores per thread, so a 2-thread run that scales
still gets about twice the share of a 1-thread run: the wall ratio 1-thread / 2-thread
shows scaling (≈ 2) or its absence (≈ 1) even under load; the load average is printed.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--parts", type=int, default=4)
    ap.add_argument("--reps", type=int, default=20)
    args = ap.parse_args()
    from famc.encoder import parallel
    from famc.encoder.segmentation.table_kernels import error_rows_direct
    rng = np.random.default_rng(0)
    V, F, K = 7061, 201, args.parts                 # dance: 7061 vertices, 201 frames
    x, yv = rng.standard_normal((V, 3)), rng.standard_normal((V, F, 3))
    A = rng.standard_normal((K, F, 3, 4))
    work = K * V * F
    yt = np.ascontiguousarray(yv.transpose(1, 2, 0))     # the kernel's (F, 3, V) layout (par19)
    error_rows_direct(x, yt, A, 0, 10)                  # compiled / loaded

    def rows() -> np.ndarray:                           # as merging.few_error_rows runs it
        blocks = parallel.vertex_blocks(V, work=work)
        with parallel.block_runner(blocks) as run:
            return np.concatenate(run(lambda b: error_rows_direct(x, yt, A, b.start, b.stop)), axis=1)
    ratios = []
    for r in range(args.rounds):
        out = {}
        for jobs in ((1, 2) if r % 2 == 0 else (2, 1)):
            with parallel.using(jobs):
                w, c = time.perf_counter(), time.process_time()
                for _ in range(args.reps):
                    res = rows()
                out[jobs] = (time.perf_counter() - w, time.process_time() - c, res)
        assert np.array_equal(out[1][2], out[2][2])
        ratios.append(out[1][0] / out[2][0])
        print(f"round {r + 1}: 1 thread wall {out[1][0]:.3f} cpu {out[1][1]:.3f}; 2 threads wall "
              f"{out[2][0]:.3f} cpu {out[2][1]:.3f}; wall 1/2 {ratios[-1]:.2f}; load {os.getloadavg()[0]:.1f}")
    print(f"median wall 1 thread / 2 threads: {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
