"""Segmentation of many components: the incremental part removal and loose pieces (issue 11.4).

The removal keeps its error table, best parts and removal gains up to date
incrementally; these tests check them against from-scratch recomputations
and against a plain dense implementation of the same algorithm.
"""
from __future__ import annotations

import numpy as np
import pytest

from famc.encoder.samples import make_sample
from famc.encoder.segmentation import segment
from famc.encoder.segmentation.errortable import ErrorTable
from famc.encoder.segmentation.loose import loose_edges
from famc.encoder.segmentation.merging import (Motion, build_partition, error_rows, few_error_rows,
                                               removal_gains)
from famc.encoder.segmentation.removal import Removal, remove_parts
from famc.encoder.segmentation.stats import group_stats, residual
from test_segmentation import adjusted_rand_index


def _rigid(rng: np.random.Generator, frames: int) -> np.ndarray:
    """(F, 3, 4) smooth random rigid motions, identity at frame 1."""
    t = np.linspace(0.0, 1.0, frames)[:, None]
    w = rng.normal(size=3) * np.sin(2.0 * t)                  # (F, 3) rotation vectors
    angle = np.linalg.norm(w, axis=1)[:, None, None]
    k = w / np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-300)
    K = np.zeros((frames, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K -= K.transpose(0, 2, 1)
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    T = rng.normal(scale=0.3, size=3) * np.sin(3.0 * t)
    return np.concatenate([R, T[:, :, None]], axis=2)


def soup(groups: int, per_group: int, frames: int = 6, seed: int = 0,
         noise: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Disjoint triangles scattered in a box; the triangles of a group share one
    rigid motion.  Returns frames, faces and the group of every vertex."""
    rng = np.random.default_rng(seed)
    T = groups * per_group
    centre = rng.uniform(0.0, 2.0, size=(T, 1, 3))
    x = (centre + rng.normal(scale=0.05, size=(T, 3, 3))).reshape(-1, 3)
    group = np.repeat(rng.permutation(np.arange(T) % groups), 3)
    out = np.empty((frames, 3 * T, 3))
    for g in range(groups):
        A = _rigid(rng, frames)
        sel = group == g
        out[:, sel] = np.einsum("fij,nj->fni", A[..., :3], x[sel] - 1.0) + 1.0 + A[:, None, :, 3]
    out[0] = x
    out[1:] += noise * rng.normal(size=out[1:].shape)
    return out, np.arange(3 * T).reshape(-1, 3), group


def _motion(frames: np.ndarray) -> Motion:
    diag = np.linalg.norm(np.ptp(frames[0], axis=0))
    return Motion.from_frames((frames - frames.mean(axis=1, keepdims=True)) / diag)


# ---------------------------------------------------------------- error table

def test_error_table_best_parts_equal_argmin():
    """Ties, dead parts, changes and a rolled-back trial: the kept best parts
    are always numpy.argmin's (first minimum) of the current matrix."""
    rng = np.random.default_rng(1)
    for _ in range(300):
        K, V = int(rng.integers(1, 14)), int(rng.integers(1, 30))
        alive = rng.random(K) < 0.8
        alive[rng.integers(K)] = True
        table = ErrorTable(rng.integers(0, 5, size=(K, V)).astype(float), alive)
        for step in range(10):
            if step == 5:
                table.begin()
                saved = table.DT.copy(), table.ids.copy(), table.alive.copy()
            D = table.DT.T
            assert np.array_equal(table.top1, np.argmin(D, axis=1))
            labels = rng.choice(np.flatnonzero(table.alive), size=V)
            if table.num_alive > 1:
                other = D.copy()
                other[np.arange(V), labels] = np.inf
                assert np.array_equal(table.second_best(labels), np.argmin(other, axis=1))
            live = np.flatnonzero(table.alive)
            dead = rng.choice(live, 1) if live.size > 1 and rng.random() < 0.3 else np.zeros(0, int)
            parts = np.unique(rng.choice(np.setdiff1d(live, dead), size=int(rng.integers(0, 4))))
            table.change(parts, rng.integers(0, 5, size=(parts.size, V)).astype(float), dead)
        table.rollback()
        for now, then in zip((table.DT, table.ids, table.alive), saved):
            assert np.array_equal(now, then)


# ---------------------------------------------------------------- incremental removal

def test_incremental_state_equals_recomputation():
    """After removals (kept and undone), statistics, residuals, error rows,
    destinations and removal gains equal a from-scratch evaluation."""
    frames, faces, _ = soup(groups=5, per_group=6, noise=1e-3)
    motion = _motion(frames)
    state = Removal(motion, build_partition(motion, np.repeat(np.arange(len(faces)), 3)))
    state.refine(10)
    state.refresh()
    for step in range(12):
        ids, bound = state.bounds()
        state.begin()
        state.remove(ids[np.argmin(bound)].reshape(1), 10)
        if step % 4 == 3:                     # undo, remove another one instead
            state.rollback()
            state.begin()
            state.remove(ids[np.argsort(bound)[1]].reshape(1), 0)
        state.refresh(state.commit())
        ids = state.ids
        V = motion.x.shape[0]
        rank = np.full(state.errors.size, -1)
        rank[ids] = np.arange(ids.size)
        st = group_stats(motion.x, motion.y, rank[state.labels], ids.size, yv=motion.yv)
        assert np.array_equal(st.n, state.stats.n[ids])
        np.testing.assert_allclose(st.N, state.stats.N[ids], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(residual(st), state.errors[ids], rtol=1e-9, atol=1e-15)
        D = state.table.DT
        # The first table is one BLAS product (its rounding ~1e-16 of ||y||²).
        np.testing.assert_allclose(D[ids], few_error_rows(motion, st), rtol=1e-9,
                                   atol=1e-13 * motion.ynorm.max())
        assert np.all(np.isinf(np.delete(D, ids, axis=0)))
        other = D.T.copy()
        other[np.arange(V), state.labels] = np.inf
        assert np.array_equal(state.dest, np.argmin(other, axis=1))
        full = removal_gains(motion, state.labels, state.dest, state.stats, state.errors, ids)
        assert np.array_equal(full, state.gains[ids])


def _reference_removal(motion: Motion, labels: np.ndarray, budget: float, max_iter: int = 10):
    """The part removal as first written: dense D compacted at every step,
    every bound recomputed (same numerics as the incremental one)."""
    part = build_partition(motion, labels)
    labels, stats, errors, D = part.labels, part.stats, part.errors, part.DT.T.copy()
    V = labels.size

    def refit(labels, stats, errors, D, touched):
        sel = np.isin(labels, touched)
        remap = np.full(errors.size, -1)
        remap[touched] = np.arange(touched.size)
        st = group_stats(motion.x[sel], None, remap[labels[sel]], touched.size, yv=motion.yv[sel])
        stats.put(touched, st)
        errors[touched] = residual(st)
        D[:, touched] = few_error_rows(motion, st).T
        keep = np.setdiff1d(np.arange(errors.size), touched[st.n == 0])
        newid = np.full(errors.size, -1)
        newid[keep] = np.arange(keep.size)
        return newid[labels], stats.take(keep), errors[keep], D[:, keep]

    def refine(labels, stats, errors, D):
        for _ in range(max_iter):
            best = np.argmin(D, axis=1)
            gain = D[np.arange(V), labels] - D[np.arange(V), best]
            moved = (best != labels) & (gain > 1e-10 * motion.ynorm)
            if not moved.any():
                break
            touched = np.union1d(labels[moved], best[moved])
            labels = np.where(moved, best, labels)
            labels, stats, errors, D = refit(labels, stats, errors, D, touched)
        return labels, stats, errors, D

    labels, stats, errors, D = refine(labels, stats, errors, D)
    while errors.size > 1:
        other = D.copy()
        other[np.arange(V), labels] = np.inf
        dest = np.argmin(other, axis=1)
        gains = removal_gains(motion, labels, dest, stats, errors, np.arange(errors.size))
        k = int(np.argmin(errors.sum() - errors + gains))
        members = labels == k
        keep = np.delete(np.arange(errors.size), k)
        newid = np.full(errors.size, -1)
        newid[keep] = np.arange(keep.size)
        trial = newid[np.where(members, dest, labels)], stats.take(keep), errors[keep].copy(), D[:, keep]
        trial = refit(*trial, newid[np.unique(dest[members])])
        trial = refine(*trial)
        if trial[2].sum() > budget:
            break
        labels, stats, errors, D = trial
    return labels, errors


@pytest.mark.parametrize("name, seed", [("components", 0), ("components", 1), ("rigid_parts", 0)])
def test_removal_equals_dense_reference(name, seed):
    s = make_sample(name, seed=seed)
    rng = np.random.default_rng(seed)
    frames = s.frames + 2e-3 * rng.normal(size=s.frames.shape)
    motion = _motion(frames)
    V, F = frames.shape[1], frames.shape[0]
    start = (np.arange(V) * 3 * (s.num_parts or 4)) // V        # over-segmented start
    budget = (3e-3) ** 2 * V * F
    ref_labels, ref_errors = _reference_removal(motion, start, budget)
    got = remove_parts(motion, build_partition(motion, start), budget)
    assert np.array_equal(got.labels, ref_labels)
    assert np.array_equal(got.errors, ref_errors)


# ---------------------------------------------------------------- many components

@pytest.mark.parametrize("noise", [0.0, 1e-4])
def test_soup_is_segmented_into_its_shared_motions(noise):
    """Rigid groups of scattered triangles: every group found, nothing merged
    across groups (exact ties are removed in batches when noise is 0)."""
    frames, faces, group = soup(groups=8, per_group=25, noise=noise)
    seg = segment(frames, faces, 1e-3)
    assert seg.num_components == 200
    assert seg.num_parts == 8
    assert adjusted_rand_index(seg.labels, group) == 1.0
    assert seg.error_sq <= seg.bound_sq


def test_loose_vertices_join_the_part_they_move_with():
    """Vertices referenced by no face, riding on the chain's bones: no part of
    their own, each in its bone's part."""
    s = make_sample("articulated_chain")
    x0 = s.frames[0]
    rng = np.random.default_rng(3)
    pick = rng.choice(x0.shape[0], 150)
    extra = x0[pick] + rng.normal(scale=0.03, size=(150, 3))
    moved = np.empty((s.frames.shape[0], 150, 3))
    for j in range(s.num_parts):
        bone = s.labels == j
        src = np.c_[x0[bone], np.ones(bone.sum())]
        A = np.linalg.lstsq(src, s.frames[:, bone].transpose(1, 0, 2).reshape(bone.sum(), -1),
                            rcond=None)[0]
        sel = s.labels[pick] == j
        moved[:, sel] = (np.c_[extra[sel], np.ones(sel.sum())] @ A).reshape(sel.sum(), -1, 3).transpose(1, 0, 2)
    moved[0] = extra
    frames = np.concatenate([s.frames, moved], axis=1)
    seg = segment(frames, s.faces, 1e-3)
    assert seg.num_components == 1 + 150
    assert seg.num_parts == s.num_parts
    assert adjusted_rand_index(seg.labels, np.r_[s.labels, s.labels[pick]]) == 1.0


def test_loose_edges_only_from_loose_pieces():
    s = make_sample("rigid_parts")
    assert loose_edges(s.frames, s.faces).shape == (0, 2)       # one welded component
    V = s.frames.shape[1]
    frames = np.concatenate([s.frames, s.frames[:, :7] + 0.01], axis=1)
    faces = np.concatenate([s.faces, [[V, V + 1, V + 2]]])      # a lone triangle, 4 lone vertices
    e = loose_edges(frames, faces)
    assert e.size and np.all(e[:, 0] < e[:, 1])
    assert np.all(e.max(axis=1) >= V)                           # every edge touches a loose vertex
    lone_triangle = (e >= V) & (e <= V + 2)
    assert not np.any(lone_triangle.all(axis=1))                # never inside its own piece


def test_refit_sparse_solve_equals_dense(monkeypatch):
    """Many parts: the joint transform refit factors sparse, to the dense result."""
    from famc.encoder import transforms
    rng = np.random.default_rng(0)
    K, V = 60, 400
    influences = np.stack([rng.integers(0, K, V), rng.integers(0, K, V)], axis=1)
    phi = transforms._skinning_design(rng.integers(0, 1000, (V, 3)), rng.integers(0, 1000, (K, 3)),
                                      influences, np.full((V, 2), 128), 8)
    G = (phi.T @ phi).tocsc()
    reg = 1e-3 * G.diagonal() + 1e-9
    rhs = rng.normal(size=(4 * K, 6))
    dense = transforms._solve_normal(G, reg, rhs)
    monkeypatch.setattr(transforms, "SPARSE_UNKNOWNS", 0)
    np.testing.assert_allclose(transforms._solve_normal(G, reg, rhs), dense, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_the_canonical_walk_is_the_breadth_first_search_from_each_components_first_vertex(seed: int) -> None:
    """canonical_walk's one compiled pass over all components equals a graph library's
    breadth-first order from every unvisited vertex in canonical rank order (neighbours
    ascending), on meshes with isolated vertices, repeated and degenerate faces."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    from famc.encoder.segmentation.canonical import canonical_vertices, canonical_walk
    rng = np.random.default_rng(seed)
    for _ in range(40):
        V, T = int(rng.integers(1, 80)), int(rng.integers(0, 90))
        faces = rng.integers(0, V, size=(T, 3))
        frames = rng.integers(0, 3, size=(2, V, 3)).astype(np.float32)
        key = canonical_vertices(frames)
        rank = np.empty(V, dtype=np.int64)
        rank[key] = np.arange(V)
        f = rank[faces]
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        g = coo_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(V, V))
        g = (g + g.T).tocsr()
        g.sort_indices()
        seen, walk = np.zeros(V, dtype=bool), []
        for start in range(V):
            if not seen[start]:
                order = breadth_first_order(g, start, directed=False, return_predecessors=False)
                seen[order] = True
                walk.append(order)
        assert np.array_equal(canonical_walk(frames, faces), key[np.concatenate(walk)])
