"""The compiled collapse loop against the Python heap loop it replaced (issue 15).

The oracle is the former ``decimate`` loop, kept here as written: a heap of
``(key, tie, a, b, sa, sb)`` tuples, adjacency sets, one cost call per
collapse.  The compiled kernel must make the same collapses in the same
order, hence bit-identical labels and part errors.
"""
from __future__ import annotations

import heapq

import numpy as np
import pytest

from famc.encoder.samples import make_sample
from famc.encoder.segmentation.api import canonical_motion
from famc.encoder.segmentation.decimation import Criterion, _resolve, decimate, mesh_edges
from famc.encoder.segmentation.kernels import merge_into, pair_costs
from famc.encoder.segmentation.loose import loose_edges
from famc.encoder.segmentation.stats import singleton_stats


def _python_decimate(stats, edges, budget, criterion):
    """The pre-numba loop of decimate (2f54083), minus the heap compaction."""
    V = len(stats)
    arrays = (stats.n, stats.m, stats.mu, stats.M, stats.N, stats.s)
    err, stamp, alive, parent = np.zeros(V), [0] * V, np.ones(V, dtype=bool), np.arange(V)
    adj = [set() for _ in range(V)]
    for a, b in edges.tolist():
        adj[a].add(b)
        adj[b].add(a)

    def keys(ia, ib):
        cost, tie = pair_costs(*arrays, ia, ib)
        return (cost if criterion is Criterion.PAPER else cost - err[ia] - err[ib]), tie

    key, tie = keys(edges[:, 0], edges[:, 1])
    heap = list(zip(key.tolist(), tie.tolist(), edges[:, 0].tolist(), edges[:, 1].tolist(),
                    [0] * len(edges), [0] * len(edges)))
    heapq.heapify(heap)
    total, order = 0.0, []
    while heap:
        _, _, a, b, sa, sb = heapq.heappop(heap)
        if sa != stamp[a] or sb != stamp[b]:
            continue
        cost = float(pair_costs(*arrays, np.array([a]), np.array([b]))[0][0])
        increase = cost - err[a] - err[b]
        if total + increase > budget:
            break
        merge_into(*arrays, a, b)
        err[a], err[b] = cost, 0.0
        total += increase
        alive[b], parent[b] = False, a
        stamp[a] += 1
        stamp[b] += 1
        order.append((a, b))
        for c in adj[b]:
            if c != a:
                adj[c].discard(b)
                adj[c].add(a)
        adj[a] |= adj[b]
        adj[a] -= {a, b}
        adj[b] = set()
        if adj[a]:
            nb = np.array(sorted(adj[a]), dtype=np.int64)
            k, t = keys(np.full(nb.size, a, dtype=np.int64), nb)
            for kk, tt, c in zip(k.tolist(), t.tolist(), nb.tolist()):
                heapq.heappush(heap, (kk, tt, a, c, stamp[a], stamp[c]) if a < c else
                               (kk, tt, c, a, stamp[c], stamp[a]))
    labels, num = _resolve(parent, alive)
    part_errors = np.zeros(num)
    part_errors[labels[alive]] = err[alive]
    return labels, part_errors, len(order)


def _cases():
    chain = make_sample("articulated_chain", frames=12)
    yield "chain", chain.frames, chain.faces
    comp = make_sample("components", frames=10)
    yield "components", comp.frames, comp.faces
    # A triangle soup: every triangle its own vertices, joined only by the loose-piece edges.
    f = chain.faces[:120]
    yield "soup", chain.frames[:, f.ravel()], np.arange(f.size).reshape(-1, 3)


@pytest.mark.parametrize("criterion", list(Criterion))
@pytest.mark.parametrize("scale", [0.02, 1.0])
def test_compiled_collapses_equal_the_python_heap_loop(criterion, scale):
    for name, frames, faces in _cases():
        _, _, faces, diag, s, motion = canonical_motion(frames, faces)
        V, F = frames.shape[1], frames.shape[0]
        budget = (0.01 * scale) ** 2 * (diag / s) ** 2 * V * F
        extra = loose_edges(motion.y, faces)
        got = decimate(singleton_stats(motion.x, motion.y), faces, budget, criterion, extra)
        edges = mesh_edges(faces, V)
        if extra.size:
            key = np.unique(np.concatenate([edges, extra]) @ np.array([V, 1]))
            edges = np.stack([key // V, key % V], axis=1)
        labels, part_errors, collapses = _python_decimate(singleton_stats(motion.x, motion.y), edges,
                                                          budget, criterion)
        assert 0 < got.collapses < V - 1, name             # the bound stops it part-way
        assert got.collapses == collapses, name
        assert np.array_equal(got.labels, labels), name
        assert got.part_errors.tobytes() == part_errors.tobytes(), name


def test_no_edges_and_an_unreachable_budget():
    st = singleton_stats(np.eye(3), np.stack([np.eye(3)] * 4))
    dec = decimate(st, np.zeros((0, 3), dtype=np.int64), 1.0)
    assert dec.num_parts == 3 and dec.collapses == 0 and list(dec.labels) == [0, 1, 2]
    st = singleton_stats(np.eye(3), np.stack([np.eye(3)] * 4))
    dec = decimate(st, np.array([[0, 1, 2]]), -1.0)     # no collapse fits a negative budget
    assert dec.num_parts == 3 and dec.collapses == 0


def test_two_point_rank_agrees_with_the_eigen_decomposition():
    """The shortcut rank of two single points is the one _pinv3 computes, or it defers (-1),
    across distances spanning the thickness floor (and exactly coincident points)."""
    from famc.encoder.segmentation.kernels import _pinv3, _two_point_rank
    rng = np.random.default_rng(7)
    M = np.zeros((2, 3, 3))
    decided = {0: 0, 1: 0}
    for scale in np.concatenate([np.geomspace(1e-8, 1e-4, 400), [0.0, 1.0]]):
        d = rng.normal(size=3)
        d *= scale / max(np.linalg.norm(d), 1e-300)
        d *= 2e-6 / scale if scale and rng.random() < 0.1 else 1.0    # on the floor: 0.5 |d|² = 2e-12
        Mm = 0.5 * d[:, None] * d[None, :]
        rank = _two_point_rank(M, 0, 1, 2.0, 0.5 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))
        if rank >= 0:
            decided[rank] += 1
            assert rank == _pinv3(Mm, 2.0, np.empty((3, 3)))[0]
    assert decided[0] > 50 and decided[1] > 50
    M[1, 0, 0] = 1e-30                                   # not a single point: computed in full
    assert _two_point_rank(M, 0, 1, 2.0, 1.0) == -1
