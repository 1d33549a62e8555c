"""Pictures of a coded animation: segmentation (paper Fig. 2), per-vertex error heat map, error per frame.

All PNG through matplotlib's Agg backend, drawn with the camera of
:func:`famc.encoder.segmentation.picture.view_basis` (flat-shaded triangles,
back to front), so the three pictures of a sequence line up.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from famc.bitstream.stream import parse_stream
from famc.bitstream.units import UnitType
from famc.encoder.segmentation.picture import draw_mesh, render_segmentation, save_figure

__all__ = ["stream_labels", "vertex_errors", "frame_errors", "render_error_heatmap",
           "plot_frame_errors", "make_pictures"]


def stream_labels(data: bytes) -> np.ndarray:
    """The partition (V,) a famc stream codes (its SKINNING_MODEL unit): what the decoder uses."""
    return np.asarray(parse_stream(data).of_type(UnitType.SKINNING_MODEL)[0].labels, dtype=np.int64)


def vertex_errors(original: np.ndarray, decoded: np.ndarray) -> np.ndarray:
    """Per-vertex RMS over frames of ``||A_t^v - Â_t^v||``, relative to the first frame's bbox diagonal."""
    a = np.asarray(original, dtype=np.float64)
    d = a - np.asarray(decoded, dtype=np.float64)
    diag = float(np.linalg.norm(a[0].max(axis=0) - a[0].min(axis=0))) or 1.0
    return np.sqrt(np.einsum("tvi,tvi->v", d, d) / a.shape[0]) / diag


def frame_errors(original: np.ndarray, decoded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame ``(RMSE, max error)`` over the vertices, relative to the first frame's bbox diagonal."""
    a = np.asarray(original, dtype=np.float64)
    d = a - np.asarray(decoded, dtype=np.float64)
    diag = float(np.linalg.norm(a[0].max(axis=0) - a[0].min(axis=0))) or 1.0
    e2 = np.einsum("tvi,tvi->tv", d, d)
    return np.sqrt(e2.mean(axis=1)) / diag, np.sqrt(e2.max(axis=1)) / diag


def _figure(w: float, h: float):
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(w, h), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def render_error_heatmap(vertices: np.ndarray, faces: np.ndarray, values: np.ndarray,
                         path: str | os.PathLike, title: str | None = None,
                         label: str = "RMS error over frames / bbox diagonal") -> None:
    """The mesh ``vertices`` coloured by per-vertex ``values`` (face = mean of its corners), colour bar."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    face_val = np.asarray(values, dtype=np.float64)[f].mean(axis=1)
    norm = Normalize(0.0, float(np.percentile(values, 99.5)) or 1.0)
    fig = _figure(6.8, 6.0)
    draw_mesh(fig.add_axes((0.02, 0.02, 0.72, 0.9)), v, f, colormaps["inferno"](norm(face_val))[:, :3],
              ambient=0.55)
    from matplotlib.cm import ScalarMappable
    cax = fig.add_axes((0.76, 0.1, 0.03, 0.75))
    fig.colorbar(ScalarMappable(norm=norm, cmap="inferno"), cax=cax, label=label)
    if title:
        fig.suptitle(title, fontsize=11)
    save_figure(fig, path)


def plot_frame_errors(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: str | os.PathLike,
                      title: str | None = None) -> None:
    """RMSE (solid) and max error (dashed) per frame, relative to the diagonal; a colour per curve."""
    fig = _figure(7.5, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    for i, (name, (rms, peak)) in enumerate(curves.items()):
        c = f"C{i}"
        ax.plot(np.arange(1, len(rms) + 1), rms, color=c, label=f"{name}: RMSE")
        ax.plot(np.arange(1, len(peak) + 1), peak, color=c, ls="--", lw=0.8, label=f"{name}: max")
    ax.set_yscale("log")
    ax.set_xlabel("frame")
    ax.set_ylabel("error / bbox diagonal")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, path)


def make_pictures(name: str, frames: np.ndarray, faces: np.ndarray, qp: int,
                  out_dir: str | os.PathLike) -> list[Path]:
    """Encode ``frames`` with famc at ``qp``, decode, and write the three pictures; return their paths."""
    from famc.decoder import decode
    from famc.encoder.config import EncoderConfig
    from famc.encoder.pipeline import encode_animation
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    r = encode_animation(frames, faces, EncoderConfig(qp=int(qp)))
    decoded = decode(r.data).frames
    labels = stream_labels(r.data)
    paths = [out / f"{name}-segmentation-qp{qp}.png", out / f"{name}-error-heatmap-qp{qp}.png",
             out / f"{name}-error-per-frame-qp{qp}.png"]
    render_segmentation(frames[0], faces, labels, paths[0],
                        title=f"{name}: {r.num_parts} parts (famc, qp {qp}), first frame")
    render_error_heatmap(frames[0], faces, vertex_errors(frames, decoded), paths[1],
                         title=f"{name}: per-vertex error of famc at qp {qp}")
    plot_frame_errors({f"famc qp {qp}": frame_errors(frames, decoded)}, paths[2],
                      title=f"{name}: error per frame, famc qp {qp}")
    return paths
