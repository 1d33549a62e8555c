"""What RDOQ of the residual coefficients buys: rdoq on against off, at equal KG error.

    python benchmarks/rdoq.py [--sequences chicken cow dance horse-gallop]
        [--sweep 0.08,0.12,0.16] [--residual-only] [--effort 0]

Per sequence: the whole stream's rate ratio rdoq on / off at equal KG error
(qp 24, 30, 36, log-log interpolation: the ``curve`` and ``rate_ratio`` of
benchmarks/ablation.py), then at qp 30 the residual bits alone
(``EncodeResult.block_bits['segment_residuals']``), the KG errors and the
encode time on / off (same process, so the ratio is meaningful on a busy machine).
``--effort`` is the encoder's (default 0, the fixed rules: the tool alone, without
the per-sequence search adapting to it).  ``--sweep`` repeats the ratio for several λ/Δ² constants (famc.encoder.rdoq.LAMBDA_SCALE).

``--residual-only`` (fast, for λ): the residuals the qp-30 encoder leaves
(its prediction with plainly quantised transforms), quantised at 9 steps from
0.5 to 2 times the qp-30 step by the dead-zone quantiser and by RDOQ at each
``--sweep`` constant; rate = bits of the normative residual codec, distortion = the
squared error of the normative reconstruction; ratio to the dead zone at equal error.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ablation import DATA, QPS, curve  # noqa: E402

import numpy as np  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream.cabac.coder import CabacEncoder  # noqa: E402
from famc.bitstream.headers import SequenceHeader  # noqa: E402
from famc.bitstream.residual_coding import ResidualCodec  # noqa: E402
from famc.bitstream.units import UnitType  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402
from famc.encoder.residuals import forward_dct, quantise, reconstruct  # noqa: E402

from famc.conformance.evaluation.ratio import rate_ratio  # noqa: E402
from famc.conformance.metrics import kg_error  # noqa: E402
from famc.encoder import rdoq  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402

RESIDUALS = "segment_residuals"


def at_qp30(frames, faces, on: bool, effort: int) -> tuple[int, int, float, float]:
    """(stream bits, residual bits, KG %, seconds) at qp 30."""
    t = time.perf_counter()
    r = encode_animation(frames, faces, replace(EncoderConfig(qp=30), rdoq=on, effort=effort))
    seconds = time.perf_counter() - t
    return 8 * len(r.data), r.block_bits[RESIDUALS], kg_error(frames, r.reconstruction), seconds


def coded_bits(levels: np.ndarray, faces: np.ndarray) -> int:
    """Bits of ``levels`` coded alone by the normative residual codec (before padding)."""
    N, V, _ = levels.shape
    seq = SequenceHeader(num_vertices=V, num_frames=N, segment_frames=N)
    ctx = SimpleNamespace(seq=seq, get=lambda t: SimpleNamespace(faces=faces) if t == UnitType.MESH else None)
    codec = ResidualCodec(0)
    enc = CabacEncoder(codec.pre_ctx_state)
    codec.encode(enc, SimpleNamespace(ctx=ctx, segment_index=0), levels)
    return enc.bit_estimate()


def residual_only(frames, faces, scales: list[float]) -> dict[str, float | None]:
    """Residual rate ratio to the dead zone at equal residual error, per quantiser."""
    model, tq, cfg = build_model(frames, faces, EncoderConfig(qp=30).resolved(), None)
    skin, faces = model.skin, model.mesh.faces
    segs = []
    for i in range(model.ctx.seq.num_segments):
        f0, f1 = model.ctx.seq.segment_range(i)
        P = process.predict(tq[f0:f1], model.mesh.q1, model.centroids, skin.influences, skin.weights,
                            skin.weight_bits, cfg.linear_bits, cfg.translation_bits)
        segs.append((model.grid[f0:f1] - P, forward_dct(model.grid[f0:f1] - P)))
    quantisers = {"dead zone": lambda c, q: quantise(c, q)}
    for kappa in scales:
        quantisers[f"rdoq {kappa:g}"] = lambda c, q, kappa=kappa: rdoq.rdoq_levels(c, q, faces, kappa)
    curves: dict[str, list[tuple[float, float]]] = {name: [] for name in quantisers}
    for m in 2.0 ** (np.arange(-4, 5) / 4):
        q = max(1, round(cfg.residual_qstep * m))
        for name, fn in quantisers.items():
            bits = sse = 0.0
            for e, c in segs:
                levels = fn(c, q)
                bits += coded_bits(levels, faces)
                sse += float(np.square(e - reconstruct(levels, q)).sum())
            curves[name].append((bits, sse))
    return {name: rate_ratio(curves[name], curves["dead zone"]) for name in quantisers}


def fmt(r: float | None) -> str:
    return "n/a" if r is None else f"{r:.4f}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--sweep", type=lambda t: [float(x) for x in t.split(",")], default=None,
                   help="λ/Δ² constants to compare (default: the module's LAMBDA_SCALE only)")
    p.add_argument("--effort", type=int, default=0, help="encoder effort (default 0: fixed rules)")
    p.add_argument("--residual-only", action="store_true",
                   help="residual rate at equal residual error only (fast; for the λ constant)")
    args = p.parse_args(argv)
    scales = args.sweep or [rdoq.LAMBDA_SCALE]
    print(f"qp {QPS}, λ/Δ² {scales}, effort {args.effort}")
    for seq in args.sequences:
        a = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
        if args.residual_only:
            ratios = residual_only(a.frames, a.faces, scales)
            print(f"{seq:<13} residual rate ratio to the dead zone at equal error: "
                  + ", ".join(f"{name} {fmt(r)}" for name, r in ratios.items()), flush=True)
            continue
        base = curve(a.frames, a.faces, rdoq=False, effort=args.effort)
        for kappa in scales:
            rdoq.LAMBDA_SCALE = kappa
            on = curve(a.frames, a.faces, rdoq=True, effort=args.effort)
            print(f"{seq:<13} λ/Δ² {kappa:<6g} rate ratio on/off at equal KG {fmt(rate_ratio(on, base))}"
                  f"   (off {[(round(b, 3), round(k, 4)) for b, k in base]},"
                  f" on {[(round(b, 3), round(k, 4)) for b, k in on]})", flush=True)
        if len(scales) == 1:
            at_qp30(a.frames[:2], a.faces, True, 0)            # compile outside the timings
            b0, r0, k0, t0 = at_qp30(a.frames, a.faces, False, args.effort)
            b1, r1, k1, t1 = at_qp30(a.frames, a.faces, True, args.effort)
            print(f"{seq:<13} qp 30: residual bits {r0} -> {r1} ({r1 / r0 - 1:+.1%}), stream bits "
                  f"{b0} -> {b1} ({b1 / b0 - 1:+.1%}), KG {k0:.4f} -> {k1:.4f} %, "
                  f"time {t0:.2f} -> {t1:.2f} s (x{t1 / t0:.2f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
