"""Polygon connectivity rates on quad-dominant variants of the test animations (a script, not a test).

For each sequence of the shared data folder, the triangles are paired into
quads across shared edges (famc.conformance.evaluation.variants.merge_quads, a
quad-dominant mesh as a modeller makes it), and ``mesh_faces( )`` is priced
through the counting sink in the encoder's order (famc.encoder.mesh_order):

* ``polygons`` — the polygons with polygons_flag (8.1.4), order_polygons;
* ``fans`` — the same polygons' fan triangles coded as plain triangles
  (polygons_flag 0, order_faces): the polygons are lost, the triangles kept;
* ``source`` — the original triangles the quads were made of (order_faces).

Printed per polygon (and per triangle for the triangle meshes), with the bits
face_fan_flag takes and the time of each order.  Every polygon stream is
decoded and checked against the polygons the encoder coded.

Run: /work/main/.venv/bin/python benchmarks/polygons.py [--data DIR]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.mesh import MESH_PRE_CTX_STATE, decode_faces, encode_faces
from famc.bitstream.surface import Polygons
from famc.conformance.evaluation.variants import merge_quads
from famc.encoder.formats.obj import read_obj
from famc.encoder.mesh_order import faces_cost, order_faces, order_polygons

SEQUENCES = ("chicken", "cow", "dance", "horse-gallop")
DEFAULT_DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"


def _timed(fn, *args, **kwargs):
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t


def _flag_bits(tris: np.ndarray, fan_start: np.ndarray, V: int) -> float:
    """Bits of the face_fan_flag elements (the element trace of the encoder)."""
    trace = sink.new_trace(mk.MAX_POLYGON_FACE_ELEMENTS * tris.shape[0])
    n = encode_faces(CabacEncoder(MESH_PRE_CTX_STATE), tris, V, trace, fan_start=fan_start)
    rows = trace[:n]
    return float(rows[rows[:, sink.T_ELEMENT] == mk.EL_FAN, sink.T_COST].sum()) / sink.ONE_BIT


def _check_round_trip(polygons: Polygons, order, V: int) -> None:
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_faces(enc, order.triangles, V, fan_start=order.fan_start)
    fan_start = np.zeros(order.triangles.shape[0], dtype=bool)
    tris, _ = decode_faces(CabacDecoder(enc.finish(), pre_ctx_state=MESH_PRE_CTX_STATE),
                           order.triangles.shape[0], V, fan_start=fan_start)
    back, coded = Polygons.from_fans(tris, fan_start), order.polygons(polygons)
    if not (np.array_equal(back.offsets, coded.offsets) and np.array_equal(back.corners, coded.corners)):
        raise SystemExit("decoded polygons differ from the coded ones")


def run(name: str, data_dir: Path) -> str:
    X, source = read_obj(data_dir / f"{name}.obj")
    V = X.shape[0]
    polygons = Polygons.from_lists(merge_quads(source))
    P, T = polygons.count, polygons.num_triangles
    quads = int(np.count_nonzero(polygons.degrees == 4))
    order, t_poly = _timed(order_polygons, polygons, V)
    _check_round_trip(polygons, order, V)
    poly = faces_cost(order.triangles, V, order.fan_start)
    flags = _flag_bits(order.triangles, order.fan_start, V)
    fans, t_fans = _timed(order_faces, polygons.fans()[0], V)
    src, t_src = _timed(order_faces, source, V)
    fan_bits, src_bits = faces_cost(fans, V), faces_cost(src, V)
    return (f"{name:13s} P={P:5d} ({100 * quads / P:.0f} % quads) T={T:5d}  bits/polygon: polygons "
            f"{poly / P:6.2f} (face_fan_flag {flags / P:4.2f}), fans {fan_bits / P:6.2f} "
            f"({fan_bits / T:5.2f}/triangle), source {src_bits / P:6.2f} ({src_bits / T:5.2f}/triangle);  "
            f"order {1e3 * t_poly:4.0f} / {1e3 * t_fans:4.0f} / {1e3 * t_src:4.0f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    args = parser.parse_args()
    order_polygons(Polygons.from_lists([[0, 1, 2, 3], [3, 2, 4]]), 5)    # loads the compiled kernels
    order_faces(np.array([[0, 1, 2], [0, 2, 3], [3, 2, 1]]), 4)
    for name in SEQUENCES:
        if (args.data / f"{name}.obj").is_file():
            print(run(name, args.data), flush=True)
        else:
            print(f"{name}: not found in {args.data}")


if __name__ == "__main__":
    main()
