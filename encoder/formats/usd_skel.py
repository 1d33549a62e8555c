"""UsdSkel skinning of a USD mesh, evaluated per frame (helper of :mod:`famc.encoder.formats.usd`).

A mesh bound to a skeleton stores its rest pose in ``points``; the motion is
in the skeleton's ``SkelAnimation``.  famc codes what a viewer shows, so the
skinning is evaluated by USD itself (``UsdSkelSkinningQuery.
ComputeSkinnedPoints``, linear blend or dual quaternion as the mesh's
``skel:skinningMethod`` says) at every time sample of the joint transforms
and of ``points`` within the stage's range, which must be evenly spaced like
``points`` samples.  USD gives skinned points in skeleton space; they are
brought into the mesh's local space (skeleton local-to-world times the
inverse of the mesh's local-to-world at that time), the space an unskinned
mesh is coded in.  Not evaluated: blend shapes (refused), skinning of
anything but the mesh's points (normals are not coded anyway).
"""
from __future__ import annotations

import numpy as np

from famc.encoder.errors import InputError

__all__ = ["skinned_frames"]


def _skinning(mesh, where: str):
    """``(skeleton query, skinning query)`` of a skinned mesh, ``None`` for a mesh with no skeleton."""
    from pxr import Usd, UsdSkel
    prim = mesh.GetPrim()
    if not UsdSkel.BindingAPI(prim).GetInheritedSkeleton():
        return None
    root = UsdSkel.Root.Find(prim)
    if not root:
        raise InputError(f"{where}: the mesh is bound to a skeleton outside any SkelRoot, where "
                         "UsdSkel does not skin it; put the skeleton and the mesh under a SkelRoot")
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
        for target in binding.GetSkinningTargets():
            if target.GetPrim() == prim:
                return cache.GetSkelQuery(binding.GetSkeleton()), target
    raise InputError(f"{where}: the mesh is bound to a skeleton but UsdSkel finds no valid "
                     "skinning for it (check skel:jointIndices and skel:jointWeights)")


def _to_local(skel_prim, mesh, time) -> np.ndarray:
    """4x4 (row vectors, as Gf) taking skeleton-space points to the mesh's local space at ``time``."""
    from pxr import UsdGeom
    skel = np.array(UsdGeom.Xformable(skel_prim).ComputeLocalToWorldTransform(time))
    local = np.array(UsdGeom.Xformable(mesh.GetPrim()).ComputeLocalToWorldTransform(time))
    return skel @ np.linalg.inv(local)


def skinned_frames(stage, mesh, where: str
                   ) -> tuple[np.ndarray, list[float | None], float | None] | None:
    """``(frames (F, V, 3) float64, time codes, spacing)`` of a skinned mesh, ``None`` if not skinned."""
    from pxr import Usd, Vt
    from famc.encoder.formats.usd import sample_times
    found = _skinning(mesh, where)
    if found is None:
        return None
    skel_query, target = found
    if target.HasBlendShapes():
        raise InputError(f"{where}: the mesh has UsdSkel blend shapes, which famc does not evaluate; "
                         "bake them into time-sampled points first")
    anim = skel_query.GetAnimQuery()
    samples = set(anim.GetJointTransformTimeSamples()) if anim else set()
    samples |= set(mesh.GetPointsAttr().GetTimeSamples())
    times, step = sample_times(stage, list(samples), where, "skeleton animation")
    times = times or [None]
    frames = []
    for t in times:
        code = Usd.TimeCode.Default() if t is None else Usd.TimeCode(t)
        rest = mesh.GetPointsAttr().Get(code)
        if rest is None or not len(rest):
            raise InputError(f"{where}: points is empty")
        points = Vt.Vec3fArray(rest)
        transforms = skel_query.ComputeSkinningTransforms(code)
        if transforms is None or not target.ComputeSkinnedPoints(transforms, points, code):
            raise InputError(f"{where}: UsdSkel could not skin the mesh at time {t}")
        p = np.asarray(points, dtype=np.float64)
        m = _to_local(skel_query.GetPrim(), mesh, code)
        frames.append(p @ m[:3, :3] + m[3, :3])
        if len(frames[-1]) != len(frames[0]):
            raise InputError(f"{where}: points has {len(p)} vertices at time {t:g} but "
                             f"{len(frames[0])} at {times[0]:g}; famc needs one vertex count")
    return np.stack(frames), times, step
