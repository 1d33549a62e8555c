"""glTF 2.0 input, the node hierarchy: local and world matrices of every node at every frame.

glTF 2.0 specification, 3.5 "Nodes and Hierarchy" and 3.5.2 "Transformations":

* a node's local transform is its ``matrix`` (16 numbers, column-major) or
  ``T · R · S`` from ``translation``, ``rotation`` (unit quaternion
  ``(x, y, z, w)``) and ``scale`` (defaults 0, identity, 1);
* an animation channel replaces the property it targets (a node with a
  ``matrix`` cannot be animated: 3.11);
* the world transform of a node is its parent's world transform times its
  local one; the nodes form disjoint trees (each node has at most one
  parent, no cycles).

:func:`world_matrices` evaluates them for all frames at once, ``(F, 4, 4)``
per node, in float64.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.formats.gltf_animation import Channel, interpolate
from famc.encoder.formats.gltf_container import Gltf

__all__ = ["parents", "world_matrices", "quaternion_matrices"]

_DEFAULTS = {"translation": (0.0, 0.0, 0.0), "rotation": (0.0, 0.0, 0.0, 1.0), "scale": (1.0, 1.0, 1.0)}


def parents(gltf: Gltf) -> list[int]:
    """Each node's parent index (-1 for a root); refuses shared children and cycles."""
    nodes = gltf.items("nodes")
    parent = [-1] * len(nodes)
    for n in range(len(nodes)):
        node = gltf.item("nodes", n, "nodes")
        for i, child in enumerate(node.get("children", [])):
            gltf.item("nodes", child, f"nodes[{n}].children[{i}]")
            if parent[child] != -1 or child == n:
                raise gltf.fail(f"nodes[{n}].children[{i}]", f"node {child} already has a parent; "
                                "glTF nodes form trees (3.5)")
            parent[child] = n
    for n in range(len(nodes)):                       # a cycle never reaches a root
        seen, m = 0, n
        while m != -1:
            m, seen = parent[m], seen + 1
            if seen > len(nodes):
                raise gltf.fail(f"nodes[{n}]", "is part of a cycle of children; glTF nodes form trees")
    return parent


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(N, 3, 3)`` of quaternions ``(N, 4)`` as ``(x, y, z, w)``, normalised first."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1)], axis=1)


def _static(gltf: Gltf, n: int, path: str) -> np.ndarray:
    """The node's own value of ``path`` (its default when absent), checked."""
    value = gltf.item("nodes", n, "nodes").get(path, _DEFAULTS[path])
    a = np.asarray(value, dtype=object)
    if a.shape != (len(_DEFAULTS[path]),) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                     for v in value):
        raise gltf.fail(f"nodes[{n}].{path}", f"must be {len(_DEFAULTS[path])} numbers, got {value!r}")
    return np.asarray(value, dtype=np.float64)


def _local(gltf: Gltf, n: int, animated: dict[str, Channel], t: np.ndarray) -> np.ndarray:
    """Node ``n``'s local matrices ``(F, 4, 4)`` at the times ``t``."""
    node = gltf.item("nodes", n, "nodes")
    F = len(t)
    if "matrix" in node:
        if animated:
            raise gltf.fail(f"nodes[{n}]", "has a matrix and is the target of an animation (3.11 "
                            "forbids it: animated nodes use translation, rotation, scale)")
        m = node["matrix"]
        if not isinstance(m, list) or len(m) != 16 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in m):
            raise gltf.fail(f"nodes[{n}].matrix", "must be 16 numbers (column-major)")
        return np.broadcast_to(np.asarray(m, dtype=np.float64).reshape(4, 4).T, (F, 4, 4))
    values = {p: (interpolate(animated[p], t) if p in animated
                  else np.broadcast_to(_static(gltf, n, p), (F, len(_DEFAULTS[p]))))
              for p in _DEFAULTS}
    out = np.zeros((F, 4, 4))
    out[:, :3, :3] = quaternion_matrices(np.asarray(values["rotation"])) * values["scale"][:, None, :]
    out[:, :3, 3] = values["translation"]
    out[:, 3, 3] = 1.0
    return out


def world_matrices(gltf: Gltf, wanted: set[int], channels: list[Channel],
                   t: np.ndarray) -> dict[int, np.ndarray]:
    """World matrices ``(F, 4, 4)`` at the times ``t`` of the ``wanted`` nodes and their ancestors."""
    parent = parents(gltf)
    by_node: dict[int, dict[str, Channel]] = {}
    for ch in channels:
        if ch.path != "weights":
            by_node.setdefault(ch.node, {})[ch.path] = ch       # a later channel wins, as in viewers
    world: dict[int, np.ndarray] = {}
    for n in sorted(wanted):
        chain = [n]                                   # n and its ancestors not yet evaluated
        while parent[chain[-1]] != -1 and chain[-1] not in world:
            chain.append(parent[chain[-1]])
        for m in reversed(chain):
            if m not in world:
                local = _local(gltf, m, by_node.get(m, {}), t)
                world[m] = local if parent[m] == -1 else np.matmul(world[parent[m]], local)
    return world
