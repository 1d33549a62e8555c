"""Candidate influences θ(v) and the vertex neighbourhoods of the skinning model (clause 8.2.2).

Both are derived from decoded data only (the mesh's faces and the decoded
labels), so encoder and decoder build them identically:

* the *vertex adjacency*: vertices u and v are neighbours when a face has the
  edge (u, v), u != v (degenerate faces contribute their proper edges only);
* the *part graph*: parts j != k are adjacent when a mesh edge joins a vertex of
  part j and a vertex of part k;
* θ(v) = the parts adjacent to label(v) in the part graph, in increasing part
  index (paper eq. 8; the vertex's own part is not a candidate, it always
  influences v).

All three are CSR arrays ``(ptr, items)`` of int64: row r is
``items[ptr[r]:ptr[r + 1]]``, sorted increasingly, without duplicates.  Built
with numpy sorting only (no loop over vertices or faces).
"""
from __future__ import annotations

import numpy as np

__all__ = ["mesh_edges", "vertex_adjacency", "part_graph"]


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """The (E, 2) directed edges (both directions) of the faces, self loops removed, unsorted."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = e[e[:, 0] != e[:, 1]]
    return np.concatenate([e, e[:, ::-1]])


def _csr(rows: np.ndarray, cols: np.ndarray, n_rows: int, n_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR of the set of pairs (rows, cols): rows sorted, each row's columns sorted and unique."""
    # np.unique, but sorting and dropping repeats directly: numpy 2.4's np.unique hashes
    # first and took 9x longer on a mesh's 10^5 edges (31 ms against 3.4 ms).
    keys = np.sort(rows * np.int64(n_cols) + cols)
    first = np.ones(keys.size, dtype=bool)
    first[1:] = keys[1:] != keys[:-1]
    keys = keys[first]
    r, c = np.divmod(keys, np.int64(n_cols))
    ptr = np.zeros(n_rows + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=n_rows), out=ptr[1:])
    return ptr, c.astype(np.int64)


def vertex_adjacency(faces: np.ndarray, num_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """8.2.2: the mesh neighbours of every vertex, CSR ``(ptr (V+1,), nbr)``."""
    e = mesh_edges(faces)
    return _csr(e[:, 0], e[:, 1], num_vertices, max(num_vertices, 1))


def part_graph(faces: np.ndarray, labels: np.ndarray, num_parts: int) -> tuple[np.ndarray, np.ndarray]:
    """8.2.2: the parts adjacent to each part, CSR ``(ptr (K+1,), parts)``, self excluded."""
    labels = np.asarray(labels, dtype=np.int64)
    e = mesh_edges(faces)
    la, lb = labels[e[:, 0]], labels[e[:, 1]]
    cross = la != lb
    return _csr(la[cross], lb[cross], num_parts, max(num_parts, 1))

