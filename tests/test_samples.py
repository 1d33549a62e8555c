"""famc.encoder.samples: proper meshes, deterministic, the documented ground truth."""
from __future__ import annotations

import numpy as np
import pytest

from famc.encoder.errors import OptionError
from famc.encoder.samples import SAMPLES, SampleAnimation, make_sample

CLOSED = {"rigid_parts", "affine_parts", "articulated_chain", "components"}


def directed_edges(faces: np.ndarray, V: int) -> np.ndarray:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return e[:, 0] * V + e[:, 1]


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_proper_triangle_mesh(name):
    s = make_sample(name)
    assert isinstance(s, SampleAnimation) and s.name == name
    F, V, three = s.frames.shape
    assert three == 3 and 2 <= F <= 60 and V <= 1000
    assert s.frames.dtype == np.float64 and np.isfinite(s.frames).all()
    assert s.faces.dtype == np.int64 and s.faces.shape[1] == 3
    assert s.faces.min() >= 0 and s.faces.max() < V
    assert np.unique(s.faces).size == V, "every vertex is used by a face"
    srt = np.sort(s.faces, axis=1)
    assert (srt[:, 0] != srt[:, 1]).all() and (srt[:, 1] != srt[:, 2]).all(), "no degenerate face"
    assert np.unique(srt, axis=0).shape[0] == s.faces.shape[0], "no duplicate face"
    key = directed_edges(s.faces, V)
    assert np.unique(key).size == key.size, "consistent orientation: no directed edge twice"
    if name in CLOSED:
        V_ = np.int64(V)
        rev = (key % V_) * V_ + key // V_
        assert np.isin(rev, key).all(), "closed surface: every edge has its twin"
        x = s.frames[0]
        volume = np.einsum("ij,ij->", x[s.faces[:, 0]], np.cross(x[s.faces[:, 1]], x[s.faces[:, 2]])) / 6
        assert volume > 0, "outward orientation"


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_deterministic_and_seeded(name):
    a, b = make_sample(name, seed=3), make_sample(name, seed=3)
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_array_equal(a.faces, b.faces)
    c = make_sample(name, seed=4)
    assert not np.array_equal(a.frames, c.frames)
    np.testing.assert_array_equal(a.frames[0], c.frames[0])   # motion varies, not the rest shape


def _max_affine_residual(s: SampleAnimation) -> float:
    xt = np.c_[s.frames[0], np.ones(s.frames.shape[1])]
    worst = 0.0
    for k in range(s.num_parts):
        sel = s.labels == k
        for y in s.frames:
            A, *_ = np.linalg.lstsq(xt[sel], y[sel], rcond=None)
            worst = max(worst, float(np.abs(xt[sel] @ A - y[sel]).max()))
    return worst


@pytest.mark.parametrize("name", sorted(CLOSED | {"single_triangle"}))
def test_ground_truth_parts_move_affinely(name):
    s = make_sample(name)
    assert s.labels.shape == (s.frames.shape[1],) and s.labels.dtype == np.int64
    assert sorted(np.unique(s.labels)) == list(range(s.num_parts))
    assert _max_affine_residual(s) < 1e-9
    # ... and different parts really move differently.
    if s.num_parts > 1:
        merged = SampleAnimation(s.name, s.frames, s.faces, np.zeros_like(s.labels))
        assert _max_affine_residual(merged) > 1e-2


def test_elastic_wave_is_not_affine():
    s = make_sample("elastic_wave")
    assert s.labels is None and s.num_parts is None
    assert _max_affine_residual(SampleAnimation("w", s.frames, s.faces, np.zeros(s.frames.shape[1], int))) > 1e-2


def test_size_parameters():
    assert make_sample("rigid_parts", parts=6, resolution=6, frames=12).num_parts == 6
    assert make_sample("articulated_chain", segments=6, frames=20).frames.shape[0] == 20
    s = make_sample("components", pieces=5, groups=2)
    assert s.num_parts == 2 and s.frames.shape[1] == 5 * (4 * 8 + 2)
    assert make_sample("elastic_wave", nx=5, ny=4).frames.shape[1] == 20


def test_bad_names_and_parameters():
    with pytest.raises(OptionError, match="available: rigid_parts"):
        make_sample("teapot")
    with pytest.raises(OptionError, match="unexpected keyword"):
        make_sample("rigid_parts", colour="red")
    with pytest.raises(OptionError, match="groups"):
        make_sample("components", pieces=2, groups=3)
    with pytest.raises(OptionError, match="frames"):
        make_sample("single_triangle", frames=1)
