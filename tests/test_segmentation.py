"""famc.encoder.segmentation.segment: recovery, the error bound, monotonicity, bad input."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import comb

from conftest import shared_sequence
from famc.encoder.errors import InputError, OptionError
from famc.encoder.samples import make_sample
from famc.encoder.segmentation import Criterion, segment

CLEAN = ["rigid_parts", "affine_parts", "articulated_chain", "components"]


def adjusted_rand_index(a: np.ndarray, b: np.ndarray) -> float:
    """Hubert & Arabie's adjusted Rand index of two labelings."""
    _, a = np.unique(a, return_inverse=True)
    _, b = np.unique(b, return_inverse=True)
    table = np.zeros((a.max() + 1, b.max() + 1))
    np.add.at(table, (a, b), 1)
    index = comb(table, 2).sum()
    rows, cols = comb(table.sum(1), 2).sum(), comb(table.sum(0), 2).sum()
    expected = rows * cols / comb(a.size, 2)
    top = (rows + cols) / 2
    return 1.0 if top == expected else float((index - expected) / (top - expected))


def direct_error(frames: np.ndarray, labels: np.ndarray, transforms: np.ndarray) -> float:
    """E(Π) of eq. 1 evaluated vertex by vertex from the returned transforms."""
    xt = np.c_[frames[0], np.ones(frames.shape[1])]
    pred = np.einsum("vfij,vj->fvi", transforms[labels], xt)
    return float(((pred - frames) ** 2).sum())


def noisy(name: str, seed: int, noise: float):
    s = make_sample(name, seed=seed)
    diag = np.linalg.norm(np.ptp(s.frames[0], axis=0))
    rng = np.random.default_rng(100 + seed)
    return s, s.frames + noise * diag * rng.normal(size=s.frames.shape)


@pytest.mark.parametrize("criterion", list(Criterion))
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("name", CLEAN)
def test_recovers_known_parts(name, seed, criterion):
    s, frames = noisy(name, seed, noise=1e-4)
    seg = segment(frames, s.faces, 1e-3, criterion=criterion)
    assert adjusted_rand_index(seg.labels, s.labels) >= 0.95
    assert seg.num_parts <= s.num_parts
    assert seg.error_sq <= seg.bound_sq and seg.error <= 1e-3


def test_exact_parts_have_zero_error():
    s = make_sample("articulated_chain")
    seg = segment(s.frames, s.faces, 1e-4)
    assert seg.num_parts == s.num_parts
    assert adjusted_rand_index(seg.labels, s.labels) == 1.0
    assert direct_error(s.frames, seg.labels, seg.transforms) < 1e-20 * s.frames.size


def test_components_are_merged_across_pieces():
    s = make_sample("components", pieces=12, groups=3)
    seg = segment(s.frames, s.faces, 1e-3)
    assert seg.num_components == 12 and seg.decimated_parts >= 12
    assert seg.num_parts == 3
    assert adjusted_rand_index(seg.labels, s.labels) == 1.0


@pytest.mark.parametrize("name", ["elastic_wave", "articulated_chain", "rigid_parts", "components"])
def test_bound_holds_and_transforms_reproduce_the_error(name):
    s, frames = noisy(name, 0, noise=0.0 if name == "elastic_wave" else 2e-3)
    for max_error in (3e-4, 2e-3, 1e-2):
        seg = segment(frames, s.faces, max_error)
        assert seg.error_sq <= seg.bound_sq
        assert seg.bound_sq == pytest.approx((max_error * seg.diagonal) ** 2 * frames.shape[1] * frames.shape[0])
        direct = direct_error(frames, seg.labels, seg.transforms)
        # Residuals from statistics carry an absolute rounding of ~1e-16·cond(M)·s
        # per part: far below the bound, but not relative to an exact fit's 0.
        tol = 1e-9 * seg.bound_sq
        assert direct == pytest.approx(seg.error_sq, rel=1e-6, abs=tol)
        assert seg.part_errors.sum() == pytest.approx(seg.error_sq)
        rms = np.sqrt(direct / frames.shape[0] / frames.shape[1]) / seg.diagonal
        assert seg.error ** 2 == pytest.approx(rms ** 2, rel=1e-6, abs=1e-9 * max_error ** 2)
        assert sorted(np.unique(seg.labels)) == list(range(seg.num_parts))
        assert seg.transforms.shape == (seg.num_parts, frames.shape[0], 3, 4)


@pytest.mark.parametrize("criterion", list(Criterion))
@pytest.mark.parametrize("name", ["elastic_wave", "articulated_chain", "affine_parts"])
def test_looser_bound_never_gives_more_parts(name, criterion):
    s, frames = noisy(name, 1, noise=0.0 if name == "elastic_wave" else 3e-3)
    parts = [segment(frames, s.faces, e, criterion=criterion).num_parts
             for e in np.geomspace(2e-4, 5e-2, 12)]
    assert all(a >= b for a, b in zip(parts, parts[1:])), parts
    assert parts[0] > parts[-1]


def test_elastic_region_needs_more_parts_when_tighter():
    s = make_sample("elastic_wave")
    tight, loose = segment(s.frames, s.faces, 5e-4), segment(s.frames, s.faces, 5e-3)
    assert tight.num_parts > loose.num_parts > 1
    assert tight.error <= 5e-4 and loose.error <= 5e-3


def test_isolated_vertices_and_degenerate_triangles():
    s = make_sample("rigid_parts")
    F, V, _ = s.frames.shape
    rng = np.random.default_rng(0)
    extra = s.frames[:, :5] + rng.normal(scale=0.05, size=(F, 5, 3))   # 5 isolated vertices
    frames = np.concatenate([s.frames, extra], axis=1)
    faces = np.concatenate([s.faces, [[0, 0, 1], [2, 2, 2]]])             # degenerate triangles
    seg = segment(frames, faces, 1e-3)
    assert seg.labels.shape == (V + 5,)
    assert seg.error_sq <= seg.bound_sq
    assert seg.num_components == 1 + 5
    # Isolated vertices need no part of their own: they join the parts they fit best.
    assert seg.num_parts <= s.num_parts + 5


def test_single_triangle_and_no_faces():
    s = make_sample("single_triangle")
    seg = segment(s.frames, s.faces, 1e-3)
    assert seg.num_parts == 1 and seg.error == 0.0
    seg = segment(s.frames, np.zeros((0, 3), dtype=np.int64), 1e-3)
    assert seg.num_parts == 1   # three isolated points still fit one affine map


def test_single_vertex_and_static_points():
    frames = np.zeros((4, 1, 3))
    seg = segment(frames, np.zeros((0, 3), dtype=np.int64), 1e-2)
    assert seg.num_parts == 1 and seg.labels.tolist() == [0]
    frames = np.ones((3, 6, 3))   # all points coincide: zero diagonal
    seg = segment(frames, np.array([[0, 1, 2], [3, 4, 5]]), 1e-2)
    assert seg.num_parts == 1 and seg.error_sq == 0.0


def test_deterministic():
    s, frames = noisy("articulated_chain", 0, noise=3e-3)
    a, b = segment(frames, s.faces, 2e-3), segment(frames, s.faces, 2e-3)
    assert np.array_equal(a.labels, b.labels) and a.error_sq == b.error_sq


@pytest.mark.parametrize("frames, faces, match", [
    (np.zeros((5, 3)), np.zeros((0, 3), dtype=int), "shape"),
    (np.zeros((1, 4, 3)), np.array([[0, 1, 2]]), "at least 2 frames"),
    (np.zeros((3, 0, 3)), np.zeros((0, 3), dtype=int), "no vertices"),
    (np.zeros((3, 4, 2)), np.array([[0, 1, 2]]), "shape"),
    (np.zeros((3, 4, 3)), np.array([[0, 1, 4]]), r"\[0, 3\]"),
    (np.zeros((3, 4, 3)), np.array([[0, -1, 2]]), r"\[0, 3\]"),
    (np.zeros((3, 4, 3)), np.array([[0, 1]]), "faces must have shape"),
    (np.zeros((3, 4, 3)), np.array([[0.0, 1.0, 2.0]]), "integer"),
    (np.full((3, 4, 3), np.nan), np.array([[0, 1, 2]]), "NaN"),
    (np.full((3, 4, 3), np.inf), np.array([[0, 1, 2]]), "NaN/inf"),
])
def test_bad_input(frames, faces, match):
    with pytest.raises(InputError, match=match):
        segment(frames, faces, 1e-3)


@pytest.mark.parametrize("max_error", [0.0, -1e-3, float("nan"), float("inf"), "0.1"])
def test_bad_bound(max_error):
    s = make_sample("single_triangle")
    with pytest.raises(OptionError, match="max_error"):
        segment(s.frames, s.faces, max_error)


def test_bad_criterion():
    s = make_sample("single_triangle")
    with pytest.raises(OptionError, match="allowed: paper, increase"):
        segment(s.frames, s.faces, 1e-3, criterion="fastest")


def test_real_sequence_within_bound():
    obj, pc2 = shared_sequence("horse-gallop")
    formats = pytest.importorskip("famc.encoder.formats")
    if not hasattr(formats, "read_animation"):
        pytest.skip("famc.encoder.formats.read_animation is not available yet")
    anim = formats.read_animation(obj, cache=pc2)
    seg = segment(anim.frames[:12], anim.faces, 1e-2)
    assert seg.error_sq <= seg.bound_sq
    assert 2 <= seg.num_parts <= 40


def test_parts_numbered_by_first_vertex():
    s, frames = noisy("elastic_wave", 0, noise=0.0)
    labels = segment(frames, s.faces, 1e-3).labels
    _, first = np.unique(labels, return_index=True)
    assert np.all(np.diff(first) > 0) and labels[0] == 0


@pytest.mark.parametrize("name", ["rigid_parts", "articulated_chain"])
def test_partition_does_not_depend_on_the_vertex_numbering(name):
    """Issue 11: the segmentation runs in a canonical order, so a renumbered mesh
    gets the same parts (as vertex sets) and the same per-part motion."""
    s, frames = noisy(name, 0, noise=2e-3)
    ref = segment(frames, s.faces, 2e-3)
    perm = np.random.default_rng(3).permutation(frames.shape[1])
    rank = np.empty_like(perm)
    rank[perm] = np.arange(perm.size)
    seg = segment(frames[:, perm], rank[s.faces][:, [1, 2, 0]], 2e-3)
    back = seg.labels[rank]                                  # labels by original vertex id
    assert seg.num_parts == ref.num_parts
    pairs = set(zip(ref.labels.tolist(), back.tolist()))
    assert len(pairs) == ref.num_parts                       # a bijection between the parts
    match = dict(pairs)
    k = np.arange(ref.num_parts)
    np.testing.assert_allclose(seg.transforms[[match[i] for i in k]], ref.transforms, atol=1e-9)
    assert seg.error_sq == pytest.approx(ref.error_sq, rel=1e-9)


def test_non_contiguous_frames_give_consistent_transforms():
    """A fancy-indexed (non C-contiguous) frames array is segmented like its copy."""
    s, frames = noisy("rigid_parts", 0, noise=2e-3)
    view = frames[:, np.arange(frames.shape[1])]
    assert not view.flags["C_CONTIGUOUS"]
    seg = segment(view, s.faces, 2e-3)
    assert direct_error(frames, seg.labels, seg.transforms) == pytest.approx(seg.error_sq, rel=1e-6)


def test_decimation_does_not_write_into_vertex_major_frames():
    """The one-point parts' statistics are the segmentation's own: decimation
    merges them in place, and with vertex-major frames (``frames[:, idx]`` of a
    C array) ``y.transpose(1, 0, 2)`` is already C-contiguous, so a
    ``np.ascontiguousarray`` of it was the caller's memory — the merges then
    rewrote the motion the error matrix is built from (error 51.1 for 0.279)."""
    from famc.encoder.segmentation.decimation import decimate
    from famc.encoder.segmentation.merging import Motion
    from famc.encoder.segmentation.stats import singleton_stats
    s, frames = noisy("rigid_parts", 0, noise=2e-3)
    y = frames[:, np.arange(frames.shape[1])]
    assert y.transpose(1, 0, 2).flags["C_CONTIGUOUS"]
    motion = Motion.from_frames(y)
    before = motion.y.copy()
    stats = singleton_stats(motion.x, motion.y)
    faces = np.asarray(s.faces, dtype=np.int64)
    decimate(stats, faces, 1e-4 * float(np.square(y).sum()), Criterion.PAPER, np.zeros((0, 2), np.int64))
    np.testing.assert_array_equal(motion.y, before)
