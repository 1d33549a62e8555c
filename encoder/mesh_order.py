"""Encoder-side order and rotation of the faces for the MESH unit (non-normative, docs/mesh.md).

The face coder of clause 8.1.1 codes each corner as an adjacency candidate, a
cache position or a difference to ``lastNew + 1``.  All three are cheap only
when the faces come in a coherent order: a face's first two corners recently
used and adjacent, its new vertex the next index.  The file order of a mesh is
rarely that, and the vertex order (which the animation data is indexed by) is
fixed, so this module reorders and rotates the faces instead.  The decoded
faces then equal the input as a multiset of triangles, each up to a cyclic
rotation (orientation, degenerate and duplicate faces kept).

Candidate orders, each coded with the normative coder and the smallest kept
(:func:`order_faces`):

* ``input`` — the file order, unchanged;
* ``newest`` — faces sorted by their largest vertex index (then the middle,
  then the smallest), each rotated so that the largest comes last: a vertex is
  then first used in index order (``face_new_delta`` = 0) by a face whose other
  corners are older, and the faces around it follow at once, while it is at
  the front of the cache;
* ``greedy1``, ``greedy2`` — the same groups of faces (one group per largest
  vertex), but inside each group the next face and its rotation are the
  cheapest under a running estimate of the coder's rates (:func:`_greedy_kernel`),
  which follows the normative candidate lists, cache and ``lastNew`` exactly;
  the second pass starts from the estimate the first ended with.

Measured bits per triangle (docs/mesh.md): 18.2 / 13.2 / 11.0 / 13.5 in the
file order of chicken / cow / dance / horse-gallop, 7.6 / 5.4 / 3.8 / 7.0 in
the chosen order.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from numba import njit

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.coder import CabacEncoder
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.mesh import FACES_CODEC, MESH_PRE_CTX_STATE, MeshPayload
from famc.bitstream.stream import DecodingContext

#: Faces of a group compared at each greedy step (the first ones left, in ``newest`` order).
WINDOW = 12
#: Greedy passes, each a candidate order (see :func:`greedy_orders`).
PASSES = 2
#: The last order chosen, by (V, T, digest of the input faces).
_MEMO: dict[tuple[int, int, bytes], np.ndarray] = {}
#: Counts of a bin estimate are halved past this total (each kept >= 1), so that the
#: estimate adapts about as fast as a CABAC context does and never calls a bin value
#: rarer than about 1/33 (the engine's most skewed state is about 1/50): near-certain
#: estimates lock the greedy choice into one habit.
COUNT_LIMIT = 32.0


def rotate_newest_last(faces: np.ndarray) -> np.ndarray:
    """Every face cyclically rotated so that its largest vertex index is the last corner."""
    k = (np.argmax(faces, axis=1) + 1) % 3
    return np.take_along_axis(faces, (k[:, None] + np.arange(3)) % 3, axis=1)


def newest_order(faces: np.ndarray) -> np.ndarray:
    """Faces sorted by (largest, middle, smallest) vertex index, each with the largest last."""
    s = np.sort(faces, axis=1)
    order = np.lexsort((s[:, 0], s[:, 1], s[:, 2]))
    return rotate_newest_last(faces[order])


# ---- the greedy order: a rate estimate that follows the normative coder --------------------

@njit(cache=True)
def _bin_cost(counts, i, b, update):
    """Estimated bits of bin value ``b`` in context ``i`` (adaptive counts); optionally learn it."""
    c = np.log2((counts[i, 0] + counts[i, 1]) / counts[i, b])
    if update:
        counts[i, b] += 1.0
        if counts[i, 0] + counts[i, 1] > COUNT_LIMIT:
            counts[i, 0] = max(0.5 * counts[i, 0], 1.0)
            counts[i, 1] = max(0.5 * counts[i, 1], 1.0)
    return c


@njit(cache=True)
def _tu_cost(counts, value, base, n_ctx, cmax, update):
    """Estimated bits of a TU value (9.5): ones then a zero unless value == cmax."""
    c = 0.0
    for i in range(value):
        c += _bin_cost(counts, base + min(i, n_ctx - 1), 1, update)
    if value < cmax:
        c += _bin_cost(counts, base + min(value, n_ctx - 1), 0, update)
    return c


@njit(cache=True)
def _uegk_cost(counts, value, base, n_ctx, k, ucoff, signed, update):
    """Estimated bits of a UEGk value: TU prefix, EGk suffix and sign in bypass bins."""
    m = abs(value)
    c = _tu_cost(counts, min(m, ucoff), base, n_ctx, ucoff, update)
    if m >= ucoff:
        x = m - ucoff
        while x >= (1 << k):       # EGk: one bin per doubling, a stop bin, then k bits
            c += 1.0
            x -= 1 << k
            k += 1
        c += 1.0 + k
    if signed and value != 0:
        c += 1.0
    return c


@njit(cache=True)
def _face_cost(faces, f, head, nxt, cache, fill, cand, seen, last_new, counts, update):
    """Estimated bits of face ``faces[f]`` coded now (8.1.1, as in enc_faces); its lastNew after.

    ``seen`` is restored unless ``update``; the caller registers the face afterwards.
    """
    bits = 0.0
    marked = np.full(3, -1, np.int64)
    for j in range(3):
        v = faces[f, j]
        done = False
        if j > 0:
            n = mk.candidates(faces, head, nxt, j, faces[f, 0], faces[f, 1], cand)
            if n > 0:
                p = mk.find_index(cand, n, v)
                bits += _tu_cost(counts, p, mk.CTX_ADJ + (j - 1) * mk.NB_ADJ, mk.NB_ADJ, n, update)
                done = p < n
        if not done:
            g = 0 if j == 0 else 1
            p = mk.find_index(cache, fill, v)
            if fill > 0:
                bits += _bin_cost(counts, mk.CTX_HIT + g, 1 if p < fill else 0, update)
            if p < fill:
                bits += _uegk_cost(counts, p, mk.CTX_CACHE + g * mk.NB_CACHE, mk.NB_CACHE,
                                   mk.K_CACHE, mk.UCOFF_CACHE, False, update)
            else:
                bits += _uegk_cost(counts, v - (last_new + 1), mk.CTX_NEW + g * mk.NB_NEW,
                                   mk.NB_NEW, mk.K_NEW, mk.UCOFF_NEW, True, update)
        if seen[v] == 0:
            seen[v] = 1
            marked[j] = v
            last_new = v
    if not update:
        for j in range(3):
            if marked[j] >= 0:
                seen[marked[j]] = 0
    return bits, last_new


@njit(cache=True)
def _greedy_kernel(src, gptr, num_vertices, window, counts, out):
    """Fill ``out`` with the faces of ``src`` (newest order), each group greedily reordered.

    Group g is ``src[gptr[g]:gptr[g+1]]`` (one largest vertex).  At each step
    the first ``window`` faces left in the group are tried in their 3 rotations
    and the cheapest estimate is coded; ties keep the ``newest`` order and
    rotation.  ``counts`` (the rate estimate) is learnt as the faces are coded.
    """
    T = src.shape[0]
    head = np.full(num_vertices, -1, np.int64)
    nxt = np.empty(3 * T, np.int64)
    cache = np.zeros(mk.CACHE_SIZE, np.int64)
    cand = np.zeros(mk.MAX_CANDIDATES, np.int64)
    seen = np.zeros(num_vertices, np.int64)
    left = np.empty(T, np.int64)
    fill = 0
    last_new = -1
    f = 0
    for g in range(gptr.shape[0] - 1):
        n_left = gptr[g + 1] - gptr[g]
        for i in range(n_left):
            left[i] = gptr[g] + i
        while n_left > 0:
            best, best_i, best_r = np.inf, 0, 0
            for i in range(min(n_left, window)):
                for r in range(3):
                    for j in range(3):
                        out[f, j] = src[left[i], (r + j) % 3]
                    c, _ = _face_cost(out, f, head, nxt, cache, fill, cand, seen, last_new,
                                      counts, False)
                    if c < best:
                        best, best_i, best_r = c, i, r
            for j in range(3):
                out[f, j] = src[left[best_i], (best_r + j) % 3]
            _, last_new = _face_cost(out, f, head, nxt, cache, fill, cand, seen, last_new,
                                     counts, True)
            fill = mk.after_face(out, f, head, nxt, cache, fill)
            for i in range(best_i, n_left - 1):    # keep the rest in newest order
                left[i] = left[i + 1]
            n_left -= 1
            f += 1


def greedy_orders(faces: np.ndarray, num_vertices: int, passes: int = PASSES,
                  window: int = WINDOW) -> list[np.ndarray]:
    """The ``newest`` groups reordered and rotated greedily by estimated rate, one order per pass.

    Each pass starts from the rate estimate the previous pass ended with, so a
    later pass chooses with the statistics its own kind of order produces (the
    first pass starts from equiprobable bins and can settle on a poorer habit).
    """
    src = np.ascontiguousarray(newest_order(faces), dtype=np.int64)
    newest = src[:, 2]
    gptr = np.r_[np.flatnonzero(np.r_[True, newest[1:] != newest[:-1]]), len(src)]
    counts = np.ones((mk.NUM_FACE_CTX, 2), np.float64)
    orders = []
    for _ in range(passes):
        out = np.empty_like(src)
        _greedy_kernel(src, gptr.astype(np.int64), int(num_vertices), int(window), counts, out)
        orders.append(out)
    return orders


# ---- choosing the order ----------------------------------------------------------------------

def faces_bits(faces: np.ndarray, num_vertices: int) -> int:
    """Bits of ``mesh_faces( )`` for ``faces`` in this order (the normative coder, alone in a block)."""
    ctx = DecodingContext(seq=SequenceHeader(num_vertices=int(num_vertices),
                                             num_faces=int(faces.shape[0])))
    enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=2 * faces.shape[0] + 64)
    FACES_CODEC.encode(enc, MeshPayload(ctx=ctx), faces)
    return 8 * len(enc.finish())


def candidate_orders(faces: np.ndarray, num_vertices: int) -> dict[str, np.ndarray]:
    """The candidate face orders of the module docstring, by name."""
    orders = {"input": faces, "newest": newest_order(faces)}
    for i, order in enumerate(greedy_orders(faces, num_vertices)):
        orders[f"greedy{i + 1}"] = order
    return orders


def order_faces(faces: np.ndarray, num_vertices: int, keep_order: bool = False) -> np.ndarray:
    """The faces in the candidate order that codes smallest (``faces`` itself if ``keep_order``).

    The result holds the same oriented triangles as ``faces`` (each up to a
    cyclic rotation), as an int64 (T, 3) array.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if keep_order or faces.shape[0] < 2:
        return faces
    # Rate searches build the model of one animation several times: order it once.
    key = (int(num_vertices), faces.shape[0], hashlib.sha256(faces.tobytes()).digest())
    if key not in _MEMO:
        orders = candidate_orders(faces, num_vertices)
        bits = {name: faces_bits(order, num_vertices) for name, order in orders.items()}
        _MEMO.clear()
        _MEMO[key] = orders[min(bits, key=bits.__getitem__)]   # ties: the first, "input"
    return _MEMO[key].copy()


# numba checks only this file's source; the mesh kernels it inlines live elsewhere.
_cache_path = getattr(getattr(_greedy_kernel, "_cache", None), "cache_path", None)
if _cache_path:
    _src = Path(__file__).resolve()
    jitcache.refresh(Path(_cache_path), (_src, Path(mk.__file__).resolve(), *jitcache.CABAC_SOURCES),
                     modules=(_src.stem,), stamp_name=f"famc-{_src.stem}-sources.sha256")

__all__ = ["order_faces", "candidate_orders", "newest_order", "greedy_orders",
           "rotate_newest_last", "faces_bits"]
