"""Blender does with famc-decode's outputs what the README's "Use it with" section says (issue 16).

Not a test: it runs only where Blender's Python module ``bpy`` is installed
(``pip install bpy`` in a separate Python 3.11 venv; it needs neither famc
nor usd-core).  Decode one stream every way, then run this with that venv::

    famc-decode -b S.famc -o dec.pc2 --mesh dec.obj && famc-decode -b S.famc -o dec.mdd
    famc-decode -b S.famc -o dec.glb && famc-decode -b S.famc -o dec.usdc
    famc-decode -b S.famc -o part.pc2 --frames 10:30 && famc-decode -b S.famc -o part.mdd --frames 10:30
    python experiments/blender_check.py --obj dec.obj --pc2 dec.pc2 --mdd dec.mdd --glb dec.glb \
        --usd dec.usdc --part part.pc2 part.mdd --fps 24

(experiments/blender_asset.py makes an input with quads, UVs and materials,
so that the USD's UVs are checked too.)

(a) USD: ``wm.usd_import`` into a scene set to a different rate (so that a
rate the importer does not set shows): vertex and polygon counts against the
PC2 and the OBJ, every polygon's vertices in order and (when the OBJ has
``vt``) every corner's UV against the OBJ's, the scene's frame range and fps
against the PC2's frames and ``--fps``, and the evaluated (Mesh Sequence
Cache) positions at the first, middle and last frames against the PC2's.
(b) GLB: ``import_scene.gltf`` into a scene at ``--fps``; at Blender frame
``k`` (the PC2's frame numbers) every evaluated vertex must lie on PC2 frame
``k`` (nearest-vertex distance, so UV-split glTF vertices are fine) within
``--tolerance`` of the bounding-box diagonal, and measurably off frames
``k - 1`` and ``k + 1`` (a blend of neighbours or a shift by one would show).
(c) Mesh Cache: ``wm.obj_import`` of the OBJ and a *Mesh Cache* modifier
reading the PC2, then the MDD, with the modifier's defaults: at every
Blender frame ``k`` the evaluated vertices are PC2 frame ``k`` bit for bit.
With ``--part`` (caches of ``--frames A:B``): the modifier's Frame Start set to
``A`` (Blender reads neither the PC2's startFrame nor the MDD's first time in
its default Frame time mode), Blender frame ``A + k`` is the part's frame ``k``.
USD and Mesh Cache positions are compared in object space (the importers put
the +Y up rotation and the metersPerUnit scale on the object); GLB positions
in world space, the glTF importer turning +Y up into Blender's +Z up in the
mesh data, so the PC2 is mapped (x, y, z) -> (x, -z, y).
Prints one line per check (``NOTE``: what Blender itself does with a correct
file, such as not taking the USD's frame rate) and ``ALL OK`` or the
failures; exit status 0/1.
"""
from __future__ import annotations

import argparse
import struct
import sys

import numpy as np


def read_pc2(path: str) -> tuple[np.ndarray, float]:
    """(frames (F, V, 3) float32, startFrame) of a PC2 file."""
    with open(path, "rb") as f:
        magic, _, V, start, _, F = struct.unpack("<12siiffi", f.read(32))
        assert magic == b"POINTCACHE2\0", f"{path}: not a PC2 file"
        return np.frombuffer(f.read(F * V * 12), dtype="<f4").reshape(F, V, 3), start


def read_mdd(path: str) -> np.ndarray:
    """(frames (F, V, 3) float32) of an MDD file (big-endian, frame times after the counts)."""
    with open(path, "rb") as f:
        F, V = struct.unpack(">ii", f.read(8))
        f.read(4 * F)
        return np.frombuffer(f.read(F * V * 12), dtype=">f4").reshape(F, V, 3).astype(np.float32)


def obj_polygons(path: str) -> tuple[list[list[int]], np.ndarray | None]:
    """The OBJ's polygons (0-based vertex lists) and its per-corner UVs (C, 2), None without vt."""
    polygons, corner_vt, vt = [], [], []
    with open(path, "rb") as f:
        for line in f:
            if line.startswith(b"vt "):
                vt.append([float(x) for x in line.split()[1:3]])
            elif line.startswith(b"f "):
                refs = [c.split(b"/") for c in line.split()[1:]]
                polygons.append([int(r[0]) - 1 for r in refs])
                corner_vt += [int(r[1]) - 1 for r in refs if len(r) > 1 and r[1]]
    uv = np.asarray(vt, dtype=np.float64)[corner_vt] if vt and corner_vt else None
    return polygons, uv


def _to_blender(p: np.ndarray) -> np.ndarray:
    """Y-up positions as Blender's importers place them (Z up)."""
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def _world(obj, depsgraph) -> np.ndarray:
    """The evaluated mesh's vertices in world space, (N, 3)."""
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    m = np.array(ev.matrix_world)
    ev.to_mesh_clear()
    co = co.reshape(-1, 3)
    return co @ m[:3, :3].T + m[:3, 3]


def _scene(bpy, fps: float):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = int(round(fps)), 1.0
    return scene


def _meshes(bpy) -> list:
    return [o for o in bpy.context.scene.objects if o.type == "MESH"]


def _local(obj, depsgraph) -> np.ndarray:
    """The evaluated mesh's vertices in object space, (N, 3)."""
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    return co.reshape(-1, 3)


def check_usd(bpy, args, frames: np.ndarray, start: float, report) -> None:
    """(a): counts, frame range, fps and positions of the imported USD."""
    before = 30 if round(args.fps) != 30 else 25
    scene = _scene(bpy, before)
    bpy.ops.wm.usd_import(filepath=args.usd)
    (obj,) = _meshes(bpy)
    F, V = frames.shape[:2]
    report("usd vertices", len(obj.data.vertices) == V, f"{len(obj.data.vertices)} (PC2 {V})")
    if args.obj:
        check_usd_surface(obj, args.obj, report)
    first, last = int(start), int(start) + F - 1
    report("usd frame range", (scene.frame_start, scene.frame_end) == (first, last),
           f"{scene.frame_start}..{scene.frame_end} (PC2 {first}..{last})")
    rate = scene.render.fps / scene.render.fps_base
    report("usd fps", abs(rate - args.fps) < 1e-6, f"scene at {rate:g} after the import (stream "
           f"{args.fps:g}; the scene was at {before} before)", note=True)
    for t in sorted({0, F // 2, F - 1}):
        scene.frame_set(first + t)
        # Object space: the points as stored (the importer puts the Y-up and unit conversion
        # on the object, reported below).
        err = float(np.abs(_local(obj, bpy.context.evaluated_depsgraph_get()) - frames[t]).max())
        report(f"usd positions at frame {first + t}", err <= 1e-6 * args.diagonal,
               f"max |difference| from PC2 frame {first + t}: {err:.3g}")
    scale = np.array(obj.matrix_world.to_scale())
    report("usd object scale", bool(np.allclose(scale, 1.0)),
           f"{scale.round(6).tolist()} (famc writes metersPerUnit 1: the USD's size is the GLB's and OBJ's)")


def check_usd_surface(obj, obj_path: str, report) -> None:
    """The imported USD's polygons (corner by corner) and UVs against famc-decode's OBJ."""
    polygons, uv = obj_polygons(obj_path)
    me = obj.data
    report("usd polygons", len(me.polygons) == len(polygons), f"{len(me.polygons)} (OBJ {len(polygons)})")
    loops = np.empty(len(me.loops), dtype=np.int64)
    me.loops.foreach_get("vertex_index", loops)
    got = [loops[p.loop_start:p.loop_start + p.loop_total].tolist() for p in me.polygons]
    same = sum(g == w for g, w in zip(got, polygons))
    report("usd polygon corners", same == len(polygons) == len(got),
           f"{same} of {len(polygons)} polygons list the OBJ's vertices in the OBJ's order")
    if uv is None:
        report("usd uvs", len(me.uv_layers) == 0, f"{len(me.uv_layers)} UV maps (the OBJ has no vt)")
        return
    if not me.uv_layers:
        report("usd uvs", False, "no UV map imported (the OBJ has vt)")
        return
    layer = me.uv_layers[0]
    got_uv = np.empty(len(me.loops) * 2, dtype=np.float64)
    layer.data.foreach_get("uv", got_uv)
    err = float(np.abs(got_uv.reshape(-1, 2) - uv).max()) if len(uv) == len(me.loops) else np.inf
    report("usd uvs", err <= 1e-6, f"UV map {layer.name!r}: max |difference| from the OBJ's vt per "
           f"corner {err:.3g} over {len(uv)} corners")


def check_mesh_cache(bpy, args, frames: np.ndarray, report) -> None:
    """(c): the OBJ with a Mesh Cache modifier reading the PC2 and the MDD, and the --part caches."""
    cases = [("PC2", args.pc2, frames, 0)] + ([("MDD", args.mdd, read_mdd(args.mdd), 0)] if args.mdd else [])
    for path in args.part or []:
        kind = "PC2" if path.lower().endswith(".pc2") else "MDD"
        part, start = read_pc2(path) if kind == "PC2" else (read_mdd(path), None)
        if start is None:           # the MDD's first time: A / fps
            with open(path, "rb") as f:
                F, _ = struct.unpack(">ii", f.read(8))
                start = struct.unpack(">f", f.read(4))[0] * args.fps
        start = int(round(start))
        whole = frames[start:start + len(part)]
        report(f"part {path}", whole.shape == part.shape and np.array_equal(whole, part),
               f"{len(part)} frames from {start}: the whole PC2's frames {start}..{start + len(part) - 1}")
        cases.append((kind, path, part, start))
    for kind, path, want, start in cases:
        scene = _scene(bpy, args.fps)
        bpy.ops.wm.obj_import(filepath=args.obj)
        (obj,) = _meshes(bpy)
        cache = obj.modifiers.new("famc", "MESH_CACHE")
        cache.cache_format, cache.filepath, cache.frame_start = kind, path, start
        worst = 0.0
        for t in range(len(want)):
            scene.frame_set(start + t)
            got = _local(obj, bpy.context.evaluated_depsgraph_get())
            worst = max(worst, float(np.abs(got - want[t]).max()) if got.shape == want[t].shape else np.inf)
        where = f"frames {start}..{start + len(want) - 1}" + (f" (Frame Start {start})" if start else "")
        report(f"mesh cache {kind} {path}", worst == 0.0,
               f"{where}: max |difference| from the file's frame {worst:.3g}")


def check_glb(bpy, args, frames: np.ndarray, start: float, report) -> None:
    """(b): the GLB in a scene at --fps plays decoded frame k at Blender frame k."""
    from mathutils.kdtree import KDTree
    scene = _scene(bpy, args.fps)
    bpy.ops.import_scene.gltf(filepath=args.glb)
    expected = _to_blender(frames.astype(np.float64))
    trees = []
    for f in expected:
        tree = KDTree(len(f))
        for i, p in enumerate(f):
            tree.insert(p, i)
        tree.balance()
        trees.append(tree)
    if args.obj:
        with open(args.obj, "rb") as f:
            names = sorted({line.split(None, 1)[1].strip().decode() for line in f
                            if line.startswith(b"usemtl ")})
        got = sorted({m.name for o in _meshes(bpy) for m in o.data.materials if m})
        report("glb materials", got == names, f"{got} (OBJ usemtl {names})")
        uv_maps = sorted({len(o.data.uv_layers) for o in _meshes(bpy)})
        has_vt = obj_polygons(args.obj)[1] is not None
        report("glb uvs", uv_maps == [1 if has_vt else 0], f"UV maps per object {uv_maps} "
               f"(the OBJ {'has' if has_vt else 'has no'} vt)")
    F = len(frames)
    tol = args.tolerance * args.diagonal
    for t in sorted({1, F // 3, F // 2, F - 2} & set(range(1, F - 1))):
        scene.frame_set(int(start) + t)
        dg = bpy.context.evaluated_depsgraph_get()
        got = np.concatenate([_world(o, dg) for o in _meshes(bpy) if not o.hide_render])
        dist = {k: max(trees[k].find(p)[2] for p in got) for k in (t - 1, t, t + 1)}
        ok = dist[t] <= tol and dist[t] < 0.5 * min(dist[t - 1], dist[t + 1])
        report(f"glb frame {int(start) + t}", ok, f"off PC2 frame k by {dist[t]:.3g} (tolerance "
               f"{tol:.3g}); off k-1 by {dist[t - 1]:.3g}, off k+1 by {dist[t + 1]:.3g}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--usd"), p.add_argument("--glb"), p.add_argument("--obj")
    p.add_argument("--pc2", required=True)
    p.add_argument("--mdd", help="(c) also the MDD through the Mesh Cache modifier (needs --obj)")
    p.add_argument("--part", nargs="+", help="(c) PC2/MDD files of famc-decode --frames A:B")
    p.add_argument("--fps", type=float, required=True, help="the stream's frame rate")
    p.add_argument("--tolerance", type=float, default=1e-3, help="GLB: fraction of the bbox diagonal")
    args = p.parse_args()
    import bpy
    frames, start = read_pc2(args.pc2)
    args.diagonal = float(np.linalg.norm(frames.max(axis=(0, 1)) - frames.min(axis=(0, 1))))
    failed = []

    def report(what: str, ok: bool, detail: str, note: bool = False) -> None:
        """One line per check; ``note``: Blender's own behaviour, printed, not a failure."""
        print(f"{'ok  ' if ok else 'NOTE' if note else 'FAIL'} {what}: {detail}")
        if not ok and not note:
            failed.append(what)
    print(f"Blender {bpy.app.version_string}; {args.pc2}: {frames.shape[0]} frames from {start:g}, "
          f"{frames.shape[1]} vertices, bbox diagonal {args.diagonal:.4g}")
    if args.usd:
        check_usd(bpy, args, frames, start, report)
    if args.glb:
        check_glb(bpy, args, frames, start, report)
    if args.obj:
        check_mesh_cache(bpy, args, frames, report)
    print("ALL OK" if not failed else "FAILED: " + ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
