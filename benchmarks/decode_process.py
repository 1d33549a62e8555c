"""Whole-process ``famc-decode`` time, split into start-up, imports, numba cache loading and decoding.

    python benchmarks/decode_process.py [--sequences chicken cow dance horse-gallop] [--repeat 3]

Each sequence of ``../shared/data`` is encoded at the default qp (once, in this
process), then decoded to PC2 by a fresh ``famc-decode`` process, ``--repeat``
times (the median is reported).  The same fresh-process runs measure, on the
same machine and in the same minutes:

* ``python``: the interpreter alone (``python -c pass``);
* ``imports``: ``import famc.decoder.cli`` and the decoder's modules (numpy, numba, bitstring);
* ``kernels``: imports plus decoding a 2-frame, 3-vertex stream, which loads
  every cached numba kernel the decoder uses (no compilation: the cache is warm);
* ``decode``: the whole ``famc-decode -b X.famc -o X.pc2``.

So ``kernels − imports`` is numba's cache loading and ``decode − kernels`` the
decoding and writing of the animation itself.  The MPEG reference decoder takes
0.3–1.8 s per sequence (BRIEF §5).
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"

_TINY = """
import sys
from famc.decoder.cli import main
sys.exit(main(['-b', sys.argv[1], '-o', sys.argv[2]]))
"""


def _run(args: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _tiny_stream(path: Path) -> None:
    from famc.encoder.pipeline import encode_animation
    frames = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 0, 1], [0, 1, 1]]], float)
    path.write_bytes(encode_animation(frames, np.array([[0, 1, 2]])).data)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    if not DATA.is_dir():
        print(f"skipped: {DATA} is absent")
        return 0
    from famc.encoder.formats import read_animation
    from famc.encoder.pipeline import encode_animation
    py = sys.executable
    decoder = str(Path(py).with_name("famc-decode"))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _tiny_stream(tmp / "tiny.famc")
        base = _run([py, "-c", "pass"], args.repeat)
        imports = _run([py, "-c", "import famc.decoder.cli, famc.decoder.api, famc.decoder.formats.pc2"],
                       args.repeat)
        kernels = _run([py, "-c", _TINY, str(tmp / "tiny.famc"), str(tmp / "tiny.pc2")], args.repeat)
        print(f"python {base:.2f} s, + imports {imports - base:.2f} s, "
              f"+ numba cache loading {kernels - imports:.2f} s (fresh processes, median of {args.repeat})")
        print(f"{'sequence':<14} {'V x F':>12} {'famc-decode s':>14} {'decoding s':>11} {'frames/s':>9}")
        for name in args.sequences:
            a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
            stream = tmp / f"{name}.famc"
            stream.write_bytes(encode_animation(a.frames, a.faces).data)
            total = _run([decoder, "-b", str(stream), "-o", str(tmp / f"{name}.pc2")], args.repeat)
            F, V = a.frames.shape[:2]
            work = total - kernels
            print(f"{name:<14} {f'{V} x {F}':>12} {total:>14.2f} {work:>11.2f} "
                  f"{F / max(work, 1e-9):>9.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
