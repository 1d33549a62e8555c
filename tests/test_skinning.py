"""Skinning weights (paper §4.1, eqs. 6–8): influence sets, fit, sparsity, prediction."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from famc.encoder import samples, skinning_fit
from famc.encoder.errors import InputError, OptionError
from famc.encoder.segmentation.stats import affine_transforms, group_stats
from famc.encoder.skinning import (fit_weights, influence_sets,
                                   partition_influences, predict, prediction_error,
                                   quantise_weights, sparsify)
from famc.encoder.skinning_fit import RCOND

def _part_transforms(frames: np.ndarray, labels: np.ndarray) -> np.ndarray:
    K = int(labels.max()) + 1
    return affine_transforms(group_stats(frames[0], frames, labels, K))


def _per_vertex_sq(frames: np.ndarray, pred: np.ndarray) -> np.ndarray:
    return np.sum((frames - pred) ** 2, axis=(0, 2))


def _smooth_chain(h: float = 0.35):
    """The articulated chain re-skinned with linear blend weights across each joint."""
    s = samples.articulated_chain(segments=4, around=8, along=25, frames=30, seed=3)
    bones = _part_transforms(s.frames, s.labels)            # exact: the chain is rigid per bone
    x = s.frames[0][:, 0]
    joint = np.clip(np.round(x), 1, 3)                      # nearest interior joint
    t = np.clip(0.5 + (x - joint) / (2 * h), 0.0, 1.0)      # 0 → bone j−1, 1 → bone j
    idx = np.stack([joint - 1, joint], axis=1).astype(np.int64)
    w = np.stack([1 - t, t], axis=1)
    frames = predict(bones, s.frames[0], idx, w)
    return s, frames, bones, idx, w


# ----------------------------------------------------------------------------- exact models

@pytest.mark.parametrize("name", ["rigid_parts", "affine_parts", "components"])
def test_ground_truth_partition_gives_one_hot(name: str) -> None:
    s = samples.make_sample(name)
    A = _part_transforms(s.frames, s.labels)
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    w = fit_weights(s.frames, s.frames[0], A, inf)
    onehot = np.zeros_like(w)
    onehot[:, 0] = 1.0
    np.testing.assert_allclose(w, onehot, atol=1e-6)
    assert prediction_error(s.frames, predict(A, s.frames[0], inf[0], w)) < 1e-12


def test_true_blend_weights_recovered_from_the_bone_transforms() -> None:
    s, frames, bones, idx, w_true = _smooth_chain()
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    w = fit_weights(frames, frames[0], bones, inf)
    dense_fit = np.zeros((w.shape[0], s.num_parts))
    np.add.at(dense_fit, (np.arange(w.shape[0])[:, None], inf[0]), w)
    dense_true = np.zeros_like(dense_fit)
    np.add.at(dense_true, (np.arange(w.shape[0])[:, None], idx), w_true)
    covered = (dense_true > 0).sum(axis=1) == np.array([
        np.isin(np.flatnonzero(dense_true[v] > 0), inf[0][v][inf[1][v]]).sum()
        for v in range(w.shape[0])])
    assert covered.all()
    np.testing.assert_allclose(dense_fit[covered], dense_true[covered], atol=1e-7)


def test_skinning_improves_on_the_partition_and_never_hurts() -> None:
    s, frames, _, _, _ = _smooth_chain()
    A = _part_transforms(frames, s.labels)
    idx1, _, w1 = partition_influences(s.labels)
    base = predict(A, frames[0], idx1, w1)
    base_v = _per_vertex_sq(frames, base)
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    pred = predict(A, frames[0], inf[0], fit_weights(frames, frames[0], A, inf))
    fit_v = _per_vertex_sq(frames, pred)
    # Least squares over a set containing the one-hot solution: no vertex gets worse.
    assert np.all(fit_v <= base_v * (1 + 1e-9) + 1e-20)
    assert prediction_error(frames, pred) < 0.8 * prediction_error(frames, base)


# ----------------------------------------------------------------------------- batched solve

def _lstsq_reference(frames, X1, A, indices, valid):
    F, V, _ = frames.shape
    xh = np.concatenate([X1, np.ones((V, 1))], axis=1)
    out = np.zeros(indices.shape)
    for v in range(V):
        cols = [np.einsum("fij,j->fi", A[k], xh[v]).ravel() for k in indices[v]]
        P = np.stack(cols, axis=1) * valid[v]
        y = frames[:, v].ravel()
        D, r = P[:, 1:] - P[:, :1], y - P[:, 0]
        D = D * valid[v, 1:]
        a = np.linalg.lstsq(D, r, rcond=RCOND)[0] if D.shape[1] else np.zeros(0)
        out[v] = np.concatenate([[1 - a.sum()], a]) * valid[v]
    return out


@settings(max_examples=30)
@given(seed=st.integers(0, 2 ** 32 - 1), degenerate=st.booleans())
def test_batched_solve_matches_per_vertex_lstsq(seed: int, degenerate: bool) -> None:
    rng = np.random.default_rng(seed)
    F, V, K, L = int(rng.integers(2, 7)), 12, 5, int(rng.integers(1, 5))
    A = rng.normal(size=(K, F, 3, 4))
    if degenerate:
        A[1] = A[0]                                  # two identical transforms
        A[2] = np.eye(3, 4)                          # a part that does not move
    X1 = rng.normal(size=(V, 3))
    frames = rng.normal(size=(F, V, 3))
    frames[0] = X1
    indices = rng.integers(0, K, size=(V, L))
    if degenerate and L > 1:
        indices[: V // 2, 0], indices[: V // 2, 1] = 0, 1
    valid = rng.random((V, L)) < 0.7
    valid[:, 0] = True
    indices = np.where(valid, indices, indices[:, :1])
    w = fit_weights(frames, X1, A, (indices, valid))
    ref = _lstsq_reference(frames, X1, A, indices, valid)
    scale = np.maximum(1.0, np.linalg.norm(ref, axis=1, keepdims=True))
    np.testing.assert_array_less(np.abs(w - ref) / scale, 1e-9)
    assert np.all(w[~valid] == 0.0)


def test_chunked_accumulation_and_prediction_match_one_chunk(monkeypatch) -> None:
    s, frames, _, _, _ = _smooth_chain()
    A = _part_transforms(frames, s.labels)
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    w_one = fit_weights(frames, frames[0], A, inf)
    p_one = predict(A, frames[0], inf[0], w_one)
    monkeypatch.setattr(skinning_fit, "CHUNK_ELEMENTS", 12 * frames.shape[1] * inf[0].shape[1] * 3)
    assert len(list(skinning_fit.frame_chunks(frames.shape[0], frames.shape[1],
                                              inf[0].shape[1]))) == 10
    w_many = fit_weights(frames, frames[0], A, inf)
    np.testing.assert_allclose(w_many, w_one, rtol=0, atol=1e-12)
    np.testing.assert_allclose(predict(A, frames[0], inf[0], w_many), p_one, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- influence sets

def _brute_sets(faces, labels, K):
    V = labels.size
    nbr = [set() for _ in range(V)]
    for a, b, c in faces:
        for p, q in ((a, b), (b, c), (c, a)):
            if p != q:
                nbr[p].add(q)
                nbr[q].add(p)
    adj = [set() for _ in range(K)]
    for p in range(V):
        for q in nbr[p]:
            adj[labels[p]].add(labels[q])
    return [{labels[v]} | adj[labels[v]] for v in range(V)]


def test_influence_sets_match_brute_force() -> None:
    rng = np.random.default_rng(7)
    _, faces = samples.uv_sphere(6, 10)
    V = int(faces.max()) + 2                             # the last vertex is isolated
    K = 6
    labels = rng.integers(0, K - 1, size=V)
    labels[V - 1] = K - 1                                # a part of one isolated vertex
    indices, valid = influence_sets(faces, labels, K)
    expect = _brute_sets(faces, labels, K)
    assert indices.shape == valid.shape and indices.shape[1] == max(len(e) for e in expect)
    assert np.all(indices[:, 0] == labels) and valid[:, 0].all()
    assert np.all(indices[~valid] == np.broadcast_to(labels[:, None], indices.shape)[~valid])
    for v in range(V):
        got = indices[v][valid[v]]
        assert len(set(got.tolist())) == got.size and set(got.tolist()) == expect[v]
        assert np.all(np.diff(got[1:]) > 0)
    assert valid[V - 1].sum() == 1


def test_influence_sets_without_faces_and_bad_input() -> None:
    labels = np.array([0, 1, 1, 2])
    indices, valid = influence_sets(np.zeros((0, 3), dtype=np.int64), labels, 3)
    assert indices.shape == (4, 1) and valid.all() and np.all(indices[:, 0] == labels)
    with pytest.raises(InputError):
        influence_sets(np.zeros((0, 3), dtype=np.int64), labels, 2)
    with pytest.raises(InputError):
        influence_sets(np.array([[0, 1, 9]]), labels, 3)


# ----------------------------------------------------------------------------- sparsity, quantisation

def test_sparsify_is_monotone_and_reaches_the_partition() -> None:
    s, frames, _, _, _ = _smooth_chain()
    A = _part_transforms(frames, s.labels)
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    prev = None
    for m in range(1, inf[0].shape[1] + 1):
        idx, val, w = sparsify(frames, frames[0], A, inf, m)
        assert idx.shape[1] <= m and np.all(val.sum(axis=1) <= m) and np.all(idx[:, 0] == s.labels)
        np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
        err = _per_vertex_sq(frames, predict(A, frames[0], idx, w))
        if prev is None:
            one = partition_influences(s.labels)
            np.testing.assert_allclose(err, _per_vertex_sq(frames, predict(A, frames[0], one[0],
                                                                           one[2])), rtol=1e-12)
        else:
            assert np.all(err <= prev * (1 + 1e-9) + 1e-20)
        prev = err
    full = _per_vertex_sq(frames, predict(A, frames[0], inf[0], fit_weights(frames, frames[0], A, inf)))
    np.testing.assert_allclose(prev, full, rtol=1e-9, atol=1e-20)


def test_sparsify_threshold_drops_useless_influences() -> None:
    s = samples.rigid_parts()
    A = _part_transforms(s.frames, s.labels)
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    idx, val, w = sparsify(s.frames, s.frames[0], A, inf, 8, min_gain=1e-6)
    assert idx.shape[1] == 1 and np.all(w[:, 0] == 1.0)


@pytest.mark.parametrize("bits", [4, 8, 12])
def test_quantised_weights_keep_the_affine_constraint(bits: int) -> None:
    rng = np.random.default_rng(bits)
    w = rng.uniform(-0.5, 1.5, size=(50, 3))
    valid = rng.random((50, 3)) < 0.6
    valid[:, 0] = True
    q = quantise_weights(w, valid, bits)
    assert np.all(q.sum(axis=1) == 1.0) and np.all(q[~valid] == 0.0)
    assert np.all(np.abs(q[:, 1:] - w[:, 1:])[valid[:, 1:]] <= 2.0 ** -(bits + 1))


def test_fit_rejects_inconsistent_inputs() -> None:
    s = samples.rigid_parts()
    A = _part_transforms(s.frames, s.labels)
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    with pytest.raises(InputError):
        fit_weights(s.frames, s.frames[0][:-1], A, inf)
    with pytest.raises(InputError):
        fit_weights(s.frames, s.frames[0], A[:, :-1], inf)
    with pytest.raises(InputError):
        fit_weights(s.frames, s.frames[0], A[:1], inf)
    bad = inf[1].copy()
    bad[0, 0] = False
    with pytest.raises(InputError):
        fit_weights(s.frames, s.frames[0], A, (inf[0], bad))
    with pytest.raises(OptionError):
        sparsify(s.frames, s.frames[0], A, inf, 0)


def test_real_sequence_skinning_beats_partition() -> None:
    from conftest import shared_sequence

    from famc.encoder.formats import read_animation
    from famc.encoder.segmentation import segment
    obj, pc2 = shared_sequence("horse-gallop")
    anim = read_animation(obj, pc2)
    frames = anim.frames.astype(np.float64)[:16]
    seg = segment(frames, anim.faces, 0.003)
    one = partition_influences(seg.labels)
    base = prediction_error(frames, predict(seg.transforms, frames[0], one[0], one[2]))
    inf = influence_sets(anim.faces, seg.labels, seg.num_parts)
    idx, val, w = sparsify(frames, frames[0], seg.transforms, inf, 3)
    err = prediction_error(frames, predict(seg.transforms, frames[0], idx, w))
    assert err < base and abs(base - seg.error) < 1e-6


def test_pruning_keeps_the_best_single_candidates() -> None:
    from famc.encoder.skinning import prune_influences
    s, frames, _, _, _ = _smooth_chain()
    A = _part_transforms(frames, s.labels)
    inf = influence_sets(s.faces, s.labels, s.num_parts)
    idx, val = prune_influences(frames, frames[0], A, inf, keep=1)
    assert idx.shape[1] <= 2 and np.all(idx[:, 0] == s.labels) and np.all(val[:, 0])
    # Each vertex keeps a candidate of its own set; the pruned fit lies between the
    # partition alone and the fit over the whole set.
    assert np.all([j in set(inf[0][v][inf[1][v]]) for v, j in enumerate(idx[:, -1])])
    pruned = _per_vertex_sq(frames, predict(A, frames[0], idx, fit_weights(frames, frames[0], A, (idx, val))))
    full = _per_vertex_sq(frames, predict(A, frames[0], inf[0], fit_weights(frames, frames[0], A, inf)))
    one = partition_influences(s.labels)
    alone = _per_vertex_sq(frames, predict(A, frames[0], one[0], one[2]))
    assert np.all(pruned <= alone * (1 + 1e-9) + 1e-20) and np.all(full <= pruned * (1 + 1e-9) + 1e-20)
    assert pruned.sum() < alone.sum()
    assert prune_influences(frames, frames[0], A, inf, keep=8)[0] is not None
