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
from typing import Iterable, Iterator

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
from famc.encoder.formats import validate_animation
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.layout import Layout, plan
from famc.encoder.levels import level_for
from famc.encoder.mesh_order import order_faces
from famc.encoder.progress import Progress, as_progress
from famc.encoder.representable import (Grid, check_coefficients, check_levels, check_reach,
                                        check_reconstruction)
from famc.encoder.skinning_quant import quantise_skinning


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
    grid: np.ndarray          # (F, V, 3) float64 input positions in grid units
    transforms: np.ndarray    # (F, K, 12) float64 fitted transforms, before quantisation
    geometry: Grid            # the grid and the residual step, for the range checks
    layout: Layout | None = None   # the output side of an Asset-profile stream (else output = coded)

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


def _segmentation(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig) -> tuple[np.ndarray, int]:
    """Labels and part count; one part when there is no motion to segment (F = 1)."""
    V = frames.shape[1]
    if frames.shape[0] < 2 or V < 2:
        return np.zeros(V, dtype=np.int64), 1
    from famc.encoder.segmentation import segment
    seg = segment(frames, faces, cfg.max_error, criterion=cfg.criterion)
    return seg.labels.astype(np.int64), seg.num_parts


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
    F, V, _ = frames.shape
    if layout is None:
        faces = order_faces(faces, V, keep_order=cfg.keep_face_order)   # the order the decoder sees
        output_faces, asset = faces, {}
    else:
        from famc.encoder.asset_mesh import coded_surface
        output_faces, asset = coded_surface(layout, cfg)
        faces = layout.welded(output_faces)       # what every later structure works on
    origin_bits, step_bits, q1 = quantise_first_frame(frames[0], cfg.position_bits)
    origin = np.array([process.float32_from_bits(b) for b in origin_bits])
    step = process.float32_from_bits(step_bits)
    grid = (frames - origin) / step
    diagonal = float(np.linalg.norm(frames[0].max(axis=0) - frames[0].min(axis=0)))
    qstep_given = cfg.residual_qstep is not None
    cfg = cfg.resolved(diagonal_steps=max(diagonal / step, 1.0))
    geometry = Grid(origin, step, diagonal if diagonal > 0 else step, cfg.qp, cfg.residual_qstep,
                    qstep_given, cfg.weld_tolerance if layout is not None and layout.has_copies else 0.0)
    check_reach(grid, q1, geometry, min(cfg.segment_frames, F))
    bar.advance(step="segmentation")
    if labels is None:
        labels, K = _segmentation(frames, faces, cfg)
    else:
        labels, K = _given_partition(labels, V)
    bar.advance(step=f"transform fits, {K} parts")
    centroids = process.part_centroids(q1, labels, K)
    A = transforms.fit_part_transforms(grid, q1, labels, K, centroids)
    tq = transforms.quantise_transforms(A, cfg.linear_bits, cfg.translation_bits)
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
    bar.advance(step="skinning weights")
    skin = _skinning(grid, q1, faces, labels, K, tq, centroids, cfg, ctx)
    ctx.remember(UnitType.SKINNING_MODEL, skin)
    if cfg.refit_transforms and K > 1 and skin.weight_bits > 0:
        A = transforms.refit_for_skinning(grid, q1, centroids, skin.influences, skin.weights,
                                          skin.weight_bits, A)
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
                   modes: np.ndarray | None = None) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """One segment's payload and its reconstruction (grid units, int64), as the decoder will get it.

    ``tq`` are the segment's quantised transforms at ``linear_bits`` (default ``cfg``'s),
    ``modes`` their ``transform_pred_mode`` (default :func:`transforms.choose_modes` of ``tq``).
    """
    bl = cfg.linear_bits if linear_bits is None else linear_bits
    first, end = model.ctx.seq.segment_range(index)
    skin = model.skin
    if modes is None:
        modes = transforms.choose_modes(tq, process.identity_transforms(model.centroids, bl,
                                                                        cfg.translation_bits))
    P = process.predict(tq, model.mesh.q1, model.centroids, skin.influences, skin.weights,
                        skin.weight_bits, bl, cfg.translation_bits)
    residual = model.grid[first:end] - P
    coeffs = residuals.forward_dct(residual)
    check_coefficients(coeffs, residual, model.geometry, first)
    levels = residuals.choose_levels(coeffs, cfg.residual_qstep, cfg.deadzone, model.mesh.coded_faces,
                                     cfg.rdoq)
    levels, _ = residuals.refine_levels(levels, residual, cfg.residual_qstep)
    check_levels(levels, model.geometry, first)
    payload = AnimationSegmentPayload(ctx=model.ctx, segment_index=index, transform_linear_bits=bl,
                                      transform_translation_bits=cfg.translation_bits,
                                      residual_qstep=cfg.residual_qstep, transform_pred_mode=modes,
                                      tq=tq, levels=levels)
    # The decoder's own reconstruction (8.3-8.5), from the prediction already at hand.
    return payload, process.reconstruct_segment(payload, model.mesh.q1, model.centroids, skin, P)


def quantised_transforms(model: _Model, A: np.ndarray, bl: int,
                         cfg: EncoderConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """A segment's ``(tq, transform_pred_mode)`` at precision ``bl``: rate–distortion optimised
    along time under the modes returned (:mod:`famc.encoder.transform_rdo`, λ =
    ``transform_lambda`` · Δ²), or plainly rounded when ``transform_lambda`` is 0 (modes None:
    :func:`encode_segment` chooses them for ``tq``)."""
    bt = cfg.translation_bits
    if cfg.transform_lambda <= 0.0:
        return transforms.quantise_transforms(A, bl, bt), None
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
    ``position_bits − 5`` only has to be right to within a few bits.  Each
    candidate is coded for real, so the choice uses the true rate and distortion.
    """
    from famc.bitstream.stream import write_payload
    first, end = model.ctx.seq.segment_range(index)
    coded: dict[int, tuple[float, tuple[AnimationSegmentPayload, np.ndarray]]] = {}

    def code(bl: int) -> float:
        if bl not in coded:
            tq, modes = quantised_transforms(model, A[first:end], bl, cfg)
            payload, recon = encode_segment(model, tq, index, cfg, bl, modes)
            bits = 8 * len(write_payload(UnitType.ANIMATION_SEGMENT, payload))
            sse = float(np.square(model.grid[first:end] - recon).sum())
            coded[bl] = (bits * max(sse, 1e-12) ** _RD_EXPONENT, (payload, recon))
        return coded[bl][0]

    centre = cfg.linear_bits
    walk = cfg.linear_bits_walk
    lo, hi = max(0, centre - 1 - walk), min(MAX_LINEAR_BITS, centre + 1 + walk)
    window = sorted({max(0, centre - 1), centre, min(MAX_LINEAR_BITS, centre + 1)})
    best = min(window, key=code)            # ties: the lowest precision, as before
    direction = 1 if best > centre else -1 if best < centre else 0
    while direction and lo <= best + direction <= hi and code(best + direction) < code(best):
        best += direction
    return coded[best][1]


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


def encode_animation(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig | None = None, *,
                     fps: float | None = None, progress: bool | Progress = False,
                     labels: np.ndarray | None = None, surface: Surface | None = None) -> EncodeResult:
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
    """
    frames, faces = validate_animation(frames, faces)
    level_for(frames.shape[1], len(faces), len(frames))   # the smallest level it needs: refused before any modelling
    cfg = cfg or EncoderConfig()
    layout = _asset_layout(frames, faces, surface, cfg)
    coded_frames, coded_faces = frames, faces
    if layout is not None:
        coded_frames, coded_faces = frames[:, layout.kept], layout.welded(faces)
    labels = _coded_labels(labels, layout)
    # The bar is closed whatever happens: a refusal's one-line message must not follow half a bar.
    with parallel.using(parallel.resolve_jobs(cfg.jobs)), as_progress(progress) as bar:
        if cfg.effort > 0:
            from famc.encoder.rdsearch import search
            choice = search(coded_frames, coded_faces, cfg, fps=fps, labels=labels, progress=bar)
            if choice.result is not None and layout is None:   # the winner already covered every frame
                return verified(choice.result, frames)
            cfg, labels = choice.config, choice.labels
        cfg = cfg.resolved()
        model, tq, cfg = build_model(coded_frames, coded_faces, cfg, fps, labels, layout, progress=bar)
        seq = model.ctx.seq
        bar.stage("coding segments", seq.num_segments, "segment")

        def coded() -> Iterator[tuple[AnimationSegmentPayload, np.ndarray]]:
            # Segments are independent once the model is built (7.4): --jobs codes them in parallel.
            for segment in parallel.segments(lambda i: best_segment(model, model.transforms, i, cfg),
                                             seq.num_segments, model.ctx,
                                             work=seq.num_frames * seq.num_vertices):
                yield segment
                bar.advance()
        data, recon, digest, sizes, blocks = assemble_stream(model, coded(), crc=cfg.crc,
                                                             hashes=cfg.hashes)
    result = EncodeResult(data, cfg, model.skin.num_parts, sizes, blocks, recon, digest,
                          geometry=model.geometry)
    return verified(result, frames)


def verified(result: EncodeResult, frames: np.ndarray) -> EncodeResult:
    """``result`` with its largest vertex error measured against the input ``frames``.

    Raises :class:`~famc.encoder.representable.UnrepresentableError` when the
    reconstruction (the decoder's output) is farther from the input than the
    quality setting explains: famc never returns a wrong animation as success.
    """
    result.max_error = check_reconstruction(frames, result.reconstruction, result.geometry)
    return result


def assemble_stream(model: _Model, segments: Iterable[tuple[AnimationSegmentPayload, np.ndarray]], *,
                    crc: bool = True, hashes: bool = True
                    ) -> tuple[bytes, np.ndarray, str, dict[str, int], dict[str, int]]:
    """The stream of ``model``'s sequence-level units and the coded ``segments`` (in order).

    Each segment comes with its grid reconstruction; returns the stream, the
    reconstructed positions (F, V, 3) float32 and their MD5 (hex), the bytes
    per unit type and the bits per bulk CABAC structure.  With ``hashes``, a decoded-output MD5
    follows every segment and the whole animation.
    """
    seq = model.ctx.seq
    units: list[tuple[UnitType, object]] = [(UnitType.SEQUENCE_HEADER, seq), (UnitType.MESH, model.mesh),
                                            (UnitType.SKINNING_MODEL, model.skin)]
    layout = model.layout
    V_out = seq.num_vertices if layout is None else layout.num_output_vertices
    recon = np.empty((seq.num_frames, V_out, 3), dtype=np.float32)
    origin = np.array([process.float32_from_bits(b) for b in model.mesh.origin])
    step = process.float32_from_bits(model.mesh.step)
    for index, (payload, q) in enumerate(segments):
        first, end = seq.segment_range(index)
        positions = process.grid_to_positions(q, origin, step)
        recon[first:end] = positions if layout is None else layout.expand(positions)
        units.append((UnitType.ANIMATION_SEGMENT, payload))
        if hashes:
            units.append((UnitType.DECODED_HASH, DecodedHash(
                hash_scope=int(HashScope.SEGMENT), segment_index=index,
                hash_value=decoded_md5(recon[first:end]))))
    digest = decoded_md5(recon)
    if hashes:
        units.append((UnitType.DECODED_HASH, DecodedHash(hash_value=digest)))
    units.append((UnitType.END_OF_STREAM, EndOfStream()))
    data, sizes, blocks = _serialise(units, crc)
    return data, recon, digest.hex(), sizes, blocks


def _serialise(units: list[tuple[UnitType, object]],
               crc: bool) -> tuple[bytes, dict[str, int], dict[str, int]]:
    """The stream, its bytes per unit type (unit headers and CRCs included), and bits per bulk block."""
    from famc.bitstream.stream import write_payload
    from famc.bitstream.units import UNIT_CRC_BYTES, UNIT_HEADER_BYTES
    sizes: dict[str, int] = {"STREAM_HEADER": 5}
    blocks: dict[str, int] = {}
    raw: list[tuple[UnitType, bytes]] = []
    for unit_type, obj in units:
        body = write_payload(unit_type, obj, blocks)
        raw.append((unit_type, body))
        name = UnitType(unit_type).name
        sizes[name] = sizes.get(name, 0) + len(body) + UNIT_HEADER_BYTES + (UNIT_CRC_BYTES if crc else 0)
    return build_stream(raw, crc=crc), sizes, blocks

