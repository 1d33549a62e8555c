"""How every conformance bitstream is produced (docs/conformance.md).

Each :class:`StreamSpec` names a small procedural animation of
:mod:`famc.encoder.samples`, an explicit :class:`EncoderConfig` and, for
features the encoder has no option for (reserved units to skip, CRCs on some
units only, a different transform precision in every segment, a mesh without
faces), a *build* step that assembles the stream from the encoder's payloads
with :func:`famc.bitstream.stream.build_stream` / :func:`serialize_stream`.
A spec without a sample names a builder of :mod:`famc.conformance.corners`,
which writes the payloads itself to reach the corners of the decoding process
that the encoder never produces (the mutation test,
:mod:`famc.conformance.mutations`, finds which).

To add a stream: append a :class:`StreamSpec` to :data:`SUITE` (its name says
what it tests; names are never reused), with a builder in :data:`BUILDERS` when
the encoder cannot make it; regenerate that stream alone (``--only NAME``) and
its row of docs/conformance.md; the committed streams stay as they are.

Regeneration is an explicit act: ``python -m famc.conformance --regenerate DIR``
(:func:`regenerate`); nothing here runs as a side effect of a test.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from famc.bitstream import process
from famc.bitstream.levels import LEVELS
from famc.bitstream.stream import parse_stream
from famc.bitstream.levels import Profile
from famc.bitstream.units import UnitType, serialize_stream, split_units
from famc.conformance.asset_streams import ASSET_BUILDERS
from famc.conformance.corners import CORNER_BUILDERS
from famc.conformance.output_hash import output_md5
from famc.encoder.config import EncoderConfig
from famc.encoder.samples import SampleAnimation, make_sample

#: File listing ``md5  name.famc`` of every stream's decoded output (md5sum format).
MD5_LIST = "md5.txt"
STREAM_SUFFIX = ".famc"
DESCRIPTION_SUFFIX = ".txt"


@dataclass(frozen=True)
class StreamSpec:
    """One conformance bitstream: its animation, its encoder configuration and how it is built."""
    name: str
    purpose: str
    features: tuple[str, ...]
    sample: str = ""                       # "": the builder writes the payloads itself
    sample_args: dict = field(default_factory=dict)
    config: EncoderConfig = EncoderConfig()
    first_frames: int | None = None        # keep only the first frames of the sample
    use_sample_labels: bool = True         # impose the sample's ground-truth partition
    fps: float | None = None
    build: str = "encode"                  # a key of BUILDERS

    def animation(self) -> SampleAnimation:
        s = make_sample(self.sample, **self.sample_args)
        if self.first_frames is not None:
            s = replace(s, frames=s.frames[: self.first_frames])
        return s

    def command(self) -> str:
        """The Python call that produces the stream (the runner's --regenerate runs it)."""
        if not self.sample:
            return (f"famc.conformance.corners.{self.build}(): every payload chosen directly and "
                    "written by the syntax writers of famc.bitstream (no encoder)")
        cfg = ", ".join(f"{f.name}={getattr(self.config, f.name)!r}"
                        for f in dataclasses.fields(EncoderConfig)
                        if getattr(self.config, f.name) != f.default)
        args = ", ".join(f"{k}={v!r}" for k, v in self.sample_args.items())
        frames = "" if self.first_frames is None else f"[:{self.first_frames}]"
        labels = ", labels=sample.labels" if self.use_sample_labels else ""
        fps = "" if self.fps is None else f", fps={self.fps!r}"
        build = "" if self.build == "encode" else f"; then the '{self.build}' build step of famc.conformance.generate"
        return (f"sample = make_sample({self.sample!r}{', ' + args if args else ''}); "
                f"encode_animation(sample.frames{frames}, sample.faces, EncoderConfig({cfg}){labels}{fps})"
                f"{build}")


# ----------------------------------------------------------------------------- builders

def _encode(spec: StreamSpec) -> bytes:
    from famc.encoder.pipeline import encode_animation
    s = spec.animation()
    labels = s.labels if spec.use_sample_labels else None
    return encode_animation(s.frames, s.faces, spec.config, fps=spec.fps, labels=labels).data


def _reserved_units(spec: StreamSpec) -> bytes:
    """The encoder's stream with reserved unit types (6.3) that a decoder must skip.

    One reserved unit goes after the sequence header, one between the mesh and
    the skinning model, one after every segment, and an empty one before the
    end; their types span 0x06..0x0E, 0x10..0x7F and 0x80..0xFF, their CRCs
    alternate present/absent and one payload imitates a sequence header.
    """
    units = split_units(_encode(spec))
    rng = np.random.default_rng(5)
    reserved = [0x06, 0x0E, 0x10, 0x7F, 0x80, 0xFF, 0x42, 0xC3]
    out: list[tuple[int, bytes, bool]] = []
    n = 0
    for unit in units:
        if unit.unit_type == UnitType.END_OF_STREAM:
            out.append((0x9A, b"", False))
        out.append((unit.unit_type, unit.payload, unit.crc_present))
        if unit.unit_type in (UnitType.SEQUENCE_HEADER, UnitType.MESH, UnitType.ANIMATION_SEGMENT):
            payload = units[0].payload if n == 0 else rng.integers(0, 256, 3 + 7 * n, dtype=np.uint8).tobytes()
            out.append((reserved[n % len(reserved)], payload, n % 2 == 0))
            n += 1
    return serialize_stream(out)


def _mixed_crc(spec: StreamSpec) -> bytes:
    """The encoder's stream with a CRC on every other unit only (6.3: a per-unit choice)."""
    units = split_units(_encode(spec))
    return serialize_stream([(u.unit_type, u.payload, i % 2 == 0) for i, u in enumerate(units)])


def _shift(values: np.ndarray, delta: int) -> np.ndarray:
    """Change a fixed-point precision by ``delta`` bits (arithmetic shift, floor when reducing)."""
    return values << delta if delta >= 0 else values >> -delta


def _at_precision(model, tq: np.ndarray, bl_from: int, bl: int, bt_from: int, bt: int):
    """The model and transforms re-expressed at ``transform_linear_bits`` bl and bt.

    When the normative process gives each part its own linear precision
    (``process.part_linear_bits``, 8.3), each part's entries shift by its own
    difference, and the model carries the new per-part precisions.
    """
    K = tq.shape[1]
    part_bits = getattr(process, "part_linear_bits", None)
    if part_bits is None:
        src, dst = np.full(K, bl_from), np.full(K, bl)
    else:
        labels = np.asarray(model.skin.labels, dtype=np.int64)
        src = part_bits(model.mesh.q1, labels, model.centroids, bl_from)
        dst = part_bits(model.mesh.q1, labels, model.centroids, bl)
    out = tq.copy()
    for k in range(K):
        out[:, k, :9] = _shift(tq[:, k, :9], int(dst[k] - src[k]))
    out[..., 9:] = _shift(tq[..., 9:], bt - bt_from)
    if hasattr(model, "linear_bits"):
        model = replace(model, linear_bits=dst)
    return model, out


def _assemble(model, payloads_and_recon, crc: bool, hashes: bool) -> bytes:
    """Units of a stream built segment by segment, with the encoder's hash units."""
    from famc.encoder.assembly import assemble_stream
    return assemble_stream(model, payloads_and_recon, crc=crc, hashes=hashes)[0]


def _segment_precisions(spec: StreamSpec) -> bytes:
    """Every segment with its own (transform_linear_bits, transform_translation_bits, residual_qstep).

    The transforms are fitted at the finest precision (bl 20, bt 8) and shifted
    down per segment, so segment s codes bl = s mod 21 and bt = s mod 9: the
    stream exercises every transform precision the syntax allows.
    """
    from famc.encoder.pipeline import build_model
    from famc.encoder.segment_coding import encode_segment
    s = spec.animation()
    cfg = replace(spec.config, linear_bits=20, translation_bits=8).resolved()
    model, tq, cfg = build_model(s.frames, s.faces, cfg, spec.fps, s.labels if spec.use_sample_labels else None)
    qsteps = [1, 3, 16, 40, 255, 1000, 65535]
    coded = []
    for index in range(model.ctx.seq.num_segments):
        bl, bt = index % 21, index % 9
        seg_model, tq_s = _at_precision(model, tq, 20, bl, 8, bt)
        seg_cfg = replace(cfg, linear_bits=bl, translation_bits=bt,
                          residual_qstep=qsteps[index % len(qsteps)])
        frames = slice(*seg_model.ctx.seq.segment_range(index))
        coded.append(encode_segment(seg_model, tq_s[frames], index, seg_cfg))
    return _assemble(model, coded, cfg.crc, cfg.hashes)


def _no_faces(spec: StreamSpec) -> bytes:
    """A stream of ``num_faces`` 0 (a point set; the encoder refuses such input, the syntax allows it)."""
    from famc.encoder.pipeline import build_model
    from famc.encoder.segment_coding import encode_segment
    s = spec.animation()
    faces = np.zeros((0, 3), dtype=np.int64)
    labels = s.labels if spec.use_sample_labels else np.zeros(s.frames.shape[1], dtype=np.int64)
    model, tq, cfg = build_model(s.frames, faces, spec.config.resolved(), spec.fps, labels)
    coded = [encode_segment(model, tq[slice(*model.ctx.seq.segment_range(i))], i, cfg)
             for i in range(model.ctx.seq.num_segments)]
    return _assemble(model, coded, cfg.crc, cfg.hashes)


BUILDERS: dict[str, Callable[[StreamSpec], bytes]] = {
    "encode": _encode,
    "reserved_units": _reserved_units,
    "mixed_crc": _mixed_crc,
    "segment_precisions": _segment_precisions,
    "no_faces": _no_faces,
    **{key: (lambda spec, fn=fn: fn()) for key, fn in CORNER_BUILDERS.items()},
    **ASSET_BUILDERS,
}


# ----------------------------------------------------------------------------- the suite

def _cfg(**kw: object) -> EncoderConfig:
    return EncoderConfig(**kw)


#: The conformance suite.  ``weight_bits`` takes every value 0..12 across the streams.
SUITE: tuple[StreamSpec, ...] = (
    StreamSpec("famc_c01_single_triangle", "smallest animation: one triangle, one part, one segment",
               ("single part (K = 1, part_labels empty)", "one segment (segment_frames = num_frames)",
                "weight_bits 0 inferred (one-hot)", "segment_frames clipped to num_frames"),
               "single_triangle", {"frames": 10}, _cfg(qp=30, segment_frames=16)),
    StreamSpec("famc_c02_rigid_segments", "rigid parts, several segments, the last one shorter",
               ("several parts", "3 segments, segment_frames 5 not dividing num_frames 12",
                "skinning with 2 influences", "weight_bits 8", "segment and animation hashes"),
               "rigid_parts", {"parts": 3, "resolution": 4, "frames": 12},
               _cfg(qp=30, segment_frames=5, weight_bits=8, max_influences=2)),
    StreamSpec("famc_c03_affine_influences", "affine parts blended with up to 4 influences",
               ("4 parts", "max_influences 4", "weight_bits 12 (largest)", "negative weights"),
               "affine_parts", {"parts": 4, "resolution": 5, "frames": 10},
               _cfg(qp=30, segment_frames=10, weight_bits=12, max_influences=4)),
    StreamSpec("famc_c04_one_hot_parts", "several parts without weights",
               ("4 parts", "weight_bits 0: vertex_influences absent, one-hot inferred",
                "max_influences 1", "segment_frames 4 (3 segments)"),
               "rigid_parts", {"parts": 4, "resolution": 4, "frames": 9},
               _cfg(qp=24, segment_frames=4, weight_bits=0, max_influences=3)),
    StreamSpec("famc_c05_single_frame", "an animation of a single frame",
               ("num_frames 1", "segment of 1 frame (DCT of length 1)", "mesh and first frame only"),
               "rigid_parts", {"parts": 2, "resolution": 4, "frames": 2}, _cfg(qp=36, segment_frames=64),
               first_frames=1, use_sample_labels=False),
    StreamSpec("famc_c06_components", "a model of several connected components, motion-segmented",
               ("several connected components", "encoder's motion-based segmentation",
                "weight_bits 4", "max_influences 2"),
               "components", {"pieces": 4, "groups": 2, "resolution": 3, "frames": 8},
               _cfg(qp=30, segment_frames=8, weight_bits=4, max_influences=2), use_sample_labels=False),
    StreamSpec("famc_c07_elastic_wave", "non-rigid motion, segmented by the encoder",
               ("no ground-truth parts", "weight_bits 2", "max_influences 3", "qp 36"),
               "elastic_wave", {"nx": 8, "ny": 4, "frames": 10},
               _cfg(qp=36, segment_frames=10, weight_bits=2, max_influences=3), use_sample_labels=False),
    StreamSpec("famc_c08_chain_frame_rate", "articulated chain with a frame rate",
               ("frame_rate_present_flag 1 (time_scale, num_units_in_frame)", "weight_bits 6",
                "max_influences 3", "2 segments of 6 frames"),
               "articulated_chain", {"segments": 3, "around": 6, "along": 9, "frames": 12},
               _cfg(qp=30, segment_frames=6, weight_bits=6, max_influences=3), fps=25.0),
    StreamSpec("famc_c09_no_crc_no_hash", "the same kind of stream without CRCs or hashes",
               ("unit_crc_present_flag 0 on every unit", "no decoded_hash unit", "weight_bits 1"),
               "rigid_parts", {"parts": 3, "resolution": 4, "frames": 8, "seed": 3},
               _cfg(qp=30, segment_frames=3, weight_bits=1, max_influences=2, crc=False, hashes=False)),
    StreamSpec("famc_c10_reserved_units", "reserved and private unit types that a decoder skips",
               ("reserved unit types skipped (6.3): 0x06 and 0x0E (of 0x06-0x0E) and 0x10 and 0x7F "
                "(of 0x10-0x7F), reserved for future versions; 0x9A (of 0x80-0xFF), private use",
                "reserved unit with an empty payload",
                "reserved units with and without CRC", "weight_bits 3"),
               "rigid_parts", {"parts": 2, "resolution": 4, "frames": 7, "seed": 1},
               _cfg(qp=30, segment_frames=4, weight_bits=3, max_influences=2), build="reserved_units"),
    StreamSpec("famc_c11_mixed_crc", "CRCs on some units only",
               ("unit_crc_present_flag 1 and 0 in one stream", "weight_bits 5", "max_influences 3"),
               "affine_parts", {"parts": 3, "resolution": 4, "frames": 8, "seed": 2},
               _cfg(qp=30, segment_frames=4, weight_bits=5, max_influences=3), build="mixed_crc"),
    StreamSpec("famc_c12_transform_precisions", "a different transform precision in every segment",
               ("segments of 1 frame", "transform_linear_bits 0..20", "transform_translation_bits 0..8",
                "residual_qstep 1..65535 (extremes included)", "weight_bits 7"),
               "rigid_parts", {"parts": 2, "resolution": 3, "frames": 21, "seed": 4},
               _cfg(qp=30, segment_frames=1, weight_bits=7, max_influences=2), build="segment_precisions"),
    StreamSpec("famc_c13_coarse_grid", "the coarsest first-frame grid and the lowest quality",
               ("position_bits 1 (smallest)", "qp 0", "weight_bits 9"),
               "affine_parts", {"parts": 2, "resolution": 4, "frames": 6, "seed": 5},
               _cfg(qp=0, segment_frames=6, position_bits=1, weight_bits=9, max_influences=2)),
    StreamSpec("famc_c14_fine_grid", "the finest grid and the highest quality",
               ("position_bits 18 (largest)", "qp 60", "large residual levels", "weight_bits 10"),
               "rigid_parts", {"parts": 2, "resolution": 4, "frames": 6, "seed": 6},
               _cfg(qp=60, segment_frames=6, position_bits=18, weight_bits=10, max_influences=2)),
    StreamSpec("famc_c15_no_faces", "a point set: num_faces 0",
               ("num_faces 0 (mesh_faces empty)", "no vertex neighbours (contexts without neighbours)",
                "single part"),
               "rigid_parts", {"parts": 2, "resolution": 3, "frames": 5, "seed": 7},
               _cfg(qp=30, segment_frames=5), use_sample_labels=False, build="no_faces"),
    StreamSpec("famc_c16_long_segment", "a longer DCT and a chain with many parts",
               ("segment of 40 frames", "5 parts", "weight_bits 11", "max_influences 3"),
               "articulated_chain", {"segments": 5, "around": 6, "along": 11, "frames": 40},
               _cfg(qp=30, segment_frames=40, weight_bits=11, max_influences=3)),
    # Streams written syntax element by syntax element (famc.conformance.corners).
    StreamSpec("famc_c17_mesh_corners", "the caps and orders of the face coder and degenerate faces",
               ("272-vertex grid: the vertex cache fills, a cache hit at index 255 (CACHE_SIZE 256)",
                "repeated faces: candidate walks cut by MAX_WALK 16, a degenerate face between the cut",
                "a vertex of degree 12: MAX_CANDIDATES 8 full, then an escape",
                "corner 2 found by the third of the four walks (order of the walks)",
                "degenerate faces: opp( ) and MEAN neighbours (8.1.2)"),
               build="mesh_corners"),
    StreamSpec("famc_c18_part_corners", "part labels, influences and the part tree at their corners",
               ("16 parts; vertices with 10 distinct neighbour labels (part_label_rank 7, escape)",
                "part_label_prev_flag for a label beyond R(v)[7]; without decoded neighbours",
                "the influence cap reached with candidates left; a weight of 20 at weight_bits 2",
                "a negative weight mean (Floor); same-part neighbours decoded later",
                "part tree: counts of repeated faces, a tie, a most-connected parent above the lowest",
                "parent_innovation_weight 1 / 2 / 1: every part below the root predicted from its "
                "parent's innovation"),
               build="part_corners"),
    StreamSpec("famc_c19_residual_corners", "residual levels at every context branch and transforms at "
               "their range limits",
               ("open grid (edges in one or two faces); levels up to 3000, both signs",
                "every band class; a band whose only significant vertex is the last; a zero band "
                "between significant ones; z alone significant",
                "transform_linear_bits 2: linear entries of +-31 and beyond +-16",
                "translations of +-(2^20 - 1) grid steps: negative positions",
                "parent_innovation_weight 2 / 1 / 2 with transform_pred_mode 1 / 0 / 0 (segment 0)"),
               build="residual_corners"),
    StreamSpec("famc_c20_asset_seams", "an exporter's asset: UV seams, quads, texture coordinates, materials",
               ("Asset profile (profile_idc 2), all four mesh flags",
                "vertex_copies( ): seam copies found by boundary-loop candidates, open-list and "
                "explicit sources; copies decode bit-identical",
                "vertex_order_flag 1: the coded vertices in the traversal order of the welded "
                "polygon edges (8.1.5.1)",
                "polygon_diagonals( ): quads and triangles as a free triangulation in the encoder's "
                "order and rotation, joined by diagonal_flag",
                "corner_texcoords( ) on a 2^-13 grid; face_materials( ) with faces of no material "
                "and a non-ASCII name"),
               "elastic_wave", {}, _cfg(qp=30, segment_frames=16), use_sample_labels=False,
               build="asset_seams"),
    StreamSpec("famc_c21_asset_lossless", "small UV charts, lossless texture coordinates, the input's "
               "polygon order",
               ("vertex_copies( ) with many seams (Vout well above num_vertices)",
                "vertex_order_flag 0: the coded vertices in output order",
                "corner_texcoords( ) lossless: binary32 keys, texcoord_bits 32",
                "polygons in the input's order and first corners (keep_face_order), as "
                "face_fan_flag fans"),
               "articulated_chain", {"along": 13, "frames": 8},
               _cfg(qp=18, segment_frames=8, keep_face_order=True, texcoord_precision=0.0,
                    vertex_order=False),
               use_sample_labels=False, build="asset_lossless"),
    StreamSpec("famc_c22_asset_shared_uvs", "texture coordinate entries shared between vertices",
               ("corner_texcoords( ) with merged entries: tc_new_flag 0 and tc_old_delta, a corner "
                "using an entry another vertex allocated before",),
               "articulated_chain", {"along": 7, "frames": 4},
               _cfg(qp=18, segment_frames=4), use_sample_labels=False, build="asset_shared_uvs"),
    StreamSpec("famc_c23_asset_welded", "faces coded over the welded vertices plus each corner's copy",
               ("welded_faces_flag 1: welded_vertex_copies( ) (copy_near_idx of the previous vertex's "
                "group, of the latest head, escapes to copy_src_head_idx), mesh_faces( ) over the "
                "welded vertices, corner_copies( ) (predicted members of every rule, ranks among 2 and more)",
                "split vertices numbered vertex by vertex (as Blender's glTF exporter writes them)",
                "polygons as face_fan_flag fans: corners inferred in corner_copies( ); texture "
                "coordinates and materials over the rebuilt output triangles"),
               "elastic_wave", {}, _cfg(qp=30, segment_frames=16, welded_choice="fans"),
               use_sample_labels=False, build="asset_welded"),
    StreamSpec("famc_c24_asset_welded_diagonals", "the welded form with polygon diagonals and the "
               "traversal vertex order",
               ("welded_faces_flag 1 with polygon_diagonals_flag 1: mesh_faces( ) over the welded "
                "vertices as a free triangulation, corner_copies( ) without fans, polygon_diagonals( ) "
                "over the rebuilt output triangles",
                "welded_faces_flag 1 with vertex_order_flag 1: the coded vertices in the traversal "
                "order of the polygons decoded after corner_copies( ) and polygon_diagonals( )",
                "split vertices numbered vertex by vertex, the welded vertices in a scrambled order"),
               "elastic_wave", {}, _cfg(qp=30, segment_frames=16), use_sample_labels=False,
               build="asset_welded_diagonals"),
    StreamSpec("famc_c25_asset_seam_edges", "the welded form's seams coded once, as edge flags",
               ("seam_edges_flag 1: mesh_faces( ) over the welded vertices, then seam_edges( ): a "
                "seam_flag per interior edge in every end state, the wedges of each welded vertex, "
                "wedge_swap_flag in each swapCtx, wedge_member_idx where three charts or more meet, "
                "wedge_members_flag 0 (the escape) where one chart meets a vertex twice",
                "split vertices numbered vertex by vertex, every copy right after its vertex: the "
                "grouping implied",
                "polygons joined by polygon_diagonals( ) over the output triangles seam_edges( ) rebuilt"),
               "elastic_wave", {}, _cfg(qp=30, segment_frames=16), use_sample_labels=False,
               build="asset_seam_edges"),
)


def spec_by_name(name: str) -> StreamSpec:
    for spec in SUITE:
        if spec.name == name:
            return spec
    raise KeyError(name)


def build(spec: StreamSpec) -> bytes:
    """The bytes of the conformance bitstream ``spec``."""
    return BUILDERS[spec.build](spec)


def describe(spec: StreamSpec, data: bytes, md5: str) -> str:
    """The description file of a stream (MPEG/JVET conformance style)."""
    parsed = parse_stream(data)
    seq = parsed.sequence_header
    skin = parsed.of_type(UnitType.SKINNING_MODEL)[0]
    level = LEVELS[seq.level_idc]
    lines = [
        f"Bitstream file name: {spec.name}{STREAM_SUFFIX}",
        f"Purpose: {spec.purpose}",
        "Specification: docs/bitstream.md, famc bitstream version 1",
        f"Profile: {Profile(seq.profile_idc).name.title()} (profile_idc {seq.profile_idc})",
        f"Level: {level.level_idc / 10:.1f} (level_idc {seq.level_idc})",
        f"Size: {len(data)} bytes, {len(parsed.units)} units",
        f"Animation: {seq.num_frames} frames, {seq.num_vertices} vertices, {seq.num_faces} faces, "
        f"{skin.num_parts} parts, segment_frames {seq.segment_frames} ({seq.num_segments} segments), "
        f"weight_bits {skin.weight_bits}, max_influences {skin.max_influences}",
        *_asset_lines(parsed, seq),
        "Features exercised:",
        *(f"  - {f}" for f in spec.features),
        f"Produced by: {spec.command()}",
        f"Regenerate: python -m famc.conformance --regenerate DIR --only {spec.name}",
        f"MD5 of the decoded output (binary32 little endian, frame, vertex, x y z"
        f"{'; then the surface, docs/conformance.md' if seq.profile_idc == Profile.ASSET else ''}): {md5}",
    ]
    return "\n".join(lines) + "\n"


def _asset_lines(parsed, seq) -> list[str]:
    """The description's line on an Asset-profile stream's output side (none for Main)."""
    if seq.profile_idc != Profile.ASSET:
        return []
    mesh = parsed.of_type(UnitType.MESH)[0]
    surface = mesh.surface()
    polygons = mesh.polygons.count
    parts = [f"{mesh.output_vertices} output vertices ({mesh.output_vertices - seq.num_vertices} copies)",
             f"{polygons} polygons"]
    if surface is not None and surface.texcoords is not None:
        mode = "lossless" if mesh.texcoord_header.texcoord_lossless_flag else "grid"
        parts.append(f"{surface.texcoords.shape[0]} texture coordinates ({mode})")
    if surface is not None and surface.face_materials is not None:
        parts.append(f"{len(surface.materials)} materials")
    return ["Output: " + ", ".join(parts)]


def regenerate(directory: str | Path, only: list[str] | None = None) -> list[Path]:
    """Write every stream of :data:`SUITE` (or those named in ``only``), its description and
    the MD5 list into ``directory``; returns the stream paths.  The MD5 is that of the
    reference decoder's output, checked against the encoder's reconstruction."""
    from famc.decoder import decode
    from famc.bitstream.fileio import atomic_write
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    md5s = read_md5_list(directory) if only else {}
    written = []
    for spec in SUITE:
        if only and spec.name not in only:
            continue
        data = build(spec)
        decoded = decode(data)
        md5 = output_md5(decoded.frames, decoded.surface)
        path = directory / f"{spec.name}{STREAM_SUFFIX}"
        with atomic_write(path) as f:
            f.write(data)
        with atomic_write(directory / f"{spec.name}{DESCRIPTION_SUFFIX}") as f:
            f.write(describe(spec, data, md5).encode())
        md5s[path.name] = md5
        written.append(path)
    with atomic_write(directory / MD5_LIST) as f:
        f.write("".join(f"{md5}  {name}\n" for name, md5 in sorted(md5s.items())).encode())
    return written


def read_md5_list(directory: str | Path) -> dict[str, str]:
    """``{file name: md5}`` from a directory's md5 list (md5sum format); empty when absent."""
    path = Path(directory) / MD5_LIST
    if not path.is_file():
        return {}
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            md5, _, name = line.partition(" ")
            out[name.strip().lstrip("*")] = md5.lower()
    return out


__all__ = ["BUILDERS", "MD5_LIST", "SUITE", "StreamSpec", "build", "describe", "read_md5_list",
           "regenerate", "spec_by_name"]
