"""encoder.part_order: the part numbering the encoder chooses for the part tree (7.4.3.1)."""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream import process
from famc.bitstream.cabac.engine import init_contexts
from famc.bitstream.transform_coding import PRE_CTX_STATE, count_transforms, part_edge_counts, part_parents
from famc.encoder import part_order as po
from famc.encoder.samples import affine_parts, articulated_chain
from famc.encoder.transforms import choose_modes, fit_part_transforms, quantise_transforms

BL, BT = 7, 0


def _model(sample):
    """(faces, labels, K, tq, ident, centroids) of a sample's true partition on a 1/1000 grid."""
    grid = sample.frames * 1000.0
    q1 = np.round(grid[0]).astype(np.int64)
    labels = np.asarray(sample.labels, dtype=np.int64)
    K = int(labels.max()) + 1
    centroids = process.part_centroids(q1, labels, K)
    tq = quantise_transforms(fit_part_transforms(grid, q1, labels, K, centroids), BL, BT)
    return sample.faces, labels, K, tq, process.identity_transforms(centroids, BL, BT), centroids


def _bits(faces, labels, K, tq, ident, order):
    """What part_order prices a numbering by."""
    parent = part_parents(faces, po.renumbered(labels, order), K)
    weights = np.full(3, max(po.WEIGHTS), dtype=np.int64)
    return count_transforms(init_contexts(PRE_CTX_STATE), tq[:, order], ident[order], choose_modes(tq, ident),
                            parent, weights=weights)


SAMPLES = {"chain": lambda: articulated_chain(segments=7, frames=24, seed=3),
           "wedges": lambda: affine_parts(parts=9, resolution=8, frames=20, seed=5)}


@pytest.mark.parametrize("name", SAMPLES)
def test_the_numbering_does_not_depend_on_the_vertex_or_part_numbers(name):
    faces, labels, K, tq, ident, centroids = _model(SAMPLES[name]())
    order = po.part_order(faces, labels, K, tq, ident, centroids)
    rng = np.random.default_rng(1)
    for _ in range(3):
        pi = rng.permutation(K)                    # old part k is called pi[k]
        perm = rng.permutation(labels.size)        # new vertex i is old perm[i]
        inv_v = np.empty_like(perm)
        inv_v[perm] = np.arange(perm.size)
        inv_p = np.empty_like(pi)
        inv_p[pi] = np.arange(K)
        got = po.part_order(inv_v[faces], pi[labels][perm], K, tq[:, inv_p], ident[inv_p], centroids[inv_p])
        assert np.array_equal(inv_p[got], order)


@pytest.mark.parametrize("name", SAMPLES)
def test_the_numbering_is_the_cheapest_of_the_rules_and_roots_and_a_permutation(name):
    faces, labels, K, tq, ident, centroids = _model(SAMPLES[name]())
    order = po.part_order(faces, labels, K, tq, ident, centroids)
    assert np.array_equal(np.sort(order), np.arange(K))
    g = po.part_graph(faces, labels, K, po.innovations(tq, ident, choose_modes(tq, ident)), centroids)
    assert len(po.numberings(g)) == 2 * len(po.RULES)
    prices = [_bits(faces, labels, K, tq, ident, po.greedy_order(g, rule, root)) for rule, root in po.numberings(g)]
    assert _bits(faces, labels, K, tq, ident, order) == min(prices)


def test_every_part_of_a_connected_part_graph_gets_a_neighbour_as_parent():
    faces, labels, K, tq, ident, centroids = _model(SAMPLES["wedges"]())
    j, k, n = part_edge_counts(faces, labels, K)
    adjacent = set(zip(j.tolist(), k.tolist()))
    order = po.part_order(faces, labels, K, tq, ident, centroids)
    old = np.asarray(order)
    parent = part_parents(faces, po.renumbered(labels, order), K)
    for new in range(1, K):
        a, b = old[new], old[parent[new]]
        assert (min(a, b), max(a, b)) in adjacent


def test_a_chain_is_numbered_along_itself():
    """The bands of a tube are adjacent to their two neighbours only: any numbering that gives
    every band a neighbour as parent starts somewhere and walks outwards both ways."""
    faces, labels, K, tq, ident, centroids = _model(SAMPLES["chain"]())
    order = po.part_order(faces, labels, K, tq, ident, centroids)
    placed = {int(order[0])}
    for k in order[1:]:
        assert int(k) - 1 in placed or int(k) + 1 in placed
        placed.add(int(k))


def test_separate_components_are_all_numbered():
    """Parts in two meshes that share no edge: the second component starts anew (parent k - 1)."""
    a = articulated_chain(segments=3, frames=12, seed=1)
    b = articulated_chain(segments=4, frames=12, seed=2)
    V = a.frames.shape[1]

    class Joined:
        frames = np.concatenate([a.frames, b.frames + 5.0], axis=1)
        faces = np.concatenate([a.faces, b.faces + V])
        labels = np.concatenate([a.labels, b.labels + 3])
    faces, labels, K, tq, ident, centroids = _model(Joined)
    order = po.part_order(faces, labels, K, tq, ident, centroids)
    assert np.array_equal(np.sort(order), np.arange(K))
    first = [int(np.flatnonzero(np.isin(order, part))[0]) for part in ([0, 1, 2], [3, 4, 5, 6])]
    assert sorted(first)[0] == 0
    # each component is numbered in one run: no interleaving once started
    comp = np.where(order < 3, 0, 1)
    assert np.count_nonzero(np.diff(comp)) == 1


def test_two_parts_keep_their_numbers():
    faces, labels, K, tq, ident, centroids = _model(articulated_chain(segments=2, frames=10))
    assert np.array_equal(po.part_order(faces, labels, K, tq, ident, centroids), np.arange(2))


def test_a_new_component_starts_at_the_part_the_last_one_predicts_best():
    """7.4.3.1 gives a part without a lower neighbour the previous part as parent: of the parts
    left, the one whose innovation the last part's predicts is numbered next."""
    rng = np.random.default_rng(4)
    inn = rng.normal(0.0, 40.0, size=(30, 4, 12)).round()
    inn[:, 2] = inn[:, 0]
    alone3 = po._class_cost(inn)
    alone = alone3.sum(axis=1)
    empty = np.zeros(0, dtype=np.int64)
    g = po.PartGraph(np.zeros(5, dtype=np.int64), empty, empty, empty, np.zeros(0), alone, alone.copy(),
                     np.arange(4), inn, alone3, np.zeros((4, 3)))
    assert po._component_start(g, np.array([1, 2, 3]), 0) == 2
    # no part gains from a neighbour (there is none): the root is the first by tie, part 0
    assert np.array_equal(po.greedy_order(g, "regret")[:2], [0, 2])


def test_a_soup_of_parts_is_numbered_once():
    """More components than MAX_COMPONENTS: one numbering, not six (each would choose a start
    for every component)."""
    rng = np.random.default_rng(2)
    K = po.MAX_COMPONENTS + 6
    inn = rng.normal(0.0, 10.0, size=(8, K, 12)).round()
    alone3 = po._class_cost(inn)
    empty = np.zeros(0, dtype=np.int64)
    g = po.PartGraph(np.zeros(K + 1, dtype=np.int64), empty, empty, empty, np.zeros(0), alone3.sum(axis=1),
                     alone3.sum(axis=1), np.arange(K), inn, alone3, rng.normal(size=(K, 3)))
    assert po.numberings(g) == [("regret", None)]
    assert np.array_equal(np.sort(po.greedy_order(g, "regret")), np.arange(K))
