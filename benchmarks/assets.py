"""Production-style assets against the welded originals (issue 11): cracks, polygons, UVs, time, bytes.

    python benchmarks/assets.py [--sequences chicken cow dance horse-gallop] [--charts 100 300]
                                [--qp 30] [--seed 0] [--numbering chart vertex] [--cases seams quads uvs]
                                [--rounds 3] [--old /path/to/old/checkout]

For every test animation it builds what an exporter writes
(:mod:`famc.conformance.evaluation.variants`): UV charts grown over the faces
with every chart-border vertex split once per chart ("seams"), the same with
triangle pairs merged into quads ("quads"), and the quads with a texture
coordinate on every corner ("uvs").  It encodes the welded original and each
variant in the same process, at default settings, decodes them and prints

* crack: the largest distance over all frames between the decoded copies of
  one welded vertex, relative to the diagonal (must be 0: copies decode
  bit-identical);
* time x, bytes x: encode CPU time (process_time) and stream bytes of the variant relative to
  the original (targets for seams and quads: time <= 1.3x, bytes <= 1.05x): each variant's
  time over that of the original encoded right before it, with ``--rounds N`` the median over
  N rounds (one round moves 10-30 % on this shared machine);
* renum x: the variant's bytes over those of the welded original renumbered as the
  asset numbers its vertices (each welded vertex where its first copy is; the original's
  own stream where that is its own order, as in the vertex numbering).  famc keeps the
  input's vertex order, and mesh_faces( ) prices a numbering: dance's welded original in
  the chart numbering alone is 5-8 % larger.  So bytes x is what the asset costs against
  the research mesh, renum x what its seams and polygons cost;
* KG x: the variant's KG error against its input over the original's;
* poly: whether the decoded polygons are the input's (same corners, same
  orientation), mode: how they are coded (diag: a free triangulation plus
  polygon_diagonals( ), 8.1.4.2; fans: face_fan_flag, 8.1.4.1), order: the
  coded vertex order (trav: vertex_order_flag 1, 8.1.5.1; out: output order),
  faces: how the faces of a seamed variant are coded (split: over the output
  vertices, welded: over the welded vertices plus corner_copies( ),
  welded_faces_flag 1, docs/copies.md 8.1.8; the encoder chooses by price),
  uv err: the largest texture-coordinate error, uv B/c: bytes
  of corner_texcoords( ) per corner.

``--old DIR`` (a checkout of an older commit with its own ``.venv``) adds two
columns: the variant's encode CPU time and bytes over the old tree's, encoded
by a process of the old tree right after this one's in every round (time x old:
the median over the rounds), so that a change is measured against its baseline
under the same machine load.

``--numbering`` says how the split vertices are numbered: ``chart`` (the
default, :func:`~famc.conformance.evaluation.variants.split_seams`' chart by
chart) and/or ``vertex`` (Blender's glTF exporter's: each welded vertex's copies
side by side, ``experiments/asset19_numbering.vertex_major``).

The figures are in the closing notes of issue 11.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import corner_uvs, grow_charts, merge_quads, split_seams
from famc.decoder import decode
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import EncodeResult, encode_animation

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))


def _coded(frames: np.ndarray, faces: np.ndarray, qp: int, surface: Surface | None = None,
           decoded: bool = True) -> tuple[EncodeResult, float, object]:
    """(result, encode CPU seconds, the decoded stream or None without ``decoded``)."""
    from famc.encoder import mesh_order
    mesh_order._MEMO.clear()              # as a process of its own: no face order searched before
    start = time.process_time()           # CPU: the shared machine's load makes wall time noise
    # jobs=1: process_time counts this process's threads only, not worker processes (same stream).
    r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1), surface=surface)
    seconds = time.process_time() - start
    return r, seconds, decode(r.data) if decoded else None


def _renumbered(frames: np.ndarray, faces: np.ndarray, source: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The welded original with its vertices in the order of their first copies in the asset
    (``source``: the welded vertex of every output vertex), or None where that is its own order."""
    _, first = np.unique(source, return_index=True)
    order = np.argsort(first, kind="stable")
    if np.array_equal(order, np.arange(order.size)):
        return None
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return np.ascontiguousarray(frames[:, order]), rank[np.asarray(faces, dtype=np.int64)]


def _crack(decoded: np.ndarray, pairs: np.ndarray, diagonal: float) -> float:
    gap = np.linalg.norm(decoded[:, pairs[:, 0]].astype(np.float64) - decoded[:, pairs[:, 1]], axis=2)
    return float(gap.max(initial=0.0)) / diagonal


def _mesh_payload(data: bytes):
    """The stream's decoded MESH payload (its flags: how polygons and vertex order were coded)."""
    from famc.bitstream.stream import DecodingContext, parse_payload
    from famc.bitstream.units import UnitType, split_units
    ctx = DecodingContext()
    for unit in split_units(data):
        payload = parse_payload(data, unit, ctx)[0]
        ctx.remember(unit.unit_type, payload)
        if unit.unit_type == UnitType.MESH:
            return payload
    raise ValueError("no MESH unit")


def _cyclic(p: list[int]) -> tuple[int, ...]:
    i = p.index(min(p))
    return tuple(p[i:] + p[:i])


def _uv_error(got: Surface, uv_of_vertex: np.ndarray) -> float:
    """Largest |decoded − input| texture coordinate over every corner (input UVs per split vertex)."""
    decoded = got.texcoords[got.corner_texcoords].astype(np.float64)
    return float(np.abs(decoded - uv_of_vertex[got.polygons.corners]).max())


def _variants(frames: np.ndarray, faces: np.ndarray, charts: int, seed: int, numbering: str = "chart"):
    """The split variant, its quads and the three cases coded: (variant, quads, cases, uv per vertex)."""
    v = split_seams(frames, faces, grow_charts(faces, charts, seed=seed + charts))
    if numbering == "vertex":
        from asset19_numbering import vertex_major
        v = vertex_major(v)
    quads = merge_quads(v.faces, seed=seed)
    polygons = Polygons.from_lists(quads)
    uv_lists = corner_uvs(v, quads, seed=seed)
    uv_of_vertex = np.zeros((v.frames.shape[1], 2))
    uv_of_vertex[polygons.corners] = np.array([uv for q in uv_lists for uv in q])
    uv32 = uv_of_vertex.astype(np.float32)
    cases = [("seams", v.faces, None),
             ("quads", polygons.fans()[0], Surface(polygons)),
             ("uvs", polygons.fans()[0], Surface(polygons, uv32, polygons.corners.copy()))]
    return v, quads, cases, uv_of_vertex


def _warm_up(qp: int) -> None:
    """Compile every kernel the cases use (numba caches, imports), so the first timing is not a compile."""
    from famc.encoder.samples import make_sample
    s = make_sample("articulated_chain")
    _coded(s.frames, s.faces, qp)
    v, _, cases, _ = _variants(s.frames, np.asarray(s.faces, np.int64), 8, 0)
    for _, faces, surface in cases:
        _coded(v.frames, faces, qp, surface)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--numbering", nargs="+", choices=["chart", "vertex"], default=["chart"],
                   help="of the split vertices: chart by chart (split_seams) and/or vertex by vertex (Blender's)")
    p.add_argument("--cases", nargs="+", choices=["seams", "quads", "uvs"], default=["seams", "quads", "uvs"],
                   help="the variants coded (default all three)")
    p.add_argument("--rounds", type=int, default=1,
                   help="encode everything this many times, interleaved; time x is the median ratio")
    p.add_argument("--old", type=Path, help="an older checkout with its .venv: time and bytes against it")
    args = p.parse_args()
    old = _OldTree(args.old, args.qp) if args.old else None
    _warm_up(args.qp)
    print(f"{'sequence':<13} {'charts':>6} {'numb':<6} {'V':>5} {'V out':>5} {'variant':<6} {'crack':>6} "
          f"{'time x':>6} {'bytes x':>7} {'renum x':>7} {'KG x':>6} {'poly':>5} {'mode':>5} {'order':>5} {'faces':>6} "
          f"{'uv err':>8} {'uv B/c':>6}" + (f" {'time x old':>10} {'bytes x old':>10}" if old else ""))
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        diagonal = float(np.linalg.norm(a.frames[0].max(axis=0) - a.frames[0].min(axis=0)))
        rows = [(charts, numbering, *_variants(a.frames, a.faces, charts, args.seed, numbering))
                for charts in args.charts for numbering in args.numbering]
        coded = [(row, case) for row in rows for case in row[4] if case[0] in args.cases]
        ratios: list[list[float]] = [[] for _ in coded]
        results: list[tuple] = []                  # (result, decoded) of the first round
        against_old: list[list[tuple[float, int]]] = [[] for _ in coded]
        if not coded:
            continue
        r0 = d0 = None
        for r in range(args.rounds):
            for i, (row, (label, faces, surface)) in enumerate(coded):
                # The original right before each variant: the machine's load drifts over minutes.
                # Decoded once, each variant in the first round only (the rest is timing).
                original, t0, dec = _coded(a.frames, a.faces, args.qp, decoded=r0 is None)
                if r0 is None:
                    r0, d0 = original, dec
                got, t, decoded = _coded(row[2].frames, faces, args.qp, surface, decoded=r == 0)
                ratios[i].append(t / t0)
                if old is not None:
                    t_old, bytes_old = old.coded(name, row[0], args.seed, row[1], label, args.qp)
                    against_old[i].append((t / t_old, len(got.data) / bytes_old))
                if r == 0:
                    results.append((got, decoded))
        kg0 = kg_error(a.frames, d0.frames)
        renumbered: dict[tuple[int, str], int] = {}        # bytes of the original in each row's numbering
        for charts, numbering, v, *_ in rows:
            got = _renumbered(a.frames, a.faces, v.source)
            renumbered[charts, numbering] = len(r0.data) if got is None else len(
                _coded(*got, args.qp, decoded=False)[0].data)
        for ((charts, numbering, v, quads, _, uv_of_vertex), (label, _, surface)), (r, d), times, vs in \
                zip(coded, results, ratios, against_old):
            line = _row(name, a.n_vertices, charts, numbering, label, v, quads, uv_of_vertex, surface, r, d,
                        float(np.median(times)), len(r0.data), renumbered[charts, numbering], kg0, diagonal)
            if vs:
                line += f" {float(np.median([t for t, _ in vs])):>10.3f} {vs[0][1]:>10.4f}"
            print(line, flush=True)

#: What the old tree's process runs: this module of its own checkout, one variant a line.
_OLD_WORKER = """
import sys
sys.path.insert(0, sys.argv[1] + "/benchmarks")
import assets as A
from famc.encoder.formats import read_animation
A._warm_up(int(sys.argv[2]))
print("ready", flush=True)
variants = {}
for line in sys.stdin:
    name, charts, seed, numbering, label, qp = line.split()
    key = (name, charts, seed, numbering)
    if key not in variants:
        a = read_animation(A.DATA / f"{name}.obj", A.DATA / f"{name}.pc2")
        variants = {key: A._variants(a.frames, a.faces, int(charts), int(seed), numbering)}
    v, _, cases, _ = variants[key]
    _, faces, surface = next(c for c in cases if c[0] == label)
    r, seconds, _ = A._coded(v.frames, faces, int(qp), surface)
    print(seconds, len(r.data), flush=True)
"""


class _OldTree:
    """A process of an older checkout (``root/.venv``) that encodes the variants it is sent,
    idle between them (so it does not load the machine while this process measures)."""

    def __init__(self, root: Path, qp: int) -> None:
        import subprocess
        self.process = subprocess.Popen([str(root / ".venv" / "bin" / "python"), "-c", _OLD_WORKER, str(root), str(qp)],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if self.process.stdout.readline().strip() != "ready":
            raise SystemExit(f"the old tree {root} did not start")

    def coded(self, name: str, charts: int, seed: int, numbering: str, label: str, qp: int) -> tuple[float, int]:
        """(encode CPU seconds, stream bytes) of the old tree's encode of this variant."""
        self.process.stdin.write(f"{name} {charts} {seed} {numbering} {label} {qp}\n")
        self.process.stdin.flush()
        seconds, size = self.process.stdout.readline().split()
        return float(seconds), int(size)


def _row(name: str, n_vertices: int, charts: int, numbering: str, label: str, v, quads, uv_of_vertex,
         surface, r: EncodeResult, d, time_x: float, bytes0: int, renum0: int, kg0: float,
         diagonal: float) -> str:
    """One printed row of :func:`main` (its columns: the module docstring)."""
    poly, uv_err, uv_bytes, mode = "-", "-", "-", "-"
    mesh = _mesh_payload(r.data)
    order = "trav" if mesh.vertex_order_flag else "out" if mesh.vertex_copies_flag else "-"
    form = "welded" if mesh.welded_faces_flag else "split" if mesh.vertex_copies_flag else "-"
    if surface is not None:
        got = d.surface.polygons.to_lists()
        poly = "same" if sorted(map(_cyclic, got)) == sorted(map(_cyclic, quads)) else "DIFF"
        mode = "diag" if mesh.polygon_diagonals_flag else "fans"
    if surface is not None and surface.texcoords is not None:
        uv_err = f"{_uv_error(d.surface, uv_of_vertex):.1e}"
        corners = sum(len(q) for q in quads)
        uv_bytes = f"{r.block_bits.get('corner_texcoords', 0) / 8 / corners:.3f}"
    return (f"{name:<13} {charts:>6} {numbering:<6} {n_vertices:>5} {v.frames.shape[1]:>5} {label:<6} "
            f"{_crack(d.frames, v.seam_pairs, diagonal):>6.0e} {time_x:>6.2f} "
            f"{len(r.data) / bytes0:>7.3f} {len(r.data) / renum0:>7.3f} {kg_error(v.frames, d.frames) / kg0:>6.3f} "
            f"{poly:>5} {mode:>5} {order:>5} {form:>6} {uv_err:>8} {uv_bytes:>6}")

if __name__ == "__main__":
    main()
