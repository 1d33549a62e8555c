"""Removing many parts in one step: the part removal's bulk paths.

One removal step costs O(V) — the receivers' error rows span every vertex —
so a soup of thousands of pieces wants fewer steps, not only cheaper ones.
Two kinds of removals are taken together:

- **exact ties** of the least bound (pieces that fit each other exactly,
  e.g. rigid fragments moving alike), any parts, none receiving another's
  vertices; the batch is kept if E(Π) ends no higher than the bound of
  removing the first of them alone;
- **loose parts** (made only of loose pieces, :mod:`.loose`): the cheapest
  ones in bound order, with pairwise disjoint *footprints* — the part and
  the parts that receive its vertices — so that no removal changes the
  statistics another one's bound was computed from: the batch's error
  before refinement is the sum the bounds predict, and they are taken while
  that sum fits the budget.

Meshes without loose pieces and without exact ties never batch: their
removal is the one-part-at-a-time algorithm.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from famc.encoder.segmentation.removal import Removal


def receivers(state: Removal, parts: np.ndarray) -> dict[int, list[int]]:
    """For each of ``parts``, the parts its vertices go to when it is removed."""
    if parts.size == 0:
        return {}
    sel = np.flatnonzero(np.isin(state.labels, parts))
    pairs = np.unique(np.stack([state.labels[sel], state.dest[sel]], axis=1), axis=0)
    starts = np.r_[0, np.flatnonzero(np.diff(pairs[:, 0])) + 1]
    return dict(zip(pairs[starts, 0].tolist(),
                    (r.tolist() for r in np.split(pairs[:, 1], starts[1:]))))


def disjoint(state: Removal, parts: np.ndarray, increases: np.ndarray | None = None,
             room: float = np.inf) -> np.ndarray:
    """The first parts of ``parts`` (in order) with pairwise disjoint footprints
    whose ``increases`` of E(Π) add up within ``room``; sorted ids."""
    recv = receivers(state, parts)
    used: set[int] = set()
    kept: list[int] = []
    total = 0.0
    for j, k in enumerate(parts.tolist()):
        footprint = {k, *recv[k]}
        if not used.isdisjoint(footprint):
            # Stop rather than skip: what follows costs more, and this one
            # should go first once the parts it overlaps have been refitted.
            break
        rise = 0.0 if increases is None else float(increases[j])
        if total + rise > room:
            break
        used |= footprint
        kept.append(k)
        total += rise
    return np.array(sorted(kept), dtype=np.int64)


def tied(state: Removal, ids: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """The parts tying for the least bound that can go together: kept
    greedily, in order, so that none receives vertices of another (they may
    share receivers — the batch is then checked against the bound itself)."""
    least = ids[bound == bound.min()]
    if least.size < 2:
        return least
    recv = receivers(state, least)
    kept: set[int] = set()
    receiving: set[int] = set()
    for k in least.tolist():
        if k in receiving or not kept.isdisjoint(recv[k]):
            continue
        kept.add(k)
        receiving.update(recv[k])
    return np.array(sorted(kept), dtype=np.int64)


def loose(state: Removal, ids: np.ndarray, bound: np.ndarray, budget: float) -> np.ndarray:
    """The cheapest loose parts, in bound order up to the first part that is
    not loose, whose removals fit the budget together."""
    if state.loose is None:
        return ids[:0]
    order = np.argsort(bound, kind="stable")
    nonloose = np.bincount(state.labels[~state.loose], minlength=state.errors.size)
    firm = np.flatnonzero(nonloose[ids[order]] > 0)
    order = order[:firm[0]] if firm.size else order
    error = state.error
    rise = bound[order] - error
    # A batch is a prefix of this order: cut it where the rises overflow the budget.
    fits = np.cumsum(rise) <= budget - error
    order = order[:np.argmin(fits)] if not fits.all() else order
    return disjoint(state, ids[order], rise[:order.size], budget - error)
