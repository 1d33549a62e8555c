"""Compiled coding of the MESH unit (docs/mesh.md 7.2.2, 8.1): faces and the first frame.

Two pairs of numba kernels run inside the mesh payload's CABAC block:

* :func:`enc_faces` / :func:`dec_faces` — connectivity (8.1.1).  Each face index
  is coded, in face order and corner order, as a position in a short list of
  *adjacency candidates* (vertices that previous faces place next to the
  corners already coded, orientation-consistent ones first), else as a position
  in a move-to-front *cache* of recently used vertices, else as the signed
  difference to ``last_new + 1`` (last_new: the last vertex that a face used
  for the first time).
* :func:`enc_first_frame` / :func:`dec_first_frame` — first-frame grid
  coordinates (8.1.3), each vertex predicted by its *recipe* (multi-way
  parallelogram, mean of decoded neighbours, previous vertex or the box centre)
  and its residual coded per coordinate with context sets chosen from the
  residual magnitudes of the vertices the prediction used.

The recipe depends on the connectivity only and is derived vectorised with
numpy by :func:`prediction_recipe` (8.1.2); the kernels only follow it.

Kernels take the CABAC state first (``es, out, ctx`` or ``ds, data, ctx``, the
signature of :meth:`CabacEncoder.run`), allocate nothing (work arrays are
passed in) and report a decoding error through ``info = [code, index]`` while
the engine's own errors stay in ``ds`` (the Python wrapper checks both).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.binarization import dec_tu, dec_uegk, enc_tu, enc_uegk
from famc.bitstream.cabac.engine import (dec_bypass, dec_decision, dec_status, enc_bypass,
                                         enc_decision)

mesh_jit = njit(cache=True, _nrt=False)

# ---- face coding (8.1.1) ------------------------------------------------------------------
CACHE_SIZE = 256         #: entries of the move-to-front vertex cache
MAX_CANDIDATES = 8       #: adjacency candidates per corner
MAX_WALK = 16            #: incident corners visited per vertex when listing candidates
NB_ADJ = 4               #: contexts of face_adj_idx per corner (1, 2)
NB_CACHE = 6             #: contexts of face_cache_idx per corner group (0; 1 and 2)
UCOFF_CACHE = 6          #: uCoff of face_cache_idx's UEGk
K_CACHE = 2              #: Exp-Golomb order of face_cache_idx's suffix
NB_NEW = 4               #: contexts of face_new_delta per corner group
UCOFF_NEW = 4            #: uCoff of face_new_delta's UEGk
K_NEW = 2                #: Exp-Golomb order of face_new_delta's suffix

CTX_ADJ = 0
CTX_HIT = CTX_ADJ + 2 * NB_ADJ           # face_cache_hit_flag, per corner group
CTX_CACHE = CTX_HIT + 2
CTX_NEW = CTX_CACHE + 2 * NB_CACHE
NUM_FACE_CTX = CTX_NEW + 2 * NB_NEW

# ---- first-frame coding (8.1.3) -----------------------------------------------------------
KIND_CONST, KIND_PREV, KIND_MEAN, KIND_PARA = 0, 1, 2, 3
MAX_POSITION_BITS = 18
NUM_CLASSES = 12         #: magnitude classes of the residual context sets
NB_LEN = MAX_POSITION_BITS + 1   #: contexts of res_len per set (one per bin)
NUM_SETS = 2 * NUM_CLASSES + 1   #: parallelogram classes, mean classes, the rest

CTX_LEN = NUM_FACE_CTX
CTX_MSB = CTX_LEN + NUM_SETS * NB_LEN   # first mantissa bin, by res_len
NUM_MESH_CTX = CTX_MSB + NB_LEN + 1

#: Decoding errors left in info[0]: the index of the face corner / vertex in info[1], the
#: decoded value in info[2] and the largest allowed one in info[3] (the smallest is 0).
MERR_NONE, MERR_INDEX, MERR_POSITION, MERR_CACHE = 0, 1, 2, 3


@mesh_jit
def _walk_add(faces, head, nxt, v, shift, exclude0, exclude1, cand, n):
    """Append to ``cand`` the vertex ``shift`` corners after ``v`` in v's recent faces."""
    c = head[v]
    for _ in range(MAX_WALK):
        if c < 0 or n >= MAX_CANDIDATES:
            break
        f = c // 3
        w = faces[f, (c % 3 + shift) % 3]
        if w != exclude0 and w != exclude1:
            dup = False
            for i in range(n):
                if cand[i] == w:
                    dup = True
                    break
            if not dup:
                cand[n] = w
                n += 1
        c = nxt[c]
    return n


@mesh_jit
def candidates(faces, head, nxt, j, i0, i1, cand):
    """8.1.1: adjacency candidates of corner j (1 or 2) given the corners i0 (and i1).

    Across an edge of a consistently oriented mesh the neighbour runs the other
    way: i1 precedes i0 in a face on edge (i0, i1); i2 precedes i1 or follows i0.
    Orientation-consistent vertices come first, then the opposite orientation.
    """
    if j == 1:
        n = _walk_add(faces, head, nxt, i0, 2, i0, i0, cand, 0)
        return _walk_add(faces, head, nxt, i0, 1, i0, i0, cand, n)
    n = _walk_add(faces, head, nxt, i1, 2, i0, i1, cand, 0)
    n = _walk_add(faces, head, nxt, i0, 1, i0, i1, cand, n)
    n = _walk_add(faces, head, nxt, i1, 1, i0, i1, cand, n)
    return _walk_add(faces, head, nxt, i0, 2, i0, i1, cand, n)


@mesh_jit
def find_index(arr, n, v):
    for i in range(n):
        if arr[i] == v:
            return i
    return n


@mesh_jit
def after_face(faces, f, head, nxt, cache, fill):
    """Register face f's corners as incident and move its vertices to the cache front."""
    for j in range(3):
        v = faces[f, j]
        nxt[3 * f + j] = head[v]
        head[v] = 3 * f + j
    for j in range(3):
        v = faces[f, j]
        p = find_index(cache, fill, v)
        if p == fill:
            if fill < CACHE_SIZE:
                fill += 1
            p = fill - 1
        for i in range(p, 0, -1):
            cache[i] = cache[i - 1]
        cache[0] = v
    return fill


@mesh_jit
def enc_faces(es, out, ctx, faces, head, nxt, cache, cand, seen):
    """Encode faces (T, 3); work arrays ``head``, ``seen`` (V,), ``nxt`` (3T,), ``cache``, ``cand``.

    The work arrays are reset here: :meth:`CabacEncoder.run` reruns a kernel
    whose output buffer overflowed, and the rerun must start from scratch.
    """
    head[:] = -1
    seen[:] = 0
    fill = 0
    last_new = -1
    for f in range(faces.shape[0]):
        for j in range(3):
            v = faces[f, j]
            done = False
            if j > 0:
                n = candidates(faces, head, nxt, j, faces[f, 0], faces[f, 1], cand)
                if n > 0:
                    p = find_index(cand, n, v)
                    enc_tu(es, out, ctx, p, CTX_ADJ + (j - 1) * NB_ADJ, NB_ADJ, n)
                    done = p < n
            if not done:
                g = 0 if j == 0 else 1
                p = find_index(cache, fill, v)
                if fill > 0:
                    enc_decision(es, out, ctx, CTX_HIT + g, 1 if p < fill else 0)
                if p < fill:
                    enc_uegk(es, out, ctx, p, CTX_CACHE + g * NB_CACHE, NB_CACHE,
                             K_CACHE, UCOFF_CACHE, False)
                else:
                    enc_uegk(es, out, ctx, v - (last_new + 1), CTX_NEW + g * NB_NEW, NB_NEW,
                             K_NEW, UCOFF_NEW, True)
            if seen[v] == 0:
                seen[v] = 1
                last_new = v
        fill = after_face(faces, f, head, nxt, cache, fill)


@mesh_jit
def dec_faces(ds, data, ctx, faces, num_vertices, head, nxt, cache, cand, seen, info):
    """Decode faces into ``faces`` (T, 3); an index outside 0..V-1 stops with MERR_INDEX."""
    head[:] = -1
    seen[:] = 0
    fill = 0
    last_new = -1
    for f in range(faces.shape[0]):
        if dec_status(ds) != 0:
            return
        for j in range(3):
            v = -1
            if j > 0:
                n = candidates(faces, head, nxt, j, faces[f, 0], faces[f, 1], cand)
                if n > 0:
                    p = dec_tu(ds, data, ctx, CTX_ADJ + (j - 1) * NB_ADJ, NB_ADJ, n)
                    if p < n:
                        v = cand[p]
            if v < 0:
                g = 0 if j == 0 else 1
                hit = 0
                if fill > 0:
                    hit = dec_decision(ds, data, ctx, CTX_HIT + g)
                if hit == 1:
                    p = dec_uegk(ds, data, ctx, CTX_CACHE + g * NB_CACHE, NB_CACHE,
                                 K_CACHE, UCOFF_CACHE, False)
                    if p >= fill:
                        info[0] = MERR_CACHE
                        info[1] = 3 * f + j
                        info[2] = p
                        info[3] = fill - 1
                        return
                    v = cache[p]
                else:
                    v = last_new + 1 + dec_uegk(ds, data, ctx, CTX_NEW + g * NB_NEW, NB_NEW,
                                                K_NEW, UCOFF_NEW, True)
                    if v < 0 or v >= num_vertices:
                        info[0] = MERR_INDEX
                        info[1] = 3 * f + j
                        info[2] = v
                        info[3] = num_vertices - 1
                        return
            faces[f, j] = v
            if seen[v] == 0:
                seen[v] = 1
                last_new = v
        fill = after_face(faces, f, head, nxt, cache, fill)


# ---- first frame (8.1.3) ------------------------------------------------------------------

@mesh_jit
def _predict(q, kind, ptr, refs, v, c, top):
    """8.1.3: prediction of coordinate c of vertex v from decoded vertices (top = 2^pb - 1)."""
    k = kind[v]
    if k == KIND_CONST:
        return (top + 1) >> 1
    if k == KIND_PREV:
        return q[refs[ptr[v]], c]
    s = 0
    if k == KIND_MEAN:
        n = ptr[v + 1] - ptr[v]
        for i in range(ptr[v], ptr[v + 1]):
            s += q[refs[i], c]
    else:
        n = (ptr[v + 1] - ptr[v]) // 3
        for i in range(ptr[v], ptr[v + 1], 3):
            s += q[refs[i], c] + q[refs[i + 1], c] - q[refs[i + 2], c]
    p = (2 * s + n) // (2 * n)
    return min(max(p, 0), top)


@mesh_jit
def _context_set(res_abs, kind, ptr, refs, v):
    """8.1.3: context set of vertex v from the mean residual magnitude of its references."""
    k = kind[v]
    if k != KIND_PARA and k != KIND_MEAN:
        return 2 * NUM_CLASSES
    s = 0
    for i in range(ptr[v], ptr[v + 1]):
        u = refs[i]
        s += res_abs[u, 0] + res_abs[u, 1] + res_abs[u, 2]
    m = s // (3 * (ptr[v + 1] - ptr[v]))
    cls = 0
    while m > 0 and cls < NUM_CLASSES - 1:
        m >>= 1
        cls += 1
    return cls if k == KIND_PARA else NUM_CLASSES + cls


@mesh_jit
def _bit_length(m):
    n = 0
    while m > 0:
        m >>= 1
        n += 1
    return n


@mesh_jit
def enc_first_frame(es, out, ctx, q, kind, ptr, refs, position_bits, res_abs):
    """Encode q (V, 3) in [0, 2^pb); ``res_abs`` (V, 3) int64 work array (see enc_faces)."""
    res_abs[:] = 0
    top = (1 << position_bits) - 1
    for v in range(q.shape[0]):
        base = CTX_LEN + _context_set(res_abs, kind, ptr, refs, v) * NB_LEN
        for c in range(3):
            r = q[v, c] - _predict(q, kind, ptr, refs, v, c, top)
            m = abs(r)
            n = _bit_length(m)
            enc_tu(es, out, ctx, n, base, NB_LEN, position_bits)
            if n >= 2:
                enc_decision(es, out, ctx, CTX_MSB + n, (m >> (n - 2)) & 1)
                for i in range(n - 3, -1, -1):
                    enc_bypass(es, out, (m >> i) & 1)
            if n > 0:
                enc_bypass(es, out, 1 if r < 0 else 0)
            res_abs[v, c] = m


@mesh_jit
def dec_first_frame(ds, data, ctx, q, kind, ptr, refs, position_bits, res_abs, info):
    """Decode q (V, 3); a coordinate outside 0..2^pb-1 stops with MERR_POSITION."""
    top = (1 << position_bits) - 1
    for v in range(q.shape[0]):
        if dec_status(ds) != 0:
            return
        base = CTX_LEN + _context_set(res_abs, kind, ptr, refs, v) * NB_LEN
        for c in range(3):
            n = dec_tu(ds, data, ctx, base, NB_LEN, position_bits)
            m = 0
            if n >= 1:
                m = 1
            if n >= 2:
                m = 2 | dec_decision(ds, data, ctx, CTX_MSB + n)
                for _ in range(n - 2):
                    m = (m << 1) | dec_bypass(ds, data)
            r = m
            if n > 0 and dec_bypass(ds, data) == 1:
                r = -m
            x = _predict(q, kind, ptr, refs, v, c, top) + r
            if x < 0 or x > top:
                info[0] = MERR_POSITION
                info[1] = 3 * v + c
                info[2] = x
                info[3] = top
                return
            q[v, c] = x
            res_abs[v, c] = m


# ---- the prediction recipe (8.1.2), vectorised ----------------------------------------------

@dataclass(frozen=True)
class Recipe:
    """8.1.2: per vertex v, ``kind[v]`` and ``refs[ptr[v]:ptr[v+1]]`` (all < v).

    KIND_PARA: triples (a, b, c) of parallelograms a + b - c; KIND_MEAN: the
    distinct decoded neighbours; KIND_PREV: [v - 1]; KIND_CONST: none.
    """
    kind: np.ndarray   # (V,) int64
    ptr: np.ndarray    # (V + 1,) int64
    refs: np.ndarray   # (M,) int64


def _parallelogram_terms(faces: np.ndarray, num_vertices: int) -> np.ndarray:
    """(n, 4) rows (v, a, b, c), sorted by v then face and corner (8.1.2 a)."""
    good = ((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
            & (faces[:, 0] != faces[:, 2]))
    fg = faces[good]
    # Corner j of face f: vertex v = f[j], opposite edge (a, b) = (f[j+1], f[j+2]).
    v = fg.reshape(-1)
    a = np.roll(fg, -1, axis=1).reshape(-1)
    b = np.roll(fg, -2, axis=1).reshape(-1)
    key = np.minimum(a, b) * num_vertices + np.maximum(a, b)
    # c(e) = the smallest vertex opposite edge e in any non-degenerate face.
    uniq, inv = np.unique(key, return_inverse=True)
    cmin = np.full(uniq.shape[0], num_vertices, dtype=np.int64)
    np.minimum.at(cmin, inv, v)
    c = cmin[inv]
    ok = (a < v) & (b < v) & (c < v)
    order = np.argsort(v[ok], kind="stable")
    return np.stack([v[ok], a[ok], b[ok], c[ok]], axis=1)[order]


def _neighbour_pairs(faces: np.ndarray, num_vertices: int) -> np.ndarray:
    """(n, 2) rows (v, u) with u < v joined by an edge, distinct, sorted (8.1.2 b)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    lo, hi = e.min(axis=1), e.max(axis=1)
    keep = lo != hi
    key = np.unique(hi[keep] * num_vertices + lo[keep])
    return np.stack([key // num_vertices, key % num_vertices], axis=1)


def prediction_recipe(faces: np.ndarray, num_vertices: int) -> Recipe:
    """8.1.2: the prediction recipe of every vertex, from the connectivity only."""
    V = int(num_vertices)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    para = _parallelogram_terms(faces, V)
    npara = np.bincount(para[:, 0], minlength=V)
    nb = _neighbour_pairs(faces, V)
    nmean = np.bincount(nb[:, 0], minlength=V)
    idx = np.arange(V)
    kind = np.where(npara > 0, KIND_PARA,
                    np.where(nmean > 0, KIND_MEAN, np.where(idx > 0, KIND_PREV, KIND_CONST)))
    nb = nb[kind[nb[:, 0]] == KIND_MEAN]
    prev = idx[kind == KIND_PREV]
    owners = np.concatenate([np.repeat(para[:, 0], 3), nb[:, 0], prev])
    values = np.concatenate([para[:, 1:].reshape(-1), nb[:, 1], prev - 1])
    order = np.argsort(owners, kind="stable")
    ptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(np.bincount(owners, minlength=V), out=ptr[1:])
    return Recipe(kind.astype(np.int64), ptr, values[order].astype(np.int64))


# ---- numba cache coherence ------------------------------------------------------------------

# numba checks only this file's source; the engine it inlines lives elsewhere.
jitcache.refresh_kernels(__file__, enc_faces)

__all__ = ["Recipe", "prediction_recipe", "enc_faces", "dec_faces", "candidates", "after_face",
           "find_index", "enc_first_frame",
           "dec_first_frame", "NUM_MESH_CTX", "MAX_POSITION_BITS", "CACHE_SIZE",
           "MAX_CANDIDATES", "MERR_NONE", "MERR_INDEX", "MERR_POSITION", "MERR_CACHE",
           "KIND_CONST", "KIND_PREV", "KIND_MEAN", "KIND_PARA"]
