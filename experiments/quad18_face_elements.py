"""Where the bits of mesh_faces( ) go, per element, welded original against seams (issue 11, quad18).

    python experiments/quad18_face_elements.py dance [--charts 100 300]

The faces in the encoder's order (order_faces: the welded original over its
file numbering, the seams variant over its output numbering) are coded with a
trace and decoded; per element (face_adj_idx, face_cache_hit_flag,
face_cache_idx, face_new_delta) how many there are and the stream bytes the
decoder reads while decoding them (CABAC: approximate per element, exact in sum).

Measured (count: bytes):

    dance    welded   adj 21183: 2160  hit 21187: 1840  cache 14101: 2308  new 7089: 223   total 6532
             seams100 adj 26887: 3670  hit 23054:  921  cache 14051: 4067  new 9006: 233   total 8892
             seams300 adj 26169: 3730  hit 24376: 1223  cache 13838: 4195  new 10541: 255  total 9404
    horse    welded   adj 32321: 5433  hit 25682: 1312  cache 16976: 5811  new 8709: 2098  total 14656
             seams100 adj 31496: 5001  hit 27462: 1593  cache 16939: 6345  new 10526: 860  total 13800
    chicken  welded 5291, seams100 4817, seams300 4348;  cow welded 3824, seams100 4075, seams300 3976

Dance's seams cost is cache indices (2.3 bits against 1.3) and adjacency
indices, not new vertices: the order search finds a worse face order on the
split mesh than on dance's welded file numbering.  On chicken and horse the
seams variant's faces are cheaper than the welded original's.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA  # noqa: E402

from famc.bitstream import mesh_kernels as mk  # noqa: E402
from famc.bitstream.cabac import sink  # noqa: E402
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder  # noqa: E402
from famc.bitstream.mesh import MESH_PRE_CTX_STATE, decode_faces, encode_faces  # noqa: E402
from famc.conformance.evaluation.variants import grow_charts, split_seams  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.mesh_order import order_faces  # noqa: E402


def elements(faces: np.ndarray, V: int) -> dict[str, tuple[float, int]]:
    faces = order_faces(faces, V)
    trace = sink.new_trace(mk.MAX_FACE_ELEMENTS * faces.shape[0])
    enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=4 * faces.shape[0] + 64)
    encode_faces(enc, faces, V)
    data = enc.finish()
    got, rows = decode_faces(CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE), faces.shape[0], V, trace)
    assert np.array_equal(got, faces)
    tr = trace[:rows]
    bits = np.diff(np.r_[tr[:, sink.T_BITPOS], 8 * len(data)])   # stream bits read by each element
    out = {}
    for el, name in mk.ELEMENT_NAMES.items():
        sel = tr[:, sink.T_ELEMENT] == el
        if sel.any():
            out[name] = (int(sel.sum()), float(bits[sel].sum() / 8))
    out["total"] = (faces.shape[0], float(len(data)))
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("name")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    args = p.parse_args()
    a = read_animation(DATA / f"{args.name}.obj", DATA / f"{args.name}.pc2")
    f = np.asarray(a.faces, np.int64)
    cases = {"welded": elements(f, a.frames.shape[1])}
    for charts in args.charts:
        v = split_seams(a.frames, f, grow_charts(f, charts, seed=charts))
        cases[f"seams{charts}"] = elements(v.faces, v.frames.shape[1])
    for name, e in cases.items():
        print(name, "  ".join(f"{k} {n}: {b:.0f} B" for k, (n, b) in e.items()), flush=True)


if __name__ == "__main__":
    main()
