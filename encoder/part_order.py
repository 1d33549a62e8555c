"""The numbering of the parts, chosen so that the part tree pairs parts that move alike
(non-normative; the tree is clause 7.4.3.1's, docs/transforms.md).

The decoder predicts each part's transforms from its *parent*'s innovation and
chooses their contexts from the parent's residual (7.4.3.2-3), and the parent is
fixed by the numbering: of the parts before it, the one sharing most mesh edges
with it.  The numbering itself costs nothing (``part_label_value`` is a
fixed-length code, 7.3.2), so it is the encoder's to choose.  Numbered by first
vertex, as the segmentation leaves them, the tree depends on the vertex order:
one partition of chicken cost 83.7 kB of transforms in one vertex numbering and
86.7 kB in another (experiments/part_order.py).

:func:`part_order` numbers them greedily.  A part's temporal innovation (its
transforms less their prediction along time, 7.4.3.2, at the modes the coder
would pick) is what its parent predicts; a parent p costs part k the proxy
``Σ log2(1 + |innovation_k − w/2 · innovation_p|)`` at the better weight w of
each parameter class, 0 (as if it had none) or 2.  From a root (the part that
loses least by having no parent, or the largest part), each step places one
of the parts adjacent to those placed, whose parent under the normative rule
is then known; when none is adjacent (a new component of the part graph:
chicken's 60 parts make 16) the rule gives the next part the last one as
parent, so the part it predicts best comes next (:func:`_component_start`).
:data:`RULES` are three ways of picking among adjacent ones; the six
numberings (:func:`numberings`) are priced by the coder's own walk
(:func:`famc.bitstream.transform_coding.count_transforms`) and the cheapest is
kept.  Every choice depends on the partition and the motion only, never on
the vertex numbering (equal costs are decided by part size, then centroid).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from famc.bitstream import transform_kernels as tk
from famc.bitstream.cabac.engine import init_contexts
from famc.bitstream.transform_coding import PRE_CTX_STATE, count_transforms, part_edge_counts, part_parents
from famc.encoder.transform_rdo import WEIGHT_CANDIDATES
from famc.encoder.transforms import ENTRY_CLASS, choose_modes, transform_residuals

#: Frames of the innovation the pair costs are measured on (evenly spaced beyond this).
MAX_COST_FRAMES = 512
#: (12, 3) one-hot parameter class of each transform entry (7.4.3.3).
_CLASS_OF_ENTRY = (ENTRY_CLASS[:, None] == np.arange(tk.NUM_CLASSES)[None, :]).astype(np.float64)
#: Values of the pair innovations held at once (float64: 32 MB).
PAIR_BLOCK = 1 << 22
#: Components of the part graph above which one numbering is priced, not six (numberings).
MAX_COMPONENTS = 64
#: Parts a new component's first part is chosen among (the nearest, see _component_start).
MAX_START_CANDIDATES = 64
#: Parent innovation weights of 7.4.3.2 a pair cost tries besides 0: those the encoder codes
#: with (1 too made the numbering cost more on cow and dance); the pricing codes with the largest.
WEIGHTS = tuple(w for w in WEIGHT_CANDIDATES if w > 0)
#: How a step picks among the candidates (keys of np.lexsort, the last the first), from
#: (alone, cost under the parent it would get, that cost less its best neighbour's):
#: on the four test animations each was the cheapest of the three on at least one.
RULES: dict[str, Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, ...]]] = {
    "regret": lambda alone, cost, regret: (cost, regret),
    "cheapest": lambda alone, cost, regret: (regret, cost),
    "gain": lambda alone, cost, regret: (-(alone - cost),),
}


def innovations(tq: np.ndarray, ident: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """(N', K, 12) float64: each part's temporal residual (7.4.3.2 without parents) at ``modes``,
    on at most MAX_COST_FRAMES frames."""
    r = transform_residuals(tq, ident, modes).astype(np.float64)
    if r.shape[0] > MAX_COST_FRAMES:
        r = r[np.linspace(0, r.shape[0] - 1, MAX_COST_FRAMES).round().astype(np.int64)]
    return r


def _class_cost(r: np.ndarray) -> np.ndarray:
    """(..., 3): Σ log2(1 + |r|) of each parameter class over frames (axis 0) and the class's
    entries (the last axis)."""
    return np.log2(1.0 + np.abs(r)).sum(axis=0) @ _CLASS_OF_ENTRY


def pair_costs(inn: np.ndarray, child: np.ndarray, par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(alone (K, 3), given (E,))``: the proxy bits of each part's classes without a parent,
    and of each ``child[i]`` with ``par[i]`` as parent at the best weight of each class."""
    alone = _class_cost(inn)                                 # (K, 3)
    given = alone[child].copy()
    step = max(1, PAIR_BLOCK // max(1, inn.shape[0] * inn.shape[2]))
    for a in range(0, child.size, step):                     # blocks of pairs: bounded memory
        c, p = child[a:a + step], par[a:a + step]
        for w in WEIGHTS:
            np.minimum(given[a:a + step], _class_cost(inn[:, c] - 0.5 * w * inn[:, p]), out=given[a:a + step])
    return alone, given.sum(axis=1)


@dataclass
class PartGraph:
    """The adjacency of the parts as lists by child (``par[start[k]:start[k + 1]]`` the
    neighbours of k in increasing order, ``mirror`` the entry of k in each neighbour's list,
    with the shared edges ``count`` and the cost of k under each), each
    part's cost alone, under its best neighbour, its rank among equal costs, the
    innovations (N', K, 12) the costs were measured on (and the cost alone by class), and its
    centroid."""
    start: np.ndarray
    par: np.ndarray
    mirror: np.ndarray
    count: np.ndarray
    cost: np.ndarray
    alone: np.ndarray
    best: np.ndarray
    tie: np.ndarray
    inn: np.ndarray
    alone3: np.ndarray
    centroid: np.ndarray

    @property
    def num_parts(self) -> int:
        return self.alone.size


def part_graph(faces: np.ndarray, labels: np.ndarray, K: int, inn: np.ndarray,
               centroids: np.ndarray) -> PartGraph:
    """The :class:`PartGraph` of the partition ``labels`` over ``faces``."""
    j, k, n = part_edge_counts(faces, labels, K)
    child, par, count = np.concatenate([k, j]), np.concatenate([j, k]), np.concatenate([n, n])
    by_child = np.lexsort((par, child))
    child, par, count = child[by_child], par[by_child], count[by_child]
    keys = child * K + par                                   # ascending
    mirror = np.searchsorted(keys, par * K + child)          # entry (par | child) of each
    alone3, cost = pair_costs(inn, child, par)
    alone = alone3.sum(axis=1)
    start = np.searchsorted(child, np.arange(K + 1))
    best = alone.copy()
    if child.size:
        np.minimum.at(best, child, cost)
    c = np.asarray(centroids)
    size = np.bincount(np.asarray(labels, dtype=np.int64), minlength=K)
    tie = np.empty(K, dtype=np.int64)
    tie[np.lexsort((c[:, 2], c[:, 1], c[:, 0], -size))] = np.arange(K)
    return PartGraph(start, par, mirror, count, cost, alone, best, tie, inn, alone3, c.astype(np.float64))


def numberings(g: PartGraph) -> list[tuple[str, int | None]]:
    """The (rule, root) of the numberings priced: every rule from the part that loses least by
    having no parent (None) and from the largest part (on dance 0.25 % fewer bytes).  Only
    the first when the part graph has more than MAX_COMPONENTS components (a soup: each
    numbering then costs a choice of start per component, and no step between them has a
    choice the rules tell apart)."""
    if _components(g) > MAX_COMPONENTS:
        return [(next(iter(RULES)), None)]
    return [(rule, root) for rule in RULES for root in (None, int(np.argmin(g.tie)))]


def _components(g: PartGraph) -> int:
    """Connected components of the part graph."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    K = g.num_parts
    child = np.repeat(np.arange(K), np.diff(g.start))
    adjacency = coo_matrix((np.ones(child.size), (child, g.par)), shape=(K, K))
    return int(connected_components(adjacency, directed=False)[0])


def greedy_order(g: PartGraph, rule: str, root: int | None = None) -> np.ndarray:
    """(K,) the old part of each new number: the greedy of the module docstring under ``rule``,
    from ``root`` (None: the part that loses least by having no parent)."""
    K = g.num_parts
    placed = np.zeros(K, dtype=bool)
    # Per unplaced part: the shared edges with its parent so far (the placed neighbour of most,
    # the first placed among equals: 7.4.3.1) and its cost under that parent.
    p_count = np.zeros(K, dtype=np.int64)
    p_cost = g.alone.copy()
    frontier = np.zeros(K, dtype=bool)
    order = np.empty(K, dtype=np.int64)
    nxt = int(np.lexsort((g.tie, g.alone - g.best))[0]) if root is None else root
    for pos in range(K):
        order[pos] = nxt
        placed[nxt] = True
        frontier[nxt] = False
        for i in range(g.start[nxt], g.start[nxt + 1]):
            m = g.par[i]
            # nxt becomes m's parent if it shares more edges with m than m's parent so far
            # (equal counts keep the earlier one, as 7.4.3.1)
            if not placed[m]:
                frontier[m] = True
                if g.count[i] > p_count[m]:
                    p_count[m] = g.count[i]
                    p_cost[m] = g.cost[g.mirror[i]]
        if pos == K - 1:
            break
        cand = np.flatnonzero(frontier)
        if cand.size:
            keys = RULES[rule](g.alone[cand], p_cost[cand], p_cost[cand] - g.best[cand])
            nxt = int(cand[np.lexsort((g.tie[cand],) + keys)[0]])
        else:                                      # a new component: its parent is the last placed
            nxt = _component_start(g, np.flatnonzero(~placed), int(order[pos]))
    return order


def _component_start(g: PartGraph, rest: np.ndarray, last: int) -> int:
    """The unplaced part to number after ``last`` when none is adjacent to the parts placed:
    7.4.3.1 gives it ``last`` as parent, so the one ``last`` predicts best (most proxy bits
    saved against having no parent), among the MAX_START_CANDIDATES nearest to ``last``'s
    centroid (thousands of components, a soup or loose pieces, would cost K² otherwise; parts
    at exactly the 64th distance are cut in array order, the one residue of the old numbers)."""
    if rest.size > MAX_START_CANDIDATES:
        d = np.square(g.centroid[rest] - g.centroid[last]).sum(axis=1)
        rest = rest[np.argpartition(d, MAX_START_CANDIDATES)[:MAX_START_CANDIDATES]]
    # Per class the bits saved against no parent, 0 where the parent does not help (exactly:
    # float noise must not decide between parts it does not help).
    saved = np.minimum(_class_cost(g.inn[:, rest] - 0.5 * max(WEIGHTS) * g.inn[:, [last]]) - g.alone3[rest],
                       0.0).sum(axis=1)
    return int(rest[np.lexsort((g.tie[rest], saved))[0]])


def renumbered(labels: np.ndarray, order: np.ndarray) -> np.ndarray:
    """``labels`` with old part ``order[i]`` numbered i."""
    new = np.empty(order.size, dtype=np.int64)
    new[order] = np.arange(order.size)
    return new[np.asarray(labels, dtype=np.int64)]


def part_order(faces: np.ndarray, labels: np.ndarray, K: int, tq: np.ndarray, ident: np.ndarray,
               centroids: np.ndarray) -> np.ndarray:
    """(K,) the old part of each new part number: of the :func:`numberings`, the one whose
    ``tq`` (N, K, 12) codes smallest as one segment (``ident`` (K, 12) its first frame's
    prediction, the modes of :func:`~famc.encoder.transforms.choose_modes`, the largest weight)."""
    if K < 3:
        return np.arange(K)
    tq = np.ascontiguousarray(tq, dtype=np.int64)
    modes = choose_modes(tq, ident)
    g = part_graph(faces, labels, K, innovations(tq, ident, modes), centroids)
    weights = np.full(tk.NUM_CLASSES, max(WEIGHTS), dtype=np.int64)
    best, best_bits = None, np.inf
    for rule, root in numberings(g):
        order = greedy_order(g, rule, root)
        if best is not None and np.array_equal(order, best):
            continue
        parent = part_parents(faces, renumbered(labels, order), K)
        bits = count_transforms(init_contexts(PRE_CTX_STATE), tq[:, order], ident[order], modes, parent,
                                weights=weights)
        if bits < best_bits:                     # ties: the earlier rule
            best, best_bits = order, bits
    return best
