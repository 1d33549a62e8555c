"""Where polygon_diagonals( ) of the welded form walks: the output triangles corner_copies( )
rebuilt, or the welded triangles mesh_faces( ) decoded (issue 11, weld20; docs/mesh.md 8.1.4.2).

    python experiments/weld20_diagonals_over.py [/tmp/asset18] [--sequences dance horse-gallop]

For the welded form's triangulation and order (encoder.asset_mesh._welded_diagonals) of
benchmarks/assets.py's vertex-numbered quads (100 charts, seed 0) and of the Blender OBJ quads over
glTF's split vertices (experiments/asset18_measure.split_quads), prints the bits of
polygon_diagonals( ) from the block's initial states over either, the number of
diagonal_flag elements, and whether the rule over the welded triangles rebuilds the same polygons
(over the output triangles it must: the encoder checks it).  Without positions (no geometry
priced) this reads only the connectivity, so it runs in seconds.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from famc.bitstream import polygon_kernels as pk  # noqa: E402
from famc.bitstream.cabac import sink  # noqa: E402
from famc.bitstream.diagonals import count_diagonals, initial_states, label_errors  # noqa: E402
from famc.bitstream import mesh_kernels as mk  # noqa: E402
from famc.encoder import asset_mesh  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.layout import plan  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def _flags(faces: np.ndarray, label: np.ndarray, V: int) -> int:
    """diagonal_flag elements the walk codes (a trace of the encoding walk's count)."""
    trace = sink.new_trace(pk.MAX_TRIANGLE_ELEMENTS * faces.shape[0])
    work = pk.work_arrays(faces.shape[0], V)
    acc = sink.new_accumulator(meter=True)
    st, data, out = sink.count_state()
    pk.count_diagonals(st, data, out, initial_states(), acc, trace, faces, label, *work)
    return int(acc[sink.A_ROWS])


def measure(name: str, frames: np.ndarray, faces: np.ndarray, surface) -> None:
    layout = plan(frames, faces, surface)
    found = asset_mesh._welded_orders(layout, False)[2]
    if found is None:
        print(f"{name:<22} no welded diagonals form")
        return
    w, out, label, _ = found
    V, Vout = layout.num_coded_vertices, layout.num_output_vertices
    b_out = count_diagonals(initial_states(), out, label, Vout)
    n_out = _flags(out, label, Vout)
    why = label_errors(w, label, V)
    if why is None:
        b_w, n_w = count_diagonals(initial_states(), w, label, V), _flags(w, label, V)
        welded = f"{b_w / 8:>8.0f} B {n_w:>6} flags"
    else:
        welded = "rule rebuilds other polygons"
    print(f"{name:<22} T {out.shape[0]:>6}  output: {b_out / 8:>8.0f} B {n_out:>6} flags   welded: {welded}",
          flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dir", nargs="?", default="/tmp/asset18")
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--assets", nargs="+", default=["suzanne", "arm", "blob", "globe"])
    args = p.parse_args()
    from assets import _variants
    for seq in args.sequences:
        a = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
        v, _, cases, _ = _variants(a.frames, np.asarray(a.faces, np.int64), 100, 0, "vertex")
        _, faces, surface = cases[1]
        measure(f"{seq} quads 100 vertex", v.frames, faces, surface)
    from asset18_measure import split_quads
    d = Path(args.dir)
    for name in args.assets:
        sf, ss = split_quads(read_animation(d / f"{name}.obj", d / f"{name}.pc2"))
        measure(f"{name} split-quads", sf, ss.polygons.fans()[0], ss)


if __name__ == "__main__":
    main()
