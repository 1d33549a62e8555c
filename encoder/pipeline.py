"""The encoder: animation in, famc stream out, in closed loop with the normative process.

Stages (each a function below): quantise the first frame onto the grid;
segment the motion (paper §3); fit the per-part transforms in grid units and
quantise them; fit and quantise the skinning weights (eq. 6-8) against the
*quantised* transforms; then per segment, predict with the normative process,
transform and quantise the residual, and reconstruct exactly as the decoder
will.  Every prediction is made from what the decoder will have.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Iterable, Iterator

import numpy as np

from famc.bitstream import process
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.levels import Profile
from famc.bitstream.surface import Surface
from famc.bitstream.payloads import AnimationSegmentPayload, MeshPayload, SkinningModelPayload
from famc.bitstream.stream import DecodingContext
from famc.bitstream.units import UnitType
from famc.encoder import parallel, transform_rdo, transforms
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import validate_animation, validate_source
from famc.encoder.framesource import (ColumnFrames, FrameSource, GridFrames, as_source, is_source,
                                     release_freed_memory)
from famc.encoder.assembly import assemble_stream
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.layout import Layout, plan
from famc.encoder.levels import level_for
from famc.encoder.mesh_order import order_faces
from famc.encoder.part_order import part_order, renumbered
from famc.encoder.progress import Progress, as_progress
from famc.encoder.representable import Grid, check_reach, check_reconstruction
from famc.encoder.segment_coding import local_segments
from famc.encoder.skinning_quant import quantise_skinning
from famc.encoder.stream_check import SegmentCheck


@dataclass
class EncodeResult:
    """The stream and what the encoder knows about it."""
    data: bytes
    config: EncoderConfig
    num_parts: int
    unit_bytes: dict[str, int] = field(default_factory=dict)
    block_bits: dict[str, int] = field(default_factory=dict)   # bits of each bulk CABAC structure
    reconstruction: np.ndarray | None = None      # (F, V, 3) float32, equal to the decoder's output
    md5: str = ""
    #: Largest vertex error of the reconstruction, relative to the first frame's bbox
    #: diagonal, and where it is (1-based frame, vertex).
    max_error: tuple[float, int, int] | None = None
    geometry: Grid | None = None                  # the grid the error is checked on
    #: (KG error %, RMSE relative to the diagonal) of a streamed encode, measured segment by
    #: segment (its reconstruction is not kept); None: measured from ``reconstruction``.
    distortion: tuple[float, float] | None = None

    @property
    def mesh_bytes(self) -> int:
        """Bytes of the first frame and connectivity (left out of the FAMC literature's rates)."""
        return self.unit_bytes.get("MESH", 0)


@dataclass
class _Model:
    """The decoded-side state the encoder shares with the decoder."""
    ctx: DecodingContext
    mesh: MeshPayload
    skin: SkinningModelPayload
    centroids: np.ndarray
    grid: FrameSource         # (F, V, 3) float64 input positions in grid units, read by blocks
    transforms: np.ndarray    # (F, K, 12) float64 fitted transforms, before quantisation
    geometry: Grid            # the grid and the residual step, for the range checks
    layout: Layout | None = None   # the output side of an Asset-profile stream (else output = coded)
    #: Segments coded before the segment coder runs (the vertex-order price's first segment,
    #: encoder.vertex_order_choice): ``{(index, linear_bits): (cfg, payload, reconstruction)}``.
    primed: dict = field(default_factory=dict, repr=False)
    #: Payloads serialised before the stream is assembled (the vertex-order price,
    #: encoder.vertex_order_choice.payload_bits): ``{unit type: (payload, body, block bits)}``,
    #: taken by assemble_stream where the model still holds that very payload.
    written: dict = field(default_factory=dict, repr=False)
    #: The translations' RD choice of the last segments quantised, shared by their precisions
    #: (encoder.segment_coding.quantised_transforms): ``{key: (columns, weight)}``.
    translations: dict = field(default_factory=dict, repr=False)

    @cached_property
    def sensitivity(self) -> np.ndarray:
        """(K, 12) squared grid error of one unit of each transform entry at bl = bt = 0."""
        skin = self.skin
        return transform_rdo.sensitivities(self.mesh.q1, self.centroids, skin.influences,
                                           skin.weights, skin.weight_bits, 0, 0)


#: ``(model, cfg) -> the segments (payload, reconstruction) in order``: how an encode codes them.
SegmentCoder = Callable[[_Model, EncoderConfig], Iterable[tuple[AnimationSegmentPayload, np.ndarray]]]


def _sequence_header(F: int, V: int, T: int, cfg: EncoderConfig, K: int, fps: float | None,
                     layout: Layout | None = None) -> SequenceHeader:
    seg = min(cfg.segment_frames, F)
    level = level_for(V, T, F, K, cfg.max_influences, seg)
    if layout is not None:      # the output vertices must fit the level too (7.2.1)
        level = max(level, level_for(layout.num_output_vertices, T, F), key=lambda lv: lv.level_idc)
    seq = SequenceHeader(level_idc=level.level_idc, num_vertices=V, num_faces=T, num_frames=F,
                         segment_frames=seg,
                         profile_idc=int(Profile.ASSET if layout is not None else Profile.MAIN))
    if fps:
        seq.frame_rate_present_flag, seq.time_scale, seq.num_units_in_frame = True, round(fps * 1000), 1000
    return seq


def recorded_frame_rate(fps: float | None) -> float | None:
    """The frame rate :func:`_sequence_header` records for ``fps`` (milli-frame precision), or None."""
    return round(fps * 1000) / 1000 if fps else None


#: Most vertex-frames (V · F) the segmentation works on.  Its statistics and error table
#: hold about 120 bytes per vertex-frame (230 MB here), so a longer animation is segmented
#: on SEGMENTATION_VERTEX_FRAMES / V frames evenly spaced over it, the first included;
#: the transforms, weights and residuals still use every frame.  Every test animation
#: (at most 1.4 M vertex-frames) is segmented on all its frames.
SEGMENTATION_VERTEX_FRAMES = 2_000_000


def segmentation_frames(F: int, V: int) -> np.ndarray:
    """The frames the segmentation sees: all, or an even subset of SEGMENTATION_VERTEX_FRAMES / V."""
    n = max(2, SEGMENTATION_VERTEX_FRAMES // max(V, 1))
    if F <= n:
        return np.arange(F)
    return np.unique(np.round(np.linspace(0, F - 1, n)).astype(np.int64))


def _segmentation(frames: FrameSource, faces: np.ndarray, cfg: EncoderConfig) -> tuple[np.ndarray, int]:
    """Labels and part count; one part when there is no motion to segment (F = 1)."""
    F, V = frames.shape[:2]
    if F < 2 or V < 2:
        return np.zeros(V, dtype=np.int64), 1
    from famc.encoder.segmentation import segment
    chosen = segmentation_frames(F, V)
    seen = frames.materialise() if chosen.size == F else frames.take_frames(chosen)
    seg = segment(seen, faces, cfg.max_error, criterion=cfg.criterion)
    return seg.labels.astype(np.int64), seg.num_parts


def _segmentation_faces(faces: np.ndarray, layout: Layout | None) -> np.ndarray:
    """The triangles the segmentation's graph is built from: ``faces``, or for polygons their
    edges and every quad's two diagonals (:func:`famc.encoder.triangulate.neighbourhood_triangles`:
    not the diagonals coded, whose every change moved the part count)."""
    if layout is None or not layout.has_polygons:
        return faces
    from famc.encoder.triangulate import neighbourhood_triangles
    return layout.welded(neighbourhood_triangles(layout.surface.polygons))


def _given_partition(labels: np.ndarray, V: int) -> tuple[np.ndarray, int]:
    """A caller's partition, renumbered 0..K-1 in order of first appearance."""
    from famc.encoder.errors import InputError
    labels = np.asarray(labels)
    if labels.shape != (V,) or not np.issubdtype(labels.dtype, np.integer):
        raise InputError(f"labels must be {V} integers, one part per vertex; got shape {labels.shape}")
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    return rank[inverse].astype(np.int64), int(first.size)


def _homogeneous_transforms(tq: np.ndarray, centroids: np.ndarray, bl: int, bt: int) -> np.ndarray:
    """Dequantised transforms as (K, F, 3, 4) matrices acting on homogeneous q1 (for the weight fit)."""
    L = tq[..., :9].reshape(*tq.shape[:2], 3, 3) / float(1 << bl)
    T = tq[..., 9:12] / float(1 << bt)
    offset = T - np.einsum("fkij,kj->fki", L, centroids.astype(np.float64))
    return np.concatenate([L, offset[..., None]], axis=3).transpose(1, 0, 2, 3)


def build_model(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, fps: float | None,
                labels: np.ndarray | None = None, layout: Layout | None = None,
                progress: Progress | None = None) -> tuple[_Model, np.ndarray, EncoderConfig]:
    """Grid, segmentation, quantised transforms for every frame, and the coded skinning model.

    ``frames`` (F, V, 3) are the coded vertices' and ``faces`` triangles over them;
    an Asset-profile ``layout`` gives the output side (its polygons are what the
    faces are coded from; ``faces`` is then ignored).  ``labels`` replaces the
    motion-based segmentation by a given partition (e.g. k-means of the
    trajectories, to measure what the paper's segmentation buys).  ``progress``
    shows the stages (mesh, segmentation, transforms, skinning weights).
    """
    bar = progress or Progress()
    bar.stage("model", 4, "stage", step="mesh")
    frames = as_source(frames)      # every stage reads the frames through it, a block at a time
    F, V, _ = frames.shape
    if layout is None:
        # The order the decoder sees, chosen beside the segmentation with --jobs: the
        # segmentation reads the faces only as canonical_faces (each rotated to its smallest
        # id, then sorted) and its walk only their edges, so the input order gives it the
        # same labels as the coded one (tests/test_parallel.py).
        ordering = parallel.alongside(order_faces, faces, V, keep_order=cfg.keep_face_order)
        asset = {}
    else:
        # Likewise the form of the polygons: the segmentation's graph is the welded input
        # triangles' edges, which every form codes, or the polygons' neighbourhoods.
        from famc.encoder.asset_mesh import coded_surface
        ordering = parallel.alongside(coded_surface, layout, cfg)
        faces = layout.welded(layout.surface.polygons.fans()[0])
    first = frames[0]
    origin_bits, step_bits, q1 = quantise_first_frame(first, cfg.position_bits)
    origin = np.array([process.float32_from_bits(b) for b in origin_bits])
    step = process.float32_from_bits(step_bits)
    grid = GridFrames(frames, origin, step)
    diagonal = float(np.linalg.norm(first.max(axis=0) - first.min(axis=0)))
    qstep_given = cfg.residual_qstep is not None
    cfg = cfg.resolved(diagonal_steps=max(diagonal / step, 1.0))
    geometry = Grid(origin, step, diagonal if diagonal > 0 else step, cfg.qp, cfg.residual_qstep,
                    qstep_given, cfg.weld_tolerance if layout is not None and layout.has_copies else 0.0)
    bar.advance(step="segmentation")
    # The reach check reads every frame; with --jobs it runs beside the segmentation,
    # which does not need it (its refusal is raised after it, the same message).
    with ordering as ordered, \
            parallel.alongside(check_reach, grid, q1, geometry, min(cfg.segment_frames, F)):
        if labels is None:
            labels, K = _segmentation(frames, _segmentation_faces(faces, layout), cfg)
        else:
            labels, K = _given_partition(labels, V)
    if layout is None:
        faces = output_faces = ordered.value
    else:
        output_faces, asset = ordered.value
        faces = layout.welded(output_faces)       # what every later structure works on
    release_freed_memory()          # each stage's temporaries leave the resident set with it
    bar.advance(step=f"transform fits, {K} parts")
    centroids = process.part_centroids(q1, labels, K)
    A = transforms.fit_part_transforms(grid, q1, labels, K, centroids)
    tq = transforms.quantise_transforms(A, cfg.linear_bits, cfg.translation_bits)
    # The part tree follows the numbering, which is free (encoder/part_order.py).
    order = part_order(faces, labels, K, tq, process.identity_transforms(centroids, cfg.linear_bits,
                                                                         cfg.translation_bits), centroids)
    labels, centroids, A, tq = renumbered(labels, order), centroids[order], A[:, order], tq[:, order]
    seq = _sequence_header(F, V, len(faces), cfg, K, fps, layout)
    ctx = DecodingContext()
    ctx.remember(UnitType.SEQUENCE_HEADER, seq)
    mesh = MeshPayload(ctx=ctx, origin=list(origin_bits), step=step_bits,
                       position_bits=cfg.position_bits, faces=output_faces, q1=q1, **asset)
    ctx.remember(UnitType.MESH, mesh)
    if layout is not None and not np.array_equal(mesh.coded_of_output, layout.coded_index):
        # The coded order was planned from the input polygons (8.1.5.1 depends on their
        # edges only); the decoder derives it from the coded ones, which must agree.
        raise AssertionError("the coded vertex order differs from the one the decoder derives")
    release_freed_memory()
    bar.advance(step="skinning weights")
    skin = _skinning(grid, q1, faces, labels, K, tq, centroids, cfg, ctx)
    release_freed_memory()
    ctx.remember(UnitType.SKINNING_MODEL, skin)
    if cfg.refit_transforms and K > 1 and skin.weight_bits > 0:
        A = transforms.refit_for_skinning(grid, q1, centroids, skin.influences, skin.weights,
                                          skin.weight_bits, A)
    release_freed_memory()
    bar.advance()
    return _Model(ctx, mesh, skin, centroids, grid, A, geometry, layout), tq, cfg


def _skinning(grid, q1, faces, labels, K, tq, centroids, cfg, ctx) -> SkinningModelPayload:
    """Fit the weights of eq. 7 against the quantised transforms, then quantise them."""
    from famc.encoder import skinning
    if cfg.weight_bits == 0 or K == 1:
        fields_ = quantise_skinning(labels, K, faces, None, None, 0, 1)
    else:
        H = _homogeneous_transforms(tq, centroids, cfg.linear_bits, cfg.translation_bits)
        X1 = q1.astype(np.float64)
        sets = skinning.influence_sets(faces, labels, K)
        sets = skinning.prune_influences(grid, X1, H, sets, keep=2 * (cfg.max_influences - 1))
        idx, valid, w = skinning.sparsify(grid, X1, H, sets, cfg.max_influences,
                                          min_gain=0.1 * cfg.max_error)
        w = np.where(valid, w, 0.0)
        fields_ = quantise_skinning(labels, K, faces, w, np.where(valid, idx, -1),
                                    cfg.weight_bits, cfg.max_influences)
    return SkinningModelPayload(ctx=ctx, **fields_)


def _asset_layout(frames: np.ndarray, faces: np.ndarray, surface: Surface | None,
                  cfg: EncoderConfig) -> Layout | None:
    """The Asset-profile layout of the input, or None when Main codes it as it is."""
    from famc.encoder.config import check
    from famc.encoder.errors import InputError
    check(cfg)                  # weld options are read before the rest is resolved
    if surface is not None:
        tris = surface.polygons.fans()[0]
        if tris.shape != faces.shape or not np.array_equal(tris, faces):
            raise InputError("faces must be the fan triangles of surface.polygons "
                             "(famc.bitstream.surface.Polygons.fans)")
    layout = plan(frames, faces, surface, cfg.weld, cfg.weld_tolerance, cfg.vertex_order)
    return layout if layout.needs_asset_profile else None


def _coded_labels(labels: np.ndarray | None, layout: Layout | None) -> np.ndarray | None:
    """A caller's partition of the output vertices as one of the coded vertices."""
    if labels is None or layout is None:
        return labels
    labels = np.asarray(labels)
    if labels.shape != (layout.num_output_vertices,):
        from famc.encoder.errors import InputError
        raise InputError(f"labels must be {layout.num_output_vertices} integers, one part per vertex; "
                         f"got shape {labels.shape}")
    return labels[layout.kept]


def encode_animation(frames: np.ndarray | FrameSource, faces: np.ndarray, cfg: EncoderConfig | None = None,
                     *, fps: float | None = None, progress: bool | Progress = False,
                     labels: np.ndarray | None = None, surface: Surface | None = None,
                     segment_coder: SegmentCoder | None = None,
                     on_segment: Callable[[int, np.ndarray], None] | None = None,
                     model_builder: Callable[..., tuple[_Model, np.ndarray, EncoderConfig]] | None = None
                     ) -> EncodeResult:
    """Encode ``frames`` (F, V, 3) over ``faces`` (T, 3) into a famc stream.

    ``surface`` gives the asset's polygons (``faces`` are then their fan
    triangles), texture coordinates and materials.  Vertices that coincide in
    every frame are coded once (``cfg.weld``, ``cfg.weld_tolerance``); either
    makes the stream Asset profile.  ``labels`` (V,) imposes a partition
    instead of the motion-based segmentation.  At ``cfg.effort`` ≥ 1 the
    segmentation bound and the quantisers are first chosen per sequence
    (:mod:`famc.encoder.rdsearch`), on the coded vertices.  ``progress``
    (true, or a :class:`~famc.encoder.progress.Progress` shared with the
    caller's loops) reports the stages on a terminal.

    ``frames`` may be a :class:`~famc.encoder.framesource.FrameSource` (a point
    cache on disk, :func:`famc.encoder.formats.open_animation`): the encode then
    streams, reading the frames a block at a time, and returns the same stream
    without keeping the reconstruction (``reconstruction`` None; the error
    check and the distortion are accumulated segment by segment).  ``effort``
    ≥ 1 reads every frame into memory first.

    ``segment_coder(model, cfg)`` codes the segments once the model is built
    (default :func:`local_segments`; famc-batch's split codes them on Dask workers,
    :mod:`famc.encoder.batch.split`): it must yield every segment's ``best_segment``.

    ``on_segment(first frame, positions)`` receives the reconstruction (the
    decoder's output, (n, V, 3) float32 per segment) in frame order, e.g. to
    write it to a file as it comes (``famc-encode -o``); the encode then keeps
    none of it (``reconstruction`` None), whatever ``frames`` is.

    ``model_builder`` replaces :func:`build_model` (same arguments and result): the rate
    control's :class:`~famc.encoder.rc_models.ModelCache` hands back a model already built
    for another residual step, which changes no part of it (the stream is the same).
    """
    cfg = cfg or EncoderConfig()
    if is_source(frames) and cfg.effort > 0:
        frames = frames.materialise()       # the parameter search codes trials on arrays
    streaming = is_source(frames)
    if streaming:
        faces = validate_source(frames, faces)     # a block at a time
    else:
        frames, faces = validate_animation(frames, faces)
        if on_segment is not None and cfg.effort == 0:
            frames, streaming = as_source(frames), True    # checked a segment at a time, not kept
    level_for(frames.shape[1], len(faces), len(frames))   # the smallest level it needs: refused before any modelling
    layout = _asset_layout(frames, faces, surface, cfg)
    coded_frames, coded_faces = frames, faces
    if layout is not None:
        coded_frames = ColumnFrames(frames, layout.kept) if streaming else frames[:, layout.kept]
        coded_faces = layout.welded(faces)
    labels = _coded_labels(labels, layout)
    # The bar is closed whatever happens: a refusal's one-line message must not follow half a bar.
    with parallel.using(parallel.resolve_jobs(cfg.jobs)), as_progress(progress) as bar:
        if cfg.effort > 0:
            from famc.encoder.rdsearch import search
            choice = search(coded_frames, coded_faces, cfg, fps=fps, labels=labels, progress=bar)
            if choice.result is not None and layout is None:   # the winner already covered every frame
                return _handed_over(verified(choice.result, frames), frames, on_segment)
            cfg, labels = choice.config, choice.labels
        elif cfg.grid_trial:
            from famc.encoder.grid_rule import choose_grid
            cfg, labels = choose_grid(coded_frames, coded_faces, cfg, fps, labels)
        cfg = cfg.resolved()
        build = model_builder or build_model
        if layout is not None and layout.ordered:     # vertex_order_flag by price (vertex_order_choice.py)
            from famc.encoder.vertex_order_choice import choose
            model, tq, cfg, layout = choose(
                lambda fr, fa, lab, lay, c=cfg: build(fr, fa, c, fps, lab, lay, progress=bar),
                layout, labels, lambda lay: ColumnFrames(frames, lay.kept) if streaming else frames[:, lay.kept])
        else:
            model, tq, cfg = build(coded_frames, coded_faces, cfg, fps, labels, layout, progress=bar)
        seq = model.ctx.seq
        bar.stage("coding segments", seq.num_segments, "segment")
        check = SegmentCheck(frames, model.geometry) if streaming else None

        def coded() -> Iterator[tuple[AnimationSegmentPayload, np.ndarray]]:
            for segment in (segment_coder or local_segments)(model, cfg):
                yield segment
                model.primed.clear()    # segment 0 is coded (a worker's copy took it, with --jobs)
                release_freed_memory()
                bar.advance()
        data, recon, digest, sizes, blocks = assemble_stream(
            model, coded(), crc=cfg.crc, hashes=cfg.hashes,
            on_segment=None if check is None else _both(check.add, on_segment))
    result = EncodeResult(data, cfg, model.skin.num_parts, sizes, blocks, recon, digest,
                          geometry=model.geometry)
    if check is None:
        return _handed_over(verified(result, frames), frames, on_segment)
    result.max_error, result.distortion = check.verdict(), check.distortion()
    return result


def _both(check: Callable[[int, np.ndarray], None],
          more: Callable[[int, np.ndarray], None] | None) -> Callable[[int, np.ndarray], None]:
    """``check``, then the caller's ``more``: a segment is handed over once it is checked."""
    if more is None:
        return check

    def both(first: int, positions: np.ndarray) -> None:
        check(first, positions)
        more(first, positions)
    return both


def _handed_over(result: EncodeResult, frames: np.ndarray,
                 on_segment: Callable[[int, np.ndarray], None] | None) -> EncodeResult:
    """An in-memory ``result`` whose reconstruction goes to ``on_segment`` segment by segment
    (the parameter search's winner, coded on arrays), then is dropped, its distortion against
    ``frames`` measured first (as a streamed encode reports it)."""
    if on_segment is None:
        return result
    from famc.encoder.metrics import compare
    m = compare(frames, result.reconstruction)
    result.distortion = (m["kg_error"], m["rmse_rel"])
    seq = stream_sequence(result.data)
    for index in range(seq.num_segments):
        first, end = seq.segment_range(index)
        on_segment(first, result.reconstruction[first:end])
    result.reconstruction = None
    return result


def stream_sequence(data: bytes) -> SequenceHeader:
    """The sequence header of a famc stream (its first unit)."""
    from famc.bitstream.stream import parse_payload
    from famc.bitstream.units import split_units
    units = split_units(data)
    return parse_payload(data, units[0], DecodingContext())[0]


def verified(result: EncodeResult, frames: np.ndarray) -> EncodeResult:
    """``result`` with its largest vertex error measured against the input ``frames``.

    Raises :class:`~famc.encoder.representable.UnrepresentableError` when the
    reconstruction (the decoder's output) is farther from the input than the
    quality setting explains: famc never returns a wrong animation as success.
    """
    result.max_error = check_reconstruction(frames, result.reconstruction, result.geometry)
    return result
