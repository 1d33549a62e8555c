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
* ``greedy1``, ``greedy2``, … — the same groups of faces (one group per largest
  vertex), but inside each group the next face and its rotation are the
  cheapest as the coder itself prices them (:func:`_greedy_kernel`): one face of
  the normative walk, ``mesh_kernels.walk_face``, over the counting sink, from
  the context states the faces chosen so far leave; the second pass starts from
  the states the first ended with.

Every candidate is priced by the whole walk over the counting sink
(:func:`faces_cost`), so the search has no model of the syntax of its own.
Measured bits per triangle (docs/mesh.md): 18.2 / 13.2 / 11.0 / 13.5 in the
file order of chicken / cow / dance / horse-gallop, 7.5 / 5.3 / 3.7 / 7.0 in
the chosen order.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from numba import njit

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import jitcache, sink
from famc.bitstream.cabac.coder import CabacEncoder
from famc.bitstream.cabac.sink import A_COST, A_METER, SINK_COUNT
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.mesh import FACES_CODEC, MESH_PRE_CTX_STATE, MeshPayload, count_faces
from famc.bitstream.stream import DecodingContext

#: Faces of a group compared at each greedy step (the first ones left, in ``newest`` order).
WINDOW = 12
#: Most greedy passes, each a candidate order (see :func:`greedy_orders`).
MAX_PASSES = 6
#: Largest pStateIdx a context has while the greedy step compares faces (p_LPS >= 1/33):
#: near-certain states lock the greedy choice into one habit (dance: 1 % more bits
#: uncapped; any cap from 48 to 58 does as well as this one).  The states the chosen
#: faces advance are the coder's own, uncapped.
MAX_TRIAL_STATE = 54
#: The last order chosen, by (V, T, digest of the input faces).
_MEMO: dict[tuple[int, int, bytes], np.ndarray] = {}
#: The stream placeholder of a counting walk (read-only, the typing of mesh_kernels' walks).
_NO_DATA = np.zeros(1, dtype=np.uint8)
_NO_DATA.setflags(write=False)


def rotate_newest_last(faces: np.ndarray) -> np.ndarray:
    """Every face cyclically rotated so that its largest vertex index is the last corner."""
    k = (np.argmax(faces, axis=1) + 1) % 3
    return np.take_along_axis(faces, (k[:, None] + np.arange(3)) % 3, axis=1)


def newest_order(faces: np.ndarray) -> np.ndarray:
    """Faces sorted by (largest, middle, smallest) vertex index, each with the largest last."""
    s = np.sort(faces, axis=1)
    order = np.lexsort((s[:, 0], s[:, 1], s[:, 2]))
    return rotate_newest_last(faces[order])


# ---- the greedy order: priced by the coder's own walk, through its counting sink ----------

@njit(cache=True, _nrt=False)
def _face_cost(out, f, head, nxt, cache, fill, cand, seen, last_new, num_vertices, capped, trial, acc,
               no_st, no_data, no_out, info):
    """Bits (fixed point) of ``out[f]`` coded next, from the states ``capped`` (left unchanged).

    mesh_kernels.walk_face over the counting sink, on a copy of the face contexts;
    the ``seen`` marks it makes are undone.
    """
    for i in range(trial.shape[0]):
        trial[i] = capped[i]
    s0, s1, s2 = seen[out[f, 0]], seen[out[f, 1]], seen[out[f, 2]]
    acc[A_COST] = 0
    mk.walk_face(SINK_COUNT, no_st, no_data, no_out, trial, acc, None, out, f, head, nxt, cache, fill, cand,
                 seen, last_new, num_vertices, info)
    seen[out[f, 2]], seen[out[f, 1]], seen[out[f, 0]] = s2, s1, s0
    return acc[A_COST]


@njit(cache=True, _nrt=False)
def _greedy_kernel(src, gptr, num_vertices, window, ctx, out, work, no_data, no_out):
    """Fill ``out`` with the faces of ``src`` (newest order), each group greedily reordered.

    Group g is ``src[gptr[g]:gptr[g+1]]`` (one largest vertex).  At each step
    the first ``window`` faces left in the group are tried in their 3 rotations
    and the cheapest under the context states ``ctx`` is coded (the states then
    advance as the coder's would); ties keep the ``newest`` order and rotation.
    ``work``: head, nxt, cache, cand, seen, left, capped, trial, acc, st, info.
    """
    head, nxt, cache, cand, seen, left, capped, trial, acc, st, info = work
    head[:] = -1
    seen[:] = 0
    acc[A_METER] = 1
    fill = 0
    last_new = -1
    f = 0
    for g in range(gptr.shape[0] - 1):
        n_left = gptr[g + 1] - gptr[g]
        for i in range(n_left):
            left[i] = gptr[g] + i
        while n_left > 0:
            for i in range(capped.shape[0]):
                capped[i] = min(ctx[i], (MAX_TRIAL_STATE << 1) | (ctx[i] & 1))
            best, best_i, best_r = -1, 0, 0
            for i in range(min(n_left, window)):
                for r in range(3):
                    for j in range(3):
                        out[f, j] = src[left[i], (r + j) % 3]
                    c = _face_cost(out, f, head, nxt, cache, fill, cand, seen, last_new, num_vertices, capped,
                                   trial, acc, st, no_data, no_out, info)
                    if best < 0 or c < best:
                        best, best_i, best_r = c, i, r
            for j in range(3):
                out[f, j] = src[left[best_i], (best_r + j) % 3]
            last_new = mk.walk_face(SINK_COUNT, st, no_data, no_out, ctx, acc, None, out, f, head, nxt, cache,
                                    fill, cand, seen, last_new, num_vertices, info)
            fill = mk.after_face(out, f, head, nxt, cache, fill)
            for i in range(best_i, n_left - 1):    # keep the rest in newest order
                left[i] = left[i + 1]
            n_left -= 1
            f += 1


def _initial_states() -> np.ndarray:
    """The mesh block's context states at its start (Table 7-3)."""
    return np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)


def _greedy_work(T: int, V: int) -> tuple[np.ndarray, ...]:
    """Work arrays of :func:`_greedy_kernel` (see its docstring)."""
    states = np.empty(mk.NUM_FACE_CTX, np.uint8)        # the coder's context type
    return (np.empty(V, np.int64), np.empty(3 * T, np.int64), np.zeros(mk.CACHE_SIZE, np.int64),
            np.zeros(mk.MAX_CANDIDATES, np.int64), np.empty(V, np.int64), np.empty(T, np.int64),
            states, states.copy(), sink.new_accumulator(meter=True), sink.count_state()[0],
            np.zeros(4, np.int64))


def greedy_orders(faces: np.ndarray, num_vertices: int, passes: int = MAX_PASSES,
                  window: int = WINDOW) -> list[np.ndarray]:
    """The ``newest`` groups reordered and rotated greedily by the coder's rate, one order per pass.

    Each pass starts from the context states the previous pass ended with, so a
    later pass chooses with the statistics its own kind of order produces (the
    first pass starts from equiprobable bins and can settle on a poorer habit).
    The passes stop at the first that repeats its predecessor's order (a fixed
    point: on the test meshes every later pass repeats it too), after 3-5 passes.
    """
    src = np.ascontiguousarray(newest_order(faces), dtype=np.int64)
    if src.size and not 0 <= src.min() <= src.max() < num_vertices:
        # The compiled search indexes its per-vertex arrays by these unchecked.
        raise ValueError(f"face indices must lie in 0..{num_vertices - 1}")
    newest = src[:, 2]
    gptr = np.r_[np.flatnonzero(np.r_[True, newest[1:] != newest[:-1]]), len(src)]
    ctx = _initial_states()[:mk.NUM_FACE_CTX].copy()
    work = _greedy_work(len(src), int(num_vertices))
    orders: list[np.ndarray] = []
    for _ in range(passes):
        out = np.empty_like(src)
        _greedy_kernel(src, gptr.astype(np.int64), int(num_vertices), int(window), ctx, out, work,
                       _NO_DATA, np.zeros(1, np.uint8))
        if orders and np.array_equal(out, orders[-1]):
            break
        orders.append(out)
    return orders


# ---- choosing the order ----------------------------------------------------------------------

def faces_cost(faces: np.ndarray, num_vertices: int) -> float:
    """Bits of ``mesh_faces( )`` for ``faces`` in this order, alone in a block: the normative
    walk over the counting sink (the coder's ideal code length, a few bits from its output)."""
    return count_faces(_initial_states(), faces, num_vertices)


def faces_bits(faces: np.ndarray, num_vertices: int) -> int:
    """Bits of ``mesh_faces( )`` for ``faces`` in this order (coded for real, alone in a block)."""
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
        bits = {name: faces_cost(order, num_vertices) for name, order in orders.items()}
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
           "rotate_newest_last", "faces_cost", "faces_bits"]
