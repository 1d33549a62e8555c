"""Why do random quads cost more than their seams? Substitution of each triangle-based choice (issue 11, quad20).

    python experiments/quad20_substitution.py dance [--charts 100] [--cases seams quads quads_src ...]

benchmarks/assets.py's quads are triangle pairs of the seams variant merged
across their shared edge (variants.merge_quads: quad (a, b, d, c) of (a, b, c)
and (c, b, d), so the source diagonal joins corners 1 and 3).  The encoder
triangulates them again (encoder/triangulate.py) and then works on its own
triangles everywhere.  Each case below replaces one of those uses and prints
every structure's bytes minus the seams case's (EncodeResult.block_bits):

* seams:      the seams variant (the reference);
* quads:      the quads as benchmarks/assets.py codes them;
* quads_src:  the encoder's triangulation replaced by the source's (every quad's
              fan from corner 1): all normative structures then see the seams'
              triangles; what is left is the polygons' own cost (diagonals, the
              traversal over polygon edges, the coding order);
* quads_seg:  today's triangulation, but the segmentation and the influence
              candidates θ(v) (encoder-only) over the source triangles;
* quads_both: today's triangulation, segmentation and θ(v) over the polygon edges
              plus both diagonals of every quad;
* quads_segsrc / quads_segboth / quads_segshort: the segmentation alone over the
              source triangles / both diagonals / the shorter diagonals (θ(v) over the coded faces);
* *_out:      the same with vertex_order false (output order, no traversal).

The monkeypatches touch only encoder-side functions; every stream is decoded
and checked against the input polygons.
"""
from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _cyclic, _variants  # noqa: E402

import famc.encoder.asset_mesh as asset_mesh  # noqa: E402
import famc.encoder.pipeline as pipeline  # noqa: E402
import famc.encoder.skinning as skinning  # noqa: E402
import famc.encoder.triangulate as triangulate  # noqa: E402
from famc.decoder import decode  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


@contextmanager
def patched(obj, name, value):
    old = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, old)


def source_rotation(polygons, rest=None, keep_first=False):
    """Every quad's fan from corner 1: merge_quads' source diagonal (b, c) of (a, b, d, c)."""
    return np.where(polygons.degrees == 4, 1, 0).astype(np.int64)


def both_diagonals(quads: list[list[int]]) -> np.ndarray:
    """Triangles whose edges are every polygon edge plus both diagonals of every quad."""
    tris = []
    for q in quads:
        if len(q) == 3:
            tris.append(q)
        else:
            a, b, d, c = q
            tris += [[a, b, d], [a, d, c], [b, d, c], [b, c, a]]
    return np.asarray(tris, dtype=np.int64)


@contextmanager
def neighbourhoods(output_triangles: np.ndarray, sets: bool = True):
    """Segmentation and (with ``sets``) θ(v) over ``output_triangles`` (output vertices) instead of
    the coded faces."""
    seen = {}
    real_surface, real_seg, real_sets = asset_mesh.coded_surface, pipeline._segmentation, skinning.influence_sets

    def coded_surface(layout, cfg):
        seen["layout"] = layout
        return real_surface(layout, cfg)

    def segmentation(frames, faces, cfg):
        return real_seg(frames, seen["layout"].welded(output_triangles), cfg)

    def influence_sets(faces, labels, K):
        return real_sets(seen["layout"].welded(output_triangles), labels, K)
    with patched(asset_mesh, "coded_surface", coded_surface), patched(pipeline, "_segmentation", segmentation), \
            patched(skinning, "influence_sets", influence_sets if sets else real_sets):
        yield


def run(case: str, v, quads, faces_seams, faces_quads, surface, qp: int):
    out = case.endswith("_out")
    base = case[:-4] if out else case
    cfg = EncoderConfig(qp=qp, jobs=1, vertex_order=not out)
    if base == "seams":
        return encode_animation(v.frames, faces_seams, cfg)
    ctxs = []
    if base == "quads_src":
        ctxs.append(patched(triangulate, "_fan_rotation", source_rotation))
        ctxs.append(patched(triangulate, "_regular_diagonals", lambda p, r, *a, **k: r))
    elif base == "quads_seg":
        ctxs.append(neighbourhoods(v.faces))
    elif base == "quads_both":
        ctxs.append(neighbourhoods(both_diagonals(quads)))
    elif base == "quads_segsrc":
        ctxs.append(neighbourhoods(v.faces, sets=False))
    elif base == "quads_segboth":
        ctxs.append(neighbourhoods(both_diagonals(quads), sets=False))
    elif base == "quads_segshort":
        from famc.bitstream.surface import Polygons
        tri = triangulate.triangulate(surface.polygons, v.frames[0])      # no groups: the shorter diagonals
        ctxs.append(neighbourhoods(surface.polygons.corners[tri.corner], sets=False))
    elif base != "quads":
        raise SystemExit(f"unknown case {case}")
    from contextlib import ExitStack
    with ExitStack() as stack:
        for c in ctxs:
            stack.enter_context(c)
        r = encode_animation(v.frames, faces_quads, cfg, surface=surface)
    got = decode(r.data).surface.polygons.to_lists()
    assert sorted(map(_cyclic, got)) == sorted(map(_cyclic, quads)), "polygons changed"
    return r


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("sequence")
    p.add_argument("--charts", type=int, default=100)
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cases", nargs="+", default=["seams", "quads", "quads_src", "quads_seg", "quads_both"])
    a = p.parse_args()
    anim = read_animation(DATA / f"{a.sequence}.obj", DATA / f"{a.sequence}.pc2")
    v, quads, cases, _ = _variants(anim.frames, anim.faces, a.charts, a.seed)
    faces_seams, faces_quads, surface = cases[0][1], cases[1][1], cases[1][2]
    rows = {}
    for case in a.cases:
        rows[case] = run(case, v, quads, faces_seams, faces_quads, surface, a.qp)
        print(f"# {case}: {len(rows[case].data)} B, K={rows[case].num_parts}", flush=True)
    ref = rows[a.cases[0]]
    keys = sorted({k for r in rows.values() for k in r.block_bits})
    print(f"{'structure':<22}" + "".join(f"{n:>12}" for n in rows))
    for k in keys:
        b0 = ref.block_bits.get(k, 0) / 8
        cells = [f"{b0:>12.0f}"] + [f"{r.block_bits.get(k, 0) / 8 - b0:>+12.0f}" for n, r in rows.items()
                                    if n != a.cases[0]]
        print(f"{k:<22}" + "".join(cells))
    print(f"{'stream bytes':<22}" + "".join(f"{len(r.data):>12}" for r in rows.values()))
    print(f"{'parts K':<22}" + "".join(f"{r.num_parts:>12}" for r in rows.values()))


if __name__ == "__main__":
    main()
