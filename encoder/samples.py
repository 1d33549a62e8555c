"""Small procedural animations with known structure.

Used by unit tests, conformance streams and the built-in demo: each generator
is deterministic for a given ``seed`` and returns a :class:`SampleAnimation`
whose mesh is a proper triangle mesh (consistently oriented, no duplicate
faces).  ``labels`` is the ground-truth partition into parts that each move
by one affine transform per frame, or ``None`` when the motion has no such
structure (``elastic_wave``).  Defaults stay small: a few hundred vertices
and 20–60 frames.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from famc.encoder.errors import OptionError


@dataclass
class SampleAnimation:
    """An animated mesh: ``frames`` (F, V, 3) over the fixed ``faces`` (T, 3)."""

    name: str
    frames: np.ndarray
    faces: np.ndarray
    labels: np.ndarray | None

    @property
    def num_parts(self) -> int | None:
        return None if self.labels is None else int(self.labels.max()) + 1


# --------------------------------------------------------------------------- meshes

def _grid_faces(rows: int, cols: int, wrap: bool = False) -> np.ndarray:
    """Two counter-clockwise triangles per cell of a rows × cols vertex grid
    (vertex ``i·cols + j``); with ``wrap`` the last column joins the first."""
    jmax = cols if wrap else cols - 1
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(jmax), indexing="ij")
    a = i * cols + j
    b = i * cols + (j + 1) % cols
    c = a + cols
    d = b + cols
    tri = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(-1, 3)
    return tri.astype(np.int64)


def _fan(centre: int, ring: np.ndarray, reverse: bool) -> np.ndarray:
    """Triangles joining ``centre`` to the closed ``ring``."""
    nxt = np.roll(ring, -1)
    tri = np.stack([np.full(ring.size, centre), nxt, ring], axis=1)
    return (tri[:, ::-1] if reverse else tri).astype(np.int64)


def uv_sphere(rings: int, segments: int, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented UV sphere: ``rings`` latitude circles of
    ``segments`` vertices plus two poles (vertices (rings·segments + 2, 3))."""
    theta = np.pi * np.arange(1, rings + 1) / (rings + 1)
    phi = 2 * np.pi * np.arange(segments) / segments
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    ring_pts = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1)
    verts = np.concatenate([ring_pts.reshape(-1, 3), [[0, 0, 1], [0, 0, -1]]]) * radius
    north, south = rings * segments, rings * segments + 1
    # Rings run from the north pole down, so the grid's (a, b, d) order is
    # counter-clockwise seen from outside once reversed.
    body = _grid_faces(rings, segments, wrap=True)[:, ::-1]
    first, last = np.arange(segments), (rings - 1) * segments + np.arange(segments)
    faces = np.concatenate([_fan(north, first, reverse=True), body, _fan(south, last, reverse=False)])
    return verts, faces


def tube(around: int, along: int, length: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented capped cylinder along +x from 0 to ``length``:
    ``along`` rings of ``around`` vertices, then the two cap centres."""
    x = np.linspace(0.0, length, along)
    phi = 2 * np.pi * np.arange(around) / around
    X, P = np.meshgrid(x, phi, indexing="ij")
    ring_pts = np.stack([X, radius * np.cos(P), radius * np.sin(P)], -1).reshape(-1, 3)
    verts = np.concatenate([ring_pts, [[0.0, 0, 0], [length, 0, 0]]])
    start, end = along * around, along * around + 1
    body = _grid_faces(along, around, wrap=True)
    faces = np.concatenate([_fan(start, np.arange(around), reverse=False), body,
                            _fan(end, (along - 1) * around + np.arange(around), reverse=True)])
    return verts, faces


# --------------------------------------------------------------------------- motions

def _rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations by ``angle[t]`` about the unit ``axis`` (Rodrigues)."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def _smooth(rng: np.random.Generator, frames: int, amplitude: float) -> np.ndarray:
    """A smooth periodic signal over ``frames`` that is 0 at the first frame."""
    t = np.arange(frames) / max(frames - 1, 1)
    freq, phase = rng.uniform(0.5, 1.5), rng.uniform(0, 2 * np.pi)
    return amplitude * (np.sin(2 * np.pi * freq * t + phase) - np.sin(phase))


def _random_motion(rng: np.random.Generator, frames: int, *, angle: float, shift: float,
                   strain: float) -> np.ndarray:
    """(F, 3, 4) transforms, identity at frame 1: rotation, translation and,
    if ``strain`` > 0, a time-varying stretch/shear."""
    R = _rotation(rng.normal(size=3), _smooth(rng, frames, angle))
    S = np.eye(3) + _smooth(rng, frames, 1.0)[:, None, None] * strain * rng.normal(size=(3, 3))
    T = np.stack([_smooth(rng, frames, shift) for _ in range(3)], axis=1)
    return np.concatenate([R @ S, T[:, :, None]], axis=2)


def _apply(A: np.ndarray, pts: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(F, n, 3) positions of ``pts`` moved by ``A`` about ``centre``.

    ``A[0]`` is the identity, so frame 1 is set to ``pts`` itself rather
    than to the rounded ``(pts − centre) + centre``.
    """
    moved = np.einsum("fij,nj->fni", A[:, :, :3], pts - centre) + centre + A[:, None, :, 3]
    moved[0] = pts
    return moved


# --------------------------------------------------------------------------- samples

def _parts_on_sphere(name: str, parts: int, resolution: int, frames: int, seed: int,
                     strain: float, by_longitude: bool) -> SampleAnimation:
    if parts < 1 or resolution < 3 or frames < 2:
        raise OptionError(f"{name}: need parts >= 1, resolution >= 3, frames >= 2")
    rng = np.random.default_rng(seed)
    verts, faces = uv_sphere(resolution, 2 * resolution)
    if by_longitude:
        ang = np.mod(np.arctan2(verts[:, 1], verts[:, 0]), 2 * np.pi)
        labels = np.minimum((ang / (2 * np.pi) * parts).astype(np.int64), parts - 1)
    else:
        labels = np.minimum(((1 - verts[:, 2]) / 2 * parts).astype(np.int64), parts - 1)
    out = np.empty((frames, verts.shape[0], 3))
    for k in range(parts):
        sel = labels == k
        A = _random_motion(rng, frames, angle=0.6, shift=0.4, strain=strain)
        out[:, sel] = _apply(A, verts[sel], verts[sel].mean(axis=0))
    return SampleAnimation(name, out, faces, labels)


def rigid_parts(parts: int = 4, resolution: int = 10, frames: int = 30,
                seed: int = 0) -> SampleAnimation:
    """A sphere cut into ``parts`` latitude bands, each moving rigidly."""
    return _parts_on_sphere("rigid_parts", parts, resolution, frames, seed, 0.0, False)


def affine_parts(parts: int = 4, resolution: int = 10, frames: int = 30,
                 seed: int = 0) -> SampleAnimation:
    """A sphere cut into ``parts`` longitude wedges, each moving by a
    time-varying affine map (rotation, stretch, shear, translation)."""
    return _parts_on_sphere("affine_parts", parts, resolution, frames, seed, 0.3, True)


def articulated_chain(segments: int = 4, around: int = 10, along: int = 33, frames: int = 40,
                      seed: int = 0) -> SampleAnimation:
    """A capped tube bending at ``segments − 1`` joints (rigid skinning).

    Each vertex follows the bone covering its rest x; bone j's pose is its
    parent's composed with a rotation about the joint (forward kinematics).
    """
    if segments < 1 or around < 3 or along < 2 or frames < 2:
        raise OptionError("articulated_chain: need segments >= 1, around >= 3, along >= 2, frames >= 2")
    rng = np.random.default_rng(seed)
    length = float(segments)
    verts, faces = tube(around, along, length, radius=0.2)
    labels = np.minimum(np.floor(verts[:, 0] * (1 - 1e-9)).astype(np.int64), segments - 1)
    pose = np.tile(np.eye(4), (frames, 1, 1))
    root = _random_motion(rng, frames, angle=0.3, shift=0.5, strain=0.0)
    pose[:, :3, :] = root
    out = np.empty((frames, verts.shape[0], 3))
    for j in range(segments):
        if j > 0:
            axis = np.array([0.0, 0.3, 1.0]) + 0.2 * rng.normal(size=3)
            R = _rotation(axis, _smooth(rng, frames, 0.9))
            joint = np.array([float(j), 0.0, 0.0])
            local = np.tile(np.eye(4), (frames, 1, 1))
            local[:, :3, :3] = R
            local[:, :3, 3] = joint - R @ joint
            pose = pose @ local
        sel = labels == j
        out[:, sel] = np.einsum("fij,nj->fni", pose[:, :3, :3], verts[sel]) + pose[:, None, :3, 3]
    return SampleAnimation("articulated_chain", out, faces, labels)


def elastic_wave(nx: int = 24, ny: int = 12, frames: int = 40, amplitude: float = 0.15,
                 seed: int = 0) -> SampleAnimation:
    """A flat sheet with a travelling transverse wave; no ground truth."""
    if nx < 2 or ny < 2 or frames < 2:
        raise OptionError("elastic_wave: need nx >= 2, ny >= 2, frames >= 2")
    rng = np.random.default_rng(seed)
    X, Y = np.meshgrid(np.linspace(0, 2, nx), np.linspace(0, 1, ny), indexing="ij")
    base = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    faces = _grid_faces(nx, ny)
    k, omega, phase = rng.uniform(2.5, 3.5), rng.uniform(1.5, 2.5), rng.uniform(0, 2 * np.pi)
    t = np.arange(frames)[:, None] / max(frames - 1, 1) * 2 * np.pi
    out = np.repeat(base[None], frames, axis=0)
    wave = np.sin(k * base[None, :, 0] - omega * t + phase) * (1 + 0.5 * base[None, :, 1])
    out[:, :, 2] = amplitude * (wave - wave[:1])
    return SampleAnimation("elastic_wave", out, faces, None)


def components(pieces: int = 9, groups: int = 3, resolution: int = 4, frames: int = 30,
               seed: int = 0) -> SampleAnimation:
    """Disconnected small spheres on a grid; pieces of a group share one
    rigid-plus-strain motion about the group's centroid (ground truth = group)."""
    if groups < 1 or pieces < groups or resolution < 2 or frames < 2:
        raise OptionError("components: need 1 <= groups <= pieces, resolution >= 2, frames >= 2")
    rng = np.random.default_rng(seed)
    sphere, sphere_faces = uv_sphere(resolution, 2 * resolution, radius=0.3)
    side = int(np.ceil(np.sqrt(pieces)))
    centres = np.array([[i % side, i // side, 0.0] for i in range(pieces)])
    group_of_piece = np.arange(pieces) % groups
    rng.shuffle(group_of_piece)
    n = sphere.shape[0]
    verts = (sphere[None] + centres[:, None]).reshape(-1, 3)
    faces = (sphere_faces[None] + n * np.arange(pieces)[:, None, None]).reshape(-1, 3)
    labels = np.repeat(group_of_piece, n)
    out = np.empty((frames, verts.shape[0], 3))
    for g in range(groups):
        sel = labels == g
        A = _random_motion(rng, frames, angle=0.5, shift=0.6, strain=0.2)
        out[:, sel] = _apply(A, verts[sel], verts[sel].mean(axis=0))
    return SampleAnimation("components", out, faces.astype(np.int64), _first_seen(labels))


def single_triangle(frames: int = 10, seed: int = 0) -> SampleAnimation:
    """One triangle in general motion (three points always fit one affine map)."""
    if frames < 2:
        raise OptionError("single_triangle: need frames >= 2")
    rng = np.random.default_rng(seed)
    verts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    out = verts[None] + np.cumsum(rng.normal(scale=0.1, size=(frames, 3, 3)), axis=0)
    out[0] = verts
    return SampleAnimation("single_triangle", out, np.array([[0, 1, 2]], dtype=np.int64),
                           np.zeros(3, dtype=np.int64))


def _first_seen(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered in order of first appearance."""
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    return rank[inv.ravel()]


SAMPLES: dict[str, Callable[..., SampleAnimation]] = {
    "rigid_parts": rigid_parts,
    "affine_parts": affine_parts,
    "articulated_chain": articulated_chain,
    "elastic_wave": elastic_wave,
    "components": components,
    "single_triangle": single_triangle,
}


def make_sample(name: str, **kwargs: object) -> SampleAnimation:
    """The sample ``name`` (a key of :data:`SAMPLES`) built with ``kwargs``."""
    try:
        generator = SAMPLES[name]
    except KeyError:
        raise OptionError(f"unknown sample {name!r}; available: {', '.join(SAMPLES)}") from None
    try:
        return generator(**kwargs)
    except TypeError as exc:
        raise OptionError(f"sample {name!r}: {exc}") from None
