"""Encode/decode time and peak memory as V and F grow (synthetic elastic sheets).

    python benchmarks/scale.py            # V in 5k..50k at F = 200, then F in 50..800 at V = 5k

Each run is a separate process so that its peak resident memory is its own
(encode and in-memory decode in one process; then ``famc-decode -o X.pc2``, which
streams segment by segment, in a process of its own, against the PC2's size).
"""
from __future__ import annotations

import json
import subprocess
import sys

CHILD = r"""
import json, os, resource, subprocess, sys, tempfile, time
from famc.encoder.samples import elastic_wave
from famc.encoder.pipeline import encode_animation
from famc.encoder.config import EncoderConfig
from famc.decoder import decode
nx, ny, F = (int(a) for a in sys.argv[1:4])
s = elastic_wave(nx=nx, ny=ny, frames=F)
t = time.perf_counter(); r = encode_animation(s.frames, s.faces, EncoderConfig()); te = time.perf_counter() - t
t = time.perf_counter(); d = decode(r.data); td = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
with tempfile.TemporaryDirectory() as tmp:
    stream, out = os.path.join(tmp, "x.famc"), os.path.join(tmp, "x.pc2")
    with open(stream, "wb") as f:
        f.write(r.data)
    decoder = os.path.join(os.path.dirname(sys.executable), "famc-decode")
    # ru_maxrss of RUSAGE_CHILDREN would count this process's pages at the fork: time(1) reports
    # the decoder's own peak (kB).
    t = time.perf_counter()
    run = subprocess.run(["/usr/bin/time", "-f", "%M", decoder, "-b", stream, "-o", out], check=True,
                         capture_output=True, text=True)
    tp = time.perf_counter() - t
    pc2_peak = int(run.stderr.strip().splitlines()[-1]) / 1024
    pc2_mb = os.path.getsize(out) / 2 ** 20
print(json.dumps(dict(V=s.frames.shape[1], F=F, parts=r.num_parts, bpvf=8 * len(r.data) / s.frames[..., 0].size,
                      encode_s=te, decode_s=td, peak_mb=peak, pc2_s=tp, pc2_mb=pc2_mb,
                      pc2_peak_mb=pc2_peak)))
"""

RUNS = [(100, 50, 200), (200, 100, 200), (250, 200, 200), (100, 50, 50), (100, 50, 800), (100, 50, 3200)]


def main() -> int:
    print(f"{'V':>7} {'F':>5} {'parts':>5} {'bpvf':>6} {'encode s':>9} {'decode s':>9} {'peak MB':>8}"
          f" | {'famc-decode to PC2: s':>21} {'peak MB':>8} {'PC2 MB':>7}")
    for nx, ny, F in RUNS:
        out = subprocess.run([sys.executable, "-c", CHILD, str(nx), str(ny), str(F)], capture_output=True,
                             text=True, check=True).stdout.strip().splitlines()[-1]
        r = json.loads(out)
        print(f"{r['V']:>7} {r['F']:>5} {r['parts']:>5} {r['bpvf']:>6.3f} {r['encode_s']:>9.1f} "
              f"{r['decode_s']:>9.2f} {r['peak_mb']:>8.0f} | {r['pc2_s']:>21.2f} {r['pc2_peak_mb']:>8.0f}"
              f" {r['pc2_mb']:>7.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
