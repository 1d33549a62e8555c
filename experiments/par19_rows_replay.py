"""The part removal's error-row calls of one encode, replayed on main's kernel and on this tree's.

    python experiments/par19_rows_replay.py dance [--other /work/wt-base10] [--rounds 3]

Encodes SEQUENCE (``--jobs 1``, qp 30) recording every ``error_rows_direct`` call, then
runs the same calls on the other tree's kernel (its ``table_kernels.py`` copied to a
temporary folder: (x, yv, A), a 64-vertex block transposed at every call) and on this
tree's ((x, yt, A, lo, hi), the trajectories laid out once), alternating, and prints
each round's CPU seconds; the results are checked equal bit for bit.
"""
from __future__ import annotations

import argparse
import importlib
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--other", type=Path, default=Path("/work/wt-base10"))
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    shutil.copy(args.other / "encoder" / "segmentation" / "table_kernels.py", Path(tmp) / "old_table_kernels.py")
    sys.path.insert(0, tmp)
    old = importlib.import_module("old_table_kernels")
    from famc.encoder import cli
    from famc.encoder.segmentation import merging
    from famc.encoder.segmentation.table_kernels import error_rows_direct
    calls = []
    real = merging.error_rows_direct

    def recorded(x, yt, A, lo, hi):
        calls.append((x, yt, A))
        return real(x, yt, A, lo, hi)
    merging.error_rows_direct = recorded
    cli.main(["-i", str(DATA / f"{args.sequence}.obj"), "--cache", str(DATA / f"{args.sequence}.pc2"),
              "-b", str(Path(tmp) / "out.famc"), "-q", "--qp", "30", "--jobs", "1"])
    x, yt, _ = calls[0]
    yv = np.ascontiguousarray(yt.transpose(2, 0, 1))
    V = x.shape[0]
    for _, _, A in calls[:3]:
        assert np.array_equal(old.error_rows_direct(x, yv, A), error_rows_direct(x, yt, A, 0, V))
    print(f"{args.sequence}: {len(calls)} calls, {sum(A.shape[0] for _, _, A in calls)} part rows of {V} vertices")
    for r in range(args.rounds):
        c = time.process_time()
        for _, _, A in calls:
            old.error_rows_direct(x, yv, A)
        t_old = time.process_time() - c
        c = time.process_time()
        for _, _, A in calls:
            error_rows_direct(x, yt, A, 0, V)
        t_new = time.process_time() - c
        print(f"round {r + 1}: CPU other {t_old:.3f} s, this {t_new:.3f} s, other/this {t_old / t_new:.2f}")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
