"""The polygons coded as free triangles plus their diagonals (docs/mesh.md 8.1.4.2; non-normative).

With polygon_diagonals_flag the encoder chooses every polygon's triangulation
and codes the triangles in any order and rotation, like a triangle mesh;
``polygon_diagonals( )`` then joins them back.  This module

* triangulates the polygons (:func:`triangulate`): a quad by its shorter
  diagonal in the first frame — an exporter's quads are mostly triangle pairs
  of a source mesh, and that choice comes close to the source's cost
  (horse-gallop at 300 charts: 7.2 bits a triangle, 9.0 with the other
  diagonal, 6.5 with the source's own; ``experiments/polygon_diagonals.py``) —,
  then, given the copy groups, each quad flipped to its other diagonal while
  that makes the welded surface more regular (:func:`_regular_diagonals`); a
  larger polygon as the fan of its corner with the shortest diagonals;
* orders the triangles as :func:`famc.encoder.mesh_order.order_polygons` does
  triangles (or keeps the input order, each polygon from its first corner);
* reads off, with the normative walk itself, which polygons the decoder will
  rebuild and in what order and rotation (:func:`diagonal_order`), so that the
  per-corner and per-polygon attributes follow them.  None if the rule of
  8.1.4.2 rebuilds other polygons (a partner beyond the MAX_WALK most recent
  corners of a vertex, say): the caller then codes fans.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np
from numba import njit

from famc.bitstream.diagonals import canonical_labels, count_diagonals, initial_states, polygons_of
from famc.bitstream.surface import Polygons
from famc.encoder.mesh_order import MAX_PASSES, MAX_ROTATED_DEGREE, PolygonOrder, faces_cost, order_polygons


@dataclass(frozen=True)
class Triangulation:
    """T triangles of the polygons: ``corner[t, j]`` the input corner (index into
    ``polygons.corners``) of corner j of triangle t, ``polygon[t]`` its polygon."""
    corner: np.ndarray     # (T, 3) int64
    polygon: np.ndarray    # (T,) int64


def _fan_rotation(polygons: Polygons, rest: np.ndarray | None, keep_first: bool) -> np.ndarray:
    """(P,) the corner each polygon's fan starts from: the one whose diagonals are shortest in
    ``rest`` (0 if ``keep_first``, without positions, for triangles and beyond
    MAX_ROTATED_DEGREE corners)."""
    P = polygons.count
    d = polygons.degrees
    rotation = np.zeros(P, dtype=np.int64)
    if keep_first or rest is None:
        return rotation
    x = rest[polygons.corners]
    for r in np.unique(d[(d > 3) & (d <= MAX_ROTATED_DEGREE)]):     # larger: d² lengths, fan from 0
        sel = np.flatnonzero(d == r)
        pts = x[polygons.offsets[sel][:, None] + np.arange(r)]            # (n, r, 3)
        # Fan from corner s: diagonals s - (s + 2 .. s + r - 2).
        lengths = np.zeros((sel.size, r))
        for s in range(r):
            others = (s + np.arange(2, r - 1)) % r
            lengths[:, s] = np.linalg.norm(pts[:, others] - pts[:, s:s + 1], axis=2).sum(axis=1)
        rotation[sel] = np.argmin(lengths, axis=1)
    return rotation


#: Sweeps of iterated conditional modes at most (dance converges in 3 to 5).
MAX_SWEEPS = 20
#: The annealed rule's sweeps and starting temperature (the valence energy's unit: one flip
#: that moves a vertex from 6 to 7 and another from 6 to 5 costs 2·2 = 4).
ANNEAL_SWEEPS, ANNEAL_TEMPERATURE = 30, 1.0
#: The triangulations :func:`diagonal_order` can build (``rule``); the encoder prices them all.
RULES = ("shorter", "regular", "annealed")


def _valence_state(polygons: Polygons, rotation: np.ndarray, rest: np.ndarray, groups: np.ndarray,
                   quad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(ends, dev, geom, odd)`` of the quads ``quad`` over the welded vertices ``groups``:
    ``ends`` (2, Q, 2) each quad's welded corner pairs of its diagonals 0-2 and 1-3, ``dev``
    every welded vertex's valence minus its target with the diagonals of ``rotation``,
    ``geom`` log(|1-3| / |0-2|) in ``rest``, and ``odd`` which diagonal each quad has
    (1: corners 1-3)."""
    d = polygons.degrees
    w = groups[polygons.corners]
    nxt = np.arange(w.size) + 1
    nxt[polygons.offsets[1:] - 1] = polygons.offsets[:-1]
    edges = [np.stack([w, w[nxt]], axis=1)]
    tri = triangulate(polygons, rotation_override=rotation)
    # A larger polygon's fan diagonals (fixed): corners 0-1 of every triangle but its first.
    later = np.r_[False, tri.polygon[1:] == tri.polygon[:-1]] & (d[tri.polygon] > 4)
    edges.append(np.stack([w[tri.corner[later, 0]], w[tri.corner[later, 1]]], axis=1))
    key = np.sort(np.concatenate(edges), axis=1)
    uniq, count = np.unique(key[key[:, 0] != key[:, 1]], axis=0, return_counts=True)
    n = int(groups.max()) + 1
    on_boundary = np.zeros(n, dtype=bool)
    on_boundary[uniq[count == 1].ravel()] = True
    dev = np.bincount(uniq.ravel(), minlength=n) - np.where(on_boundary, 4, 6)
    c = w[polygons.offsets[quad][:, None] + np.arange(4)]                   # (Q, 4) welded corners
    x = rest[polygons.corners[polygons.offsets[quad][:, None] + np.arange(4)]]
    geom = np.log(np.maximum(np.linalg.norm(x[:, 1] - x[:, 3], axis=1), 1e-300)
                  / np.maximum(np.linalg.norm(x[:, 0] - x[:, 2], axis=1), 1e-300))
    odd = (rotation[quad] % 2).astype(np.int64)
    ends = np.ascontiguousarray(np.stack([c[:, [0, 2]], c[:, [1, 3]]]), dtype=np.int64)
    chosen = ends[odd, np.arange(quad.size)]                                # (Q, 2)
    dev = dev.astype(np.int64) + np.bincount(chosen.ravel(), minlength=n)
    return ends, dev, geom, odd


def _uniforms(count: int) -> np.ndarray:
    """The first ``count`` values of ``random.Random(0).random()``, vectorised: two 32-bit words
    of the generator's stream per value, as CPython forms them (53 bits: a >> 5, b >> 6)."""
    if count == 0:
        return np.zeros(0)
    raw = random.Random(0).getrandbits(64 * count).to_bytes(8 * count, "little")
    words = np.frombuffer(raw, dtype="<u4").astype(np.uint64)
    return ((words[0::2] >> 5) * 67108864 + (words[1::2] >> 6)) / 9007199254740992.0


@njit(cache=True)
def _sweeps(ends: np.ndarray, dev: np.ndarray, geom: np.ndarray, odd: np.ndarray,
            temperatures: np.ndarray, uniforms: np.ndarray, max_sweeps: int) -> None:
    """Flip quads (``odd``, ``dev`` updated in place) to lower Σ dev² + log(chosen / other
    length): a sweep per temperature (a worse flip taken when the next of ``uniforms`` is
    below exp(−Δ / T): a fixed stream, the same triangulation on every run), then sweeps
    of iterated conditional modes (only better flips) until none is left or ``max_sweeps``.
    Sequential by nature (each flip changes its neighbours' gains), hence compiled."""
    used = 0
    for s in range(temperatures.size + max_sweeps):
        temperature = temperatures[s] if s < temperatures.size else 0.0
        changed = False
        for q in range(odd.size):
            k = odd[q]
            a, b = ends[k, q, 0], ends[k, q, 1]
            e, f = ends[1 - k, q, 0], ends[1 - k, q, 1]
            if a == b or e == f:
                continue
            gain = (2 * (dev[a] + dev[b] - dev[e] - dev[f]) - 4) - (geom[q] if k == 0 else -geom[q])
            take = gain > 0
            if not take and temperature > 0:
                take = uniforms[used] < math.exp(gain / temperature)
                used += 1
            if take:
                dev[a] -= 1
                dev[b] -= 1
                dev[e] += 1
                dev[f] += 1
                odd[q] = 1 - k
                changed = True
        if temperature == 0 and not changed:
            break


def _regular_diagonals(polygons: Polygons, rotation: np.ndarray, rest: np.ndarray,
                       groups: np.ndarray, anneal: bool = False) -> np.ndarray:
    """``rotation`` with quads moved to their other diagonal where that makes the welded surface
    more regular (non-normative; issue 11).

    The vertices of a source mesh have mostly 6 neighbours (4 on a boundary; dance: 92 % of
    them), and a quad split by the other diagonal than its source triangles' moves two of its
    corners to 5 and two to 7.  So, over the welded vertices (``groups``: each output vertex's
    group, e.g. ``Layout.first``), quads are flipped to lower
    Σ (valence − target)² + log(chosen / other diagonal length in ``rest``) (the length
    breaks the ties): by iterated conditional modes from the shorter diagonals, and with
    ``anneal`` after ANNEAL_SWEEPS sweeps of simulated annealing, which also moves the chains
    of wrong diagonals whose single flips only shift a 5-7 pair along.  Measured on
    benchmarks/assets.py's dance quads (100 charts): the source's diagonal in 89.6 % of quads
    for the shorter, 93.5 % regular, 97.2 % annealed; the source triangulation itself saves
    2.1 KB of 86.6 KB there (``experiments/quad20_substitution.py``,
    ``quad20_diagonal_valence.py``).  On an irregular mesh the rule can lose (chicken:
    79.8 / 77.8 / 74.8 %): the encoder prices every rule (:data:`RULES`).
    """
    quad = np.flatnonzero(polygons.degrees == 4)
    if quad.size == 0:
        return rotation
    ends, dev, geom, odd = _valence_state(polygons, rotation, rest, groups, quad)
    start = odd.copy()
    steps = ANNEAL_SWEEPS if anneal else 0
    temperatures = np.array([ANNEAL_TEMPERATURE * (1 - s / steps) for s in range(steps)])
    # At most one draw per quad and annealing sweep.
    _sweeps(ends, dev, geom, odd, temperatures, _uniforms(steps * quad.size), MAX_SWEEPS)
    flipped = odd != start
    out = rotation.copy()
    out[quad[flipped]] = (out[quad[flipped]] + 1) % 4
    return out


def fan_rotation(polygons: Polygons, rest: np.ndarray | None = None, keep_first: bool = False,
                 groups: np.ndarray | None = None, rule: str = "regular") -> np.ndarray:
    """(P,) the corner each polygon's fan starts from: :func:`_fan_rotation`'s, and with
    ``groups`` and ``rule`` "regular" or "annealed" the quads then made regular over the welded
    vertices (:func:`_regular_diagonals`)."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    rot = _fan_rotation(polygons, rest, keep_first)
    if groups is not None and rest is not None and not keep_first and rule != "shorter":
        rot = _regular_diagonals(polygons, rot, rest, groups, anneal=rule == "annealed")
    return rot


def triangulate(polygons: Polygons, rest: np.ndarray | None = None, keep_first: bool = False,
                groups: np.ndarray | None = None, rule: str = "regular",
                rotation_override: np.ndarray | None = None) -> Triangulation:
    """The fans of the polygons from the corners :func:`fan_rotation` chooses
    (``rotation_override``: these corners), in polygon order."""
    d = polygons.degrees
    rot = rotation_override if rotation_override is not None else \
        fan_rotation(polygons, rest, keep_first, groups, rule)
    tri_per = d - 2
    poly = np.repeat(np.arange(polygons.count), tri_per)
    first = np.zeros(polygons.count + 1, dtype=np.int64)
    np.cumsum(tri_per, out=first[1:])
    k = np.arange(int(first[-1])) - first[poly] + 1
    base, dd, r = polygons.offsets[poly], d[poly], rot[poly]
    corner = np.stack([base + r % dd, base + (r + k) % dd, base + (r + k + 1) % dd], axis=1)
    return Triangulation(corner.astype(np.int64), poly.astype(np.int64))


def diagonal_order(polygons: Polygons, num_vertices: int, rest: np.ndarray | None = None,
                   keep_order: bool = False, groups: np.ndarray | None = None, rule: str = "regular",
                   rotation: np.ndarray | None = None,
                   passes: int = MAX_PASSES) -> tuple[np.ndarray, np.ndarray, PolygonOrder] | None:
    """``(triangles, label, order)`` of polygon_diagonals_flag 1: the triangles in coding order,
    each one's polygon label, and the polygons' order and rotation as the decoder rebuilds
    them; None if the diagonals' rule cannot rebuild these polygons (see the module doc).
    ``groups`` (each vertex's copy group) lets the quads' diagonals follow the welded surface
    by ``rule`` (:func:`triangulate`); ``rotation``: the fans' corners given (:func:`fan_rotation`);
    ``passes``: of the triangles' order search (mesh_order.order_polygons)."""
    tri = triangulate(polygons, rest, keep_first=keep_order, groups=groups, rule=rule, rotation_override=rotation)
    faces = polygons.corners[tri.corner]
    pick = order_polygons(Polygons.from_triangles(faces), num_vertices, keep_order=keep_order,
                          polygons_flag=False, passes=passes)
    q = np.arange(3)[None, :]
    corner = tri.corner[pick.order[:, None], (pick.rotation[:, None] + q) % 3]     # (T, 3) input corners
    triangles = np.ascontiguousarray(polygons.corners[corner])
    label = tri.polygon[pick.order]
    rebuilt, rep = polygons_of(triangles, label, num_vertices)
    # The input corner of every rebuilt corner: the same walk, its lists read through ``corner``.
    src_lists = polygons_of(triangles, label, num_vertices, values=corner)[0]
    if src_lists.count != polygons.count:
        return None
    T = triangles.shape[0]
    if not np.array_equal(rep, canonical_labels(label)):
        return None
    offsets, src = src_lists.offsets, src_lists.corners
    order = label[np.flatnonzero(rep == np.arange(T))]
    rotation = src[offsets[:-1]] - polygons.offsets[order]
    if np.any((rotation < 0) | (rotation >= polygons.degrees[order])):
        return None
    coded = PolygonOrder(triangles, np.ones(T, dtype=bool), order, rotation)
    if not (np.array_equal(coded.corner_order(polygons), src)
            and np.array_equal(rebuilt.corners, polygons.corners[src])):
        return None
    return triangles, label, coded


def neighbourhood_triangles(polygons: Polygons) -> np.ndarray:
    """Triangles whose edges are the polygons' edges, every quad's two diagonals and a larger
    polygon's fan diagonals from its first corner: the encoder's neighbourhoods for the
    segmentation (non-normative), the same whichever diagonals are coded.

    The segmentation is a greedy merge whose part count moves by one with small changes of
    its graph (one part more: about 1 KB of transforms on dance); over the coded
    triangulation it followed every change of a quad's diagonal.  Over both diagonals,
    benchmarks/assets.py's dance quads (100 charts) took 84077 B against 86340 B over the
    coded triangles (``experiments/quad20_substitution.py``, case quads_segboth).  It is a
    gamble on each mesh, not a rule that always wins: over chicken, cow and dance, two seeds,
    both diagonals won 7 of 10 rows and lost 3 (chicken, seed 1, 100 charts: 1.123 against
    1.088 x the welded original; ``experiments/quad20_segmentation_graph.py``).
    """
    tris = polygons.fans()[0]
    quad = np.flatnonzero(polygons.degrees == 4)
    if quad.size == 0:
        return tris
    c = polygons.corners[polygons.offsets[quad][:, None] + np.arange(4)]
    other = np.concatenate([c[:, [1, 2, 3]], c[:, [1, 3, 0]]])         # the fan from corner 1
    return np.concatenate([tris, other])


def diagonal_bits(triangles: np.ndarray, label: np.ndarray, num_vertices: int) -> float:
    """Bits of mesh_faces( ) and polygon_diagonals( ) for polygon_diagonals_flag 1 (fresh states)."""
    return faces_cost(triangles, num_vertices) + count_diagonals(initial_states(), triangles, label, num_vertices)


__all__ = ["RULES", "Triangulation", "fan_rotation", "triangulate", "diagonal_order", "diagonal_bits", "neighbourhood_triangles"]
