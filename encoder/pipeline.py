"""The encoder: animation in, famc stream out, in closed loop with the normative process.

Stages (each a function below): quantise the first frame onto the grid;
segment the motion (paper §3); fit the per-part transforms in grid units and
quantise them; fit and quantise the skinning weights (eq. 6-8) against the
*quantised* transforms; then per segment, predict with the normative process,
transform and quantise the residual, and reconstruct exactly as the decoder
will.  Every prediction is made from what the decoder will have.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Generator, Iterable, Iterator, TypeVar

import numpy as np

from famc.bitstream import process
from famc.bitstream.headers import DecodedHash, EndOfStream, HashScope, SequenceHeader, decoded_md5
from famc.bitstream.levels import Profile
from famc.bitstream.limits import MAX_LINEAR_BITS
from famc.bitstream.surface import Surface
from famc.bitstream.payloads import AnimationSegmentPayload, MeshPayload, SkinningModelPayload
from famc.bitstream.stream import DecodingContext, build_stream
from famc.bitstream.transform_coding import part_parents
from famc.bitstream.units import UnitType
from famc.encoder import parallel, residuals, transform_rdo, transforms
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import validate_animation, validate_source
from famc.encoder.framesource import (ColumnFrames, FrameSource, GridFrames, as_source, is_source,
                                     release_freed_memory)
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.layout import Layout, plan
from famc.encoder.levels import level_for
from famc.encoder.mesh_order import order_faces
from famc.encoder.part_order import part_order, renumbered
from famc.encoder.progress import Progress, as_progress
from famc.encoder.representable import (Grid, check_coefficients, check_levels, check_reach,
                                        check_reconstruction)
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

    @cached_property
    def sensitivity(self) -> np.ndarray:
        """(K, 12) squared grid error of one unit of each transform entry at bl = bt = 0."""
        skin = self.skin
        return transform_rdo.sensitivities(self.mesh.q1, self.centroids, skin.influences,
                                           skin.weights, skin.weight_bits, 0, 0)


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


def encode_segment(model: _Model, tq: np.ndarray, index: int, cfg: EncoderConfig,
                   linear_bits: int | None = None,
                   modes: np.ndarray | None = None,
                   weights: np.ndarray | None = None) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """One segment's payload and its reconstruction (grid units, int64), as the decoder will get it.

    ``tq`` are the segment's quantised transforms at ``linear_bits`` (default ``cfg``'s),
    ``modes`` their ``transform_pred_mode`` (default :func:`transforms.choose_modes` of ``tq``),
    ``weights`` their ``parent_innovation_weight`` (default 0: the temporal prediction alone).
    """
    bl = cfg.linear_bits if linear_bits is None else linear_bits
    first, end = model.ctx.seq.segment_range(index)
    skin = model.skin
    if modes is None:
        modes = transforms.choose_modes(tq, process.identity_transforms(model.centroids, bl,
                                                                        cfg.translation_bits))
    P = process.predict(tq, model.mesh.q1, model.centroids, skin.influences, skin.weights,
                        skin.weight_bits, bl, cfg.translation_bits)
    # One segment of a large mesh is most of the encoder's memory (each (N, V, 3) array is
    # 77 MB at 50k vertices × 64 frames): the residual is formed again after the quantiser
    # rather than kept through it, and the quantiser works in the coefficients' memory.
    residual = model.grid[first:end] - P
    coeffs = residuals.forward_dct(residual)
    check_coefficients(coeffs, residual, model.geometry, first)
    del residual
    P = _compact(P)                                 # int32 while the quantiser runs
    levels = residuals.choose_levels(coeffs, cfg.residual_qstep, cfg.deadzone, model.mesh.coded_faces,
                                     cfg.rdoq, overwrite=True)
    del coeffs
    residual = model.grid[first:end] - P            # the same values as above
    levels, rebuilt = residuals.refine_levels(levels, residual, cfg.residual_qstep)
    del residual
    check_levels(levels, model.geometry, first)
    payload = AnimationSegmentPayload(ctx=model.ctx, segment_index=index, transform_linear_bits=bl,
                                      transform_translation_bits=cfg.translation_bits,
                                      residual_qstep=cfg.residual_qstep, transform_pred_mode=modes,
                                      parent_innovation_weight=np.zeros(3, np.int64) if weights is None
                                      else weights, tq=tq, levels=levels)
    # The decoder's reconstruction (8.3-8.5): the prediction plus the normative inverse DCT
    # of the final levels, which refine_levels has just computed (column by column, the
    # same integers as process.reconstruct_segment's; tests/test_streaming.py holds them equal).
    rebuilt += P
    return payload, rebuilt


def quantised_transforms(model: _Model, A: np.ndarray, bl: int, cfg: EncoderConfig
                         ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """A segment's ``(tq, transform_pred_mode, parent_innovation_weight)`` at precision ``bl``:
    rate–distortion optimised along time under the modes and weights returned
    (:mod:`famc.encoder.transform_rdo`, λ = ``transform_lambda`` · Δ²), or plainly rounded when
    ``transform_lambda`` is 0 (modes and weights None: :func:`encode_segment` chooses them)."""
    bt = cfg.translation_bits
    if cfg.transform_lambda <= 0.0:
        return transforms.quantise_transforms(A, bl, bt), None, None
    scaled = np.array(A, dtype=np.float64)
    scaled[..., :9] *= float(1 << bl)
    scaled[..., 9:] *= float(1 << bt)
    S = model.sensitivity.copy()
    S[:, :9] /= float(4 ** bl)
    S[:, 9:] /= float(4 ** bt)
    lam = cfg.transform_lambda * (cfg.residual_qstep / 16.0) ** 2
    ident = process.identity_transforms(model.centroids, bl, bt)
    # The coder's part tree (7.4.3.1): the quantiser prices each entry with the contexts it will have.
    parent = part_parents(model.mesh.coded_faces, model.skin.labels, model.skin.num_parts)
    return transform_rdo.rdo_quantise(scaled, ident, S, lam, bl, bt, parent=parent)


#: Local slope of the rate–distortion curves (rate ∝ KG^-0.8 on the test animations,
#: docs/codec.md): minimising R·D^0.4 picks the candidate of least rate at equal error.
_RD_EXPONENT = 0.4


def best_segment(model: _Model, A: np.ndarray, index: int,
                 cfg: EncoderConfig) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """The segment coded with the transform precision of least R·D^0.4.

    The precision the rate needs depends on the motion: an elastic cow wants
    coarser linear parts than a running horse, a smooth synthetic wave two or
    three bits finer than the rule (docs/codec.md).  ``linear_bits`` − 1,
    ``linear_bits`` and ``linear_bits`` + 1 are coded; when an end of that
    window wins, the search walks on in its direction (up to
    ``cfg.linear_bits_walk`` more bits) while the cost falls, so the rule
    ``position_bits − 5`` only has to be right to within a few bits
    (:func:`linear_bits_search`).  Each candidate is coded for real
    (:func:`segment_candidate`), so the choice uses the true rate and distortion.
    """
    search = linear_bits_search(cfg)
    costs: dict[int, float] = {}
    # Only the best coding so far is kept: a segment's reconstruction is as large as its frames.
    kept: tuple[float, int, AnimationSegmentPayload, np.ndarray] | None = None
    try:
        wanted = next(search)
        while True:
            for bl in wanted:
                if bl not in costs:
                    cost, payload, recon = segment_candidate(model, A, index, cfg, bl)
                    costs[bl] = cost
                    if kept is None or cost < kept[0]:      # ties: the one coded first
                        kept = (cost, bl, payload, recon)
                    del payload, recon
            wanted = search.send(costs)
    except StopIteration as stop:
        assert kept is not None and kept[1] == stop.value
    return chosen_segment(kept[2], kept[3])


def linear_bits_search(cfg: EncoderConfig) -> Generator[list[int], dict[int, float], int]:
    """:func:`best_segment`'s choice of precision, as a generator: it yields the
    precisions it needs coded next, is sent the costs of every one coded so far,
    and returns the chosen one.  The window is asked for at once, so ``--jobs``
    codes its candidates side by side (:func:`famc.encoder.parallel.searched_segments`);
    the choice is the serial one whatever order the costs arrive in."""
    centre = cfg.linear_bits
    walk = cfg.linear_bits_walk
    lo, hi = max(0, centre - 1 - walk), min(MAX_LINEAR_BITS, centre + 1 + walk)
    window = sorted({max(0, centre - 1), centre, min(MAX_LINEAR_BITS, centre + 1)})
    costs = yield window
    best = min(window, key=costs.__getitem__)       # ties: the lowest precision, as before
    direction = 1 if best > centre else -1 if best < centre else 0
    while direction and lo <= best + direction <= hi:
        step = best + direction
        if step not in costs:
            costs = yield [step]
        if not costs[step] < costs[best]:
            break
        best = step
    return best


def segment_candidate(model: _Model, A: np.ndarray, index: int, cfg: EncoderConfig,
                      bl: int) -> tuple[float, AnimationSegmentPayload, np.ndarray]:
    """Segment ``index`` coded at transform precision ``bl``: its cost R·D^0.4, payload
    and reconstruction (levels and reconstruction int32 when they fit: :func:`chosen_segment`
    gives them back as :func:`encode_segment` returns them)."""
    from famc.bitstream.stream import write_payload
    first, end = model.ctx.seq.segment_range(index)
    done = model.primed.pop((index, bl), None)      # already coded for the same A and cfg?
    if done is not None and A is model.transforms and done[0] == cfg:
        payload, recon = done[1:]
    else:
        tq, modes, weights = quantised_transforms(model, A[first:end], bl, cfg)
        payload, recon = encode_segment(model, tq, index, cfg, bl, modes, weights)
    bits = 8 * len(write_payload(UnitType.ANIMATION_SEGMENT, payload))
    miss = model.grid[first:end] - recon
    sse = float(np.square(miss, out=miss).sum())    # in place: the same sum, no second temporary
    del miss
    payload.levels = _compact(payload.levels)
    return bits * max(sse, 1e-12) ** _RD_EXPONENT, payload, _compact(recon)


def chosen_segment(payload: AnimationSegmentPayload,
                   recon: np.ndarray) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """The candidate :func:`best_segment` returns: its levels int64 again (as the writer's
    kernels take them)."""
    payload.levels = np.asarray(payload.levels, dtype=np.int64)
    return payload, recon


def _compact(grid: np.ndarray) -> np.ndarray:
    """Integer grid positions as int32 when they fit (half the memory of the segment kept
    while the next candidate is coded; :func:`assemble_stream` reads the same values)."""
    info = np.iinfo(np.int32)
    if grid.size and info.min <= int(grid.min()) and int(grid.max()) <= info.max:
        return grid.astype(np.int32)
    return grid


#: ``(model, cfg) -> the segments (payload, reconstruction) in order``: how an encode codes them.
SegmentCoder = Callable[[_Model, EncoderConfig], Iterable[tuple[AnimationSegmentPayload, np.ndarray]]]


def local_segments(model: _Model, cfg: EncoderConfig) -> Iterator[tuple[AnimationSegmentPayload, np.ndarray]]:
    """Every segment's :func:`best_segment`, in order, in this process or (``--jobs``) its forks."""
    seq = model.ctx.seq
    # Segments are independent once the model is built (7.4): --jobs codes them in parallel.
    # With a pool, each candidate precision of a segment is a task of its own, so that a
    # few segments, or uneven ones (dance: 64/64/64/9 frames), still fill every worker.
    return parallel.searched_segments(
        lambda i: _trimmed(best_segment(model, model.transforms, i, cfg)),
        lambda i: linear_bits_search(cfg),
        lambda i, bl: _trimmed(segment_candidate(model, model.transforms, i, cfg, bl)),
        chosen_segment, seq.num_segments, model.ctx, work=seq.num_frames * seq.num_vertices)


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


_Coded = TypeVar("_Coded", bound=tuple)


def _trimmed(segment: _Coded) -> _Coded:
    """``segment`` (or a candidate), its coding's freed temporaries given back first
    (:func:`release_freed_memory`)."""
    release_freed_memory()
    return segment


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


def assemble_stream(model: _Model, segments: Iterable[tuple[AnimationSegmentPayload, np.ndarray]], *,
                    crc: bool = True, hashes: bool = True,
                    on_segment: Callable[[int, np.ndarray], None] | None = None
                    ) -> tuple[bytes, np.ndarray | None, str, dict[str, int], dict[str, int]]:
    """The stream of ``model``'s sequence-level units and the coded ``segments`` (in order).

    Each segment comes with its grid reconstruction; returns the stream, the
    reconstructed positions (F, V, 3) float32 and their MD5 (hex), the bytes
    per unit type and the bits per bulk CABAC structure.  With ``hashes``, a decoded-output MD5
    follows every segment and the whole animation.  Each unit is serialised as
    it comes, so only the bytes of the segments stay.  With ``on_segment``, the
    reconstruction is not kept (None is returned in its place): each segment's
    positions go to ``on_segment(first frame, positions)`` instead, and the MD5
    is accumulated.
    """
    seq = model.ctx.seq
    out = _Units(crc)
    for unit in [(UnitType.SEQUENCE_HEADER, seq), (UnitType.MESH, model.mesh),
                 (UnitType.SKINNING_MODEL, model.skin)]:
        out.add(*unit)
    layout = model.layout
    V_out = seq.num_vertices if layout is None else layout.num_output_vertices
    recon = np.empty((seq.num_frames, V_out, 3), dtype=np.float32) if on_segment is None else None
    md5 = hashlib.md5()             # 7.5 over every frame: the same bytes as decoded_md5(recon)
    origin = np.array([process.float32_from_bits(b) for b in model.mesh.origin])
    step = process.float32_from_bits(model.mesh.step)
    for index, (payload, q) in enumerate(segments):
        first, end = seq.segment_range(index)
        positions = process.grid_to_positions(q, origin, step)
        positions = np.ascontiguousarray(positions if layout is None else layout.expand(positions),
                                         dtype=np.float32)
        if recon is not None:
            recon[first:end] = positions
        else:
            on_segment(first, positions)
        md5.update(positions.astype("<f4", copy=False).tobytes())
        out.add(UnitType.ANIMATION_SEGMENT, payload)
        if hashes:
            out.add(UnitType.DECODED_HASH, DecodedHash(
                hash_scope=int(HashScope.SEGMENT), segment_index=index,
                hash_value=decoded_md5(positions)))
    digest = md5.digest()
    if hashes:
        out.add(UnitType.DECODED_HASH, DecodedHash(hash_value=digest))
    out.add(UnitType.END_OF_STREAM, EndOfStream())
    data, sizes, blocks = out.finish()
    return data, recon, digest.hex(), sizes, blocks


class _Units:
    """The stream's units serialised one by one: their bytes, bytes per unit type (unit
    headers and CRCs included) and bits per bulk block."""

    def __init__(self, crc: bool) -> None:
        self.crc = crc
        self.sizes: dict[str, int] = {"STREAM_HEADER": 5}
        self.blocks: dict[str, int] = {}
        self.raw: list[tuple[UnitType, bytes]] = []

    def add(self, unit_type: UnitType, obj: object) -> None:
        from famc.bitstream.stream import write_payload
        from famc.bitstream.units import UNIT_CRC_BYTES, UNIT_HEADER_BYTES
        body = write_payload(unit_type, obj, self.blocks)
        self.raw.append((unit_type, body))
        name = UnitType(unit_type).name
        self.sizes[name] = (self.sizes.get(name, 0) + len(body) + UNIT_HEADER_BYTES
                            + (UNIT_CRC_BYTES if self.crc else 0))

    def finish(self) -> tuple[bytes, dict[str, int], dict[str, int]]:
        return build_stream(self.raw, crc=self.crc), self.sizes, self.blocks
