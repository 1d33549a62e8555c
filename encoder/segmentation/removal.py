"""Part removal and refinement: the over-segmentation fix (paper §3, end).

Decimation never joins two connected components, so a model made of many
pieces keeps at least one part per piece.  The paper then repeatedly removes
the part whose removal costs least: its vertices go to the other parts and a
*refinement* alternates (a) fitting every part's transforms (eq. 2) and (b)
moving every vertex to the part that predicts it best,
``k_0 = argmin_k Σ_t ||A_t^k X_1^v − X_t^v||²``, until no vertex moves or an
iteration cap; removals stop when every one would break E(Π) ≤ E_0.

Evaluating the refined cost of every candidate at every step costs K
refinements per removal.  We rank candidates by an exact but cheaper
quantity instead — :func:`.merging.removal_gains`, the error after moving
the part's vertices to their second-best part and refitting the receiving
parts — and refine only the ``candidates`` best-ranked ones, keeping the one
whose refined error is lowest.

Nothing here costs V × K per removal, so that thousands of components (a
triangle soup, loose vertices) stay affordable:

- the error matrix is an :class:`.errortable.ErrorTable` — a removed part's
  row is masked, every vertex's best parts are updated from the parts that
  changed;
- a refit recomputes the statistics and error rows of the parts it touches;
- the removal gains are kept per part and refreshed only for the parts whose
  vertices, destinations or receivers changed (each gain is the same float a
  from-scratch evaluation gives, so the ranking is the one of recomputing
  everything at every step);
- a rejected trial is undone from a journal of what it overwrote;
- exact ties and parts made of loose pieces are removed in batches
  (:mod:`.batches`); without either, the removal is one part at a time.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.segmentation import batches
from famc.encoder.segmentation.errortable import ErrorTable
from famc.encoder.segmentation.merging import Motion, Partition, few_error_rows, part_stats, removal_gains
from famc.encoder.segmentation.stats import PartStats, residual

#: A vertex moves only if its error drops by more than this fraction of its
#: energy: rounding noise of D must not make the refinement oscillate.
_MOVE_TOL = 1e-10


class Removal:
    """The partition being reduced, with parts numbered as at construction.

    A part keeps its id (its row in the error table) for the whole removal;
    removed parts are marked dead.  Ids are in the order of the partition's
    parts, so "lowest id first" ties break as on the compacted partition.
    """

    def __init__(self, motion: Motion, part: Partition, loose: np.ndarray | None = None) -> None:
        self.motion = motion
        self.loose = loose if loose is not None and loose.any() else None   # (V,) loose vertices
        cols = part.table_rows
        if cols.size and np.any(np.diff(cols) <= 0):        # id order must be part order
            part = Partition(part.labels, part.stats, part.errors, part.DT[cols])
            cols = part.table_rows
        K0 = part.DT.shape[0]
        alive = np.zeros(K0, dtype=bool)
        alive[cols] = True
        self.labels = cols[part.labels]
        self.stats = _widen(part.stats, cols, K0)
        self.errors = np.zeros(K0)
        self.errors[cols] = part.errors
        self.table = ErrorTable(part.DT, alive)
        self.gains = np.zeros(K0)
        self.dest = np.zeros_like(self.labels)
        self._journal: tuple | None = None
        self.error_tried = np.inf           # E(Π) of the last trial

    # ------------------------------------------------------------- state

    @property
    def ids(self) -> np.ndarray:
        """The living parts' ids, increasing."""
        return np.flatnonzero(self.table.alive)

    @property
    def error(self) -> float:
        """E(Π), summed as over the compacted parts."""
        return float(self.errors[self.table.alive].sum())

    def partition(self) -> Partition:
        """The current partition (its error matrix shared, not copied)."""
        ids = self.ids
        rank = np.cumsum(self.table.alive) - 1
        return Partition(rank[self.labels], self.stats.take(ids), self.errors[ids].copy(),
                         self.table.DT, ids)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(ids, E(Π) after removing each of them with refitted receivers)."""
        ids = self.ids
        errors = self.errors[ids]
        return ids, float(errors.sum()) - errors + self.gains[ids]

    # ------------------------------------------------------------- changes

    def refit(self, touched: np.ndarray, dead: np.ndarray | None = None) -> None:
        """Recompute statistics, residuals and error-table rows of the parts ``touched``
        (sorted ids); parts left empty die, and so do the parts ``dead``."""
        sel = np.flatnonzero(np.isin(self.labels, touched))
        remap = np.full(self.errors.size, -1, dtype=np.int64)
        remap[touched] = np.arange(touched.size)
        st = part_stats(self.motion, sel, remap[self.labels[sel]], touched.size)
        self._save(touched)
        self.stats.put(touched, st)
        self.errors[touched] = residual(st)
        empty = touched[st.n == 0]
        self.table.change(touched, few_error_rows(self.motion, st),
                          empty if dead is None else np.union1d(dead, empty))

    def refine(self, max_iter: int) -> None:
        """Alternate reassignment (k_0 = argmin_k D[v, k]) and refitting (eq. 2).

        Stops when no vertex moves or after ``max_iter`` passes.  Each pass
        lowers E(Π) or leaves it unchanged: reassignment lowers the error for
        fixed transforms, refitting lowers it for the fixed partition.
        """
        t, labels = self.table, self.labels
        for _ in range(max_iter):
            rows = np.flatnonzero(t.top1 != labels)
            gain = t.own(labels, rows) - t.val1[rows]
            moved = rows[gain > _MOVE_TOL * self.motion.ynorm[rows]]
            if moved.size == 0:
                break
            touched = np.union1d(labels[moved], t.top1[moved])
            labels[moved] = t.top1[moved]
            self.refit(touched)

    def remove(self, parts: np.ndarray, max_iter: int) -> None:
        """Remove ``parts`` (sorted ids, none a destination of another's vertices):
        their vertices go to their destinations, the receivers are refitted,
        then refine."""
        members = np.flatnonzero(np.isin(self.labels, parts))
        self.labels[members] = self.dest[members]
        self._save(parts)
        self.refit(np.unique(self.dest[members]), dead=parts)
        self.refine(max_iter)

    def refresh(self, changed: np.ndarray | None = None) -> None:
        """Destinations and removal gains after the parts ``changed`` (sorted ids)
        changed — or of every part when ``changed`` is None."""
        dest = self.table.second_best(self.labels)
        if changed is None:
            parts = self.ids
        else:
            hit = (dest != self.dest) | np.isin(dest, changed) | np.isin(self.labels, changed)
            parts = np.unique(self.labels[hit])
        self.dest = dest
        if parts.size:
            self.gains[parts] = removal_gains(self.motion, self.labels, dest, self.stats,
                                              self.errors, parts)

    # ------------------------------------------------------------- trials

    def begin(self) -> None:
        """Start a trial: what follows can be undone by :meth:`rollback`."""
        self.table.begin()
        self._journal = (self.labels.copy(), set(), [])

    def commit(self) -> np.ndarray:
        """Keep the trial; returns the ids of the parts it changed."""
        changed = np.array(sorted(self._journal[1]), dtype=np.int64)
        self.table.commit()
        self._journal = None
        return changed

    def rollback(self) -> None:
        """Undo the trial."""
        labels, _, entries = self._journal
        self.labels[:] = labels
        for ids, st, err in entries:
            self.stats.put(ids, st)
            self.errors[ids] = err
        self.table.rollback()
        self._journal = None

    def _save(self, parts: np.ndarray) -> None:
        """Journal the statistics and residuals of ``parts`` before a trial overwrites them."""
        if self._journal is None:
            return
        _, saved, entries = self._journal
        new = np.array([p for p in parts.tolist() if p not in saved], dtype=np.int64)
        if new.size:
            saved.update(new.tolist())
            entries.append((new, self.stats.take(new), self.errors[new].copy()))


def _widen(st: PartStats, cols: np.ndarray, K0: int) -> PartStats:
    """``st`` laid out over ``K0`` ids, part k at ``cols[k]`` (the others zero)."""
    out = PartStats(*(np.zeros((K0,) + a.shape[1:]) for a in
                      (st.n, st.m, st.mu, st.M, st.N, st.s)))
    out.put(cols, st)
    return out


def remove_parts(motion: Motion, part: Partition, budget: float, *, max_iter: int = 10,
                 candidates: int = 1, loose: np.ndarray | None = None) -> Partition:
    """Remove parts while the refined E(Π) stays within ``budget`` (module docstring).

    Exact ties of the least bound and parts made of ``loose`` vertices (V,)
    are removed in batches when they can be (:mod:`.batches`).
    """
    state = Removal(motion, part, loose)
    state.refine(max_iter)
    state.refresh()
    while state.table.num_alive > 1:
        ids, bound = state.bounds()
        least = float(bound.min())
        if _halving(state, batches.tied(state, ids, bound), max_iter, min(budget, least)):
            continue
        if _halving(state, batches.loose(state, ids, bound, budget), max_iter, budget):
            continue
        if candidates == 1:
            if not _try(state, ids[np.argmin(bound)].reshape(1), max_iter, budget):
                break
            continue
        best, best_error = None, np.inf
        for k in ids[np.argsort(bound, kind="stable")[:candidates]].tolist():
            _try(state, np.array([k]), max_iter, budget, keep=False)
            if state.error_tried <= budget and (best is None or state.error_tried < best_error):
                best, best_error = k, state.error_tried
        if best is None:
            break
        _try(state, np.array([best]), max_iter, np.inf)      # replay the winner (deterministic)
    return state.partition()


def _halving(state: Removal, batch: np.ndarray, max_iter: int, limit: float) -> bool:
    """Remove ``batch`` (sorted ids, more than one) together if E(Π) stays within
    ``limit``, else its first half, and so on down to two; False if none."""
    while batch.size > 1:
        if _try(state, batch, max_iter, limit):
            return True
        batch = batch[:batch.size // 2]
    return False


def _try(state: Removal, parts: np.ndarray, max_iter: int, limit: float, keep: bool = True) -> bool:
    """Remove ``parts``; keep the result (and refresh the bounds) if ``keep`` and
    the refined E(Π) ≤ ``limit``, else undo it.  ``state.error_tried`` holds the error."""
    state.begin()
    state.remove(parts, max_iter)
    state.error_tried = state.error
    if keep and state.error_tried <= limit:
        state.refresh(state.commit())
        return True
    state.rollback()
    return False
