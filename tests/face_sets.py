"""Comparison of face lists as the encoder may reorder them (docs/mesh.md, encoder side).

Unless ``keep_face_order`` is set, the decoded faces equal the input as a
multiset of oriented triangles, each up to a cyclic rotation: the order of the
faces and the corner each starts with may change, nothing else.
"""
from __future__ import annotations

import numpy as np


def canonical_faces(faces: np.ndarray) -> np.ndarray:
    """Each face as its lexicographically smallest rotation, then the rows sorted (T, 3).

    (The smallest rotation, not "start at the smallest index": a degenerate
    face (a, a, b) has two rotations starting at a.)
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    rots = np.stack([np.roll(f, -r, axis=1) for r in range(3)], axis=1)      # (T, 3, 3)
    V = int(f.max()) + 1 if f.size else 1
    key = (rots[..., 0] * V + rots[..., 1]) * V + rots[..., 2]
    f = rots[np.arange(f.shape[0]), np.argmin(key, axis=1)]
    return f[np.lexsort((f[:, 2], f[:, 1], f[:, 0]))]


def same_faces(a: np.ndarray, b: np.ndarray) -> bool:
    """True when ``a`` and ``b`` hold the same oriented triangles with the same multiplicities."""
    return np.array_equal(canonical_faces(a), canonical_faces(b))
