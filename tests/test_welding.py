"""Seam copies are found exactly or within a tolerance, never across vertices that part (issue 11)."""
from __future__ import annotations

import numpy as np
import pytest

from famc.conformance.evaluation.variants import grow_charts, split_seams
from famc.encoder.errors import OptionError
from famc.encoder.samples import make_sample
from famc.encoder.welding import coincident_groups, welded


@pytest.fixture(scope="module")
def seams():
    s = make_sample("articulated_chain")
    return s, split_seams(s.frames.astype(np.float64), s.faces, grow_charts(s.faces, 10, seed=5))


def test_exact_groups_are_the_seam_copies(seams):
    s, v = seams
    rep = coincident_groups(v.frames)
    # Two split vertices share a representative exactly when they copy one welded vertex.
    assert np.array_equal(rep[v.seam_pairs[:, 0]], rep[v.seam_pairs[:, 1]])
    assert len(np.unique(rep)) == s.frames.shape[1]
    assert np.all(rep <= np.arange(rep.size))              # the first of its group, in input order
    kept, faces = welded(rep, v.faces)
    assert np.array_equal(v.source[kept][faces], s.faces)


def test_a_copy_that_moves_apart_in_one_frame_is_no_copy(seams):
    _, v = seams
    frames = v.frames.copy()
    a, b = v.seam_pairs[0]
    frames[3, b, 2] += 1e-9
    rep = coincident_groups(frames)
    assert rep[a] != rep[b]
    assert coincident_groups(frames, tolerance=1e-6)[b] == coincident_groups(frames, 1e-6)[a]
    assert coincident_groups(frames, tolerance=1e-12)[b] != coincident_groups(frames, 1e-12)[a]


def test_negative_zero_equals_zero_and_bad_tolerances_are_refused():
    frames = np.zeros((2, 3, 3))
    frames[:, 1] = -0.0
    frames[:, 2] = 1.0
    assert coincident_groups(frames).tolist() == [0, 0, 2]
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(OptionError):
            coincident_groups(frames, bad)


def test_a_chain_of_close_vertices_is_split_where_it_reaches_beyond_the_tolerance():
    # Each vertex 0.6 tolerances from the next: transitively one chain, but every member
    # must stay within the tolerance of the vertex it is coded as (its group's first).
    x = np.array([[0.0, 0, 0], [0.6, 0, 0], [1.2, 0, 0], [1.8, 0, 0], [2.4, 0, 0]])
    frames = np.stack([x, x + 1.0])
    rep = coincident_groups(frames, tolerance=1.0)
    assert rep.tolist() == [0, 0, 2, 2, 4]
    d = np.linalg.norm(frames - frames[:, rep], axis=2)
    assert d.max() <= 1.0


def test_exact_groups_equal_the_k_d_tree_pairs_at_distance_zero_joined():
    # Tolerance 0 sorts trajectories instead of querying a k-d tree: the same groups as the
    # tree's pairs at distance 0 kept in every frame and joined, on grids full of ties
    # (and of -0.0), copies that part in a later frame included.
    from famc.encoder import welding
    rng = np.random.default_rng(7)
    for _ in range(200):
        F, V = int(rng.integers(1, 5)), int(rng.integers(1, 40))
        frames = rng.integers(-1, 2, size=(F, V, 3)).astype(np.float64)
        frames[frames == 0] *= rng.choice([1.0, -1.0], size=int((frames == 0).sum()))
        tree = welding._components(welding._close_pairs(frames, 0.0), V)
        assert np.array_equal(coincident_groups(frames), tree)
