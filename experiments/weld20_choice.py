"""The MESH structures the encoder chooses for benchmarks/assets.py's variants, as digests, so
that two trees (or two settings) can be compared without whole encodes (issue 11, weld20).

    python experiments/weld20_choice.py [--numbering chart vertex] [--charts 100 300]
                                        [--set welded_choice=fans] [--no-texcoord-price]

For every sequence, chart count, numbering and variant (seams, quads, uvs) of
benchmarks/assets.py (seed 0) it runs the encoder's own choice
(encoder.asset_mesh.coded_surface on the layout encode_animation plans, the grid resolved as the
encoder resolves it) and prints the form (split / fans / diag for welded_faces_flag 0 or 1 with
fans / diagonals; mode diag / fans of the polygons) and an MD5 over the output triangles and every
MESH field it returns (labels, fans, copies, texture coordinates, materials).  Equal digests mean
equal mesh_faces( ) .. face_materials( ) data; the header gains one bit, welded_faces_flag, where
copies meet diagonals.  Run it with each tree's venv to compare them.  ``--no-texcoord-price``
prices every form without corner_texcoords( ) (asset_mesh._texcoord_bits patched to 0), the
welded diagonals still allowed: whether the texture coordinates change a choice.
"""
from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from famc.encoder.asset_mesh import coded_surface  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import _asset_layout  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def digest(triangles: np.ndarray, fields: dict) -> str:
    h = hashlib.md5(np.ascontiguousarray(triangles, dtype=np.int64).tobytes())
    for key in sorted(fields):
        value = fields[key]
        for part in (vars(value).values() if hasattr(value, "__dict__") else (value,)):
            if isinstance(part, np.ndarray):
                h.update(key.encode() + np.ascontiguousarray(part).tobytes())
            else:
                h.update(f"{key}={part!r}".encode())
    return h.hexdigest()[:12]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--numbering", nargs="+", default=["chart", "vertex"])
    p.add_argument("--set", nargs="*", default=[], help="EncoderConfig options name=value")
    p.add_argument("--no-texcoord-price", action="store_true")
    args = p.parse_args()
    options = {k: {"True": True, "False": False}.get(v, v) for k, v in (s.split("=") for s in args.set)}
    if args.no_texcoord_price:
        import famc.encoder.asset_mesh as asset_mesh
        asset_mesh._texcoord_bits = lambda *a: 0.0
    from assets import _variants
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in args.charts:
            for numbering in args.numbering:
                v, _, cases, _ = _variants(a.frames, a.faces, charts, 0, numbering)
                for label, faces, surface in cases:
                    cfg = EncoderConfig(qp=30, jobs=1, **options)
                    layout = _asset_layout(v.frames, np.asarray(faces, np.int64), surface, cfg)
                    triangles, fields = coded_surface(layout, cfg.resolved())
                    form = ("split" if not fields.get("welded_faces_flag") else
                            "diag" if fields.get("polygon_diagonals_flag") else "fans")
                    mode = ("-" if not fields["polygons_flag"] else
                            "diag" if fields["polygon_diagonals_flag"] else "fans")
                    print(f"{name:<13} {charts:>4} {numbering:<6} {label:<6} {form:<6} {mode:<5} "
                          f"{digest(triangles, fields)}", flush=True)


if __name__ == "__main__":
    main()
