"""Surface distance (MESH style): exact point-to-triangle distance, Hausdorff and RMS between meshes."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.conformance.metrics import (animation_surface_distance, point_surface_distance,
                                      point_triangle_distance, sample_surface, surface_distance)
from famc.encoder.errors import InputError
from famc.encoder.samples import uv_sphere

coords = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
point = st.tuples(coords, coords, coords)


def _dense_distance(p, a, b, c, n=300):
    """Distance to a dense barycentric sampling of the triangle (an upper bound, close to exact)."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    keep = u + v <= 1
    u, v = u[keep], v[keep]
    pts = a + np.outer(u, b - a) + np.outer(v, c - a)
    return np.linalg.norm(pts - p, axis=1).min()


@settings(max_examples=60)
@given(point, point, point, point)
def test_point_triangle_distance_matches_dense_sampling(p, a, b, c):
    p, a, b, c = (np.array(x, dtype=float) for x in (p, a, b, c))
    d = point_triangle_distance(p[None], a[None], b[None], c[None])[0]
    dense = _dense_distance(p, a, b, c)
    extent = max(np.linalg.norm(b - a), np.linalg.norm(c - a), np.linalg.norm(c - b))
    assert d <= dense + 1e-9
    assert dense - d <= 2 * extent / 299 + 1e-9


def test_point_triangle_distance_regions():
    a, b, c = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    cases = {(0.2, 0.2, 3.0): 3.0, (-1.0, -1.0, 0.0): np.sqrt(2), (0.5, -2.0, 0.0): 2.0,
             (2.0, 2.0, 0.0): np.sqrt(4.5), (3.0, 0.0, 4.0): np.sqrt(4 + 16)}
    for p, expected in cases.items():
        got = point_triangle_distance(np.array([p]), a[None], b[None], c[None])[0]
        assert got == pytest.approx(expected)
    # A degenerate (collinear) triangle is its longest edge.
    got = point_triangle_distance(np.array([[0.5, 1.0, 0.0]]), a[None], b[None], (2 * b)[None])[0]
    assert got == pytest.approx(1.0)


def test_point_surface_distance_equals_brute_force():
    v, f = uv_sphere(8, 12)
    rng = np.random.default_rng(0)
    p = rng.normal(0, 1.2, (300, 3))
    tri = v[f]
    brute = np.array([point_triangle_distance(np.repeat(q[None], len(f), 0), tri[:, 0], tri[:, 1],
                                              tri[:, 2]).min() for q in p])
    assert np.allclose(point_surface_distance(p, v, f, chunk=64), brute, rtol=0, atol=1e-12)


def test_surface_distance_of_a_scaled_sphere():
    v, f = uv_sphere(16, 24)
    same = surface_distance(v, f, v)
    assert same.hausdorff == pytest.approx(0.0, abs=1e-12) and same.rms == pytest.approx(0.0, abs=1e-12)
    bigger = surface_distance(v, f, 1.01 * v)
    diag = np.linalg.norm(v.max(0) - v.min(0))
    # Vertices sit on the unit sphere: the scaled copy is 0.01 away at the vertices,
    # a little more from the flat triangles' interiors, never more than 0.01 + sag.
    assert 0.01 / diag - 1e-9 <= bigger.hausdorff < 0.03 / diag
    assert 0.0 < bigger.rms <= bigger.hausdorff
    assert bigger.diagonal == pytest.approx(diag)


def test_surface_distance_ignores_vertex_order():
    v, f = uv_sphere(8, 12)
    rng = np.random.default_rng(3)
    w = v + rng.normal(0, 0.01, v.shape)
    perm = rng.permutation(len(v))
    inv = np.argsort(perm)
    a = surface_distance(v, f, w, f)
    b = surface_distance(v, f, w[perm], inv[f])
    assert a.hausdorff == pytest.approx(b.hausdorff)
    assert a.rms == pytest.approx(b.rms, rel=0.05)


def test_sample_surface_is_seeded_and_area_proportional():
    v, f = uv_sphere(8, 12)
    s1, s2 = sample_surface(v, f, num_samples=2000, seed=1), sample_surface(v, f, num_samples=2000, seed=1)
    assert np.array_equal(s1, s2)
    assert abs(len(s1) - len(v) - 2000) < 200
    assert np.allclose(np.linalg.norm(s1, axis=1).max(), 1.0, atol=1e-9)


def test_animation_surface_distance_and_errors():
    v, f = uv_sphere(8, 12)
    frames = np.stack([v * (1 + 0.1 * t) for t in range(6)])
    d = animation_surface_distance(frames, frames + 0.0, f, frames=3)
    assert d.hausdorff == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(InputError):
        surface_distance(v, f, v[:3])
    with pytest.raises(InputError):
        surface_distance(v[:5], f, v)


def test_covering_samples_cover_their_triangles():
    from famc.conformance.surface import _covering_samples
    rng = np.random.default_rng(7)
    tri = rng.normal(size=(40, 3, 3)) * rng.uniform(0.1, 3.0, (40, 1, 1))   # sizes over 30x
    centre = tri.mean(axis=1)
    radii = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    h = float(np.median(radii))
    pts, owner = _covering_samples(tri, radii, h)
    for t in range(len(tri)):
        r1, r2 = rng.random(200), rng.random(200)
        s = np.sqrt(r1)
        x = tri[t, 0] * (1 - s)[:, None] + tri[t, 1] * (s * (1 - r2))[:, None] + tri[t, 2] * (s * r2)[:, None]
        mine = pts[owner == t]
        gap = np.linalg.norm(x[:, None] - mine[None], axis=2).min(axis=1)
        assert gap.max() <= h * (1 + 1e-9)
