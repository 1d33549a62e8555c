"""A face order that prefers a polygon's next triangle, for polygon_diagonals( ) (issue 11, quad21).

Measured, not landed (experiments/quad21_pair_order.py prints the figures).

With polygon_diagonals_flag (docs/mesh.md 8.1.4.2) the triangles of a polygon may
come in any order, and encoder.mesh_order orders them as a triangle mesh, priced
by mesh_faces( ) alone: on benchmarks/assets.py's dance quads only 36-40 % of the
quads have their two triangles one after the other, and 8.1.4.2's context for
"the partner is the previous triangle" is right 38 % of the time.

:func:`_pair_kernel` is mesh_order's greedy step over triangles (the ``newest``
groups, one per largest vertex, the first WINDOW left priced in each rotation by
mesh_kernels.walk_face over the counting sink) with one more kind of candidate:
the triangles not coded yet of the polygon coded last, priced ``bonus`` bits
below their cost.  ``same_group`` restricts those to the current group: taken
from a later group, a partner codes its new vertex out of index order, and that
cost 1.5 KB of faces on dance at bonus 0 (the greedy sees only the step it takes).
:func:`paired_orders` returns one order per bonus and greedy pass; the caller
prices them by mesh_faces( ) plus polygon_diagonals( ).
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from numba import njit

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import jitcache, sink
from famc.bitstream.cabac.sink import A_COST, A_METER, SINK_COUNT
from famc.bitstream.surface import Polygons
from famc.encoder.mesh_order import MAX_PASSES, WINDOW, _cap_states, _initial_states, newest_polygons

#: The preference (bits) for a polygon's next triangle, one order search each (the caller prices them).
BONUSES: tuple[float, ...] = (0.5, 4.0)
#: Partners from the current ``newest`` group only (see the module docstring).
SAME_GROUP = True
#: The last orders searched, by (V, digest of the polygons and their triangles).
_MEMO: dict[tuple[int, bytes], list[tuple[np.ndarray, np.ndarray]]] = {}
_NO_DATA = np.zeros(1, dtype=np.uint8)
_NO_DATA.setflags(write=False)


@njit(cache=True, _nrt=False)
def _put(tf, t, r, out, f):
    """Triangle ``tf[t]`` from its corner r (cyclic, orientation kept) into ``out[f]``."""
    for j in range(3):
        out[f, j] = tf[t, (r + j) % 3]


@njit(cache=True, _nrt=False)
def _price(out, f, head, nxt, cache, fill, cand, seen, last_new, V, base, trial, acc, st, no_data, no_out,
           info):
    """Bits (fixed point) of triangle ``out[f]`` coded next from the states ``base`` (left unchanged)."""
    for i in range(mk.NUM_FACE_CTX):
        trial[i] = base[i]
    s0, s1, s2 = seen[out[f, 0]], seen[out[f, 1]], seen[out[f, 2]]
    acc[A_COST] = 0
    mk.walk_face(SINK_COUNT, st, no_data, no_out, trial, acc, None, out, f, None, -1, head, nxt, cache, fill,
                 cand, seen, last_new, V, info)
    seen[out[f, 2]], seen[out[f, 1]], seen[out[f, 0]] = s2, s1, s0
    return acc[A_COST]


@njit(cache=True, _nrt=False)
def _remove(left, n_left, p):
    """``left[:n_left]`` without p (kept in order), and its new length."""
    for i in range(n_left):
        if left[i] == p:
            for k in range(i, n_left - 1):
                left[k] = left[k + 1]
            return n_left - 1
    return n_left


@njit(cache=True, _nrt=False, nogil=True)
def _pair_kernel(tf, units, gptr, poly, tptr, bonus, same_group, V, window, ctx, out, pick, work, no_data, no_out):
    """Fill ``out`` with the triangles ``tf`` greedily ordered and rotated, a polygon's next
    triangle preferred by ``bonus`` (fixed point bits).

    mesh_order's greedy step over triangles (``units``: the triangles in ``newest``
    order, group g = units[gptr[g]:gptr[g + 1]], one largest vertex; the first
    ``window`` left tried in each rotation, the cheapest coded, ties in newest order),
    with one more kind of candidate: every triangle not coded yet of the polygon
    ``poly`` of the triangle coded last (its triangles tf[tptr[p]:tptr[p + 1]], from any
    group), in each rotation, priced ``bonus`` below its cost.  ``pick[f]`` = (triangle,
    rotation) of the f-th coded.  ``work``: head, nxt, cache, cand, seen, left, done,
    capped, trial, acc, st, info.
    """
    head, nxt, cache, cand, seen, left, done, capped, trial, acc, st, info = work
    head[:] = -1
    seen[:] = 0
    done[:] = 0
    acc[A_METER] = 1
    fill = 0
    last_new = -1
    f = 0
    for g in range(gptr.shape[0] - 1):
        n_left = 0
        for i in range(gptr[g], gptr[g + 1]):
            if done[units[i]] == 0:
                left[n_left] = units[i]
                n_left += 1
        u = units[gptr[g]]
        top = max(tf[u, 0], tf[u, 1], tf[u, 2])       # the group's largest vertex
        while n_left > 0:
            _cap_states(ctx, capped, False)
            best, best_t, best_r = -1, 0, 0
            for i in range(min(n_left, window)):
                t = left[i]
                for r in range(3):
                    _put(tf, t, r, out, f)
                    c = _price(out, f, head, nxt, cache, fill, cand, seen, last_new, V, capped, trial, acc, st,
                               no_data, no_out, info)
                    if best < 0 or c < best:
                        best, best_t, best_r = c, t, r
            if f > 0:
                p = poly[pick[f - 1, 0]]
                for t in range(tptr[p], tptr[p + 1]):
                    if done[t] == 1 or (same_group and max(tf[t, 0], tf[t, 1], tf[t, 2]) != top):
                        continue
                    for r in range(3):
                        _put(tf, t, r, out, f)
                        c = _price(out, f, head, nxt, cache, fill, cand, seen, last_new, V, capped, trial, acc,
                                   st, no_data, no_out, info) - bonus
                        if c < best:
                            best, best_t, best_r = c, t, r
            _put(tf, best_t, best_r, out, f)
            last_new = mk.walk_face(SINK_COUNT, st, no_data, no_out, ctx, acc, None, out, f, None, -1, head, nxt,
                                    cache, fill, cand, seen, last_new, V, info)
            fill = mk.after_face(out, f, head, nxt, cache, fill, seen)
            pick[f, 0] = best_t
            pick[f, 1] = best_r
            done[best_t] = 1
            f += 1
            n_left = _remove(left, n_left, best_t)


def _work(T: int, V: int) -> tuple[np.ndarray, ...]:
    """Work arrays of :func:`_pair_kernel` (see its docstring)."""
    states = _initial_states()
    return (np.empty(V, np.int64), np.empty(3 * T, np.int64), np.zeros(mk.CACHE_SIZE, np.int64),
            np.zeros(mk.MAX_CANDIDATES, np.int64), np.empty(V, np.int64), np.empty(T, np.int64),
            np.zeros(T, np.uint8), states, states.copy(), sink.new_accumulator(meter=True),
            sink.count_state()[0], np.zeros(4, np.int64))


def paired_orders(faces: np.ndarray, polygon: np.ndarray, num_vertices: int, bonuses: tuple[float, ...] | None = None,
                  passes: int = MAX_PASSES, window: int = WINDOW) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(order, rotation)`` (T,) of the triangles ``faces`` (T, 3), triangle t of polygon
    ``polygon[t]`` (non-decreasing: the triangulation lists each polygon's triangles
    together): coded triangle k is ``faces[order[k]]`` from its corner ``rotation[k]``.  One
    per bonus and greedy pass of :func:`_pair_kernel`; each bonus's passes start from the
    initial states, each later pass from the states the previous one ended with, and stop at
    the first that repeats an earlier order (as mesh_order's greedy passes)."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    polygon = np.ascontiguousarray(polygon, dtype=np.int64)
    bonuses = BONUSES if bonuses is None else tuple(bonuses)
    T, V = faces.shape[0], int(num_vertices)
    if T == 0 or not bonuses:
        return []
    if np.any(np.diff(polygon) < 0) or polygon.min() < 0:
        raise ValueError("the triangles must list each polygon's together, in polygon order")
    digest = hashlib.sha256(faces.tobytes())
    digest.update(polygon.tobytes())
    digest.update(np.asarray(bonuses, dtype=np.float64).tobytes())
    key = (V, digest.digest())
    if key not in _MEMO:
        _MEMO.clear()
        _MEMO[key] = _search(faces, polygon, V, bonuses, passes, window)
    return [(o.copy(), r.copy()) for o, r in _MEMO[key]]


def _search(faces: np.ndarray, polygon: np.ndarray, V: int, bonuses: tuple[float, ...], passes: int,
            window: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`paired_orders` (not memoised)."""
    T = faces.shape[0]
    tptr = np.searchsorted(polygon, np.arange(int(polygon[-1]) + 2)).astype(np.int64)
    units = np.ascontiguousarray(newest_polygons(Polygons.from_triangles(faces))[0], dtype=np.int64)
    newest = faces.max(axis=1)[units]
    gptr = np.r_[np.flatnonzero(np.r_[True, newest[1:] != newest[:-1]]), T].astype(np.int64)
    work = _work(T, V)
    found: list[tuple[np.ndarray, np.ndarray]] = []
    for bonus in bonuses:
        ctx = _initial_states()
        seen: list[np.ndarray] = []
        for _ in range(passes):
            out = np.empty((T, 3), np.int64)
            pick = np.empty((T, 2), np.int64)
            _pair_kernel(faces, units, gptr, polygon, tptr, int(round(bonus * sink.ONE_BIT)), SAME_GROUP, V, int(window), ctx,
                         out, pick, work, _NO_DATA, np.zeros(1, np.uint8))
            if any(np.array_equal(out, o) for o in seen):
                break
            seen.append(out)
            found.append((pick[:, 0].copy(), pick[:, 1].copy()))
    return found


# numba checks only this file's source; the kernels it inlines live elsewhere.
_cache_path = getattr(getattr(_pair_kernel, "_cache", None), "cache_path", None)
if _cache_path:
    import famc.encoder.mesh_order as _mesh_order
    _src = Path(__file__).resolve()
    jitcache.refresh(Path(_cache_path), (_src, Path(mk.__file__).resolve(), Path(_mesh_order.__file__).resolve(),
                                          *jitcache.CABAC_SOURCES),
                     modules=(_src.stem,), stamp_name=f"famc-{_src.stem}-sources.sha256")

__all__ = ["paired_orders"]
