"""The MESH unit's bulk syntax (docs/mesh.md 7.2.2, 7.2.3, 8.1), written once as compiled walks.

:func:`walk_faces` is the one description of ``mesh_faces( )`` and
:func:`walk_first_frame` that of ``mesh_first_frame( )``.  Each asks a bin sink
(:mod:`famc.bitstream.cabac.sink`) for every bin, so the same code decodes,
encodes, counts bits for the encoder's decisions and traces every element:

* faces (8.1.1) — each face index is coded, in face order and corner order, as
  a position in a short list of *adjacency candidates* (vertices that previous
  faces place next to the corners already coded, orientation-consistent ones
  first), else as a position in a move-to-front *cache* of recently used
  vertices, else as the signed difference to ``lastNew + 1`` (lastNew: the last
  vertex that a face used for the first time).  :func:`walk_face` is one face of
  that walk, which the encoder's face-order search prices with the count sink;
* polygons (8.1.4) — with polygons_flag, each triangle after the first starts
  with ``face_fan_flag``: 1 continues the previous triangle's polygon as its fan,
  corners 0 and 1 inferred, only corner 2 coded (with the same candidates);
* first frame (8.1.3) — grid coordinates, each vertex predicted by its *recipe*
  (multi-way parallelogram, mean of decoded neighbours, previous vertex or the
  box centre) and its residual coded per coordinate with context sets chosen
  from the residual magnitudes of the vertices the prediction used.

The recipe depends on the connectivity only and is derived vectorised with
numpy by :func:`prediction_recipe` (8.1.2); the walk only follows it.

The walks follow the engine's conventions: they allocate nothing (work arrays
are passed in) and never raise.  Decoding stops at the first engine error or
out-of-range value and reports the latter through ``info`` = [MERR_*, index of
the face corner / vertex coordinate, decoded value, largest allowed value].
Every walk takes both ``data`` (read-only, the stream; a placeholder when not
decoding) and ``out`` (writable, the coder's output; a placeholder when not
encoding) so that numba compiles one version for every sink.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from famc.bitstream.arrays import sorted_unique
from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import (A_COST, A_ROWS, SINK_COUNT, SINK_DECODE, SINK_ENCODE, element_start,
                                       s_bypass, s_decision, s_tu, s_uegk, trace_element)

#: The per-face and per-coordinate functions are inlined by numba itself: LLVM will not
#: inline them (they take many arrays), and a call passing ~95 words per face cost ~10 %
#: of the walk.
inline_jit = njit(cache=True, _nrt=False, inline="always")

# ---- face coding (8.1.1) ------------------------------------------------------------------
CACHE_SIZE = 256         #: entries of the move-to-front vertex cache
#: ``seen[v]`` of the walks: v in no face yet (seen(v) = 0 of 8.1.1), used by a face, used and
#: in the cache.  The cache membership is the walks' own (informative): a vertex not in it is
#: known absent without a scan of CACHE_SIZE entries (after_face's time halved on horse-gallop).
UNSEEN, SEEN, CACHED = 0, 1, 2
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
NUM_MAIN_MESH_CTX = CTX_MSB + NB_LEN + 1

# ---- context ranges of the Asset profile's structures (docs/mesh.md 7.2.1) --------------------
# Each structure's walk indexes the block's one context array from its own base; the ranges
# are fixed here so that the structures' modules never overlap.  A Main-profile stream uses
# none of them (its bits do not depend on how many unused contexts the block has).
CTX_FAN = NUM_MAIN_MESH_CTX             #: face_fan_flag (mesh_faces( ), 8.1.4): 4 contexts
NB_FAN = 4
CTX_COPY = CTX_FAN + 4                  #: vertex_copies( ) (8.1.5): 16 contexts
CTX_TEXCOORD = CTX_COPY + 16            #: corner_texcoords( ) (8.1.6): 128 contexts
CTX_MATERIAL = CTX_TEXCOORD + 128       #: face_materials( ) (8.1.7): 8 contexts
CTX_DIAG = CTX_MATERIAL + 8             #: diagonal_flag (polygon_diagonals( ), 8.1.4.2): 8 contexts
NB_DIAG = 8
CTX_WELD = CTX_DIAG + NB_DIAG           #: welded form's vertex_copies( ) and corner_copies( ) (8.1.8): 16
CTX_SEAM = CTX_WELD + 16                #: seam_edges( ) (8.1.9): 40 contexts
NUM_MESH_CTX = CTX_SEAM + 40

#: Decoding errors left in info[0]: the index of the face corner / vertex coordinate in
#: info[1], the decoded value in info[2] and the largest allowed one in info[3] (the
#: smallest is 0).
MERR_NONE, MERR_INDEX, MERR_POSITION, MERR_CACHE = 0, 1, 2, 3

#: Element ids of the trace rows (famc.bitstream.cabac.sink.TRACE_COLS), names in ELEMENT_NAMES.
EL_ADJ, EL_HIT, EL_CACHE, EL_NEW = 1, 2, 3, 4
EL_LEN, EL_MSB, EL_LOW, EL_SIGN = 5, 6, 7, 8
EL_FAN = 9
EL_DIAG = 10     #: diagonal_flag of polygon_diagonals( ) (famc.bitstream.polygon_kernels)
ELEMENT_NAMES = {EL_ADJ: "face_adj_idx", EL_HIT: "face_cache_hit_flag", EL_CACHE: "face_cache_idx",
                 EL_FAN: "face_fan_flag", EL_DIAG: "diagonal_flag",
                 EL_NEW: "face_new_delta", EL_LEN: "res_len", EL_MSB: "res_msb_bit",
                 EL_LOW: "res_low_bit", EL_SIGN: "res_sign_flag"}
#: Most elements a face can have (corner 0: 2; corners 1 and 2: 3 each), for trace buffers.
MAX_FACE_ELEMENTS = 8
#: ... and with polygons_flag (face_fan_flag before them).
MAX_POLYGON_FACE_ELEMENTS = MAX_FACE_ELEMENTS + 1


# ---- elements over the sinks, traced unless ``trace`` is None --------------------------------
# ``trace`` None is a type of its own to numba: the untraced walks are compiled without the
# trace code, so that these helpers stay small enough to inline.

@cabac_jit
def _flag(mode, st, data, out, ctx, acc, trace, ctx_idx, value, element, i0, i1):
    """One context-coded bin as an element."""
    if trace is None:
        return s_decision(mode, st, data, out, ctx, acc, ctx_idx, value)
    cost, pos = element_start(mode, st, acc)
    b = s_decision(mode, st, data, out, ctx, acc, ctx_idx, value)
    trace_element(trace, acc, cost, pos, element, i0, i1, -1, b, ctx_idx)
    return b


@cabac_jit
def _bypass(mode, st, data, out, acc, trace, value, element, i0, i1, i2):
    """One bypass bin as an element."""
    if trace is None:
        return s_bypass(mode, st, data, out, acc, value)
    cost, pos = element_start(mode, st, acc)
    b = s_bypass(mode, st, data, out, acc, value)
    trace_element(trace, acc, cost, pos, element, i0, i1, i2, b, -1)
    return b


@cabac_jit
def _tu(mode, st, data, out, ctx, acc, trace, value, ctx_base, n_ctx, cmax, element, i0, i1):
    """A TU element (9.5.3); traced with ctxIdx -1 (its bins use several contexts)."""
    if trace is None:
        return s_tu(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, cmax)
    cost, pos = element_start(mode, st, acc)
    got = s_tu(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, cmax)
    trace_element(trace, acc, cost, pos, element, i0, i1, -1, got, -1)
    return got


@cabac_jit
def _uegk(mode, st, data, out, ctx, acc, trace, value, ctx_base, n_ctx, k, ucoff, signed, element, i0, i1):
    """A UEGk element (9.5.5); traced with ctxIdx -1."""
    if trace is None:
        return s_uegk(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, k, ucoff, signed)
    cost, pos = element_start(mode, st, acc)
    got = s_uegk(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, k, ucoff, signed)
    trace_element(trace, acc, cost, pos, element, i0, i1, -1, got, -1)
    return got


@cabac_jit
def _report(info, code, index, value, top):
    """Record a decoding error (the first one only); returns -1, the walk's "no vertex"."""
    if info[0] == MERR_NONE:
        info[0] = code
        info[1] = index
        info[2] = value
        info[3] = top
    return -1


# ---- faces (7.2.2, 8.1.1) -------------------------------------------------------------------

@cabac_jit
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


@cabac_jit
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


@cabac_jit
def find_index(arr, n, v):
    for i in range(n):
        if arr[i] == v:
            return i
    return n


@cabac_jit
def after_face(faces, f, head, nxt, cache, fill, seen):
    """8.1.1: register face f's corners as incident and move its vertices to the cache front
    (``seen`` of the vertices entering and leaving the cache kept: :data:`CACHED`)."""
    for j in range(3):
        v = faces[f, j]
        nxt[3 * f + j] = head[v]
        head[v] = 3 * f + j
    for j in range(3):
        v = faces[f, j]
        if seen[v] == CACHED:
            p = find_index(cache, fill, v)
        else:           # enters at the front; the last entry leaves a full cache
            if fill < CACHE_SIZE:
                fill += 1
            else:
                seen[cache[fill - 1]] = SEEN
            p = fill - 1
            seen[v] = CACHED
        for i in range(p, 0, -1):
            cache[i] = cache[i - 1]
        cache[0] = v
    return fill


@inline_jit
def _corner(mode, st, data, out, ctx, acc, trace, faces, f, j, head, nxt, cache, fill, cand,
            seen, last_new, num_vertices, info):
    """The vertex index of corner j of face f (7.2.2, 8.1.1): face_adj_idx, else
    face_cache_hit_flag and face_cache_idx or face_new_delta.  -1 after a decoding error.
    Encoding and counting, a vertex not :data:`CACHED` is not in the cache: its position
    (``fill``, a miss) is known without scanning it."""
    v = faces[f, j] if mode != SINK_DECODE else -1
    if j > 0:
        n = candidates(faces, head, nxt, j, faces[f, 0], faces[f, 1], cand)
        if n > 0:
            p = find_index(cand, n, v) if mode != SINK_DECODE else 0
            p = _tu(mode, st, data, out, ctx, acc, trace, p, CTX_ADJ + (j - 1) * NB_ADJ, NB_ADJ, n,
                    EL_ADJ, f, j)
            if p < n:
                return cand[p]
    g = 0 if j == 0 else 1
    p = (find_index(cache, fill, v) if seen[v] == CACHED else fill) if mode != SINK_DECODE else 0
    hit = 0
    if fill > 0:       # inferred 0 when the cache is empty
        hit = _flag(mode, st, data, out, ctx, acc, trace, CTX_HIT + g, 1 if p < fill else 0, EL_HIT, f, j)
    if hit == 1:
        p = _uegk(mode, st, data, out, ctx, acc, trace, p, CTX_CACHE + g * NB_CACHE, NB_CACHE,
                  K_CACHE, UCOFF_CACHE, False, EL_CACHE, f, j)
        if p >= fill:
            return _report(info, MERR_CACHE, 3 * f + j, p, fill - 1)
        return cache[p]
    v = last_new + 1 + _uegk(mode, st, data, out, ctx, acc, trace, v - (last_new + 1), CTX_NEW + g * NB_NEW,
                             NB_NEW, K_NEW, UCOFF_NEW, True, EL_NEW, f, j)
    if v < 0 or v >= num_vertices:
        return _report(info, MERR_INDEX, 3 * f + j, v, num_vertices - 1)
    return v


@cabac_jit
def _edge_elsewhere(faces, head, nxt, g):
    """8.1.4: whether the edge {corner 0, corner 2} of face g is an edge of another decoded
    face, among the MAX_WALK most recent corners incident to corner 0's vertex."""
    a, c = faces[g, 0], faces[g, 2]
    x = head[a]
    for _ in range(MAX_WALK):
        if x < 0:
            break
        h = x // 3
        if h != g:
            k = x % 3
            if faces[h, (k + 1) % 3] == c or faces[h, (k + 2) % 3] == c:
                return True
        x = nxt[x]
    return False


@cabac_jit
def fan_context(faces, head, nxt, f, run, prev):
    """8.1.4: ctxIdx of face_fan_flag of triangle f > 0 (triangle f - 1 registered).

    ``run``: triangles of the polygon of f - 1 so far; ``prev``: triangles of the
    polygon before it (0: none).  A fan continues across the edge {corner 0,
    corner 2} of f - 1, so an edge another face already has (a manifold mesh has
    two faces on an edge) all but rules it out: its own context; then a polygon
    of one triangle so far, after a triangle or after a larger polygon (triangles
    and quads come in runs), and a polygon of two or more.
    """
    if _edge_elsewhere(faces, head, nxt, f - 1):
        return CTX_FAN + 3
    if run == 1:
        return CTX_FAN + (0 if prev == 1 else 1)
    return CTX_FAN + 2


@inline_jit
def walk_face(mode, st, data, out, ctx, acc, trace, faces, f, fan, fan_ctx, head, nxt, cache, fill, cand,
              seen, last_new, num_vertices, info):
    """Triangle f over the sink ``mode`` (8.1.1, 8.1.4); returns lastNew after it.

    ``fan_ctx`` >= 0: face_fan_flag is coded first with that context (``fan[f]``,
    decoded into it); a 1 infers corners 0 and 1 from triangle f - 1 (checked by
    the caller when encoding) and codes only corner 2.  ``fan_ctx`` -1 (f = 0) or
    ``fan`` None (polygons_flag 0, compiled without this code): no flag.
    Decoding stores the corners into ``faces[f]``; every mode marks the new
    vertices in ``seen`` (:data:`SEEN`).  The caller registers the face with :func:`after_face`.
    """
    j0 = 0
    if fan is not None and fan_ctx >= 0:
        b = _flag(mode, st, data, out, ctx, acc, trace, fan_ctx, fan[f], EL_FAN, f, -1)
        if mode == SINK_DECODE:
            fan[f] = b
        if b == 1:
            # Both inferred corners are corners of f - 1: already seen, lastNew unchanged.
            if mode == SINK_DECODE:
                faces[f, 0] = faces[f - 1, 0]
                faces[f, 1] = faces[f - 1, 2]
            j0 = 2
    for j in range(j0, 3):
        v = _corner(mode, st, data, out, ctx, acc, trace, faces, f, j, head, nxt, cache, fill, cand,
                    seen, last_new, num_vertices, info)
        if v < 0:
            return last_new
        if mode == SINK_DECODE:
            faces[f, j] = v
        if seen[v] == UNSEEN:
            seen[v] = SEEN
            last_new = v
    return last_new


@cabac_jit
def walk_faces(mode, st, data, out, ctx, acc, trace, faces, fan, num_vertices, head, nxt, cache, cand, seen,
               info):
    """mesh_faces( ) (7.2.2) over the sink ``mode`` (famc.bitstream.cabac.sink).

    Decoding fills ``faces`` (T, 3); encoding and counting read it (indices
    checked by the caller).  ``fan`` None is polygons_flag 0 (a type of its own:
    compiled without the fan code, as ``trace``); else polygons_flag 1 and
    ``fan`` (T,) int64 holds face_fan_flag of every triangle (decoded into it;
    fan[0] = 0 and a 1 only where triangle t continues t - 1's fan, both checked
    by the caller when encoding).  Work arrays: ``head``, ``seen`` (V,),
    ``nxt`` (3T,), ``cache`` (CACHE_SIZE,), ``cand`` (MAX_CANDIDATES,); they are
    reset here, because :meth:`CabacEncoder.run` reruns a walk whose output
    buffer overflowed.
    """
    head[:] = -1
    seen[:] = 0
    info[0] = MERR_NONE
    fill = 0
    last_new = -1
    run = 0
    prev = 0
    if fan is not None and mode == SINK_DECODE and fan.shape[0] > 0:
        fan[0] = 0
    for f in range(faces.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        fan_ctx = -1
        if fan is not None and f > 0:
            fan_ctx = fan_context(faces, head, nxt, f, run, prev)
        last_new = walk_face(mode, st, data, out, ctx, acc, trace, faces, f, fan, fan_ctx, head, nxt, cache,
                             fill, cand, seen, last_new, num_vertices, info)
        if info[0] != MERR_NONE:
            return
        if fan is not None:
            if fan_ctx >= 0 and fan[f] == 1:
                run += 1
            else:
                prev = run
                run = 1
        fill = after_face(faces, f, head, nxt, cache, fill, seen)


# ---- first frame (7.2.3, 8.1.3) --------------------------------------------------------------

@cabac_jit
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


@cabac_jit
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


@cabac_jit
def bit_length(m):
    """bitLength(m) of 8.1.3 (0 for 0)."""
    n = 0
    while m > 0:
        m >>= 1
        n += 1
    return n


@inline_jit
def _residual(mode, st, data, out, ctx, acc, trace, r, base, position_bits, v, c):
    """One coordinate's residual r (7.2.3): res_len, res_msb_bit, res_low_bit's, res_sign_flag."""
    mag = abs(r)
    n = _tu(mode, st, data, out, ctx, acc, trace, bit_length(mag), base, NB_LEN, position_bits, EL_LEN, v, c)
    if n == 0:
        return 0
    m = 1
    if n >= 2:
        # The leading one is implied by res_len; the next bit is context-coded by res_len.
        m = 2 | _flag(mode, st, data, out, ctx, acc, trace, CTX_MSB + n, (mag >> (n - 2)) & 1, EL_MSB, v, c)
        for i in range(n - 3, -1, -1):
            m = (m << 1) | _bypass(mode, st, data, out, acc, trace, (mag >> i) & 1, EL_LOW, v, c, n - 3 - i)
    if _bypass(mode, st, data, out, acc, trace, 1 if r < 0 else 0, EL_SIGN, v, c, -1) == 1:
        return -m
    return m


@cabac_jit
def walk_first_frame(mode, st, data, out, ctx, acc, trace, q, kind, ptr, refs, position_bits, res_abs,
                     info):
    """mesh_first_frame( ) (7.2.3, 8.1.3) over the sink ``mode`` (famc.bitstream.cabac.sink).

    Decoding fills ``q`` (V, 3); encoding and counting read it (range checked by
    the caller).  ``res_abs`` (V, 3) int64 is a work array (reset here, see
    :func:`walk_faces`); afterwards it holds every coordinate's |residual|.
    """
    res_abs[:] = 0
    info[0] = MERR_NONE
    top = (1 << position_bits) - 1
    for v in range(q.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        base = CTX_LEN + _context_set(res_abs, kind, ptr, refs, v) * NB_LEN
        for c in range(3):
            pred = _predict(q, kind, ptr, refs, v, c, top)
            r = _residual(mode, st, data, out, ctx, acc, trace, q[v, c] - pred if mode != SINK_DECODE else 0,
                          base, position_bits, v, c)
            if mode == SINK_DECODE:
                if pred + r < 0 or pred + r > top:
                    _report(info, MERR_POSITION, 3 * v + c, pred + r, top)
                    return
                q[v, c] = pred + r
            res_abs[v, c] = abs(r)


# ---- entry points: the walks over each sink --------------------------------------------------
# The sink is a global constant here, so numba compiles the walks (and the sink functions
# they call) once per sink with ``mode`` a literal: the branches of the other sinks fold
# away and the per-bin functions inline.  Called from Python with a plain int ``mode``,
# a walk would compile one generic version that is several times slower.

@cabac_jit
def _restart(acc):
    """Cost and trace rows from zero: CabacEncoder.run reruns a call whose buffer overflowed,
    and the rerun must not append to the first run's trace."""
    acc[A_COST] = 0
    acc[A_ROWS] = 0


@cabac_jit
def encode_faces(es, out, ctx, acc, trace, no_data, faces, fan, num_vertices, head, nxt, cache,
                 cand, seen, info):
    """:func:`walk_faces` encoding (the ``CabacEncoder.run`` signature)."""
    _restart(acc)
    walk_faces(SINK_ENCODE, es, no_data, out, ctx, acc, trace, faces, fan, num_vertices, head, nxt,
               cache, cand, seen, info)


@cabac_jit
def decode_faces(ds, data, ctx, acc, trace, no_out, faces, fan, num_vertices, head, nxt, cache,
                 cand, seen, info):
    """:func:`walk_faces` decoding (the ``CabacDecoder.run`` signature)."""
    walk_faces(SINK_DECODE, ds, data, no_out, ctx, acc, trace, faces, fan, num_vertices, head, nxt,
               cache, cand, seen, info)


@cabac_jit
def count_faces(st, data, out, ctx, acc, trace, faces, fan, num_vertices, head, nxt, cache, cand,
                seen, info):
    """:func:`walk_faces` counting: the cost of ``faces`` from the states ``ctx`` (advanced
    as the encoder would), added to ``acc[A_COST]``."""
    walk_faces(SINK_COUNT, st, data, out, ctx, acc, trace, faces, fan, num_vertices, head, nxt,
               cache, cand, seen, info)


@cabac_jit
def encode_first_frame(es, out, ctx, acc, trace, no_data, q, kind, ptr, refs, position_bits, res_abs, info):
    """:func:`walk_first_frame` encoding."""
    _restart(acc)
    walk_first_frame(SINK_ENCODE, es, no_data, out, ctx, acc, trace, q, kind, ptr, refs, position_bits,
                     res_abs, info)


@cabac_jit
def decode_first_frame(ds, data, ctx, acc, trace, no_out, q, kind, ptr, refs, position_bits, res_abs, info):
    """:func:`walk_first_frame` decoding."""
    walk_first_frame(SINK_DECODE, ds, data, no_out, ctx, acc, trace, q, kind, ptr, refs, position_bits,
                     res_abs, info)


@cabac_jit
def count_first_frame(st, data, out, ctx, acc, trace, q, kind, ptr, refs, position_bits, res_abs, info):
    """:func:`walk_first_frame` counting (see :func:`count_faces`)."""
    walk_first_frame(SINK_COUNT, st, data, out, ctx, acc, trace, q, kind, ptr, refs, position_bits,
                     res_abs, info)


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
    key = sorted_unique(hi[keep] * num_vertices + lo[keep])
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

# numba checks only this file's source; the engine and sinks it inlines live elsewhere.
jitcache.refresh_kernels(__file__, walk_faces)

__all__ = ["Recipe", "prediction_recipe", "walk_faces", "walk_face", "walk_first_frame", "encode_faces",
           "decode_faces", "count_faces", "encode_first_frame", "decode_first_frame", "count_first_frame",
           "candidates", "after_face", "fan_context", "find_index", "bit_length", "ELEMENT_NAMES",
           "MAX_FACE_ELEMENTS", "MAX_POLYGON_FACE_ELEMENTS", "NUM_FACE_CTX", "NUM_MESH_CTX",
           "MAX_POSITION_BITS", "NUM_MAIN_MESH_CTX", "CTX_FAN", "NB_FAN", "CTX_DIAG", "NB_DIAG", "CTX_WELD", "CTX_SEAM", "EL_DIAG",
           "MAX_WALK", "CTX_COPY", "UNSEEN", "SEEN", "CACHED", "CTX_TEXCOORD",
           "CTX_MATERIAL", "CACHE_SIZE", "MAX_CANDIDATES", "MERR_NONE", "MERR_INDEX", "MERR_POSITION",
           "MERR_CACHE", "KIND_CONST", "KIND_PREV", "KIND_MEAN", "KIND_PARA"]
