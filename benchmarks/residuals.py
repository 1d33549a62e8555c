"""Residual-coding benchmark: temporal DCT + dead-zone quantiser + CABAC on real residuals.

For each of the shared test animations (skipped when absent): a geometry grid
of 2^14 steps over the first frame's bounding box; the segmentation of
``famc.encoder.segmentation.segment(frames, faces, max_error)``; the residual
``frames_grid - P`` of its partition-only prediction ``P`` (the float affine
prediction rounded to the grid — a stand-in for the normative fixed-point one);
segments of 64 frames.  At each qstep it codes the residual of every segment
with :class:`~famc.bitstream.residual_coding.ResidualCodec`, decodes it, checks
the round trip, and prints the residual stream's rate (bits per vertex per
frame, the transforms and the first frame not counted), the reconstruction's
RMSE relative to the bbox diagonal and KG error (BRIEF §4), and the coding
speed both ways (coefficients per second).

    /work/venv/bin/python benchmarks/residuals.py [--max-error 0.003] [--deadzone 0.6667]
        [--qsteps 8,16,32,64,128] [--raw] [names...]

``--raw`` uses the first frame as the prediction (no motion compensation).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import types
from pathlib import Path

import numpy as np

from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.residual_coding import ResidualCodec
from famc.bitstream.units import UnitType
from famc.conformance.metrics import kg_error, rmse_rel
from famc.encoder.formats import read_animation
from famc.encoder.residuals import DEFAULT_DEADZONE, code_residual
from famc.encoder.segmentation import segment

DATA = Path(os.environ.get("FAMC_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
SEQUENCES = ("chicken", "cow", "dance", "horse-gallop")
SEGMENT_FRAMES = 64
GRID_BITS = 14


def grid(frames: np.ndarray) -> tuple[np.ndarray, float]:
    """Origin and step of a 2^14 grid over the first frame's bounding box."""
    lo, hi = frames[0].min(axis=0), frames[0].max(axis=0)
    return lo, float((hi - lo).max()) / ((1 << GRID_BITS) - 1)


def prediction(frames: np.ndarray, faces: np.ndarray, max_error: float, raw: bool) -> tuple[np.ndarray, str]:
    """Partition-only prediction (F, V, 3) in input units, and a description."""
    if raw:
        return np.broadcast_to(frames[0], frames.shape), "first frame"
    t = time.perf_counter()
    seg = segment(frames, faces, max_error)
    A = seg.transforms[seg.labels]                                   # (V, F, 3, 4)
    X1 = np.concatenate([frames[0], np.ones((frames.shape[1], 1))], axis=1)
    pred = np.einsum("vfij,vj->fvi", A, X1)
    return pred, f"K={seg.num_parts} partition ({time.perf_counter() - t:.1f} s)"


def _context(N: int, V: int, faces: np.ndarray) -> types.SimpleNamespace:
    seq = SequenceHeader(num_vertices=V, num_frames=N, segment_frames=N)
    mesh = types.SimpleNamespace(faces=faces)
    ctx = types.SimpleNamespace(seq=seq, get=lambda t: mesh if t == UnitType.MESH else None)
    return types.SimpleNamespace(ctx=ctx, segment_index=0)


def code_segments(resid: np.ndarray, faces: np.ndarray, qstep: int, deadzone: float):
    """Code all segments; returns (bytes, reconstructed residual, encode s, decode s)."""
    F, V, _ = resid.shape
    codec = ResidualCodec(0)
    total, t_enc, t_dec = 0, 0.0, 0.0
    recon = np.empty(resid.shape, dtype=np.int64)
    for f0 in range(0, F, SEGMENT_FRAMES):
        part = resid[f0:f0 + SEGMENT_FRAMES]
        levels, recon[f0:f0 + part.shape[0]] = code_residual(part, qstep, deadzone)
        s = _context(part.shape[0], V, faces)
        t = time.perf_counter()
        enc = CabacEncoder(codec.pre_ctx_state)
        codec.encode(enc, s, levels)
        data = enc.finish()
        t_enc += time.perf_counter() - t
        t = time.perf_counter()
        dec = CabacDecoder(data, pre_ctx_state=codec.pre_ctx_state)
        back = codec.decode(dec, s)
        dec.finish()
        t_dec += time.perf_counter() - t
        if not np.array_equal(back, levels):
            raise SystemExit("round trip failed")
        total += len(data)
    return total, recon, t_enc, t_dec


def bench(name: str, args: argparse.Namespace) -> None:
    anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    frames, faces = anim.frames.astype(np.float64), np.asarray(anim.faces, dtype=np.int64)
    F, V, _ = frames.shape
    origin, step = grid(frames)
    pred, how = prediction(frames, faces, args.max_error, args.raw)
    P = np.rint((pred - origin) / step).astype(np.int64)
    resid = (frames - origin) / step - P
    print(f"\n## {name}: F={F} V={V}, prediction: {how}, residual RMS {np.sqrt((resid ** 2).mean()):.2f} grid steps")
    print("qstep   bpvf   RMSE/diag     KG %   enc Mc/s  dec Mc/s")
    code_segments(resid[:2], faces, 16, args.deadzone)          # compile outside the timings
    for qstep in args.qsteps:
        nbytes, recon, te, td = code_segments(resid, faces, qstep, args.deadzone)
        decoded = origin + (P + recon) * step
        n = resid.size
        print(f"{qstep:5d} {8 * nbytes / (V * F):6.3f}  {rmse_rel(frames, decoded):.3e}  "
              f"{kg_error(frames, decoded):7.4f}  {n / te / 1e6:8.1f}  {n / td / 1e6:8.1f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", default=list(SEQUENCES))
    p.add_argument("--max-error", type=float, default=0.003)
    p.add_argument("--deadzone", type=float, default=DEFAULT_DEADZONE)
    p.add_argument("--qsteps", type=lambda t: [int(x) for x in t.split(",")], default=[8, 16, 32, 64, 128])
    p.add_argument("--raw", action="store_true", help="predict by the first frame (no segmentation)")
    args = p.parse_args(argv)
    for name in args.names:
        if not (DATA / f"{name}.obj").is_file():
            print(f"skipping {name}: not in {DATA}", file=sys.stderr)
            continue
        bench(name, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
