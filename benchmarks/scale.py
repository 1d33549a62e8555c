"""Whole-process CPU time and peak memory of famc-encode as V and F grow (issue 15, item 3).

    python benchmarks/scale.py --base /path/to/main/.venv          # new vs main, same run
    python benchmarks/scale.py --runs 10000x5000 200000x3           # chosen sizes only

Each animation is a synthetic sheet written to /tmp as OBJ + PC2, frame block
by frame block (``experiments/long_capture.py``; never committed).  Every
encode is a process of its own under ``/usr/bin/time``: CPU is user + system
seconds, peak is the maximum resident set (the memory-mapped cache counts
while it is mapped).  The growth law shows in the columns: with the cache
streamed, peak memory follows V (the mesh, the statistics, one segment), not
V · F.  ``--base`` runs the same encode with another installation (e.g. a
worktree of main with its own venv) and says whether the streams are equal;
sizes above ``--base-limit`` vertex-frames are not run on it (main holds the
whole input as float64 several times).  ``famc-decode -o X.pc2`` (which
streams segment by segment) is measured too with ``--decode``.  At the end the
growth law: exponents ``a`` of ``y ∝ V^a`` at F = 200 and ``y ∝ F^a`` at
V = 10k (least squares on logs) for CPU, peak RSS, and peak RSS above the
process's floor (a 200-vertex encode: interpreter, numpy, numba).
"""
from __future__ import annotations

import argparse
import filecmp
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "experiments"))
from long_capture import write_capture  # noqa: E402

import numpy as np  # noqa: E402

#: (V, F): V grows at F = 200, then F grows at V = 10k, then a large mesh of few frames.
RUNS = [(5_000, 200), (20_000, 200), (50_000, 200), (10_000, 200), (10_000, 1000), (10_000, 5000),
        (200_000, 3)]


def _sheet(V: int) -> tuple[int, int]:
    """Grid sides nx × ny with nx · ny = V and nx ≈ 2 ny (V must factor so)."""
    ny = int(round((V / 2) ** 0.5))
    while V % ny:
        ny -= 1
    return V // ny, ny


def _timed(cmd: list[str]) -> tuple[float, float]:
    """``(CPU seconds, peak MB)`` of ``cmd`` run under /usr/bin/time."""
    run = subprocess.run(["/usr/bin/time", "-f", "%U %S %M", *cmd], capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{run.stderr}")
    user, system, peak = run.stderr.strip().splitlines()[-1].split()
    return float(user) + float(system), int(peak) / 1024


def growth_law(rows: list[tuple[int, int, float, float]], floor: float) -> list[str]:
    """Exponent fits of CPU and peak memory (above the process's ``floor``) against V at fixed F
    and against F at fixed V: ``y ∝ x^a`` by least squares on logs, over each group of ≥ 2 runs."""
    lines = []
    for axis, name in ((0, "V"), (1, "F")):
        other = 1 - axis
        groups: dict[int, list[tuple[int, int, float, float]]] = {}
        for row in rows:
            groups.setdefault(row[other], []).append(row)
        for fixed, group in sorted(groups.items()):
            xs = sorted({r[axis] for r in group})
            if len(xs) < 2:
                continue
            x = np.log([r[axis] for r in group])
            fits = []
            for label, col, base in (("CPU", 2, 0.0), ("peak", 3, 0.0), ("peak above floor", 3, floor)):
                y = np.array([r[col] - base for r in group])
                if np.all(y > 0):
                    fits.append(f"{label} ∝ {name}^{np.polyfit(x, np.log(y), 1)[0]:.2f}")
            lines.append(f"growth with {name} at {'F' if axis == 0 else 'V'} = {fixed} "
                         f"({name} = {', '.join(str(v) for v in xs)}): " + ", ".join(fits))
    return lines


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", help="venv of the installation to compare with (its bin/famc-encode)")
    p.add_argument("--base-limit", type=float, default=12e6,
                   help="largest V·F run on --base (default 12e6)")
    p.add_argument("--runs", nargs="*", help="sizes VxF (default: the built-in sweep)")
    p.add_argument("--jobs", type=int, default=1, help="famc-encode --jobs (default 1: CPU comparable)")
    p.add_argument("--decode", action="store_true", help="also time famc-decode -o X.pc2")
    args = p.parse_args()
    runs = [tuple(int(x) for x in r.lower().split("x")) for r in args.runs] if args.runs else RUNS
    here = os.path.dirname(sys.executable)
    print(f"{'V':>7} {'F':>5} {'cache MB':>8} | {'new CPU s':>9} {'peak MB':>8} | "
          f"{'main CPU s':>10} {'peak MB':>8} {'same':>5}" + (" | decode s  peak MB" if args.decode else ""))
    rows: list[tuple[int, int, float, float]] = []
    with tempfile.TemporaryDirectory(prefix="famc-scale-", dir="/tmp") as tmp:
        # The process's own floor (interpreter, numpy, numba's compiled kernels): a tiny encode.
        obj, pc2 = write_capture(20, 10, 10, os.path.join(tmp, "floor"))
        _, floor = _timed([os.path.join(here, "famc-encode"), "-i", obj, "--cache", pc2, "-q",
                           "--jobs", str(args.jobs), "-b", os.path.join(tmp, "floor.famc")])
        print(f"process floor (200 vertices x 10 frames): peak {floor:.0f} MB", flush=True)
        for V, F in runs:
            nx, ny = _sheet(V)
            obj, pc2 = write_capture(nx, ny, F, os.path.join(tmp, f"s{V}x{F}"))
            new_b, base_b = os.path.join(tmp, "new.famc"), os.path.join(tmp, "base.famc")
            enc = ["-i", obj, "--cache", pc2, "-q", "--jobs", str(args.jobs)]
            cpu, peak = _timed([os.path.join(here, "famc-encode"), *enc, "-b", new_b])
            rows.append((V, F, cpu, peak))
            line = f"{V:>7} {F:>5} {os.path.getsize(pc2) / 2**20:>8.0f} | {cpu:>9.1f} {peak:>8.0f} | "
            if args.base and V * F <= args.base_limit:
                bcpu, bpeak = _timed([os.path.join(args.base, "bin", "famc-encode"), *enc, "-b", base_b])
                line += f"{bcpu:>10.1f} {bpeak:>8.0f} {str(filecmp.cmp(new_b, base_b, shallow=False)):>5}"
            else:
                line += f"{'-':>10} {'-':>8} {'-':>5}"
            if args.decode:
                dcpu, dpeak = _timed([os.path.join(here, "famc-decode"), "-b", new_b, "-o",
                                      os.path.join(tmp, "d.pc2")])
                line += f" | {dcpu:>8.1f} {dpeak:>8.0f}"
            print(line, flush=True)
            for f in (obj, pc2, new_b, base_b, os.path.join(tmp, "d.pc2")):
                if os.path.exists(f):
                    os.remove(f)
    for line in growth_law(rows, floor):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
