"""CABAC coding of residual levels (7.4.2, 9.6): round trips, syntax engines, robustness."""
from __future__ import annotations

import random
import time
import types
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import BitstreamError, FamcError
from famc.bitstream.bitio import BitReader, BitWriter
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.residual_coding import ResidualCodec, lower_neighbours
from famc.bitstream.residual_kernels import (CTX_BAND_SIG, CTX_COEFF_SIG, CTX_GT1, CTX_REM, MAX_LEVEL,
                                             NUM_CONTEXTS, REM_CTX_PER_CLASS, REM_UCOFF)
from famc.bitstream.syntax import SyntaxEngine, SyntaxReader, SyntaxTracer, SyntaxWriter
from famc.bitstream.units import UnitType


def context(N: int, V: int, faces: np.ndarray | None, num_frames: int | None = None) -> Any:
    seq = SequenceHeader(num_vertices=V, num_frames=num_frames or N, segment_frames=N)
    mesh = None if faces is None else types.SimpleNamespace(faces=faces, coded_faces=faces)
    return types.SimpleNamespace(seq=seq, get=lambda t: mesh if t == UnitType.MESH else None)


@dataclass
class Seg:
    """Stands in for the ANIMATION_SEGMENT payload: what the codec reads from it."""
    ctx: Any = None
    segment_index: int = 0
    levels: Any = None
    extra: list = field(default_factory=list)


CODEC = ResidualCodec(ctx_base=2)
PRE = np.concatenate([[30, 90], CODEC.pre_ctx_state])


def demo(rw: SyntaxEngine, s: Seg) -> None:
    """Not registered: two header-level ae(v) contexts before the residual block."""
    rw.ue(s, "segment_index", 0, 100)
    rw.cabac_begin("demo_cabac", PRE)
    rw.ae_block(s, "levels", CODEC, name="residual_levels")
    rw.cabac_end("demo_cabac")


def write(s: Seg) -> bytes:
    w = SyntaxWriter(BitWriter())
    demo(w, s)
    return w.w.to_bytes()


def read(data: bytes, ctx: Any, engine=SyntaxReader) -> Seg:
    s = Seg(ctx=ctx)
    demo(engine(BitReader(data)), s)
    return s


def random_faces(rng: np.random.Generator, V: int, T: int) -> np.ndarray:
    return rng.integers(0, V, size=(T, 3)) if V > 0 else np.zeros((0, 3), dtype=np.int64)


@st.composite
def segments(draw):
    N, V = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["zero", "sparse", "laplace", "extreme", "mixed"]))
    shape = (N, V, 3)
    if kind == "zero":
        levels = np.zeros(shape, dtype=np.int64)
    elif kind == "sparse":
        levels = rng.integers(-2, 3, shape) * (rng.random(shape) < 0.1)
    elif kind == "laplace":
        levels = np.round(rng.laplace(scale=draw(st.sampled_from([0.5, 5, 500])), size=shape)).astype(np.int64)
    elif kind == "extreme":
        levels = rng.choice([-MAX_LEVEL, -1, 0, 1, MAX_LEVEL], size=shape)
    else:
        levels = rng.integers(-MAX_LEVEL, MAX_LEVEL + 1, shape) * (rng.random(shape) < 0.3)
    faces = None if draw(st.booleans()) else random_faces(rng, V, draw(st.integers(0, 3 * V)))
    segs = draw(st.integers(1, 3))
    index = draw(st.integers(0, segs - 1))
    return Seg(ctx=context(N, V, faces, N * segs), segment_index=index,
               levels=np.ascontiguousarray(levels, dtype=np.int64))


@settings(max_examples=150)
@given(segments())
def test_round_trip_through_the_syntax_engines(s):
    data = write(s)
    back = read(data, s.ctx)
    assert back.levels.dtype == np.int64 and np.array_equal(back.levels, s.levels)
    assert write(back) == data


def test_single_frame_single_vertex_and_last_segment():
    for N, V in ((1, 1), (1, 5), (9, 1)):
        s = Seg(ctx=context(N, V, None), levels=np.arange(3 * N * V, dtype=np.int64).reshape(N, V, 3) - 2)
        assert np.array_equal(read(write(s), s.ctx).levels, s.levels)
    # A shorter last segment: 10 frames in segments of 4 -> the third has 2 frames.
    ctx = context(4, 3, None, num_frames=10)
    s = Seg(ctx=ctx, segment_index=2, levels=np.ones((2, 3, 3), dtype=np.int64))
    assert np.array_equal(read(write(s), ctx).levels, s.levels)
    with pytest.raises(BitstreamError, match="size"):
        write(Seg(ctx=ctx, segment_index=2, levels=np.ones((4, 3, 3), dtype=np.int64)))


def test_writer_checks_range_and_type():
    ctx = context(2, 2, None)
    lev = np.zeros((2, 2, 3), dtype=np.int64)
    lev[1, 0, 2] = MAX_LEVEL + 1
    with pytest.raises(BitstreamError, match="out of range"):
        write(Seg(ctx=ctx, levels=lev))
    with pytest.raises(BitstreamError):
        write(Seg(ctx=ctx, levels=np.zeros((2, 2, 3))))            # floats


def test_block_too_small_for_the_contexts():
    s = Seg(ctx=context(2, 2, None), levels=np.zeros((2, 2, 3), dtype=np.int64))
    enc = CabacEncoder(np.full(NUM_CONTEXTS, 64))                   # ctx_base 2 does not fit
    with pytest.raises(BitstreamError, match="context"):
        CODEC.encode(enc, s, s.levels)


def test_tracer_summarises_the_block():
    s = Seg(ctx=context(3, 4, None), levels=np.zeros((3, 4, 3), dtype=np.int64))
    s.levels[1, 2] = [0, -7, 1]
    tracer = SyntaxTracer(BitReader(write(s)))
    demo(tracer, Seg(ctx=s.ctx))
    line = next(x for x in tracer.lines if x.element == "residual_levels")
    assert "2 non-zero in 1 significant bands" in line.value and "max |level| 7" in line.value


def test_lower_neighbours_matches_brute_force():
    rng = np.random.default_rng(3)
    V = 40
    faces = random_faces(rng, V, 90)
    ptr, idx = lower_neighbours(faces, V)
    want = {v: set() for v in range(V)}
    for f in faces.tolist():
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            if a != b:
                want[max(a, b)].add(min(a, b))
    for v in range(V):
        assert idx[ptr[v]:ptr[v + 1]].tolist() == sorted(want[v])
    with pytest.raises(BitstreamError, match="faces"):
        lower_neighbours(np.array([[0, 1, V]]), V)


def test_neighbour_contexts_pay_off_on_smooth_data():
    """Levels correlated across mesh neighbours cost fewer bits with the faces than without."""
    rng = np.random.default_rng(5)
    V, N = 400, 16
    side = 20
    grid = np.arange(V).reshape(side, side)
    faces = np.concatenate([np.stack([grid[:-1, :-1], grid[1:, :-1], grid[:-1, 1:]], -1).reshape(-1, 3),
                            np.stack([grid[1:, 1:], grid[:-1, 1:], grid[1:, :-1]], -1).reshape(-1, 3)])
    active = (rng.random((N, side // 4, side // 4)) < 0.3).repeat(4, 1).repeat(4, 2).reshape(N, V)
    levels = (active[..., None] * rng.integers(1, 3, (N, V, 3))).astype(np.int64)
    sizes = [len(write(Seg(ctx=context(N, V, f), levels=levels))) for f in (faces, None)]
    assert sizes[0] < 0.9 * sizes[1], sizes


def _payload() -> tuple[bytes, Seg]:
    rng = np.random.default_rng(11)
    N, V = 8, 60
    lev = np.round(rng.laplace(scale=3.0, size=(N, V, 3)) / (1 + np.arange(N))[:, None, None]).astype(np.int64)
    s = Seg(ctx=context(N, V, random_faces(rng, V, 100)), levels=lev)
    return write(s), s


def test_every_truncation_raises_a_famc_error():
    data, s = _payload()
    for n in range(len(data)):
        with pytest.raises(FamcError):
            read(data[:n], s.ctx)


def test_corruption_raises_only_famc_errors_and_never_hangs():
    data, s = _payload()
    rng = random.Random(2)
    rejected = 0
    for trial in range(400):
        buf = bytearray(data)
        if trial % 2:
            buf[rng.randrange(1, len(buf))] ^= 1 << rng.randrange(8)
        else:
            i = rng.randrange(1, len(buf))
            buf[i:i + 4] = bytes(rng.randrange(256) for _ in range(4))
        try:
            back = read(bytes(buf), s.ctx)
        except FamcError:
            rejected += 1
        else:
            assert np.abs(back.levels).max() <= MAX_LEVEL
    assert rejected > 300


def test_huge_decoded_level_is_rejected():
    """A remainder decoded beyond 2^20 - 1 names the coefficient (a hand-made block)."""
    codec = ResidualCodec(0)
    enc = CabacEncoder(codec.pre_ctx_state)
    # N = V = 1: band_sig 1, the single vertex is inferred significant, x: sig 1, gt1 1,
    # remainder MAX_LEVEL (|level| = MAX_LEVEL + 2) with order 0, sign 0.
    enc.decision(CTX_BAND_SIG, 1)
    enc.decision(CTX_COEFF_SIG, 1)
    enc.decision(CTX_GT1, 1)
    enc.uegk(MAX_LEVEL, CTX_REM, REM_CTX_PER_CLASS, 0, REM_UCOFF)
    enc.bypass(0)
    dec = CabacDecoder(enc.finish(), pre_ctx_state=codec.pre_ctx_state)
    with pytest.raises(BitstreamError, match=r"coeff_abs_level_minus2\[0\]\[0\]\[0\]"):
        codec.decode(dec, Seg(ctx=context(1, 1, None)))


def test_round_trip_on_a_realistic_block():
    """A segment shaped like chicken (throughput: benchmarks/residuals.py, not a timed test)."""
    rng = np.random.default_rng(0)
    N, V = 64, 3030
    faces = random_faces(rng, V, 6000)
    scale = 2.0 / (1 + np.arange(N))[:, None, None]
    levels = np.round(rng.laplace(size=(N, V, 3)) * scale).astype(np.int64)
    s = Seg(ctx=context(N, V, faces), levels=levels)
    codec = ResidualCodec(0)
    enc = CabacEncoder(codec.pre_ctx_state)
    codec.encode(enc, s, levels)
    data = enc.finish()
    dec = CabacDecoder(data, pre_ctx_state=codec.pre_ctx_state)
    back = codec.decode(dec, s)
    dec.finish()
    assert np.array_equal(back, levels)
