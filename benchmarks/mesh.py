"""MESH unit rates and speed on the test animations (a script, not a test).

For each sequence of the shared data folder: bits per triangle of the
connectivity (the whole payload with an all-zero first frame at position_bits
1, so the 17-byte grid header and the ~3 cheap bins a vertex of that frame are
counted in it, under 0.1 bit per triangle), in the file's face order ("input")
and in the order the encoder chooses (famc.encoder.mesh_order.order_faces,
"reordered", with the time it takes); bits per vertex of the first frame at 12,
14 and 16 bits (the payload's size minus the connectivity-only payload; the
first frame's coding does not depend on the face order); and the encode and
decode times of the 16-bit payload (best of ``--repeat`` runs, after one
warm-up run that loads the compiled kernels).  Every decode is checked against
the encoder's faces and first frame.

Run: /work/venv/bin/python benchmarks/mesh.py [--data DIR] [--repeat R]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from famc.bitstream.headers import SequenceHeader
from famc.bitstream.mesh import MeshPayload
from famc.bitstream.stream import DecodingContext, read_payload, write_payload
from famc.bitstream.units import UnitType
from famc.encoder.formats.obj import read_obj
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.mesh_order import order_faces

SEQUENCES = ("chicken", "cow", "dance", "horse-gallop")
DEFAULT_DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"


def _write(s: MeshPayload) -> bytes:
    return write_payload(UnitType.MESH, s)


def _read(data: bytes, ctx: DecodingContext) -> MeshPayload:
    return read_payload(UnitType.MESH, data, ctx)


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _connectivity_bits(faces: np.ndarray, V: int, ctx: DecodingContext) -> int:
    return 8 * len(_write(MeshPayload(ctx=ctx, position_bits=1, faces=faces,
                                      q1=np.zeros((V, 3), np.int64))))


def run(name: str, data_dir: Path, repeat: int) -> str:
    X, input_faces = read_obj(data_dir / f"{name}.obj")
    V, T = X.shape[0], input_faces.shape[0]
    ctx = DecodingContext(seq=SequenceHeader(num_vertices=V, num_faces=T))
    t = time.perf_counter()
    faces = order_faces(input_faces, V)
    t_order = time.perf_counter() - t
    conn = _connectivity_bits(faces, V, ctx)
    parts = [f"{name:13s} V={V:5d} T={T:5d}  connectivity bits/triangle: input "
             f"{_connectivity_bits(input_faces, V, ctx) / T:6.3f}, reordered {conn / T:6.3f} "
             f"(order {1e3 * t_order:5.0f} ms);  first frame bits/vertex:"]
    for bits in (12, 14, 16):
        origin, step, q1 = quantise_first_frame(X, bits)
        s = MeshPayload(ctx=ctx, origin=origin, step=step, position_bits=bits, faces=faces, q1=q1)
        data = _write(s)
        r = _read(data, ctx)
        if not (np.array_equal(r.faces, faces) and np.array_equal(r.q1, q1)):
            raise SystemExit(f"{name}: decoded mesh differs from the input at {bits} bits")
        parts.append(f"{bits}b {(8 * len(data) - conn) / V:6.3f}")
    te = _best(lambda: _write(s), repeat)
    td = _best(lambda: _read(data, ctx), repeat)
    parts.append(f"; encode {1e3 * te:5.1f} ms  decode {1e3 * td:5.1f} ms")
    return " ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    order_faces(np.array([[0, 1, 2], [0, 2, 3], [3, 2, 1]]), 4)   # loads the compiled kernels
    for name in SEQUENCES:
        if (args.data / f"{name}.obj").is_file():
            print(run(name, args.data, args.repeat))
        else:
            print(f"{name}: not found in {args.data}")


if __name__ == "__main__":
    main()
