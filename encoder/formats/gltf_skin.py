"""glTF 2.0 input, deformation: morph targets, then the skin, per frame.

glTF 2.0 specification:

* 3.7.2.2 "Morph Targets": a vertex is ``base + Σ_i w_i · target_i``; the
  weights are the animated ones, else the node's ``weights``, else the
  mesh's, else zero;
* 3.8 "Skins", 3.7.3 "Skinned Mesh Attributes": joint ``j``'s matrix is
  ``world(joints[j]) · inverseBindMatrices[j]`` (identity when the skin has
  none) and a vertex is ``Σ_i WEIGHTS[i] · jointMatrix(JOINTS[i]) · p`` over
  every ``JOINTS_n``/``WEIGHTS_n`` set, ``p`` being the morphed position;
* "Only the joint transforms are applied to the skinned mesh; the transform
  of the skinned mesh node MUST be ignored" (3.8.2); a mesh without a skin
  is placed by its node's world transform.

The results are world positions, what a viewer draws.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.formats.gltf_accessors import read_accessor
from famc.encoder.formats.gltf_container import Gltf
from famc.encoder.formats.gltf_surface import MeshData

__all__ = ["morph", "default_weights", "joint_matrices", "skin", "transform", "skin_joints"]


def default_weights(gltf: Gltf, node: dict | None, mesh: dict, count: int, where: str) -> np.ndarray:
    """The morph weights without animation: the node's, else the mesh's, else zeros (3.7.2.2)."""
    for owner, value in (("node", None if node is None else node.get("weights")), ("mesh", mesh.get("weights"))):
        if value is None:
            continue
        if (not isinstance(value, list) or len(value) != count
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise gltf.fail(f"{where} ({owner}).weights", f"must be {count} numbers, one per morph "
                            f"target, got {value!r}")
        return np.asarray(value, dtype=np.float64)
    return np.zeros(count)


def morph(mesh: MeshData, weights: np.ndarray) -> np.ndarray:
    """Positions ``(F, V, 3)`` for morph weights ``(F, W)``."""
    F, (W, V, _) = weights.shape[0], mesh.targets.shape
    if W == 0:
        return np.broadcast_to(mesh.positions, (F, V, 3)).copy()
    return mesh.positions + (weights @ mesh.targets.reshape(W, 3 * V)).reshape(F, V, 3)


def skin_joints(gltf: Gltf, skin_index: int, where: str) -> tuple[list[int], np.ndarray]:
    """``(joint nodes, inverse bind matrices (J, 4, 4))`` of ``skins[skin_index]``."""
    sk = gltf.item("skins", skin_index, where)
    here = f"skins[{skin_index}]"
    joints = sk.get("joints")
    if not isinstance(joints, list) or not joints:
        raise gltf.fail(here, "a skin needs a non-empty 'joints' array")
    for i, j in enumerate(joints):
        gltf.item("nodes", j, f"{here}.joints[{i}]")
    if "inverseBindMatrices" not in sk:
        return joints, np.broadcast_to(np.eye(4), (len(joints), 4, 4))
    ibm = read_accessor(gltf, sk["inverseBindMatrices"], f"{here}.inverseBindMatrices", ("MAT4",), (5126,))
    if len(ibm) < len(joints):
        raise gltf.fail(f"{here}.inverseBindMatrices", f"has {len(ibm)} matrices for {len(joints)} joints")
    return joints, ibm[:len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)   # column-major


def joint_matrices(joints: list[int], ibm: np.ndarray, world: dict[int, np.ndarray]) -> np.ndarray:
    """``world(joint) · IBM`` for every joint and frame: ``(F, J, 4, 4)``."""
    return np.stack([np.matmul(world[j], ibm[i]) for i, j in enumerate(joints)], axis=1)


def _check_influences(gltf: Gltf, mesh: MeshData, count: int, where: str) -> np.ndarray:
    """The joint indices with unused ones (zero weight) set to 0; refuses invalid ones."""
    if mesh.joints is None or mesh.weights is None:
        raise gltf.fail(where, "is skinned but its primitives have no JOINTS_0/WEIGHTS_0")
    bad = (mesh.weights != 0) & (mesh.joints >= count)
    if bad.any():
        v = int(np.argmax(bad.any(axis=1)))
        raise gltf.fail(where, f"vertex {v} uses joint {int(mesh.joints[v][bad[v]][0])}, but the skin "
                        f"has {count} joints")
    unweighted = ~np.any(mesh.weights != 0, axis=1)
    if unweighted.any():
        raise gltf.fail(where, f"vertex {int(np.argmax(unweighted))} has no joint weight "
                        f"({int(unweighted.sum())} vertices have none); a skinned vertex needs one")
    return np.where(mesh.weights != 0, mesh.joints, 0)


def skin(gltf: Gltf, mesh: MeshData, morphed: np.ndarray, mats: np.ndarray, where: str) -> np.ndarray:
    """Linear blend skinning of ``morphed`` ``(F, V, 3)`` with joint matrices ``(F, J, 4, 4)``."""
    joints = _check_influences(gltf, mesh, mats.shape[1], where)
    out = np.zeros_like(morphed)
    for f in range(morphed.shape[0]):              # one frame at a time: (V, 4, 4) per influence
        for i in range(joints.shape[1]):
            m = mats[f, joints[:, i]]
            moved = np.einsum("vij,vj->vi", m[:, :3, :3], morphed[f]) + m[:, :3, 3]
            out[f] += mesh.weights[:, i, None] * moved
    return out


def transform(positions: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Positions ``(F, V, 3)`` placed by per-frame matrices ``(F, 4, 4)``."""
    return np.einsum("fij,fvj->fvi", world[:, :3, :3], positions) + world[:, None, :3, 3]
