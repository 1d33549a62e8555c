"""The vertex × part error matrix of the part removal, with each vertex's best parts.

The removal needs, for every vertex v, the part that predicts it best
(refinement: ``k_0 = argmin_k D[v, k]``) and the best part other than its
own (where its vertices go if its part is removed).  Both are the two
smallest entries of row v.  Recomputing them after every removal costs
V × K, and so does compacting D when a part disappears; with thousands of
components that is V × K² over the whole removal.

:class:`ErrorTable` keeps D at its first width instead: a removed part's
entries are set to +inf (a mask, not a copy), and the best entries of
every vertex are updated from the parts that changed only.  The order is
``(value, part)`` lexicographic, which is ``numpy.argmin``'s rule on the
compacted matrix (its first minimum), so results equal a from-scratch
``argmin`` exactly.  A few best parts are kept per vertex, with a lower
bound of the others, so that a vertex is rescanned whole only when fewer
than two of its kept parts remain below that bound.

D is stored part-major, ``DT[k, v] = D[v, k]``: what changes at every step
are whole parts, so their entries are contiguous.

Changes can be undone: :meth:`begin` starts a trial, :meth:`rollback`
restores the state at :meth:`begin` (the original entries of every
overwritten part are kept, copied once), :meth:`commit` keeps the changes.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.segmentation.table_kernels import rescan_rows, update_rows


#: Best parts kept per vertex: more than two, so that one getting worse
#: rarely forces a rescan of the vertex's row.
KEPT = 4


class ErrorTable:
    """``DT`` (K0, V) with dead parts at +inf and every vertex's best parts."""

    def __init__(self, DT: np.ndarray, alive: np.ndarray) -> None:
        self.DT = DT
        self.alive = alive
        self.DT[~alive] = np.inf
        V = DT.shape[1]
        self.ids = np.full((V, KEPT), -1, dtype=np.int64)     # sorted by (value, part)
        self.vals = np.full((V, KEPT), np.inf)
        # (rest, rest_id): no part outside the list comes before it in (value, part) order.
        self.rest, self.rest_id = np.full(V, np.inf), np.zeros(V, dtype=np.int64)
        rescan_rows(DT, np.arange(V), self.ids, self.vals, self.rest, self.rest_id)
        self._saved: dict[int, np.ndarray] | None = None
        self._arrays: tuple[np.ndarray, ...] = ()

    @property
    def num_alive(self) -> int:
        return int(np.count_nonzero(self.alive))

    @property
    def top1(self) -> np.ndarray:
        """(V,) every vertex's best part."""
        return self.ids[:, 0]

    @property
    def val1(self) -> np.ndarray:
        """(V,) its error."""
        return self.vals[:, 0]

    def second_best(self, labels: np.ndarray) -> np.ndarray:
        """Every vertex's best part other than ``labels[v]``: removal destinations."""
        return np.where(self.ids[:, 0] == labels, self.ids[:, 1], self.ids[:, 0])

    def change(self, parts: np.ndarray, rows: np.ndarray, dead: np.ndarray) -> None:
        """Overwrite the entries of ``parts`` with ``rows`` (n, V) and remove the
        parts ``dead`` (their entries become +inf); both sorted, unique."""
        both = np.union1d(parts, dead)
        if both.size == 0:
            return
        self._save(both)
        self.DT[parts] = rows
        self.alive[dead] = False
        self.DT[dead] = np.inf
        changed = np.zeros(self.alive.size, dtype=np.bool_)
        changed[both] = True
        update_rows(self.DT, both, changed, self.ids, self.vals, self.rest, self.rest_id)

    def own(self, labels: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``D[v, labels[v]]`` for the vertices ``rows``."""
        return self.DT[labels[rows], rows]

    # ------------------------------------------------------------- trials

    def begin(self) -> None:
        self._saved = {}
        self._arrays = tuple(a.copy() for a in (self.alive, self.ids, self.vals, self.rest, self.rest_id))

    def commit(self) -> None:
        self._saved, self._arrays = None, ()

    def rollback(self) -> None:
        assert self._saved is not None, "rollback without begin"
        for p, row in self._saved.items():
            self.DT[p] = row
        for now, then in zip((self.alive, self.ids, self.vals, self.rest, self.rest_id), self._arrays):
            now[...] = then
        self.commit()

    def _save(self, parts: np.ndarray) -> None:
        if self._saved is None:
            return
        for p in parts.tolist():
            if p not in self._saved:
                self._saved[p] = self.DT[p].copy()
