"""A plain-Python reading of corner_copies( )'s prediction (docs/copies.md 8.1.8), no compiled code.

``reference_elements(welded, faces, first, fan)`` lists, for every coded corner in order,
``(corner index 3f + j, predicted member, rule, hit, rank or None, k)`` as the text derives them.
"""
from __future__ import annotations

import numpy as np

MAX_EDGE_WALK = 16


def _groups(first: np.ndarray) -> tuple[np.ndarray, list[list[int]]]:
    heads = [v for v in range(first.size) if first[v] == v]
    rank_of = {h: i for i, h in enumerate(heads)}
    welded = np.array([rank_of[int(first[v])] for v in range(first.size)], dtype=np.int64)
    members: list[list[int]] = [[] for _ in heads]
    for v in range(first.size):
        members[welded[v]].append(v)
    return welded, members


def reference_elements(welded: np.ndarray, faces: np.ndarray, first: np.ndarray,
                       fan: np.ndarray | None = None) -> list[tuple]:
    _, members = _groups(np.asarray(first))
    T = welded.shape[0]
    fan = np.zeros(T, dtype=bool) if fan is None else np.asarray(fan, dtype=bool)
    corners_of: list[list[int]] = [[] for _ in members]     # earlier corners, newest first
    last: dict[int, int] = {}
    out = []

    def edge(g: int, gi: int) -> tuple[int, int] | None:
        for c in corners_of[g][:MAX_EDGE_WALK]:
            t, jj0 = divmod(c, 3)
            for jj in range(3):
                if jj != jj0 and welded[t, jj] == gi:
                    return int(faces[t, jj0]), int(faces[t, jj])
        return None

    for f in range(T):
        def known(i: int, j: int) -> bool:
            return i < j or len(members[welded[f, i]]) == 1 or bool(fan[f] and i < 2)
        for j in range(3):
            g = int(welded[f, j])
            k = len(members[g])
            if (fan[f] and j < 2) or k == 1:
                continue
            pred, rule = None, 0
            for i in range(3):
                gi = int(welded[f, i])
                if i != j and gi != g and known(i, j):
                    e = edge(g, gi)
                    if e is not None and e[1] == int(faces[f, i]):
                        pred, rule = e[0], 1
                        break
            if pred is None:
                for i in range(3):
                    gi = int(welded[f, i])
                    if i != j and gi != g and not known(i, j):
                        e = edge(g, gi)
                        if e is not None:
                            pred, rule = e[0], 2
                            break
            if pred is None:
                pred = last.get(g, members[g][0])
            m = int(faces[f, j])
            others = [x for x in members[g] if x != pred]
            out.append((3 * f + j, pred, rule, int(m == pred), None if m == pred else others.index(m), k))
        for j in range(3):
            g = int(welded[f, j])
            corners_of[g].insert(0, 3 * f + j)
            last[g] = int(faces[f, j])
    return out
