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

Polygons (:func:`order_polygons`, the Asset profile's polygons_flag, 8.1.4) are
coded as their fans, which stay consecutive, so the unit of every candidate is
a polygon: the polygons are ordered and each keeps its cyclic corner order
(its orientation) but may start at any corner, which chooses its fan's
diagonals.  ``newest`` sorts them by their three largest indices, the largest
last; the greedy step tries each polygon in each rotation, prices its whole fan
(face_fan_flag included) with the same walk, one triangle after the other, and
keeps the cheapest per triangle.  Triangles without polygons_flag are that
search with polygons of 3 corners, which is exactly :func:`order_faces`.
"""
from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass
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
from famc.bitstream.surface import Polygons

#: Faces of a group compared at each greedy step (the first ones left, in ``newest`` order).
WINDOW = 12
#: Most greedy passes, each a candidate order (see :func:`greedy_orders`).
MAX_PASSES = 6
#: A pass after the first that saves less than this share of the cheapest pass before it
#: is the search's last: on the welded diagonals of horse-gallop's quads passes 3-6 saved
#: 3 of 15054 bytes together, so passes 4-6 (0.2 s) are no longer run
#: (experiments/asset13_greedy_passes.py), while a pass that helps saves 0.2-6 % (the test
#: animations' own faces reach the fixed point first).
MIN_PASS_GAIN = 0.0005
#: Largest pStateIdx a context has while the greedy step compares faces (p_LPS >= 1/33):
#: near-certain states lock the greedy choice into one habit (dance: 1 % more bits
#: uncapped; any cap from 48 to 58 does as well as this one).  The states the chosen
#: faces advance are the coder's own, uncapped.
MAX_TRIAL_STATE = 54
#: Polygons of more corners are tried in their ``newest`` rotation only: pricing every
#: rotation of a fan costs d·(d − 2) triangles.
MAX_ROTATED_DEGREE = 16
#: The searches of the last polygon lists ordered (:class:`_Searched`), by (V, polygons_flag,
#: digest of the input polygons), oldest first: an asset's forms order up to six lists and
#: then continue the chosen one (encoder.asset_mesh), and rate searches build the model of
#: one animation several times.
_MEMO: dict[tuple[int, bool, bytes], "_Searched"] = {}
MEMO_SIZE = 8
#: One search at a time: a memo entry is continued in place (encodes in threads of one process).
_MEMO_LOCK = threading.Lock()
#: The stream placeholder of a counting walk (read-only, the typing of mesh_kernels' walks).
_NO_DATA = np.zeros(1, dtype=np.uint8)
_NO_DATA.setflags(write=False)


@dataclass(frozen=True)
class PolygonOrder:
    """Polygons in the order and rotation the coder is given them (:func:`order_polygons`).

    Coded polygon q is input polygon ``order[q]`` starting at its corner
    ``rotation[q]`` (its cyclic corner order, hence its orientation, kept);
    ``triangles`` (T, 3) and ``fan_start`` (T,) bool are their fans (8.1.4).
    """
    triangles: np.ndarray
    fan_start: np.ndarray
    order: np.ndarray
    rotation: np.ndarray

    def corner_order(self, polygons: Polygons) -> np.ndarray:
        """(C,) the input corner (index into ``polygons.corners``) of every coded corner:
        what per-corner attributes are permuted by."""
        return _corner_index(polygons, self.order, self.rotation)

    def polygons(self, polygons: Polygons) -> Polygons:
        """The coded polygons (what the decoder outputs) of the input ``polygons``."""
        return _coded(polygons, self.order, self.rotation)

    def copy(self) -> "PolygonOrder":
        return PolygonOrder(self.triangles.copy(), self.fan_start.copy(), self.order.copy(),
                            self.rotation.copy())


def _corner_index(polygons: Polygons, order: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(C,) input corner of every corner of the polygons ``order`` rotated by ``rotation``."""
    d = polygons.degrees[order]
    first = np.zeros(d.shape[0] + 1, dtype=np.int64)
    np.cumsum(d, out=first[1:])
    q = np.repeat(np.arange(d.shape[0]), d)
    k = np.arange(first[-1]) - first[q]
    return polygons.offsets[order][q] + (rotation[q] + k) % d[q]


def _coded(polygons: Polygons, order: np.ndarray, rotation: np.ndarray) -> Polygons:
    """The polygons ``order`` of ``polygons``, each from its corner ``rotation``."""
    d = polygons.degrees[order]
    offsets = np.zeros(d.shape[0] + 1, dtype=np.int64)
    np.cumsum(d, out=offsets[1:])
    return Polygons(offsets, polygons.corners[_corner_index(polygons, order, rotation)])


def arrange(polygons: Polygons, order: np.ndarray, rotation: np.ndarray) -> PolygonOrder:
    """The :class:`PolygonOrder` of ``polygons`` coded in ``order`` with first corners ``rotation``."""
    order = np.asarray(order, dtype=np.int64)
    rotation = np.asarray(rotation, dtype=np.int64)
    triangles, fan_start = _coded(polygons, order, rotation).fans()
    return PolygonOrder(np.ascontiguousarray(triangles, dtype=np.int64), fan_start, order, rotation)


def input_order(polygons: Polygons) -> PolygonOrder:
    """The polygons in their input order, each from its first corner (the ``input`` candidate,
    and the order kept with ``keep_order``)."""
    P = polygons.count
    return arrange(polygons, np.arange(P), np.zeros(P, np.int64))


def rotate_newest_last(faces: np.ndarray) -> np.ndarray:
    """Every face cyclically rotated so that its largest vertex index is the last corner."""
    k = (np.argmax(faces, axis=1) + 1) % 3
    return np.take_along_axis(faces, (k[:, None] + np.arange(3)) % 3, axis=1)


def newest_order(faces: np.ndarray) -> np.ndarray:
    """Faces sorted by (largest, middle, smallest) vertex index, each with the largest last."""
    s = np.sort(faces, axis=1)
    order = np.lexsort((s[:, 0], s[:, 1], s[:, 2]))
    return rotate_newest_last(faces[order])


def newest_polygons(polygons: Polygons) -> tuple[np.ndarray, np.ndarray]:
    """(order, rotation) of :func:`newest_order` for polygons: sorted by their three largest
    vertex indices (largest first; ties in input order), each starting after its first
    largest corner, so that the largest is the last corner (of its fan's last triangle)."""
    d = polygons.degrees
    P = d.shape[0]
    pid = np.repeat(np.arange(P), d)
    sorted_corners = polygons.corners[np.lexsort((polygons.corners, pid))]
    end = polygons.offsets[1:]
    top = sorted_corners[end - 1]
    order = np.lexsort((sorted_corners[end - 3], sorted_corners[end - 2], top))
    at_top = np.flatnonzero(polygons.corners == np.repeat(top, d))
    first_top = at_top[np.unique(pid[at_top], return_index=True)[1]] - polygons.offsets[:-1]
    return order, ((first_top + 1) % d)[order]


# ---- the greedy order: priced by the coder's own walk, through its counting sink ----------

@njit(cache=True, _nrt=False)
def _put_fan(corners, s, d, r, out, fan, f):
    """Polygon ``corners[s:s + d]`` from its corner r as the fan out[f:f + d - 2] (8.1.4)."""
    i = r + 1 if r + 1 < d else 0     # corner r + k + 1 mod d, without a division per corner
    for k in range(d - 2):
        out[f + k, 0] = corners[s + r]
        out[f + k, 1] = corners[s + i]
        i = i + 1 if i + 1 < d else 0
        out[f + k, 2] = corners[s + i]
        if fan is not None:
            fan[f + k] = 0 if k == 0 else 1


@njit(cache=True, _nrt=False)
def _cap_states(src, dst, fans):
    """The face contexts (and the fan contexts with polygons_flag) of ``src`` into ``dst``,
    pStateIdx capped at MAX_TRIAL_STATE."""
    for i in range(mk.NUM_FACE_CTX):
        dst[i] = min(src[i], (MAX_TRIAL_STATE << 1) | (src[i] & 1))
    if fans:
        for i in range(mk.CTX_FAN, mk.CTX_FAN + mk.NB_FAN):
            dst[i] = min(src[i], (MAX_TRIAL_STATE << 1) | (src[i] & 1))


@njit(cache=True, _nrt=False)
def _face_cost(out, f, fan, fan_ctx, head, nxt, cache, fill, cand, seen, last_new, num_vertices, capped,
               trial, acc, no_st, no_data, no_out, info):
    """Bits (fixed point) of the triangle ``out[f]`` coded next (its face_fan_flag with
    ``fan_ctx`` >= 0), from the states ``capped`` (left unchanged): :func:`_fan_cost` of a
    triangle without the registrations to undo, as the search prices every triangle
    3 × WINDOW times."""
    for i in range(mk.NUM_FACE_CTX):
        trial[i] = capped[i]
    if fan is not None:
        for i in range(mk.CTX_FAN, mk.CTX_FAN + mk.NB_FAN):
            trial[i] = capped[i]
    s0, s1, s2 = seen[out[f, 0]], seen[out[f, 1]], seen[out[f, 2]]
    acc[A_COST] = 0
    mk.walk_face(SINK_COUNT, no_st, no_data, no_out, trial, acc, None, out, f, fan, fan_ctx, head, nxt, cache,
                 fill, cand, seen, last_new, num_vertices, info)
    seen[out[f, 2]], seen[out[f, 1]], seen[out[f, 0]] = s2, s1, s0
    return acc[A_COST]


@njit(cache=True, _nrt=False)
def _fan_cost(corners, s, d, out, fan, f, run, prev, head, nxt, cache, tcache, fill, cand, seen,
              saved, last_new, num_vertices, capped, trial, acc, no_st, no_data, no_out, info):
    """Bits (fixed point) of the fan in ``out[f:f + d - 2]`` of polygon ``corners[s:s + d]`` coded
    next, from the states ``capped`` (left unchanged).

    mesh_kernels.walk_face over the counting sink for each triangle (with its
    face_fan_flag), on a copy of the contexts, each triangle but the last registered
    (mk.after_face, on a copy of the cache) before the next is priced; the
    registrations and the ``seen`` marks are undone (the polygon's corners', and those of
    the entries the copy's registrations can push out of a full cache: its last 3 (n − 1)).
    """
    for i in range(mk.NUM_FACE_CTX):
        trial[i] = capped[i]
    if fan is not None:
        for i in range(mk.CTX_FAN, mk.CTX_FAN + mk.NB_FAN):
            trial[i] = capped[i]
    n = d - 2
    fill0 = fill
    for k in range(d):
        saved[k] = seen[corners[s + k]]
    c = cache
    if n > 1:
        for i in range(fill):
            tcache[i] = cache[i]
        c = tcache
    acc[A_COST] = 0
    for k in range(n):
        fan_ctx = mk.fan_context(out, head, nxt, f + k, run, prev) if f + k > 0 else -1
        last_new = mk.walk_face(SINK_COUNT, no_st, no_data, no_out, trial, acc, None, out, f + k, fan,
                                fan_ctx, head, nxt, c, fill, cand, seen, last_new, num_vertices, info)
        if k < n - 1:
            fill = mk.after_face(out, f + k, head, nxt, c, fill, seen)
            run, prev = (1, run) if k == 0 else (run + 1, prev)
    for k in range(n - 2, -1, -1):
        for j in range(2, -1, -1):
            head[out[f + k, j]] = nxt[3 * (f + k) + j]
    for i in range(max(0, fill0 - 3 * (n - 1)), fill0):
        seen[cache[i]] = mk.CACHED            # still in the cache the copy was taken of
    for k in range(d - 1, -1, -1):
        seen[corners[s + k]] = saved[k]
    return acc[A_COST]


@njit(cache=True, _nrt=False, nogil=True)   # nogil: --jobs orders the faces beside the segmentation
def _greedy_kernel(soff, corners, gptr, num_vertices, window, ctx, out, fan, pick, work, no_data, no_out):
    """Fill ``out``/``fan`` with the fans of the polygons ``corners[soff[p]:soff[p+1]]``
    (``newest`` order and rotation), each group greedily reordered and rotated.

    Group g is polygons gptr[g] .. gptr[g+1] - 1 (one largest vertex).  At each
    step the first ``window`` polygons left in the group are tried in each rotation
    (the first only above MAX_ROTATED_DEGREE corners) and the cheapest per
    triangle under the context states ``ctx`` is coded (the states then advance as
    the coder's would); ties keep the ``newest`` order and rotation.  ``pick[q]``
    = (polygon, rotation) of the q-th coded.  ``fan`` None: polygons_flag 0 (every
    polygon a triangle, no face_fan_flag; compiled apart, as in the walk), else
    the face_fan_flag of every triangle.  ``work``: head, nxt,
    cache, tcache, cand, seen, saved, left, capped, trial, acc, st, info.
    """
    head, nxt, cache, tcache, cand, seen, saved, left, capped, trial, acc, st, info = work
    head[:] = -1
    seen[:] = 0
    acc[A_METER] = 1
    fill = 0
    last_new = -1
    run, prev = 0, 0
    f = 0
    q = 0
    for g in range(gptr.shape[0] - 1):
        n_left = gptr[g + 1] - gptr[g]
        for i in range(n_left):
            left[i] = gptr[g] + i
        while n_left > 0:
            _cap_states(ctx, capped, fan is not None)
            best, best_n, best_i, best_r = -1, 1, 0, 0
            for i in range(min(n_left, window)):
                p = left[i]
                # d a constant without polygons_flag: the loops over rotations and fan triangles
                # unroll as for triangles (the search was ~15 % slower with d read).
                s, d = soff[p], (3 if fan is None else soff[p + 1] - soff[p])
                for r in range(d if d <= MAX_ROTATED_DEGREE else 1):
                    _put_fan(corners, s, d, r, out, fan, f)
                    # fan None (triangles) is compiled apart, without the fan code (as the walk).
                    if fan is None:
                        c = _face_cost(out, f, fan, -1, head, nxt, cache, fill, cand, seen, last_new,
                                       num_vertices, capped, trial, acc, st, no_data, no_out, info)
                    elif d == 3:
                        fan_ctx = mk.fan_context(out, head, nxt, f, run, prev) if f > 0 else -1
                        c = _face_cost(out, f, fan, fan_ctx, head, nxt, cache, fill, cand, seen, last_new,
                                       num_vertices, capped, trial, acc, st, no_data, no_out, info)
                    else:
                        c = _fan_cost(corners, s, d, out, fan, f, run, prev, head, nxt, cache, tcache,
                                      fill, cand, seen, saved, last_new, num_vertices, capped, trial, acc, st,
                                      no_data, no_out, info)
                    if best < 0 or c * best_n < best * (d - 2):     # cheapest per triangle
                        best, best_n, best_i, best_r = c, d - 2, i, r
            p = left[best_i]
            s, d = soff[p], soff[p + 1] - soff[p]
            _put_fan(corners, s, d, best_r, out, fan, f)
            for k in range(d - 2):
                fan_ctx = mk.fan_context(out, head, nxt, f, run, prev) if f > 0 else -1
                last_new = mk.walk_face(SINK_COUNT, st, no_data, no_out, ctx, acc, None, out, f, fan, fan_ctx,
                                        head, nxt, cache, fill, cand, seen, last_new, num_vertices, info)
                fill = mk.after_face(out, f, head, nxt, cache, fill, seen)
                run, prev = (1, run) if k == 0 else (run + 1, prev)
                f += 1
            pick[q, 0] = p
            pick[q, 1] = best_r
            q += 1
            for i in range(best_i, n_left - 1):    # keep the rest in newest order
                left[i] = left[i + 1]
            n_left -= 1


def _initial_states() -> np.ndarray:
    """The mesh block's context states at its start (Table 7-3)."""
    return np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)


def _greedy_work(polygons: Polygons, V: int) -> tuple[np.ndarray, ...]:
    """Work arrays of :func:`_greedy_kernel` (see its docstring)."""
    T, P = polygons.num_triangles, polygons.count
    states = _initial_states()                    # the coder's context type and size
    max_degree = int(polygons.degrees.max()) if P else 3
    return (np.empty(V, np.int64), np.empty(3 * T, np.int64), np.zeros(mk.CACHE_SIZE, np.int64),
            np.zeros(mk.CACHE_SIZE, np.int64), np.zeros(mk.MAX_CANDIDATES, np.int64), np.empty(V, np.int64),
            np.zeros(max_degree, np.int64), np.empty(P, np.int64), states, states.copy(),
            sink.new_accumulator(meter=True), sink.count_state()[0], np.zeros(4, np.int64))


def _checked(polygons: Polygons, num_vertices: int, polygons_flag: bool | None) -> bool:
    """polygons_flag for ``polygons`` (None: whether any polygon is not a triangle), else ValueError."""
    d = polygons.degrees
    if d.size and d.min() < 3:
        raise ValueError("every polygon needs at least 3 corners")
    c = polygons.corners
    if c.size and not 0 <= c.min() <= c.max() < num_vertices:
        # The compiled search indexes its per-vertex arrays by these unchecked.
        raise ValueError(f"face indices must lie in 0..{num_vertices - 1}")
    if polygons_flag is None:
        return not polygons.is_triangles()
    if not polygons_flag and not polygons.is_triangles():
        raise ValueError("polygons other than triangles need polygons_flag")
    return bool(polygons_flag)


class _GreedySearch:
    """The greedy passes of one polygon list, run one at a time (:func:`order_polygons`'s
    ``passes``): the context states and work arrays a pass leaves are the next one's, so a
    search continued later gives the orders one run to its end gives."""

    def __init__(self, polygons: Polygons, num_vertices: int, fans: bool, window: int = WINDOW,
                 newest: PolygonOrder | None = None) -> None:
        self.polygons, self.num_vertices, self.fans, self.window = polygons, int(num_vertices), fans, int(window)
        newest = newest or arrange(polygons, *newest_polygons(polygons))
        self.order, self.rotation = newest.order, newest.rotation
        self.src = newest.polygons(polygons)
        newest = self.src.corners[self.src.offsets[1:] - 1]
        self.gptr = np.r_[np.flatnonzero(np.r_[True, newest[1:] != newest[:-1]]), self.src.count].astype(np.int64)
        self.ctx = _initial_states()
        self.work: tuple[np.ndarray, ...] | None = _greedy_work(polygons, self.num_vertices)
        self.last: np.ndarray | None = None         # the triangles of the last pass
        self.count = 0                               # the passes that gave an order
        self.bits: list[float] = []                  # faces_cost of each pass's order

    @property
    def finished(self) -> bool:
        """A pass repeated its predecessor's order (a fixed point: every later pass repeats
        it), or the last one gained less than MIN_PASS_GAIN, or MAX_PASSES were run."""
        return self.work is None

    def next_order(self) -> PolygonOrder | None:
        """The next pass's order (its price appended to ``bits``), None once finished."""
        if self.work is None:
            return None
        polygons, src = self.polygons, self.src
        out = np.empty((polygons.num_triangles, 3), np.int64)
        fan = np.zeros(polygons.num_triangles, np.int64) if self.fans else None
        pick = np.empty((src.count, 2), np.int64)
        _greedy_kernel(src.offsets, src.corners, self.gptr, self.num_vertices, self.window, self.ctx, out, fan,
                       pick, self.work, _NO_DATA, np.zeros(1, np.uint8))
        if self.last is not None and np.array_equal(out, self.last):
            self.work = self.last = None
            return None
        self.last = out
        self.count += 1
        p = pick[:, 0]
        fan_start = fan == 0 if fan is not None else np.ones(out.shape[0], dtype=bool)
        rot = (self.rotation[p] + pick[:, 1]) % polygons.degrees[self.order[p]]
        bits = faces_cost(out, self.num_vertices, fan_start if self.fans else None)
        if self.count >= MAX_PASSES or (self.bits and bits > (1 - MIN_PASS_GAIN) * min(self.bits)):
            self.work = self.last = None
        self.bits.append(bits)
        return PolygonOrder(out, fan_start, self.order[p], rot)


def greedy_polygon_orders(polygons: Polygons, num_vertices: int, polygons_flag: bool,
                          passes: int = MAX_PASSES, window: int = WINDOW) -> list[PolygonOrder]:
    """The ``newest`` groups reordered and rotated greedily by the coder's rate, one order per pass.

    Each pass starts from the context states the previous pass ended with, so a
    later pass chooses with the statistics its own kind of order produces (the
    first pass starts from equiprobable bins and can settle on a poorer habit).
    The passes stop at the first that repeats its predecessor's order (a fixed
    point: on the test meshes every later pass repeats it too), after 3-5 passes,
    or after one that saves less than MIN_PASS_GAIN of the cheapest pass before it.
    """
    fans = _checked(polygons, num_vertices, polygons_flag)
    search = _GreedySearch(polygons, num_vertices, fans, window)
    orders: list[PolygonOrder] = []
    while len(orders) < passes and (order := search.next_order()) is not None:
        orders.append(order)
    return orders


def greedy_orders(faces: np.ndarray, num_vertices: int, passes: int = MAX_PASSES,
                  window: int = WINDOW) -> list[np.ndarray]:
    """:func:`greedy_polygon_orders` of triangles (polygons_flag 0): the faces of each pass."""
    tris = Polygons.from_triangles(np.ascontiguousarray(faces, dtype=np.int64))
    return [o.triangles for o in greedy_polygon_orders(tris, num_vertices, False, passes, window)]


# ---- choosing the order ----------------------------------------------------------------------

def faces_cost(faces: np.ndarray, num_vertices: int, fan_start: np.ndarray | None = None) -> float:
    """Bits of ``mesh_faces( )`` for ``faces`` in this order, alone in a block: the normative
    walk over the counting sink (the coder's ideal code length, a few bits from its output).
    ``fan_start``: polygons_flag 1, the faces being the fans it marks (8.1.4)."""
    return count_faces(_initial_states(), faces, num_vertices, fan_start)


def faces_bits(faces: np.ndarray, num_vertices: int, fan_start: np.ndarray | None = None) -> int:
    """Bits of ``mesh_faces( )`` for ``faces`` in this order (coded for real, alone in a block)."""
    ctx = DecodingContext(seq=SequenceHeader(num_vertices=int(num_vertices),
                                             num_faces=int(faces.shape[0])))
    enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=2 * faces.shape[0] + 64)
    FACES_CODEC.encode(enc, MeshPayload(ctx=ctx, polygons_flag=fan_start is not None, fan_start=fan_start),
                       faces)
    return 8 * len(enc.finish())


def candidate_polygon_orders(polygons: Polygons, num_vertices: int,
                             polygons_flag: bool | None = None) -> dict[str, PolygonOrder]:
    """The candidate orders of the module docstring, by name, for ``polygons``."""
    fans = _checked(polygons, num_vertices, polygons_flag)
    orders = {"input": input_order(polygons),
              "newest": arrange(polygons, *newest_polygons(polygons))}
    for i, order in enumerate(greedy_polygon_orders(polygons, num_vertices, fans)):
        orders[f"greedy{i + 1}"] = order
    return orders


def candidate_orders(faces: np.ndarray, num_vertices: int) -> dict[str, np.ndarray]:
    """The candidate face orders of the module docstring, by name (triangles, polygons_flag 0)."""
    tris = Polygons.from_triangles(np.ascontiguousarray(faces, dtype=np.int64))
    return {name: o.triangles for name, o in candidate_polygon_orders(tris, num_vertices, False).items()}


class _Searched:
    """The candidates of one polygon list priced so far: ``input``, ``newest``, then each greedy
    pass as its search (:class:`_GreedySearch`) is continued.  The cheapest after each pass is
    kept as its order and rotation only (the fans are rebuilt from them, the same triangles),
    so a memo entry holds no triangle lists once its search has ended."""

    def __init__(self, polygons: Polygons, num_vertices: int, fans: bool) -> None:
        self.polygons, self.num_vertices, self.fans = polygons, int(num_vertices), fans
        newest = arrange(polygons, *newest_polygons(polygons))
        self.search: _GreedySearch | None = _GreedySearch(polygons, num_vertices, fans, newest=newest)
        #: [k]: (bits, order, rotation) of the cheapest candidate after k greedy passes
        self.best: list[tuple[float, np.ndarray, np.ndarray]] = []
        for o in (input_order(polygons), newest):
            self._offer(o)
        self.best = self.best[-1:]

    def _offer(self, o: PolygonOrder, bits: float | None = None) -> None:
        if bits is None:
            bits = faces_cost(o.triangles, self.num_vertices, o.fan_start if self.fans else None)
        if not self.best or bits < self.best[-1][0]:         # ties: the earlier candidate
            self.best.append((bits, o.order, o.rotation))
        else:
            self.best.append(self.best[-1])

    def cheapest(self, passes: int) -> PolygonOrder:
        """The cheapest of input, newest and the first ``passes`` greedy orders."""
        while self.search is not None and len(self.best) <= passes:
            order = self.search.next_order()
            if order is not None:
                self._offer(order, self.search.bits[-1])
            if self.search.finished:
                self.search = None                          # its work arrays freed
        _, order, rotation = self.best[min(passes, len(self.best) - 1)]
        return arrange(self.polygons, order, rotation)


def order_polygons(polygons: Polygons, num_vertices: int, keep_order: bool = False,
                   polygons_flag: bool | None = None, passes: int = MAX_PASSES) -> PolygonOrder:
    """The candidate order of ``polygons`` whose fans code smallest (the input order and first
    corners if ``keep_order``), priced with polygons_flag (None: whether any polygon is not a
    triangle; 0 needs triangles).  Triangles with polygons_flag 0 get :func:`order_faces`'s order.

    ``passes`` < MAX_PASSES: the cheapest of the candidates up to that greedy pass, a function of
    the polygons and ``passes`` alone; the search is kept, and asked again for more passes it
    goes on from there (encoder.asset_mesh prices its forms on the first pass and searches the
    one it codes to the end).
    """
    fans = _checked(polygons, num_vertices, polygons_flag)
    if keep_order or polygons.count < 2:
        return input_order(polygons)
    digest = hashlib.sha256(polygons.offsets.astype(np.int64).tobytes())
    digest.update(polygons.corners.astype(np.int64).tobytes())
    key = (int(num_vertices), fans, digest.digest())
    with _MEMO_LOCK:
        entry = _MEMO.pop(key, None) or _Searched(polygons, num_vertices, fans)
        _MEMO[key] = entry                                  # the newest last
        while len(_MEMO) > MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)))
        return entry.cheapest(min(int(passes), MAX_PASSES))


def order_faces(faces: np.ndarray, num_vertices: int, keep_order: bool = False) -> np.ndarray:
    """The faces in the candidate order that codes smallest (``faces`` itself if ``keep_order``).

    The result holds the same oriented triangles as ``faces`` (each up to a
    cyclic rotation), as an int64 (T, 3) array.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if keep_order or faces.shape[0] < 2:
        return faces
    return order_polygons(Polygons.from_triangles(faces), num_vertices, polygons_flag=False).triangles


# numba checks only this file's source; the mesh kernels it inlines live elsewhere.
_cache_path = getattr(getattr(_greedy_kernel, "_cache", None), "cache_path", None)
if _cache_path:
    _src = Path(__file__).resolve()
    jitcache.refresh(Path(_cache_path), (_src, Path(mk.__file__).resolve(), *jitcache.CABAC_SOURCES),
                     modules=(_src.stem,), stamp_name=f"famc-{_src.stem}-sources.sha256")

__all__ = ["order_faces", "order_polygons", "PolygonOrder", "arrange", "input_order", "candidate_orders",
           "candidate_polygon_orders", "newest_order", "newest_polygons", "greedy_orders",
           "greedy_polygon_orders", "rotate_newest_last", "faces_cost", "faces_bits"]
