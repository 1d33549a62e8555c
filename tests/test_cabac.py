"""CABAC engine (docs/cabac.md 9.2-9.4): tables, bit-exactness against the spec
transcription of tests/cabac_reference.py, termination checks, overflow retry,
robustness to truncated and corrupted blocks."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numba import njit

from cabac_reference import RefDecoder, RefEncoder
from famc.bitstream.cabac import CabacDecoder, CabacEncoder, engine as en, tables as tb
from famc.bitstream.errors import BitstreamError, TruncatedError

SETTINGS = settings(max_examples=80, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

KIND = {"d": 0, "b": 1, "t": 2}


# ---- kernels: the engine called from compiled loops, as bulk coders will do -----------
# (not cached: a cached kernel embeds the engine code it was compiled with)

@njit
def _encode_kernel(es, out, ctx, kind, ctx_idx, val):
    for i in range(kind.shape[0]):
        if kind[i] == 0:
            en.enc_decision(es, out, ctx, ctx_idx[i], val[i])
        elif kind[i] == 1:
            en.enc_bypass(es, out, val[i])
        else:
            en.enc_terminate(es, out, val[i])
    return en.enc_finish(es, out)


@njit
def _decode_kernel(ds, data, ctx, kind, ctx_idx, dec):
    for i in range(kind.shape[0]):
        if kind[i] == 0:
            dec[i] = en.dec_decision(ds, data, ctx, ctx_idx[i])
        elif kind[i] == 1:
            dec[i] = en.dec_bypass(ds, data)
        else:
            dec[i] = en.dec_terminate(ds, data)
    return en.dec_finish(ds, data)


def _arrays(bins):
    kind = np.array([KIND[b[0]] for b in bins], dtype=np.int64)
    ctx_idx = np.array([b[1] if b[0] == "d" else 0 for b in bins], dtype=np.int64)
    val = np.array([b[-1] for b in bins], dtype=np.int64)
    return kind, ctx_idx, val


def encode_numba(bins, pre, capacity=1 << 16):
    es, ctx = en.new_encoder_state(), en.init_contexts(pre)
    out = np.zeros(capacity, dtype=np.uint8)
    n = _encode_kernel(es, out, ctx, *_arrays(bins))
    return out, int(n), es


def decode_numba(data, bins, pre):
    ds, ctx = en.new_decoder_state(), en.init_contexts(pre)
    arr = np.frombuffer(data, dtype=np.uint8)
    en.dec_init(ds, arr, 0, arr.shape[0])
    kind, ctx_idx, _ = _arrays(bins)
    dec = np.zeros(len(bins), dtype=np.int64)
    status = _decode_kernel(ds, arr, ctx, kind, ctx_idx, dec)
    return dec, int(status), ds


# ---- strategies ----------------------------------------------------------------------

@st.composite
def bin_sequences(draw, max_bins=1500):
    """Context states, then a mix of decisions (skewed per context), bypass, terminate 0."""
    n_ctx = draw(st.integers(1, 12))
    pre = draw(st.lists(st.integers(1, 126), min_size=n_ctx, max_size=n_ctx))
    p_one = draw(st.lists(st.sampled_from([0.01, 0.05, 0.2, 0.5, 0.8, 0.97]),
                          min_size=n_ctx, max_size=n_ctx))
    seed = draw(st.integers(0, 2**32 - 1))
    # Long sequences matter: carries through held-back 0xFF bytes need a few hundred bins.
    n = draw(st.one_of(st.integers(0, 30), st.sampled_from([max_bins // 3, max_bins]),
                       st.integers(0, max_bins)))
    p_bypass = draw(st.sampled_from([0.0, 0.15, 0.6, 1.0]))
    rng = np.random.default_rng(seed)
    bins = []
    for _ in range(n):
        u = rng.random()
        if u < 0.02:
            bins.append(("t", 0))
        elif u < 0.02 + p_bypass:
            bins.append(("b", int(rng.integers(2))))
        else:
            c = int(rng.integers(n_ctx))
            bins.append(("d", c, int(rng.random() < p_one[c])))
    return np.array(pre, dtype=np.int64), bins


# ---- tables (9.2.2) -------------------------------------------------------------------

def test_table_shapes_and_known_rows():
    assert tb.RANGE_TAB_LPS.shape == (64, 4) and tb.RANGE_TAB_LPS.dtype == np.uint8
    assert tb.TRANS_IDX_LPS.shape == tb.TRANS_IDX_MPS.shape == (64,)
    assert tb.RANGE_TAB_LPS[0].tolist() == [128, 176, 208, 240]
    assert tb.RANGE_TAB_LPS[5].tolist() == [111, 135, 160, 185]
    assert tb.RANGE_TAB_LPS[12].tolist() == [77, 94, 111, 128]
    assert tb.RANGE_TAB_LPS[62].tolist() == [6, 7, 8, 9]
    assert tb.RANGE_TAB_LPS[63].tolist() == [2, 2, 2, 2]
    assert tb.TRANS_IDX_MPS[62] == 62 and tb.TRANS_IDX_MPS[63] == 63
    assert tb.TRANS_IDX_MPS[:62].tolist() == list(range(1, 63))
    assert tb.TRANS_IDX_LPS[0] == 0 and tb.TRANS_IDX_LPS[63] == 63
    assert tb.TRANS_IDX_LPS[:16].tolist() == [0, 0, 1, 2, 2, 4, 4, 5, 6, 7, 8, 9, 9, 11, 11, 12]
    assert tb.TRANS_IDX_LPS[48:63].tolist() == [33, 33, 34, 34, 35, 35, 35, 36, 36, 36, 37,
                                                37, 37, 38, 38]
    # Regression sums of the whole tables (H.264 Tables 9-44 / 9-45).
    assert int(tb.RANGE_TAB_LPS.astype(np.int64).sum()) == 14514
    assert int(tb.TRANS_IDX_LPS.astype(np.int64).sum()) == 1442


def test_table_monotonicity():
    r = tb.RANGE_TAB_LPS[:63].astype(np.int64)
    assert np.all(np.diff(r, axis=0) <= 0), "LPS range must shrink as the state grows"
    assert np.all(np.diff(r, axis=1) > 0), "LPS range must grow with codIRange"
    lps = tb.TRANS_IDX_LPS[:63].astype(np.int64)
    assert np.all(np.diff(lps) >= 0) and np.all(lps[1:] < np.arange(1, 63))
    # Each LPS range is about p_LPS(state) * codIRange: p_LPS falls geometrically
    # from 0.5 to 0.01875 (H.264 9.3.3.2.1.1).
    alpha = (0.01875 / 0.5) ** (1 / 63)
    p = 0.5 * alpha ** np.arange(63)
    mid = np.array([288, 352, 416, 480])
    assert np.all(np.abs(r / (p[:, None] * mid) - 1) < 0.15)


def test_packed_tables_follow_the_base_tables():
    for packed in range(128):
        s, m = packed >> 1, packed & 1
        for q in range(4):
            assert tb.PACKED_RANGE_LPS[packed * 4 + q] == tb.RANGE_TAB_LPS[s, q]
        assert tb.PACKED_NEXT_MPS[packed] == (tb.TRANS_IDX_MPS[s] << 1) | m
        swapped = 1 - m if s == 0 else m
        assert tb.PACKED_NEXT_LPS[packed] == (tb.TRANS_IDX_LPS[s] << 1) | swapped
    for r in range(4, 256):
        assert 256 <= (r << int(tb.RENORM_SHIFT[r >> 3])) < 512, r


def test_docs_tables_match_the_code():
    """docs/cabac.md Tables 9-1 and 9-2 state exactly the tables of the code."""
    doc = Path(__file__).resolve().parent.parent / "docs" / "cabac.md"
    if not doc.is_file():
        pytest.skip("docs/cabac.md not found")
    text = doc.read_text(encoding="utf-8")
    t1 = text.split("**Table 9-1")[1].split("**Table 9-2")[0]
    rows = [[int(x) for x in line.strip("|").replace("| |", "|").split("|")]
            for line in t1.splitlines() if re.match(r"\| \d", line)]
    lps = np.zeros((64, 4), dtype=np.int64)
    for r in rows:
        lps[r[0]], lps[r[5]] = r[1:5], r[6:10]
    assert np.array_equal(lps, tb.RANGE_TAB_LPS)
    t2 = text.split("**Table 9-2")[1].split("## 9.3")[0]
    def row(name):
        return [int(x) for line in t2.splitlines() if line.startswith(f"| {name} |")
                for x in line.strip("|").split("|")[1:]]
    assert row("pStateIdx") == list(range(64))
    assert row("transIdxLPS") == tb.TRANS_IDX_LPS.tolist()
    assert row("transIdxMPS") == tb.TRANS_IDX_MPS.tolist()


# ---- context initialisation (9.2.1) ---------------------------------------------------

def test_init_contexts_mapping():
    ctx = en.init_contexts(np.array([1, 63, 64, 126, 20]))
    assert ctx.dtype == np.uint8
    assert [(c >> 1, c & 1) for c in ctx.tolist()] == [(62, 0), (0, 0), (0, 1), (62, 1), (43, 0)]


@pytest.mark.parametrize("bad", [[0], [127], [64, -3], [[64]], [64.0]])
def test_init_contexts_rejects(bad):
    with pytest.raises(BitstreamError, match="preCtxState"):
        en.init_contexts(np.array(bad))


# ---- bit-exactness against the spec transcription -----------------------------------

@SETTINGS
@given(bin_sequences())
def test_engine_matches_reference(case):
    pre, bins = case
    ref = RefEncoder(pre)
    ref.code(bins)
    expected = ref.finish()
    out, n, es = encode_numba(bins, pre)
    assert out[:n].tobytes() == expected
    assert not es[en.E_OVERFLOW] and es[en.E_BINS] == len(bins) + 1

    dec, status, ds = decode_numba(expected, bins, pre)
    assert status == 0, en.DECODER_ERRORS.get(status)
    assert dec.tolist() == [b[-1] for b in bins]
    assert ds[en.D_OVERREAD] == 0 and ds[en.D_BINS] == len(bins) + 1
    refdec = RefDecoder(expected, pre)
    assert refdec.decode_like(bins) == bins and refdec.terminate() == 1
    # The reference decoder read exactly up to the stop bit; the engine then read the
    # padding up to the end of the block.
    assert refdec.pos <= ds[en.D_POS] == 8 * len(expected) < refdec.pos + 8


def test_long_sequences_match_reference():
    """Long bypass-heavy and skewed blocks: carries through runs of 0xFF bytes occur."""
    for seed, p_bypass in ((0, 0.5), (1, 0.9), (2, 0.15)):
        rng = np.random.default_rng(seed)
        n = 6000
        u = rng.random(n)
        c = rng.integers(0, 4, n)
        bins = [("b", int(rng.integers(2))) if u[i] < p_bypass else
                ("d", int(c[i]), int(rng.random() < (0.03, 0.3, 0.5, 0.9)[c[i]]))
                for i in range(n)]
        pre = np.array([120, 64, 30, 5])
        ref = RefEncoder(pre)
        ref.code(bins)
        out, nbytes, _ = encode_numba(bins, pre)
        assert out[:nbytes].tobytes() == ref.finish()
        dec, status, _ = decode_numba(out[:nbytes].tobytes(), bins, pre)
        assert status == 0 and dec.tolist() == [b[-1] for b in bins]


@SETTINGS
@given(bin_sequences(max_bins=300))
def test_python_classes_match_kernels(case):
    pre, bins = case
    enc = CabacEncoder(pre, capacity=16)
    for b in bins:
        if b[0] == "d":
            enc.decision(b[1], b[2])
        elif b[0] == "b":
            enc.bypass(b[1])
        else:
            enc.terminate(b[1])
    estimate = enc.bit_estimate()
    data = enc.finish()
    out, n, _ = encode_numba(bins, pre)
    assert data == out[:n].tobytes()
    assert len(data) == (estimate + 7) // 8 and data[-1] != 0  # the stop bit is in the last byte
    dec = CabacDecoder(data, pre_ctx_state=pre)
    got = [(b[0], b[1], dec.decision(b[1])) if b[0] == "d" else
           (b[0], dec.bypass() if b[0] == "b" else dec.terminate()) for b in bins]
    assert got == bins
    dec.finish()
    with pytest.raises(BitstreamError, match="after the end"):
        dec.bypass()


def test_block_inside_a_larger_buffer():
    pre = np.array([64, 30, 100])
    bins = [("d", i % 3, (i * 7) % 5 == 0) for i in range(500)] + [("b", i & 1) for i in range(50)]
    bins = [(b[0], b[1], int(b[2])) if b[0] == "d" else b for b in bins]
    ref = RefEncoder(pre)
    ref.code(bins)
    block = ref.finish()
    buf = b"\xa5" * 7 + block + b"\xff" * 5
    dec = CabacDecoder(buf, 7, 7 + len(block), pre_ctx_state=pre)
    assert RefDecoder(block, pre).decode_like(bins) == [
        (b[0], b[1], dec.decision(b[1])) if b[0] == "d" else (b[0], dec.bypass()) for b in bins]
    dec.finish()
    assert dec.bitpos == 8 * (7 + len(block))


def test_empty_block_and_explicit_terminate():
    pre = np.array([64])
    enc = CabacEncoder(pre)
    data = enc.finish()
    assert data == RefEncoder(pre).finish() and len(data) == 2
    CabacDecoder(data, pre_ctx_state=pre).finish()
    enc = CabacEncoder(pre)
    enc.bypass(1)
    enc.terminate(1)
    with pytest.raises(BitstreamError, match="after the end"):
        enc.bypass(0)
    data = enc.finish()
    dec = CabacDecoder(data, pre_ctx_state=pre)
    assert dec.bypass() == 1 and dec.terminate() == 1
    dec.finish()


# ---- overflow and retry ---------------------------------------------------------------

@SETTINGS
@given(bin_sequences(max_bins=400), st.integers(0, 40))
def test_overflow_then_exact_retry(case, capacity):
    pre, bins = case
    full, n, _ = encode_numba(bins, pre)
    small, n_small, es = encode_numba(bins, pre, capacity=capacity)
    assert n_small == n
    assert bool(es[en.E_OVERFLOW]) == (n > capacity)
    kept = min(n, capacity)
    assert small[:kept].tobytes() == full[:kept].tobytes()
    exact, n_exact, es = encode_numba(bins, pre, capacity=n)
    assert not es[en.E_OVERFLOW] and exact[:n_exact].tobytes() == full[:n].tobytes()


@njit
def _bulk_kernel(es, out, ctx, count):
    for i in range(count):
        en.enc_decision(es, out, ctx, i % 2, (i % 3) == 0)
        en.enc_bypass(es, out, (i * 5) % 7 > 3)
    return count


@njit
def _bulk_decode(ds, data, ctx, count):
    errors = 0
    for i in range(count):
        errors += en.dec_decision(ds, data, ctx, i % 2) != ((i % 3) == 0)
        errors += en.dec_bypass(ds, data) != ((i * 5) % 7 > 3)
    return errors


def test_encoder_run_retries_a_kernel():
    pre = np.array([64, 64])
    enc = CabacEncoder(pre, capacity=16)
    enc.fl(5, 3)
    assert enc.run(_bulk_kernel, 5000) == 5000
    enc.fl(6, 3)
    data = enc.finish()
    assert len(data) > 16
    ref = RefEncoder(pre)
    ref.code([("b", b) for b in (1, 0, 1)])
    for i in range(5000):
        ref.code([("d", i % 2, int(i % 3 == 0)), ("b", int((i * 5) % 7 > 3))])
    ref.code([("b", b) for b in (1, 1, 0)])
    assert data == ref.finish()
    dec = CabacDecoder(data, pre_ctx_state=pre)
    assert dec.fl(3) == 5
    assert dec.run(_bulk_decode, 5000) == 0
    assert dec.fl(3) == 6
    dec.finish()
    with pytest.raises(TruncatedError):
        CabacDecoder(data[:len(data) // 2], pre_ctx_state=pre).run(_bulk_decode, 5000)


# ---- termination checks and bad blocks (9.3.6) ----------------------------------------

def _sample_block():
    pre = np.array([64, 10, 120, 80])
    enc = CabacEncoder(pre)
    rng = np.random.default_rng(7)
    for i in range(400):
        enc.uegk(int(rng.integers(-40, 40)), 0, 3, 0, 6, True)
        enc.decision(3, int(rng.random() < 0.1))
        enc.fl(int(rng.integers(16)), 4)
    return pre, enc.finish()


def _decode_sample(pre, data):
    dec = CabacDecoder(data, pre_ctx_state=pre)
    for _ in range(400):
        dec.uegk(0, 3, 0, 6, True)
        dec.decision(3)
        dec.fl(4)
    dec.finish()


def test_every_truncation_is_detected():
    pre, data = _sample_block()
    _decode_sample(pre, data)
    for n in range(len(data)):
        with pytest.raises(BitstreamError):
            _decode_sample(pre, data[:n])


def test_trailing_bytes_and_padding_are_detected():
    pre, data = _sample_block()
    with pytest.raises(BitstreamError, match="ends before the end of the block"):
        _decode_sample(pre, data + b"\x00")
    last = data[-1]
    low_zero = (last & -last).bit_length() - 1          # position of the stop bit
    if low_zero > 0:
        with pytest.raises(BitstreamError, match="padding"):
            _decode_sample(pre, data[:-1] + bytes([last | 1]))


def test_corruption_raises_bitstream_errors_only():
    pre, data = _sample_block()
    rng = np.random.default_rng(11)
    detected = 0
    trials = 200
    for t in range(trials):
        buf = bytearray(data)
        if t % 2:
            pos = int(rng.integers(8 * len(buf)))
            buf[pos >> 3] ^= 0x80 >> (pos & 7)
        else:
            a = int(rng.integers(len(buf)))
            buf[a:a + 4] = rng.integers(0, 256, 4, dtype=np.uint8).tobytes()[:len(buf) - a]
        if bytes(buf) == data:
            continue
        try:
            _decode_sample(pre, bytes(buf))
        except BitstreamError:
            detected += 1
    assert detected >= 0.95 * trials


@SETTINGS
@given(st.binary(min_size=0, max_size=64), st.lists(st.sampled_from("dbtu"), max_size=200))
def test_garbage_never_crashes(data, ops):
    pre = np.array([64, 3, 120])
    try:
        dec = CabacDecoder(data, pre_ctx_state=pre)
        for op in ops:
            if op == "d":
                dec.decision(1)
            elif op == "b":
                dec.bypass()
            elif op == "u":
                dec.uegk(0, 2, 0, 4, True)
            elif dec.terminate():
                break
        dec.finish()
    except BitstreamError:
        pass


def test_decoder_rejects_bad_ranges_and_init():
    pre = np.array([64])
    with pytest.raises(BitstreamError, match="outside the data"):
        CabacDecoder(b"\x00\x00", 1, 3, pre_ctx_state=pre)
    with pytest.raises(TruncatedError):
        CabacDecoder(b"", pre_ctx_state=pre)
    with pytest.raises(BitstreamError, match="510 or 511"):
        CabacDecoder(b"\xff\x80", pre_ctx_state=pre)
    ds = en.new_decoder_state()
    data = np.zeros(4, dtype=np.uint8)
    en.dec_init(ds, data, 3, 9)  # the compiled function clamps instead of indexing out
    assert ds[en.D_ERR] == en.DERR_RANGE and ds[en.D_END] == ds[en.D_START] == 24
    for _ in range(100):
        en.dec_bypass(ds, data)
    assert ds[en.D_OVERREAD] == 109


def test_bad_arguments_raise_bitstream_errors():
    enc = CabacEncoder(np.array([64, 64]))
    with pytest.raises(BitstreamError, match="context index"):
        enc.decision(2, 0, element="foo")
    with pytest.raises(BitstreamError, match="element foo"):
        enc.decision(-1, 0, element="foo")
    with pytest.raises(BitstreamError, match="bin"):
        enc.bypass(2)
    dec = CabacDecoder(enc.finish(), pre_ctx_state=np.array([64, 64]))
    with pytest.raises(BitstreamError, match="context"):
        dec.tu(1, 2, 5)


def test_jitcache_refresh_drops_stale_files(tmp_path):
    from famc.bitstream.cabac import jitcache
    src = tmp_path / "engine.py"
    src.write_text("x = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    files = [cache / "engine.enc_init-10.py311.nbi", cache / "engine.enc_init-10.py311.1.nbc",
             cache / "other.kernel-3.py311.nbi"]
    for f in files:
        f.write_bytes(b"")
    assert jitcache.refresh(cache, [src])           # no stamp yet: the files may be stale
    assert not files[0].exists() and files[2].exists()
    for f in files:
        f.write_bytes(b"")
    assert not jitcache.refresh(cache, [src])       # unchanged sources: files kept
    assert all(f.exists() for f in files)
    src.write_text("x = 2\n")
    assert jitcache.refresh(cache, [src])           # changed: this module's files go
    assert not files[0].exists() and not files[1].exists() and files[2].exists()
    assert jitcache.package_cache_dir() is not None
