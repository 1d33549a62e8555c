"""How far RDOQ's reconstruction strays from the input, in residual steps (issue 12).

    python experiments/max_error.py [s:articulated_chain ... chicken cow dance horse-gallop]

For each animation (``s:NAME`` = a built-in sample, else ``../shared/data/NAME``) and
qp 12/30/48, prints the largest per-coordinate error of the reconstruction in units
of the residual quantiser step Δ and relative to the bbox diagonal.  The figure sets
``famc.encoder.representable.ERROR_STEPS`` (8× the largest value measured: 4.1 Δ).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import make_sample

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def run(name: str, frames: np.ndarray, faces: np.ndarray) -> None:
    for qp in (12, 30, 48):
        r = encode_animation(frames, faces, EncoderConfig(qp=qp))
        g = r.geometry
        err = np.abs(r.reconstruction.astype(np.float64) - frames).max()
        print(f"{name:<22} qp {qp:2d}  max |error| {err / (g.delta * g.step):5.2f} Δ  "
              f"{err / g.diagonal:.3e} of the diagonal (Δ = {g.delta * g.step / g.diagonal:.3e})",
              flush=True)


def main(names: list[str]) -> None:
    for n in names or ["s:articulated_chain", "s:rigid_parts", "s:elastic_wave", "s:components",
                       "chicken", "cow", "dance", "horse-gallop"]:
        if n.startswith("s:"):
            s = make_sample(n[2:])
            run(n, s.frames.astype(np.float64), s.faces)
        else:
            a = read_animation(DATA / f"{n}.obj", DATA / f"{n}.pc2")
            run(n, a.frames, a.faces)


if __name__ == "__main__":
    main(sys.argv[1:])
