"""MESH unit (docs/mesh.md): faces and first frame, round trips, recipe, robustness."""
from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import shared_sequence
from famc.bitstream import mesh_kernels as mk
from famc.bitstream.errors import BitstreamError, FamcError
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.mesh import MeshPayload
from famc.bitstream.process import float32_from_bits
from famc.bitstream.stream import DecodingContext, read_payload, write_payload
from famc.bitstream.units import UnitType
from famc.encoder.errors import InputError, OptionError
from famc.encoder.geometry import quantise_first_frame


def _ctx(V: int, T: int) -> DecodingContext:
    return DecodingContext(seq=SequenceHeader(num_vertices=V, num_faces=T))


def _payload(faces, q1, pb, origin=(0, 0, 0), step=0x3F800000) -> MeshPayload:
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    q1 = np.asarray(q1, dtype=np.int64)
    return MeshPayload(ctx=_ctx(q1.shape[0], faces.shape[0]), origin=list(origin), step=step,
                       position_bits=pb, faces=faces, q1=q1)


def write(s: MeshPayload) -> bytes:
    return write_payload(UnitType.MESH, s)


def read(data: bytes, ctx: DecodingContext) -> MeshPayload:
    return read_payload(UnitType.MESH, data, ctx)


def assert_round_trip(s: MeshPayload) -> bytes:
    data = write(s)
    r = read(data, s.ctx)
    assert np.array_equal(r.faces, s.faces) and np.array_equal(r.q1, s.q1)
    assert (r.origin, r.step, r.position_bits) == (list(s.origin), s.step, s.position_bits)
    assert write(r) == data
    return data


# ---- random meshes ----------------------------------------------------------------------

@st.composite
def meshes(draw):
    """Small meshes: grids cut into components, random vertex order, degenerate faces."""
    V = draw(st.integers(1, 40))
    pb = draw(st.integers(1, 18))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["none", "one", "grid", "random", "soup"]))
    if kind == "none" or V < 3:
        faces = np.zeros((0, 3), np.int64)
    elif kind == "one":
        faces = rng.permutation(V)[:3][None]
    elif kind == "grid":
        w = max(2, int(np.sqrt(V)))
        h = V // w
        idx = np.arange(w * h).reshape(h, w)
        a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
        faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                                np.stack([b, d, c], -1).reshape(-1, 3)])
        faces = rng.permutation(V)[faces] if draw(st.booleans()) else faces
        faces = faces[rng.permutation(len(faces))] if draw(st.booleans()) else faces
    else:
        T = draw(st.integers(1, 60))
        faces = rng.integers(0, V, (T, 3))
        if kind == "soup":   # many degenerate faces and repeated edges
            deg = rng.random(T) < 0.3
            faces[deg, 1] = faces[deg, 0]
            faces = np.concatenate([faces, faces[:T // 3]])
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    top = (1 << pb) - 1
    q1 = rng.integers(0, top + 1, (V, 3)) if draw(st.booleans()) else \
        np.clip(np.cumsum(rng.integers(-3, 4, (V, 3)), axis=0) + top // 2, 0, top)
    return _payload(faces, q1, pb)


@settings(max_examples=150)
@given(meshes())
def test_round_trip_random_meshes(s):
    assert_round_trip(s)


def test_round_trip_edge_cases():
    assert_round_trip(_payload(np.zeros((0, 3)), [[5, 6, 7]], 3))                 # V = 1, T = 0
    assert_round_trip(_payload([[2, 0, 1]], [[0, 0, 0], [1, 1, 1], [3, 2, 1]], 2))  # one triangle
    assert_round_trip(_payload([[0, 0, 0], [1, 1, 2], [2, 1, 2]], np.zeros((3, 3)), 1))  # degenerate
    # non-manifold: five faces on one edge, two components, a duplicate face
    faces = [[0, 1, 2], [0, 1, 3], [1, 0, 4], [0, 1, 5], [0, 1, 2], [6, 7, 8], [8, 7, 9]]
    q1 = np.arange(30).reshape(10, 3) % 16
    assert_round_trip(_payload(faces, q1, 4))
    top = (1 << 18) - 1
    assert_round_trip(_payload([[0, 1, 2], [2, 1, 3]], [[0, 0, 0], [top] * 3, [0, top, 0], [top, 0, 0]], 18))
    assert_round_trip(_payload([[0, 1, 2]], np.zeros((3, 3)), 16,
                               origin=(0xFF7FFFFF, 0x80000000, 0x00000001), step=0x7F7FFFFF))


# ---- the prediction recipe ----------------------------------------------------------------

def reference_recipe(faces: np.ndarray, V: int):
    """A straightforward per-vertex reading of 8.1.2 (for the test only)."""
    good = [f for f in faces.tolist() if len(set(f)) == 3]
    opposite: dict[tuple[int, int], int] = {}
    for f in good:
        for j in range(3):
            e = tuple(sorted((f[(j + 1) % 3], f[(j + 2) % 3])))
            opposite[e] = min(opposite.get(e, V), f[j])
    kinds, refs = [], []
    for v in range(V):
        para = []
        for f in good:
            for j in range(3):
                a, b = f[(j + 1) % 3], f[(j + 2) % 3]
                if f[j] == v and a < v and b < v and opposite[tuple(sorted((a, b)))] < v:
                    para.append((a, b, opposite[tuple(sorted((a, b)))]))
        nbrs = sorted({u for f in faces.tolist() for j in range(3) for u in (f[(j + 1) % 3],)
                       if f[j] == v and u < v} |
                      {f[j] for f in faces.tolist() for j in range(3) if f[(j + 1) % 3] == v and f[j] < v})
        if para:
            kinds.append(mk.KIND_PARA)
            refs.append(sorted(para))
        elif nbrs:
            kinds.append(mk.KIND_MEAN)
            refs.append(nbrs)
        elif v > 0:
            kinds.append(mk.KIND_PREV)
            refs.append([v - 1])
        else:
            kinds.append(mk.KIND_CONST)
            refs.append([])
    return kinds, refs


@settings(max_examples=80)
@given(meshes())
def test_recipe_matches_reference(s):
    V = s.q1.shape[0]
    r = mk.prediction_recipe(s.faces, V)
    kinds, refs = reference_recipe(s.faces, V)
    assert r.kind.tolist() == kinds
    for v in range(V):
        got = r.refs[r.ptr[v]:r.ptr[v + 1]].tolist()
        assert all(u < v for u in got)
        if kinds[v] == mk.KIND_PARA:
            got = sorted(tuple(got[i:i + 3]) for i in range(0, len(got), 3))
        assert got == refs[v], v


def test_parallelogram_prediction_is_exact_on_a_flat_grid():
    """A regular grid is predicted without residual except its first row and column."""
    w = 12
    idx = np.arange(w * w).reshape(w, w)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    q1 = np.stack([idx % w * 100, idx // w * 100, np.full_like(idx, 7)], -1).reshape(-1, 3) + 1000
    r = mk.prediction_recipe(faces, w * w)
    assert (r.kind[w + 1:] == mk.KIND_PARA).sum() >= (w - 1) * (w - 1) - w
    base = 8 * len(write(_payload(faces, np.zeros_like(q1), 14)))   # faces + 3 bins a vertex
    grid = 8 * len(write(_payload(faces, q1, 14))) - base
    noisy = q1 + np.random.default_rng(1).integers(-40, 41, q1.shape)
    assert grid < (8 * len(write(_payload(faces, noisy, 14))) - base) / 4


# ---- validation and robustness ------------------------------------------------------------

def test_writer_rejects_bad_payloads():
    good = _payload([[0, 1, 2]], np.zeros((3, 3)), 4)
    for change, element in ((dict(faces=np.array([[0, 1, 3]])), "mesh_faces"),
                            (dict(faces=np.array([[0, 1, 2], [0, 1, 2]])), "mesh_faces"),
                            (dict(q1=np.full((3, 3), 16)), "mesh_first_frame"),
                            (dict(q1=np.zeros((2, 3), np.int64)), "mesh_first_frame"),
                            (dict(origin=[0, 0x7F800000, 0]), "origin[1]"),
                            (dict(step=0), "step"), (dict(step=0x7F800000), "step"),
                            (dict(position_bits=19), "position_bits")):
        bad = MeshPayload(**{**good.__dict__, **change})
        with pytest.raises(BitstreamError, match=element.replace("[", r"\[").replace("]", r"\]")):
            write(bad)
    with pytest.raises(BitstreamError, match="sequence header"):
        write(MeshPayload())


def _sample_mesh() -> MeshPayload:
    rng = np.random.default_rng(3)
    w = 9
    idx = np.arange(w * w).reshape(w, w)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    q1 = np.stack([idx % w * 50, idx // w * 50, 3 * (idx % 5)], -1).reshape(-1, 3) + rng.integers(0, 9, (w * w, 3))
    return _payload(faces, q1, 12)


def test_truncations_raise_famc_errors():
    s = _sample_mesh()
    data = write(s)
    for n in range(len(data)):
        with pytest.raises(FamcError):
            read(data[:n], s.ctx)


def test_corruptions_raise_only_famc_errors():
    s = _sample_mesh()
    data = write(s)
    rng = random.Random(11)
    rejected = 0
    for i in range(400):
        buf = bytearray(data)
        if i % 2:
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        else:
            p = rng.randrange(len(buf))
            buf[p:p + 4] = bytes(rng.randrange(256) for _ in range(4))
        try:
            r = read(bytes(buf[:len(data)]), s.ctx)
        except FamcError:
            rejected += 1
            continue
        assert r.faces.min() >= 0 and r.faces.max() < 81 and r.q1.max() < 4096 and r.q1.min() >= 0
    assert rejected > 300


def test_decoder_rejects_an_out_of_range_index_by_name():
    """A stream coded for V = 4 read with V = 3 leaves the index range: BitstreamError, not IndexError."""
    s = _payload([[0, 1, 2], [3, 2, 1]], np.zeros((4, 3)), 4)
    data = write(s)
    s3 = DecodingContext(seq=SequenceHeader(num_vertices=3, num_faces=2))
    with pytest.raises(BitstreamError, match="mesh_faces|mesh_first_frame|CABAC"):
        read(data, s3)


# ---- quantisation helper ------------------------------------------------------------------

def test_quantise_first_frame():
    X = np.array([[0.0, 1.0, -2.0], [4.0, 3.0, -2.0], [1.0, 1.5, 0.0]])
    origin, step, q1 = quantise_first_frame(X, 12)
    o = np.array([float32_from_bits(b) for b in origin])
    st_ = float32_from_bits(step)
    assert np.array_equal(o, [0.0, 1.0, -2.0]) and st_ == np.float32(4.0 / 4095)
    assert q1.min() == 0 and q1.max() == 4095 and q1.dtype == np.int64
    assert np.abs(o + q1 * st_ - X).max() <= st_ / 2 + 1e-6
    _, step1, q = quantise_first_frame(X[:1], 5)
    assert float32_from_bits(step1) == 1.0 and not q.any()
    with pytest.raises(OptionError):
        quantise_first_frame(X, 19)
    with pytest.raises(InputError):
        quantise_first_frame(np.array([[np.nan, 0, 0]]), 12)


# ---- the real sequences -------------------------------------------------------------------

@pytest.mark.parametrize("name", ["chicken", "horse-gallop"])
def test_real_sequences_round_trip(name):
    from famc.encoder.formats.obj import read_obj
    obj, _ = shared_sequence(name)
    X, faces = read_obj(obj)
    origin, step, q1 = quantise_first_frame(X, 14)
    data = assert_round_trip(_payload(faces, q1, 14, origin, step))
    # Far below raw indices (3 log2 V bits a face) plus raw coordinates (3 x 14 bits a vertex).
    assert 8 * len(data) < 0.6 * (faces.shape[0] * 3 * np.log2(X.shape[0]) + 42 * X.shape[0])
