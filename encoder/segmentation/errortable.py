"""The vertex × part error matrix of the part removal, with each row's two best parts.

The removal needs, for every vertex v, the part that predicts it best
(refinement: ``k_0 = argmin_k D[v, k]``) and the best part other than its
own (where its vertices go if its part is removed).  Both are the two
smallest entries of row v.  Recomputing them after every removal costs
V × K, and so does compacting D when a part disappears; with thousands of
components that is V × K² over the whole removal.

:class:`ErrorTable` keeps D at its first width instead: a removed part's
column is set to +inf (a mask, not a copy), and the two best entries of
every row are updated from the columns that changed only — a row is
rescanned whole only when one of its two best columns changed.  The order
is ``(value, column)`` lexicographic, which is ``numpy.argmin``'s rule on
the compacted matrix (its first minimum), so results equal a from-scratch
``argmin`` exactly.

Changes can be undone: :meth:`begin` starts a trial, :meth:`rollback`
restores the state at :meth:`begin` (the original of every overwritten
column is kept, copied once), :meth:`commit` keeps the changes.
"""
from __future__ import annotations

import numpy as np

_NONE = np.iinfo(np.int64).max


class ErrorTable:
    """``D`` (V, K0) with dead columns at +inf and every row's two smallest entries."""

    def __init__(self, D: np.ndarray, alive: np.ndarray) -> None:
        self.D = D
        self.alive = alive
        self.D[:, ~alive] = np.inf
        rows = np.arange(D.shape[0])
        self.top1, self.val1, self.top2, self.val2 = _two_smallest(D, rows)
        self._saved: dict[int, np.ndarray] | None = None
        self._arrays: tuple[np.ndarray, ...] = ()

    @property
    def num_alive(self) -> int:
        return int(np.count_nonzero(self.alive))

    def second_best(self, labels: np.ndarray) -> np.ndarray:
        """Every vertex's best part other than ``labels[v]``: removal destinations."""
        return np.where(self.top1 == labels, self.top2, self.top1)

    def set_columns(self, parts: np.ndarray, columns: np.ndarray) -> None:
        """Overwrite the columns of ``parts`` (sorted, unique) with ``columns`` (V, n)."""
        self._save(parts)
        self.D[:, parts] = columns
        self._update(parts)

    def kill(self, parts: np.ndarray) -> None:
        """Remove ``parts`` (sorted, unique): their columns become +inf."""
        if parts.size == 0:
            return
        self._save(parts)
        self.alive[parts] = False
        self.D[:, parts] = np.inf
        self._update(parts)

    def own(self, labels: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``D[v, labels[v]]`` for the vertices ``rows``."""
        return self.D[rows, labels[rows]]

    # ------------------------------------------------------------- trials

    def begin(self) -> None:
        self._saved = {}
        self._arrays = tuple(a.copy() for a in (self.alive, self.top1, self.val1, self.top2, self.val2))

    def commit(self) -> None:
        self._saved, self._arrays = None, ()

    def rollback(self) -> None:
        assert self._saved is not None, "rollback without begin"
        if self._saved:
            parts = np.fromiter(self._saved, dtype=np.int64, count=len(self._saved))
            self.D[:, parts] = np.stack([self._saved[p] for p in parts.tolist()], axis=1)
        for now, then in zip((self.alive, self.top1, self.val1, self.top2, self.val2), self._arrays):
            now[:] = then
        self.commit()

    def _save(self, parts: np.ndarray) -> None:
        if self._saved is None:
            return
        new = [p for p in parts.tolist() if p not in self._saved]
        if new:
            cols = self.D[:, new]
            for j, p in enumerate(new):
                self._saved[p] = cols[:, j].copy()

    # ------------------------------------------------------------- top two

    def _update(self, parts: np.ndarray) -> None:
        """Restore the two best entries of every row after the columns ``parts`` changed."""
        hit = np.isin(self.top1, parts) | np.isin(self.top2, parts)
        stale = np.flatnonzero(hit)
        if stale.size:
            # One of the row's two best changed: only a full rescan knows the new order.
            self.top1[stale], self.val1[stale], self.top2[stale], self.val2[stale] = \
                _two_smallest(self.D, stale)
        rest = np.flatnonzero(~hit)
        if rest.size == 0:
            return
        cand = self.D[:, parts][rest]                       # (n, |parts|)
        # Only rows where a changed column now beats the second best can change.
        better = np.flatnonzero((cand.min(axis=1) <= self.val2[rest]))
        if better.size == 0:
            return
        rows = rest[better]
        vals = np.concatenate([self.val1[rows, None], self.val2[rows, None], cand[better]], axis=1)
        ids = np.concatenate([self.top1[rows, None], self.top2[rows, None],
                              np.broadcast_to(parts, (rows.size, parts.size))], axis=1)
        i1, v1 = _lexmin(vals, ids)
        vals = np.where(ids == i1[:, None], np.inf, vals)
        i2, v2 = _lexmin(vals, ids)
        self.top1[rows], self.val1[rows], self.top2[rows], self.val2[rows] = i1, v1, i2, v2


def _lexmin(vals: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the entry of least ``(value, id)``: its id and value."""
    v = vals.min(axis=1)
    i = np.where(vals == v[:, None], ids, _NONE).min(axis=1)
    return i, v


#: Rows rescanned per block: bounds the copy a rescan makes (entries).
_BLOCK = 1 << 22


def _two_smallest(D: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(first, its value, second, its value)`` of the rows ``rows`` of D, argmin's order."""
    out = tuple(np.empty(rows.size, dtype=t) for t in (np.int64, np.float64, np.int64, np.float64))
    step = max(1, _BLOCK // max(1, D.shape[1]))
    for lo in range(0, rows.size, step):
        sub = D[rows[lo:lo + step]]
        ar = np.arange(sub.shape[0])
        i1 = np.argmin(sub, axis=1)
        v1 = sub[ar, i1]
        sub[ar, i1] = np.inf
        i2 = np.argmin(sub, axis=1)
        for o, a in zip(out, (i1, v1, i2, sub[ar, i2])):
            o[lo:lo + step] = a
    return out
