"""Throughput of the CABAC engine on a realistic bin mix (a script, not a test).

About 10 million bins: ~85 % context-coded over 32 contexts whose LPS probability
runs from 0.02 to 0.3, ~15 % bypass and an occasional terminate bin 0, coded and
decoded inside njit kernels that call the per-bin engine functions.  Prints the
time of the first calls: of the cached engine through the Python coders (what a
decoder's start-up pays) and of the benchmark kernels (compiled on every run: a
cached kernel would keep the engine code it was first compiled with, numba only
checks the kernel's own file).  Then exactly

    encode bins/s: N
    decode bins/s: N

Run: /work/venv/bin/python benchmarks/cabac.py [--bins N] [--repeat R] [--seed S]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from famc.bitstream.cabac import CabacDecoder, CabacEncoder
from famc.bitstream.cabac.engine import (dec_bypass, dec_decision, dec_finish, dec_init,
                                         dec_terminate, enc_bypass, enc_decision, enc_finish,
                                         enc_terminate, init_contexts, new_decoder_state,
                                         new_encoder_state)

KIND_DECISION, KIND_BYPASS, KIND_TERMINATE = 0, 1, 2
N_CTX = 32


def make_bins(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kinds, context indices and bin values of ``n`` bins (vectorised)."""
    rng = np.random.default_rng(seed)
    u = rng.random(n)
    kind = np.where(u < 0.15, KIND_BYPASS, KIND_DECISION).astype(np.uint8)
    kind[u > 1 - 2e-4] = KIND_TERMINATE
    ctx_idx = rng.integers(0, N_CTX, n).astype(np.int32)
    p_lps = np.geomspace(0.02, 0.3, N_CTX)
    mps = rng.integers(0, 2, N_CTX)
    is_lps = rng.random(n) < p_lps[ctx_idx]
    val = np.where(is_lps, 1 - mps[ctx_idx], mps[ctx_idx]).astype(np.uint8)
    val[kind == KIND_BYPASS] = rng.integers(0, 2, int((kind == KIND_BYPASS).sum()))
    val[kind == KIND_TERMINATE] = 0
    return kind, ctx_idx, val


@njit
def encode_kernel(es, out, ctx, kind, ctx_idx, val):
    for i in range(kind.shape[0]):
        k = kind[i]
        if k == 0:
            enc_decision(es, out, ctx, ctx_idx[i], val[i])
        elif k == 1:
            enc_bypass(es, out, val[i])
        else:
            enc_terminate(es, out, val[i])
    return enc_finish(es, out)


@njit
def decode_kernel(ds, data, ctx, kind, ctx_idx, dec):
    for i in range(kind.shape[0]):
        k = kind[i]
        if k == 0:
            dec[i] = dec_decision(ds, data, ctx, ctx_idx[i])
        elif k == 1:
            dec[i] = dec_bypass(ds, data)
        else:
            dec[i] = dec_terminate(ds, data)
    return dec_finish(ds, data)


def encode(kind, ctx_idx, val, pre):
    es, ctx = new_encoder_state(), init_contexts(pre)
    out = np.zeros(kind.shape[0] // 4 + 1024, dtype=np.uint8)
    t = time.perf_counter()
    nbytes = encode_kernel(es, out, ctx, kind, ctx_idx, val)
    return out[:nbytes].copy(), time.perf_counter() - t


def decode(data, kind, ctx_idx, pre):
    ds, ctx = new_decoder_state(), init_contexts(pre)
    dec = np.zeros(kind.shape[0], dtype=np.uint8)
    t = time.perf_counter()
    dec_init(ds, data, 0, data.shape[0])
    status = decode_kernel(ds, data, ctx, kind, ctx_idx, dec)
    return dec, status, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bins", type=int, default=10_000_000)
    ap.add_argument("--repeat", type=int, default=3, help="best of R timed runs")
    ap.add_argument("--seed", type=int, default=2024)
    args = ap.parse_args()
    pre = np.full(N_CTX, 64, dtype=np.int64)

    t0 = time.perf_counter()
    enc = CabacEncoder(pre)
    enc.decision(0, 1)
    enc.bypass(0)
    enc.terminate(0)
    dec = CabacDecoder(enc.finish(), pre_ctx_state=pre)
    dec.decision(0), dec.bypass(), dec.terminate()
    dec.finish()
    print(f"first call, engine per-bin functions (cache load or compile): "
          f"{time.perf_counter() - t0:.3f} s")
    small = make_bins(1000, args.seed)
    t0 = time.perf_counter()
    data, _ = encode(*small, pre)
    decode(data, small[0], small[1], pre)
    print(f"first call, benchmark kernels (JIT compile): {time.perf_counter() - t0:.3f} s")

    kind, ctx_idx, val = make_bins(args.bins, args.seed)
    t_enc = t_dec = float("inf")
    for _ in range(args.repeat):
        data, t = encode(kind, ctx_idx, val, pre)
        t_enc = min(t_enc, t)
        dec, status, t = decode(data, kind, ctx_idx, pre)
        t_dec = min(t_dec, t)
        if status != 0 or not np.array_equal(dec, val):
            raise SystemExit(f"round trip failed: status {status}")
    print(f"bins: {args.bins}, bytes: {data.shape[0]}, "
          f"bits/bin: {8 * data.shape[0] / args.bins:.4f}")
    print(f"encode bins/s: {args.bins / t_enc:.0f}")
    print(f"decode bins/s: {args.bins / t_dec:.0f}")


if __name__ == "__main__":
    main()
