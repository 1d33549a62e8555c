"""GLB size against the PC2 and the GLB's position error against the decoded frames, per test animation.

    python benchmarks/gltf_size.py                 # the four animations of ../shared/data at --qp 30
    python benchmarks/gltf_size.py --streams DIR   # reuse DIR/NAME.famc (encoded and saved there if absent)

For each animation: the stream is decoded, then written as famc-decode
writes a GLB (quantised within half the stream's grid step; with
``--gltf-meshopt``; with ``--gltf-float``); the table gives the GLB / PC2
size ratios, the number of meshes (chunks of <= 256 targets), the seconds
to build the quantised GLB, and the largest coordinate difference between
what the quantised GLB plays at each key and the decoded frame, in grid
steps, computed exactly (float64) and as a GPU does (float32).  The meshopt
file holds the same bytes once decompressed (checked by the tests against
meshoptimizer's decoder), so its error is the quantised one.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("FAMC_SHARED_DATA", ROOT.parent / "shared" / "data"))
NAMES = ("chicken", "cow", "dance", "horse-gallop")


def stream(name: str, folder: Path, qp: int) -> bytes:
    """The famc stream of ``name`` from ``folder``, encoded (and saved there) when absent."""
    path = folder / f"{name}.famc"
    if path.is_file():
        return path.read_bytes()
    from famc.encoder import encode
    from famc.encoder.formats import read_animation
    anim = read_animation(str(DATA / f"{name}.obj"), str(DATA / f"{name}.pc2"))
    data = encode(anim.frames, anim.faces, qp=qp)
    folder.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return data


def worst(glb: bytes, frames: np.ndarray, dtype: type) -> float:
    """Largest |GLB position - decoded position| over every key and coordinate."""
    from famc.decoder.formats.gltf_read import parse_glb, positions, read_accessor
    gltf, blob = parse_glb(glb)
    anim = gltf["animations"][0]
    times = np.unique(np.concatenate([read_accessor(gltf, blob, anim["samplers"][c["sampler"]]["input"])[:, 0]
                                      for c in anim["channels"] if c["target"]["path"] == "weights"]))
    return max(float(np.abs(positions(gltf, blob, float(t), dtype) - frames[k]).max())
               for k, t in enumerate(times))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--streams", type=Path, default=ROOT / "benchmarks" / "out" / "gltf",
                   help="folder of NAME.famc streams (missing ones are encoded there)")
    p.add_argument("--qp", type=int, default=30, help="qp of the streams encoded here")
    args = p.parse_args()
    if not DATA.is_dir():
        print(f"no test animations in {DATA} (set FAMC_SHARED_DATA)", file=sys.stderr)
        return 1
    from famc.decoder import decode
    from famc.decoder.formats.gltf import build_glb, stream_max_error
    print(f"{'animation':<13} {'F':>4} {'PC2 MB':>7} | {'GLB MB':>7} {'/PC2':>6} {'meshes':>6} "
          f"{'err/step':>8} {'f32':>6} {'s':>5} | {'meshopt':>7} {'/PC2':>6} | {'float MB':>8} {'/PC2':>6}")
    for name in NAMES:
        data = stream(name, args.streams, args.qp)
        anim = decode(data)
        tol = stream_max_error(data)
        pc2 = (DATA / f"{name}.pc2").stat().st_size
        t = time.perf_counter()
        glb = build_glb(anim.frames, anim.faces, anim.fps, max_error=tol)
        seconds = time.perf_counter() - t
        packed = build_glb(anim.frames, anim.faces, anim.fps, max_error=tol, meshopt=True)
        raw = build_glb(anim.frames, anim.faces, anim.fps, quantize=False)
        from famc.decoder.formats.gltf_read import parse_glb
        meshes = len(parse_glb(glb)[0]["meshes"])
        step = 2 * tol
        print(f"{name:<13} {len(anim.frames):>4} {pc2 / 1e6:>7.2f} | {len(glb) / 1e6:>7.2f} {len(glb) / pc2:>6.3f} "
              f"{meshes:>6} {worst(glb, anim.frames, np.float64) / step:>8.4f} "
              f"{worst(glb, anim.frames, np.float32) / step:>6.4f} {seconds:>5.1f} | "
              f"{len(packed) / 1e6:>7.2f} {len(packed) / pc2:>6.3f} | "
              f"{len(raw) / 1e6:>8.2f} {len(raw) / pc2:>6.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
