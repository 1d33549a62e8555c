"""The welded form with polygon_diagonals( ) and corner_texcoords( ) in its price, on Blender's
own exports (issue 11, weld20): real encodes, each case with the settings that tell them apart.

    python experiments/weld20_glb.py [/tmp/asset18] [--assets suzanne arm blob globe]

Cases as in experiments/weld19_glb.py: the welded BEAUTY-triangulated twin (``tri``, the
baseline), the GLB as read (triangles, UVs, materials), the GLB without UVs (``glb-seams``) and
the OBJ quads over glTF's split vertices without UVs (``split-quads``).  Settings:

* ``split``: ``welded_faces=False`` (the split form only);
* ``weld19``: the choice of last session: welded fans only, UVs not priced
  (``welded_choice="fans"``);
* ``new``: the defaults (welded fans or welded diagonals, UVs priced).

Cases where a setting cannot differ (glb-seams: triangles and no UVs) run ``split`` and ``new``.
Prints bytes, bytes x and KG x against the twin, the encode's CPU seconds (process_time; the
kernels are compiled by a first encode of the twin), the form chosen (split for
welded_faces_flag 0; weld, fans, diag for 1 over triangles, with fans, with diagonals) and the
largest gap between decoded copies.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from asset18_measure import split_quads  # noqa: E402
from weld19_glb import _cracks  # noqa: E402

from famc.bitstream.stream import parse_stream  # noqa: E402
from famc.bitstream.units import UnitType  # noqa: E402
from famc.decoder import decode  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.metrics import kg_error  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402

SETTINGS = {"split": {"welded_faces": False},
            "weld19": {"welded_choice": "fans"},
            "new": {}}


def _coded(frames, faces, qp, surface=None, **options):
    start = time.process_time()
    r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1, **options), surface=surface)
    return r, time.process_time() - start, decode(r.data)


def form(data: bytes) -> str:
    """split (welded_faces_flag 0); weld, fans or diag (welded_faces_flag 1 over triangles, with
    fans, with diagonals)."""
    m = parse_stream(data).of_type(UnitType.MESH)[0]
    if not m.welded_faces_flag:
        return "split"
    if not m.polygons_flag:
        return "weld"
    return "diag" if m.polygon_diagonals_flag else "fans"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dir", nargs="?", default="/tmp/asset18")
    p.add_argument("--assets", nargs="+", default=["suzanne", "arm", "blob", "globe"])
    p.add_argument("--qp", type=int, default=30)
    args = p.parse_args()
    d = Path(args.dir)
    print(f"{'asset':<8} {'case':<11} {'setting':<7} {'form':<5} {'bytes':>6} {'bytes x':>7} {'KG x':>6} "
          f"{'CPU s':>6} {'crack':>5}")
    for name in args.assets:
        t = read_animation(d / f"{name}_tri.obj", d / f"{name}.pc2")
        _coded(t.frames, t.faces, args.qp)                      # compiles
        r0, c0, d0 = _coded(t.frames, t.faces, args.qp)
        kg0 = kg_error(t.frames, d0.frames)
        print(f"{name:<8} {'tri':<11} {'-':<7} {'-':<5} {len(r0.data):>6} {1:>7.3f} {1:>6.3f} {c0:>6.1f}", flush=True)
        g = read_animation(d / f"{name}.glb")
        o = read_animation(d / f"{name}.obj", d / f"{name}.pc2")
        sf, ss = split_quads(o)
        for label, frames, faces, surface, settings in (
                ("glb", g.frames, g.faces, g.surface, ("split", "weld19", "new")),
                ("glb-seams", g.frames, g.faces, None, ("split", "new")),
                ("split-quads", sf, ss.polygons.fans()[0], ss, ("split", "weld19", "new"))):
            for setting in settings:
                r, c, dec = _coded(frames, faces, args.qp, surface, **SETTINGS[setting])
                print(f"{name:<8} {label:<11} {setting:<7} {form(r.data):<5} {len(r.data):>6} "
                      f"{len(r.data) / len(r0.data):>7.3f} {kg_error(frames, dec.frames) / kg0:>6.3f} "
                      f"{c:>6.1f} {_cracks(r, dec):>5.0e}", flush=True)


if __name__ == "__main__":
    main()
