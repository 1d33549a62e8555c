"""Pictures of a segmentation: the first frame, one colour per part (the paper's Fig. 2).

Rendered with matplotlib's Agg backend (no screen needed) as flat-shaded
triangles drawn back to front.  The camera looks along the first frame's
axis of least spread (the model's "depth"), turned 25° about the vertical
for some relief; "up" is the input's +y projected into the picture (the
convention of the OBJ files of ``../shared/data``), or +z when y points at
the camera.
"""
from __future__ import annotations

import os

import numpy as np

#: Neighbouring parts whose colours are at least this far apart (CIE76 ΔE) count as separated;
#: about 2.3 is a just-noticeable difference, 20 an obvious one even on shaded faces.
SEPARATED = 20.0
#: ΔE beyond which a larger difference does not count (neighbour_colours' score).
_ENOUGH = 60.0


def _lab(rgb: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of sRGB colours in [0, 1] (..., 3): distances there follow perception."""
    c = np.asarray(rgb, dtype=np.float64)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    xyz = lin @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                          [0.0193, 0.1192, 0.9505]]).T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]),
                     200 * (f[..., 1] - f[..., 2])], axis=-1)


def part_colours(num: int) -> np.ndarray:
    """(num, 3) RGB colours in [0, 1], each as far as possible (in CIELAB) from all before it.

    Farthest-point order over a grid of hues × saturations × brightnesses
    (no greys, nothing too dark to shade): the first colours are the most
    distinct, and any ``num`` of them are pairwise different.
    """
    from matplotlib.colors import hsv_to_rgb
    num = max(int(num), 0)
    hues = max(36, -(-num // 9))
    h, sat, val = np.meshgrid(np.arange(hues) / hues, (0.45, 0.7, 0.95), (0.6, 0.8, 1.0), indexing="ij")
    rgb = hsv_to_rgb(np.stack([h, sat, val], axis=-1).reshape(-1, 3))
    lab = _lab(rgb)
    chosen = [int(np.argmax(lab[:, 2] - lab[:, 1]))]        # start from a saturated blue, as tab10
    nearest = np.linalg.norm(lab - lab[chosen[0]], axis=1)
    while len(chosen) < min(num, len(rgb)):
        k = int(np.argmax(nearest))
        chosen.append(k)
        nearest = np.minimum(nearest, np.linalg.norm(lab - lab[k], axis=1))
    return rgb[chosen]


def part_adjacency(faces: np.ndarray, labels: np.ndarray) -> list[set[int]]:
    """For each part, the parts it shares a triangle with (touching on the surface)."""
    labels = np.asarray(labels, dtype=np.int64)
    K = int(labels.max()) + 1 if labels.size else 0
    near: list[set[int]] = [set() for _ in range(K)]
    corners = labels[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    pairs = np.concatenate([corners[:, [0, 1]], corners[:, [1, 2]], corners[:, [2, 0]]])
    pairs = np.unique(np.sort(pairs[pairs[:, 0] != pairs[:, 1]], axis=1), axis=0)
    for a, b in pairs:
        near[a].add(int(b))
        near[b].add(int(a))
    return near


def neighbour_colours(faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(K, 3) RGB colours of the parts such that touching parts differ clearly.

    Greedy graph colouring over the palette of :func:`part_colours` (as many
    colours as parts, at least 24): parts in order of decreasing number of
    neighbours each take, among the colours at least :data:`SEPARATED` from
    every coloured neighbour, the one that is both far from its neighbours'
    and far from every colour used so far (the sum of the two ΔE, each
    capped at 60), so that colours repeat only between parts that do not
    touch; when no colour is that far, the one farthest from its neighbours.
    On horse-gallop's 64 parts (bound 0.001, 144 touching pairs) touching
    parts differ by ΔE 57 or more and no colour repeats; the former palette
    (tab20, then golden-angle hues by part number) left pairs at ΔE 18-27.
    """
    labels = np.asarray(labels, dtype=np.int64)
    near = part_adjacency(faces, labels)
    K = len(near)
    palette = part_colours(max(K, 24))
    lab = _lab(palette)
    dist = np.linalg.norm(lab[:, None] - lab[None], axis=2)          # (P, P) ΔE
    colour = np.full(K, -1, dtype=np.int64)
    used = np.full(len(palette), np.inf)                             # ΔE to the nearest used colour
    for p in sorted(range(K), key=lambda q: (-len(near[q]), q)):
        taken = [colour[n] for n in near[p] if colour[n] >= 0]
        to_neighbours = dist[:, taken].min(axis=1) if taken else np.full(len(palette), np.inf)
        ok = to_neighbours >= SEPARATED
        # Capped: beyond an obvious difference, farther is no better, and the two aims balance.
        score = (np.where(ok, np.minimum(to_neighbours, _ENOUGH) + np.minimum(used, _ENOUGH), -np.inf)
                 if ok.any() else to_neighbours)
        colour[p] = int(np.argmax(score))
        used = np.minimum(used, dist[colour[p]])
    return palette[colour]


def view_basis(vertices: np.ndarray) -> np.ndarray:
    """(3, 3) rows: picture right, picture up, towards the viewer."""
    depth = np.array([0.0, 0.0, 1.0])
    if len(vertices) >= 3:
        depth = np.linalg.svd(vertices - vertices.mean(axis=0), full_matrices=False)[2][-1]
    up = np.array([0.0, 1.0, 0.0])
    if abs(depth @ up) > 0.9:
        up = np.array([0.0, 0.0, 1.0])
    # Turn the camera about the up axis for some relief.
    a = np.radians(25.0)
    side = np.cross(up, depth)
    side /= np.linalg.norm(side)
    depth = np.cos(a) * depth + np.sin(a) * side
    up = up - (up @ depth) * depth
    up /= np.linalg.norm(up)
    right = np.cross(up, depth)
    return np.stack([right, up, depth])


def draw_mesh(ax, vertices: np.ndarray, faces: np.ndarray, face_colours: np.ndarray,
              ambient: float = 0.35) -> None:
    """Draw ``faces`` flat-shaded with ``face_colours`` (T, 3) on ``ax``, seen by :func:`view_basis`.

    Triangles go back to front (painter's algorithm); a face's colour is
    darkened by how obliquely it faces the camera, down to ``ambient``.
    """
    from matplotlib.collections import PolyCollection
    p = vertices @ view_basis(vertices).T                         # (V, 3) right, up, depth
    tri = p[faces]                                                # (T, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    shade = ambient + (1.0 - ambient) * np.abs(normal[:, 2]) / np.where(length > 0, length, 1.0)
    colours = np.asarray(face_colours, dtype=np.float64) * shade[:, None]
    order = np.argsort(tri[:, :, 2].mean(axis=1), kind="stable")    # far to near
    ax.add_collection(PolyCollection(tri[order, :, :2], facecolors=colours[order],
                                     edgecolors=colours[order], linewidths=0.2))
    lo, hi = p[:, :2].min(axis=0), p[:, :2].max(axis=0)
    pad = 0.03 * max(float((hi - lo).max()), 1e-12)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.axis("off")


def render_segmentation(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray,
                        path: str | os.PathLike, title: str | None = None, *,
                        size: float = 6.0) -> None:
    """Write a PNG of the mesh ``vertices`` (V, 3) / ``faces`` (T, 3) coloured by ``labels``.

    A triangle takes the colour of the part of most of its vertices (its
    first vertex's when all three differ); touching parts get clearly
    different colours (:func:`neighbour_colours`).
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    labels = np.asarray(labels, dtype=np.int64)
    l0, l1, l2 = labels[faces].T
    face_label = np.where(l1 == l2, l1, l0)
    colours = neighbour_colours(faces, labels)[face_label] if faces.size else np.zeros((0, 3))
    fig = Figure(figsize=(size, size), dpi=120)
    FigureCanvasAgg(fig)
    draw_mesh(fig.add_axes((0.02, 0.02, 0.96, 0.9 if title else 0.96)), vertices, faces, colours)
    if title:
        fig.suptitle(title, fontsize=11)
    save_figure(fig, path)


def save_figure(fig: Figure, path: str | os.PathLike) -> None:
    """Write ``fig`` atomically (a complete picture or none), in the format of the extension."""
    from famc.bitstream.fileio import atomic_write
    ext = os.path.splitext(os.fspath(path))[1].lstrip(".").lower() or "png"
    with atomic_write(path) as fh:
        fig.savefig(fh, format=ext)
