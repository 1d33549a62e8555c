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

#: Colours of the first parts (matplotlib's tab20, saturated ones first);
#: further parts take hues spaced by the golden angle.
_BASE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
         "#7f7f7f", "#bcbd22", "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896",
         "#c5b0d5", "#c49c94", "#f7b6d2", "#c7c7c7", "#dbdb8d", "#9edae5"]


def part_colours(num: int) -> np.ndarray:
    """(num, 3) RGB colours in [0, 1], distinct for neighbouring part numbers."""
    from matplotlib.colors import hsv_to_rgb, to_rgb
    base = np.array([to_rgb(c) for c in _BASE])
    if num <= len(base):
        return base[:num]
    k = np.arange(num - len(base))
    hsv = np.stack([(k * 0.618034) % 1.0, 0.55 + 0.35 * (k % 3) / 2, 0.65 + 0.3 * (k % 2)], axis=1)
    return np.concatenate([base, hsv_to_rgb(hsv)])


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
    first vertex's when all three differ).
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
    colours = part_colours(int(labels.max()) + 1 if labels.size else 1)[face_label]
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
