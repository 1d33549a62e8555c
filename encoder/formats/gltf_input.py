"""glTF 2.0 input (``.glb``, ``.gltf``): one mesh's animation as frames of world positions.

:func:`read_gltf` is what ``famc-encode -i anim.glb`` and
``read_animation('anim.gltf')`` run (``docs/gltf.md``, "glTF input"):

1. the file and its buffers (:mod:`~famc.encoder.formats.gltf_container`,
   accessors in :mod:`~famc.encoder.formats.gltf_accessors`);
2. the mesh: the first one, or ``mesh`` (``--gltf-mesh``) given as a name or
   an index, its primitives merged (:mod:`~famc.encoder.formats.gltf_surface`);
   it is placed by the first node that instantiates it, searched in the
   default scene's tree first, then among all nodes; a mesh no node uses
   is taken as it is, unanimated;
3. the animation: the first one, or ``animation`` (``--gltf-animation``), its
   channels sampled at the frame times of
   :func:`~famc.encoder.formats.gltf_animation.frame_times` (the keys when
   evenly spaced, else ``fps``, 25 by default); no animation gives one frame;
4. per frame: morph weights, the skin or the node's world transform
   (:mod:`~famc.encoder.formats.gltf_skin`, node hierarchy in
   :mod:`~famc.encoder.formats.gltf_nodes`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from famc.bitstream.surface import Surface
from famc.encoder.errors import OptionError
from famc.encoder.formats.gltf_animation import frame_times, interpolate, read_channels
from famc.encoder.formats.gltf_container import Gltf, load_gltf
from famc.encoder.formats.gltf_nodes import parents, world_matrices
from famc.encoder.formats.gltf_skin import default_weights, joint_matrices, morph, skin, skin_joints, transform
from famc.encoder.formats.gltf_surface import read_mesh

__all__ = ["GltfAnimation", "read_gltf", "GLTF_EXTENSIONS"]

GLTF_EXTENSIONS = (".glb", ".gltf")
_SINGULAR = {"meshes": "mesh", "animations": "animation"}


@dataclass
class GltfAnimation:
    """What :func:`read_gltf` found: frames (F, V, 3) float64, triangles, surface, timing, names."""
    frames: np.ndarray
    faces: np.ndarray
    surface: Surface | None
    fps: float | None
    start_frame: float
    mesh: str
    animation: str | None


def _pick(gltf: Gltf, key: str, choice: object, option: str) -> int:
    """The index of ``json[key]`` chosen by ``choice`` (None: the first; an index or a name)."""
    items = gltf.items(key)
    if not items:
        raise gltf.fail("", f"has no {key}" + ("" if choice is None else f" ({option} {choice})"))
    if choice is None:
        return 0
    names = [it.get("name") if isinstance(it, dict) else None for it in items]
    text = str(choice)
    if isinstance(choice, int) and not isinstance(choice, bool) or text.isdigit() and text not in names:
        if 0 <= int(text) < len(items):
            return int(text)
        raise OptionError(f"{option} {text}: {gltf.name} has {len(items)} {key} (indices 0..{len(items) - 1})")
    if text in names:
        return names.index(text)
    shown = ", ".join(repr(n) for n in names[:10] if n is not None) or "none"
    raise OptionError(f"{option} {text!r}: {gltf.name} has no {_SINGULAR[key]} of that name (names: {shown}"
                      f"{', ...' if len(names) > 10 else ''}; or give an index 0..{len(items) - 1})")


def _scene_order(gltf: Gltf) -> list[int]:
    """The default scene's nodes depth first (then every other node, by index)."""
    scenes = gltf.items("scenes")
    scene = gltf.json.get("scene", 0)
    roots = []
    if scenes:
        roots = list(gltf.item("scenes", scene, "scene").get("nodes", []))
    parent, root_set = parents(gltf), set(roots)
    order, stack = [], list(reversed(roots))
    while stack:
        n = stack.pop()
        node = gltf.item("nodes", n, "scene nodes")
        if parent[n] != -1 and n in root_set:
            raise gltf.fail("scenes", f"node {n} is a scene root but has a parent")
        order.append(n)
        stack.extend(reversed(node.get("children", [])))
    seen = set(order)
    return order + [n for n in range(len(parent)) if n not in seen]


def _mesh_node(gltf: Gltf, mesh: int) -> int | None:
    """The node placing ``meshes[mesh]``: the first in scene order that instantiates it."""
    return next((n for n in _scene_order(gltf) if gltf.item("nodes", n, "nodes").get("mesh") == mesh),
                None)


def _target_counts(gltf: Gltf) -> dict[int, int]:
    """Morph targets of each node's mesh (what a ``weights`` channel of that node must carry)."""
    counts = {}
    for n, node in enumerate(gltf.items("nodes")):
        if isinstance(node, dict) and "mesh" in node:
            prims = gltf.item("meshes", node["mesh"], f"nodes[{n}].mesh").get("primitives") or [{}]
            counts[n] = len(prims[0].get("targets", [])) if isinstance(prims[0], dict) else 0
    return counts


def _mtllib(gltf: Gltf) -> str | None:
    """The OBJ material library famc's writer keeps in the scene's extras (docs/gltf.md)."""
    scenes, index = gltf.items("scenes"), gltf.json.get("scene", 0)
    if not (isinstance(index, int) and 0 <= index < len(scenes) and isinstance(scenes[index], dict)):
        return None
    extras = scenes[index].get("extras")
    value = extras.get("mtllib") if isinstance(extras, dict) else None
    return value if isinstance(value, str) else None


def _check_visible(gltf: Gltf, world: np.ndarray, times: np.ndarray, mesh: int) -> None:
    """Refuse a mesh scaled to nothing in some frame: a visibility switch, not a deformation."""
    hidden = np.abs(np.linalg.det(world[:, :3, :3])) < 1e-300
    if hidden.any():
        k = int(np.argmax(hidden))
        raise gltf.fail(f"meshes[{mesh}]", f"is hidden (its node's scale is 0) at frame {k} (t = "
                        f"{times[k]:g} s), so it is not one mesh over the whole animation; a long famc GLB "
                        "holds several meshes of up to 256 morph targets shown in turn: decode it "
                        "in shorter pieces (famc-decode --frames A:B) or encode its PC2")


def _label(gltf: Gltf, key: str, index: int) -> str:
    name = gltf.item(key, index, key).get("name")
    return f"{_SINGULAR[key]} {index}" + (f" {name!r}" if isinstance(name, str) and name else "")


def read_gltf(name: str, *, fps: float | None = None, mesh: object = None,
              animation: object = None) -> GltfAnimation:
    """Read a glTF/GLB animation (module docstring); ``fps`` forces the sampling rate."""
    gltf = load_gltf(name)
    m = _pick(gltf, "meshes", mesh, "--gltf-mesh")
    a = _pick(gltf, "animations", animation, "--gltf-animation") if (
        animation is not None or gltf.items("animations")) else None
    data = read_mesh(gltf, m, _mtllib(gltf))
    n = _mesh_node(gltf, m)
    channels = read_channels(gltf, a, _target_counts(gltf)) if a is not None and n is not None else []
    times, rate = frame_times(channels, fps)
    node = None if n is None else gltf.item("nodes", n, "nodes")
    W = data.targets.shape[0]
    weights = np.broadcast_to(default_weights(gltf, node, gltf.item("meshes", m, "meshes"), W,
                                              f"nodes[{n}]"), (len(times), W))
    for ch in channels:
        if ch.node == n and ch.path == "weights":
            weights = interpolate(ch, times)
    frames = morph(data, weights)
    if node is not None and "skin" in node:
        joints, ibm = skin_joints(gltf, node["skin"], f"nodes[{n}].skin")
        world = world_matrices(gltf, set(joints), channels, times)
        frames = skin(gltf, data, frames, joint_matrices(joints, ibm, world), f"meshes[{m}]")
    elif node is not None:
        world = world_matrices(gltf, {n}, channels, times)[n]
        _check_visible(gltf, world, times, m)
        frames = transform(frames, world)
    # Key times are float32: t0 · rate is a frame number up to their rounding (2 -> 1.99999996).
    start = round(float(times[0]) * rate, 4) if rate else 0.0
    return GltfAnimation(frames, data.faces, data.surface, rate, start, _label(gltf, "meshes", m),
                         None if a is None else _label(gltf, "animations", a))
