"""Conformance streams written syntax element by syntax element, to hit the corners of the text.

The encoder at its defaults never produces most of the cases where two
readings of the decoding process part: it orders faces so that candidate
walks are short, fits weights far inside their range, and so on.  The streams
here are built from payloads chosen directly (the payload writers of
:mod:`famc.bitstream` code them; nothing of the encoder is used), each
construction aimed at rules the mutation test (:mod:`famc.conformance.mutations`)
showed the encoder's streams leave untested:

* :func:`mesh_corners` — the face coder of 8.1.1 and the recipe of 8.1.2:
  more than CACHE_SIZE vertices and a cache hit at index 255, candidate walks
  that meet the MAX_WALK cap (repeated faces), a vertex of degree > 8 whose
  escape fills MAX_CANDIDATES, a degenerate face at the cap, both
  opposite-orientation walks contributing, and degenerate faces that decide a
  vertex's prediction kind;
* :func:`part_corners` — the skinning model and the part tree: neighbourhoods
  of 10 distinct labels (rank 7, the prev-flag rule beyond rank 8), the
  influence cap with candidates left, a weight beyond 2^(W+2), a negative
  weight mean, and part-tree ties and edge counts (7.4.3.1) under transforms
  whose residuals make the parent's context matter;
* :func:`residual_corners` — segment_residuals( ) on an open mesh with
  hand-made levels (every band class, a band whose only significant vertex is
  the last, a band gap, large remainders) and transforms at the edges of their
  ranges (7.4.3.4), with negative positions.

Every stream carries CRCs and decoded hashes of both scopes, like the encoder's.
"""
from __future__ import annotations

import numpy as np

from famc.bitstream import process
from famc.bitstream.headers import DecodedHash, EndOfStream, HashScope, SequenceHeader, decoded_md5
from famc.bitstream.influences import part_graph
from famc.bitstream.mesh import MeshPayload
from famc.bitstream.segment import AnimationSegmentPayload
from famc.bitstream.skinning_model import SkinningModelPayload
from famc.bitstream.stream import DecodingContext, build_stream
from famc.bitstream.units import UnitType

#: Grid of every stream here: origin 0, step 1.0 (binary32 bit patterns).
_ORIGIN = [0, 0, 0]
_STEP_ONE = 0x3F800000


class _Builder:
    """A stream assembled from payloads: sequence header, mesh, skinning model, segments."""

    def __init__(self, faces: np.ndarray, q1: np.ndarray, position_bits: int, num_frames: int,
                 segment_frames: int) -> None:
        V = q1.shape[0]
        self.ctx = DecodingContext()
        self.seq = SequenceHeader(level_idc=10, num_vertices=V, num_faces=len(faces),
                                  num_frames=num_frames, segment_frames=segment_frames)
        self.ctx.remember(UnitType.SEQUENCE_HEADER, self.seq)
        self.mesh = MeshPayload(ctx=self.ctx, origin=list(_ORIGIN), step=_STEP_ONE,
                                position_bits=position_bits, faces=np.asarray(faces, dtype=np.int64),
                                q1=np.asarray(q1, dtype=np.int64))
        self.ctx.remember(UnitType.MESH, self.mesh)
        self.skin: SkinningModelPayload | None = None
        self.segments: list[AnimationSegmentPayload] = []

    def skinning(self, labels: np.ndarray, num_parts: int, weight_bits: int = 0, max_influences: int = 1,
                 used: dict[int, tuple[int, int]] | None = None) -> None:
        """The model: ``used[v] = (part, weight)`` is v's one influence besides its own part
        (it must be a candidate of θ(v)); the own weight makes the row sum 2^W (8.2.5)."""
        V = len(labels)
        infl = np.full((V, max_influences), -1, dtype=np.int64)
        infl[:, 0] = labels
        wts = np.zeros_like(infl)
        for v, (k, w) in (used or {}).items():
            infl[v, 1], wts[v, 1] = k, w
        wts[:, 0] = (1 << weight_bits) - wts[:, 1:].sum(axis=1) if weight_bits else 1
        self.skin = SkinningModelPayload(ctx=self.ctx, num_parts=num_parts, weight_bits=weight_bits,
                                         max_influences=max_influences,
                                         labels=np.asarray(labels, dtype=np.int64), influences=infl,
                                         weights=wts)
        self.ctx.remember(UnitType.SKINNING_MODEL, self.skin)

    def centroids(self) -> np.ndarray:
        return process.part_centroids(self.mesh.q1, self.skin.labels, self.skin.num_parts)

    def identity(self, bl: int, bt: int) -> np.ndarray:
        return process.identity_transforms(self.centroids(), bl, bt)

    def segment(self, tq: np.ndarray, levels: np.ndarray, bl: int, bt: int, qstep: int,
                modes: tuple[int, int, int] = (0, 0, 0), weights: tuple[int, int, int] = (0, 0, 0)) -> None:
        """The next segment: ``modes`` is its transform_pred_mode and ``weights`` its
        parent_innovation_weight per parameter class (7.4.3.2)."""
        self.segments.append(AnimationSegmentPayload(
            ctx=self.ctx, segment_index=len(self.segments), transform_linear_bits=bl,
            transform_translation_bits=bt, residual_qstep=qstep,
            transform_pred_mode=np.array(modes, dtype=np.int64),
            parent_innovation_weight=np.array(weights, dtype=np.int64), tq=np.asarray(tq, dtype=np.int64),
            levels=np.asarray(levels, dtype=np.int64)))

    def stream(self) -> bytes:
        """The units, with a decoded hash after every segment and one for the whole animation."""
        units: list[tuple[UnitType, object]] = [(UnitType.SEQUENCE_HEADER, self.seq),
                                                (UnitType.MESH, self.mesh),
                                                (UnitType.SKINNING_MODEL, self.skin)]
        origin = np.array([process.float32_from_bits(b) for b in self.mesh.origin])
        step = process.float32_from_bits(self.mesh.step)
        frames = []
        for seg in self.segments:
            q = process.reconstruct_segment(seg, self.mesh.q1, self.centroids(), self.skin)
            frames.append(process.grid_to_positions(q, origin, step))
            units += [(UnitType.ANIMATION_SEGMENT, seg),
                      (UnitType.DECODED_HASH, DecodedHash(hash_scope=int(HashScope.SEGMENT),
                                                          segment_index=seg.segment_index,
                                                          hash_value=decoded_md5(frames[-1])))]
        units += [(UnitType.DECODED_HASH, DecodedHash(hash_value=decoded_md5(np.concatenate(frames)))),
                  (UnitType.END_OF_STREAM, EndOfStream())]
        return build_stream(units)


class _Vertices:
    """Vertex numbers handed out in order (the order the first frame is decoded in)."""

    def __init__(self, start: int = 0) -> None:
        self.count = start

    def take(self, n: int = 1) -> list[int]:
        out = list(range(self.count, self.count + n))
        self.count += n
        return out


def padded_candidates(faces: np.ndarray, labels: np.ndarray, num_parts: int) -> np.ndarray:
    """θ(v) of 8.2.2 per vertex as a (V, Lmax) int64 array padded with -1 (stream generation and
    tests; the decoder walks part_graph's CSR lists instead)."""
    labels = np.asarray(labels, dtype=np.int64)
    ptr, parts = part_graph(faces, labels, num_parts)
    counts = np.diff(ptr)
    width = int(counts.max(initial=0))
    table = np.full((num_parts, width), -1, dtype=np.int64)
    row = np.repeat(np.arange(num_parts), counts)
    table[row, np.arange(parts.size) - ptr[row]] = parts
    return table[labels]


def _random_motion(rng: np.random.Generator, ident: np.ndarray, frames: int, bl: int,
                   spread: float) -> np.ndarray:
    """(frames, K, 12) transforms: the identity plus a random walk of ±``spread`` units per frame,
    so that every residual differs and the context rules of 7.4.3.3 matter."""
    steps = rng.integers(-spread, spread + 1, size=(frames,) + ident.shape)
    steps[0] //= 2
    tq = ident[None] + np.cumsum(steps, axis=0)
    lin_max = (1 << (bl + 3)) - 1
    tq[..., :9] = np.clip(tq[..., :9], -lin_max, lin_max)
    return tq


# ------------------------------------------------------------------------------------- meshes

def _cache_after(faces: list[tuple[int, int, int]], size: int = 256) -> list[int]:
    """The move-to-front cache of 8.1.1 after ``faces`` (most recent first)."""
    cache: list[int] = []
    for face in faces:
        for v in face:
            if v in cache:
                cache.remove(v)
            elif len(cache) == size:
                cache.pop()
            cache.insert(0, v)
    return cache


def mesh_corner_faces() -> tuple[np.ndarray, int, dict[str, list[int]]]:
    """The faces of :func:`mesh_corners`, the vertex count and the vertices of each construction."""
    vs = _Vertices()
    faces: list[tuple[int, int, int]] = []
    nx, ny = 17, 16                                    # 272 vertices: more than CACHE_SIZE
    grid = np.array(vs.take(nx * ny)).reshape(ny, nx)
    for y in range(ny - 1):
        for x in range(nx - 1):
            a, b, c, d = grid[y, x], grid[y, x + 1], grid[y + 1, x + 1], grid[y + 1, x]
            faces += [(a, b, c), (a, c, d)]
    # A: a degenerate face (x, y, x) is the 16th and 17th corner of x's incident list: the cap of
    # MAX_WALK cuts between its corners, so the corner order within a face (higher j first) and
    # the cap itself decide whether y is candidate 1; the next face codes y there.
    x, y, a, b = vs.take(4)
    faces += [(x, y, x)] + [(a, x, b)] * 15 + [(x, y, vs.take()[0])]
    # B: an older face (c, x2, d) is x2's 17th corner: a cap of 17 would list c and d.
    x2, a2, b2, c2, d2 = vs.take(5)
    faces += [(c2, x2, d2)] + [(a2, x2, b2)] * 16 + [(x2, d2, vs.take()[0])]
    # C: a vertex of degree 11: the walk fills MAX_CANDIDATES = 8 and a new vertex escapes.
    hub, *ring = vs.take(12)
    faces += [(hub, ring[i], ring[i + 1]) for i in range(10)] + [(hub, vs.take()[0], ring[0])]
    # D: for j = 2 all four walks contribute; corner 2 is the third candidate (walk 3's).
    p, q, u, w1, t, w2 = vs.take(6)
    faces += [(p, u, w1), (q, w2, t), (p, q, w2)]
    # F: degenerate faces and the prediction kind (8.1.2): with them, p3 would be PARA (opp
    # of {p1, p2} = p1) and p5 would have no decoded neighbour (PREV).
    p1, p2, p3, p4, other, p5 = vs.take(6)
    faces += [(p1, p2, p1), (p1, p2, p3), (p4, p5, p5), (other, grid[0, 0], grid[0, 1])]
    # E: a cache hit at index 255, the last entry of a full cache.
    last = _cache_after(faces)[255]
    faces.append((last, ring[3], hub))
    marks = {"walk_cut": [x, y], "walk_17": [x2, d2], "hub": [hub], "walks_j2": [p, q, w2],
             "degenerate": [p3, p5], "cache_255": [last]}
    return np.array(faces, dtype=np.int64), vs.count, marks


def mesh_corners() -> bytes:
    """Stream c17: the face coder's caps and orders, and degenerate faces in the recipe (8.1)."""
    faces, V, _ = mesh_corner_faces()
    rng = np.random.default_rng(17)
    q1 = rng.integers(0, 1 << 10, size=(V, 3))
    b = _Builder(faces, q1, position_bits=10, num_frames=3, segment_frames=3)
    b.skinning(np.zeros(V, dtype=np.int64), 1)
    tq = _random_motion(rng, b.identity(8, 2), 3, 8, 3)
    b.segment(tq, np.zeros((3, V, 3), dtype=np.int64), 8, 2, 16)
    return b.stream()


# ------------------------------------------------------------------------------------- skinning

def part_corner_model() -> tuple[np.ndarray, np.ndarray, int, dict[int, tuple[int, int]], dict[str, list[int]]]:
    """Faces, labels, K, the used influences and the vertices of each construction of :func:`part_corners`."""
    vs = _Vertices()
    faces: list[tuple[int, int, int]] = []
    labels: dict[int, int] = {}
    used: dict[int, tuple[int, int]] = {}

    def part(vertices: list[int], k: int) -> list[int]:
        labels.update({v: k for v in vertices})
        return vertices

    # Isolated vertices: part_label_prev_flag without decoded neighbours (ctxIdx 9).
    for k in (0, 0, 11, 11, 0, 12):
        part(vs.take(), k)
    # Hub 1: ten neighbours of ten parts, one each; its label is R(v)[7] (rank 7).
    ring = [part(vs.take(), k)[0] for k in range(1, 11)]
    hub1 = part(vs.take(), labels[ring[2]])[0]
    faces += [(hub1, ring[i], ring[i + 1]) for i in range(9)]
    # Hub 2: the same, but its label is R(v)[9] and equals that of the vertex before it, which is
    # no neighbour: part_label_prev_flag is coded although label[v - 1] is in R(v).
    ring2 = [part(vs.take(), k)[0] for k in range(1, 11)]
    before = part(vs.take(), labels[ring2[0]])[0]
    hub2 = part(vs.take(), labels[ring2[0]])[0]
    faces += [(hub2, ring2[i], ring2[i + 1]) for i in range(9)]
    # Parts 11 and 12, the lower neighbours of the part-tree constructions.
    p11 = part(vs.take(10), 11)
    p12 = part(vs.take(10), 12)
    # Part 13: 3 x the same face to part 11 (6 counts, 2 distinct edges) against 4 single
    # edges to part 12 (4 counts): parent 11, but 12 when each edge counts once.
    a1, a2 = part(vs.take(2), 13)
    faces += [(a1, p11[0], p11[1])] * 3 + [(a1, p12[0], p12[1]), (a2, p12[2], p12[3])]
    # Part 14: 2 counts to each of 11 and 12: the tie goes to the smaller, 11.
    (d1,) = part(vs.take(), 14)
    faces += [(d1, p11[2], p11[3]), (d1, p12[4], p12[5])]
    # Part 15: 2 counts to 11, 4 to 12: parent 12, not the lowest neighbour.
    (e1,) = part(vs.take(), 15)
    faces += [(e1, p11[4], p11[5]), (e1, p12[6], p12[7]), (e1, p12[7], p12[8])]
    # Influences (W = 2, L = 2): a1 uses the first of its two candidates (11, 12) with a weight of
    # 20 (|w| < 2^(W+3) = 32, not < 16); the flags stop at the cap although 12 is left.
    used[a1] = (11, 20)
    # Part 0 fan: three decoded neighbours of part 0 use part 11 with weights summing to -4, so
    # pred = Floor(-5 / 6) = -1 for the centre (0 when rounded toward zero).
    fan = part(vs.take(3), 0)
    centre = part(vs.take(), 0)[0]
    faces += [(fan[0], fan[1], centre), (fan[1], fan[2], centre), (fan[2], p11[9], centre)]
    for v, w in zip(fan, (-1, -1, -2)):
        used[v] = (11, w)
    used[centre] = (11, 3)
    lab = np.array([labels[v] for v in range(vs.count)], dtype=np.int64)
    marks = {"hub_rank7": [hub1], "hub_prev_flag": [before, hub2], "tree": [13, 14, 15],
             "weights": [a1, centre]}
    return np.array(faces, dtype=np.int64), lab, 16, used, marks


def part_corners() -> bytes:
    """Stream c18: part labels, influences and the part tree at their corners (7.3, 8.2, 7.4.3.1)."""
    faces, labels, K, used, _ = part_corner_model()
    V = labels.size
    theta = padded_candidates(faces, labels, K)
    for v, (k, _) in used.items():
        assert k in theta[v], (v, k)
    rng = np.random.default_rng(18)
    q1 = rng.integers(0, 1 << 8, size=(V, 3))
    b = _Builder(faces, q1, position_bits=8, num_frames=4, segment_frames=4)
    b.skinning(labels, K, weight_bits=2, max_influences=2, used=used)
    tq = _random_motion(rng, b.identity(6, 2), 4, 6, 6)
    # every part below the root predicted from its parent's innovation, weights 1, 2, 1 (7.4.3.2)
    b.segment(tq, np.zeros((4, V, 3), dtype=np.int64), 6, 2, 16, weights=(1, 2, 1))
    return b.stream()


# ------------------------------------------------------------------------------------- residuals

def _grid_faces(nx: int, ny: int) -> np.ndarray:
    """An open grid of nx x ny vertices (row-major), two triangles per cell: border edges lie in
    one face, inner edges in two."""
    faces = []
    for y in range(ny - 1):
        for x in range(nx - 1):
            a, b, c, d = y * nx + x, y * nx + x + 1, (y + 1) * nx + x + 1, (y + 1) * nx + x
            faces += [(a, b, c), (a, c, d)]
    return np.array(faces, dtype=np.int64)


def _levels(rng: np.random.Generator, N: int, V: int) -> np.ndarray:
    """Levels with a heavy tail: mostly 0, often ±1..3, sometimes up to ±60, rarely ±3000."""
    mag = np.where(rng.random((N, V, 3)) < 0.55, 0, rng.integers(1, 4, size=(N, V, 3)))
    big = rng.random((N, V, 3)) < 0.12
    mag = np.where(big & (mag > 0), rng.integers(4, 61, size=(N, V, 3)), mag)
    huge = rng.random((N, V, 3)) < 0.01
    mag = np.where(huge & (mag > 0), rng.integers(1000, 3001, size=(N, V, 3)), mag)
    return mag * np.where(rng.random((N, V, 3)) < 0.5, -1, 1)


def residual_corners() -> bytes:
    """Stream c19: residual levels at the branches of 9.6 and transforms at the edges of 7.4.3.4."""
    nx, ny = 6, 5
    faces = _grid_faces(nx, ny)
    V = nx * ny
    rng = np.random.default_rng(19)
    q1 = rng.integers(0, 1 << 8, size=(V, 3))
    labels = (np.arange(V) % nx >= nx // 2).astype(np.int64)
    b = _Builder(faces, q1, position_bits=8, num_frames=11, segment_frames=9)
    b.skinning(labels, 2)
    # Segment 0: nine frequencies (every band class); band 2 has only its last vertex
    # significant (vertex_sig_flag inferred), band 4 is zero between significant bands 3 and 5.
    levels = _levels(rng, 9, V)
    levels[2] = 0
    levels[2, V - 1] = (0, 0, -5)
    levels[4] = 0
    levels[6, :, :2] = 0                       # z alone significant: coeff_sig_flag of z inferred
    tq = _random_motion(rng, b.identity(7, 1), 9, 7, 4)
    # diagonal entries extrapolated by half; part 1 predicted from part 0's innovation, weights 2, 1, 2
    b.segment(tq, levels, 7, 1, 24, modes=(1, 0, 0), weights=(2, 1, 2))
    # Segment 1: linear entries at ±(2^(bl+3) - 1) and beyond 2^(bl+2), translations at
    # ±(2^(20+bt) - 1): part 1 far on the negative side.
    bl, bt = 2, 0
    lin_max, tr_max = (1 << (bl + 3)) - 1, (1 << (20 + bt)) - 1
    tq = np.repeat(b.identity(bl, bt)[None], 2, axis=0)
    tq[0, 0, :9] = (lin_max, -20, 3, 17, -lin_max, 0, 1, 2, lin_max)
    tq[1, 0, :9] = (-lin_max, 18, -3, -17, lin_max, 5, 0, -2, 19)
    tq[:, 0, 9:] = ((tr_max, 1000, -tr_max), (tr_max - 7, -3, -tr_max + 1))
    tq[:, 1, 9:] = ((-tr_max, -tr_max, -tr_max), (-tr_max + 2, -tr_max, 12))
    tq[:, 1, :9] += rng.integers(-9, 10, size=(2, 9))
    b.segment(tq, _levels(rng, 2, V), bl, bt, 40)
    return b.stream()


#: The builders of the streams above, by the key the generator's StreamSpec names.
CORNER_BUILDERS = {"mesh_corners": mesh_corners, "part_corners": part_corners,
                   "residual_corners": residual_corners}

__all__ = ["CORNER_BUILDERS", "mesh_corners", "mesh_corner_faces", "part_corners", "part_corner_model",
           "residual_corners", "padded_candidates"]
