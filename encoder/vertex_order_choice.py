"""``vertex_order_flag`` chosen by price (issue 11, docs/copies.md 8.1.5.1).

With vertex copies, the coded vertices are numbered either along the surface
(flag 1, the traversal of 8.1.5.1) or in the output's order (flag 0).  Every
per-vertex structure is coded in that numbering — the first frame's
prediction, the labels and influences, the transforms' part order and the
residuals' contexts — so which order is cheaper depends on the asset: the
traversal saved 2.4 % on dance's seams, output order 3.4 % on the held-out
cow's polygons.  The segmentation does not depend on the numbering
(:mod:`famc.encoder.segmentation.canonical`), so it runs once, and neither
does the fit but through the order of its sums: the other order's model is
the first one renumbered (:func:`renumbered`), and the two are priced with
the counting sink: their MESH and SKINNING_MODEL payloads and their first
animation segment coded at the configured transform precision (the
segments are alike, the first stands for all of them).  The cheaper model
is coded; ties keep the traversal.

The segments differ far less than the payloads: on 32 seams and quads
variants an opposing segment difference was at most 1.2 % of a segment,
while the payloads differed by 4-8 % of one on horse-gallop
(experiments/asset13_vertex_order_prices.py).  So when the payloads differ
by more than :data:`PAYLOAD_MARGIN` of the traversal's segment they decide
alone, and a losing twin's segment is not coded (0.43 s of horse-gallop's
7.6 s quads encode: its one 48-frame segment).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable

import numpy as np

from famc.bitstream.units import UnitType
from famc.encoder import workers
from famc.encoder.layout import Layout

#: What builds a model: ``(coded frames, coded faces, labels, layout) -> (model, tq, cfg)``.
Builder = Callable[[Any, np.ndarray, "np.ndarray | None", Layout], tuple[Any, np.ndarray, Any]]


def output_order_layout(layout: Layout) -> Layout:
    """``layout`` with its coded vertices in output order (vertex_order_flag 0): each copy
    group's head numbered by its place among the heads (:func:`famc.bitstream.copies.coded_index`)."""
    from famc.bitstream.copies import coded_index
    index = coded_index(layout.first)
    heads = np.flatnonzero(layout.first == np.arange(layout.num_output_vertices))
    kept = np.empty_like(heads)
    kept[index[heads]] = heads
    return replace(layout, kept=kept, coded_index=index, ordered=False)


#: Payload bits, as a share of the traversal's first segment, beyond which the payloads
#: choose the order alone (three times the largest opposing segment difference measured).
PAYLOAD_MARGIN = 0.03


def payload_bits(model: Any) -> int:
    """Bits of ``model``'s MESH and SKINNING_MODEL payloads (what the vertex order changes
    but for the segments).  They are kept in ``model.written``: the winner's are the stream's
    (its MESH payload took 0.05-0.14 s of horse-gallop's quads to write)."""
    from famc.encoder.assembly import serialised
    bits = 0
    for unit_type, payload in ((UnitType.MESH, model.mesh), (UnitType.SKINNING_MODEL, model.skin)):
        body, blocks = serialised(unit_type, payload)
        model.written[unit_type] = (payload, body, blocks)
        bits += 8 * len(body)
    return bits


def segment_bits(model: Any, cfg: Any) -> int:
    """Bits of ``model``'s first segment at ``cfg.linear_bits``; the segment is kept in
    ``model.primed`` for the segment coder (the winner's is not coded again)."""
    from famc.bitstream.stream import write_payload
    from famc.encoder.segment_coding import compact, encode_segment, quantised_transforms
    first, end = model.ctx.seq.segment_range(0)
    tq, modes, weights = quantised_transforms(model, model.transforms[first:end], cfg.linear_bits, cfg, 0)
    segment, recon = encode_segment(model, tq, 0, cfg, cfg.linear_bits, modes, weights)
    model.primed[(0, cfg.linear_bits)] = (cfg, segment, compact(recon))     # int32: half the memory
    return 8 * len(write_payload(UnitType.ANIMATION_SEGMENT, segment))


def transferred_labels(labels: np.ndarray, source: Layout, target: Layout) -> np.ndarray:
    """A partition of ``source``'s coded vertices as one of ``target``'s (same groups)."""
    return np.asarray(labels)[source.coded_index][target.kept]


def renumbered(model: Any, tq: np.ndarray, cfg: Any, other: Layout, frames: Any) -> tuple[Any, np.ndarray] | None:
    """``(model, tq)`` of ``model`` (built on ``model.layout``) in ``other``'s coded vertex order.

    Nothing the fit computes depends on the numbering but through the order of
    its sums: the partition is the same groups with the same part numbers
    (``build_model`` numbers the parts from the partition and the motion,
    not from the vertex order: :mod:`famc.encoder.part_order`), the
    centroids are integers (8.2), the transforms are per part, and each
    vertex's weights are fitted, pruned and eliminated from its own normal
    equations over its own candidates (:func:`famc.encoder.skinning.sparsify`).
    So the model is renumbered instead of fitted again (a second fit cost
    about 2 s of chicken's 12 s; its quantised transforms and coded skinning
    came out identical, the float transforms within 1e-9 grid units,
    experiments/vertex_order_twin.py; the streams of the four and their seams
    and quads variants are byte-identical to the second fit's).  The
    candidates θ(v) come from the triangulation, which
    :func:`~famc.encoder.asset_mesh.coded_surface` chooses per numbering:
    when ``other``'s triangles differ, None (fit again).  ``frames`` are
    ``other``'s coded frames.
    """
    from dataclasses import replace as copied
    from famc.bitstream.payloads import MeshPayload
    from famc.bitstream.stream import DecodingContext
    from famc.encoder.asset_mesh import coded_surface
    from famc.encoder.framesource import GridFrames, as_source
    from famc.encoder.pipeline import _Model
    output_faces, asset = coded_surface(other, cfg)
    here = model.layout.coded_index[other.kept]         # model's vertex of each of other's
    if not _same_triangles(model.mesh.coded_faces, here[other.welded(output_faces)]):
        return None
    labels = np.asarray(model.skin.labels)[here]        # the parts keep their numbers
    ctx = DecodingContext()
    ctx.remember(UnitType.SEQUENCE_HEADER, copied(model.ctx.seq))
    m = model.mesh
    mesh = MeshPayload(ctx=ctx, origin=list(m.origin), step=m.step, position_bits=m.position_bits,
                       faces=output_faces, q1=np.asarray(m.q1)[here], **asset)
    ctx.remember(UnitType.MESH, mesh)
    skin = _renumbered_skin(model.skin, here, np.arange(model.skin.num_parts), labels, ctx)
    ctx.remember(UnitType.SKINNING_MODEL, skin)
    grid = GridFrames(as_source(frames), model.grid.origin, model.grid.step)
    return _Model(ctx, mesh, skin, model.centroids, grid, model.transforms, model.geometry, other), tq


def _renumbered_skin(skin: Any, here: np.ndarray, part: np.ndarray, labels: np.ndarray, ctx: Any) -> Any:
    """The SKINNING_MODEL of ``skin`` over vertices ``here`` and parts ``part`` (7.3: own part
    first, the other influences in increasing part index, then -1)."""
    from famc.bitstream.payloads import SkinningModelPayload
    K = int(skin.num_parts)
    influences = np.asarray(skin.influences)[here]
    weights = np.asarray(skin.weights)[here]
    influences = np.where(influences >= 0, part[np.maximum(influences, 0)], -1)
    order = np.argsort(np.where(influences[:, 1:] >= 0, influences[:, 1:], K), axis=1, kind="stable")
    influences[:, 1:] = np.take_along_axis(influences[:, 1:], order, axis=1)
    weights[:, 1:] = np.take_along_axis(weights[:, 1:], order, axis=1)
    return SkinningModelPayload(ctx=ctx, num_parts=K, weight_bits=skin.weight_bits,
                                max_influences=skin.max_influences, labels=labels,
                                influences=influences, weights=weights)


def _same_triangles(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the triangle lists ``a`` and ``b`` hold the same triangles, in any order and rotation."""
    a, b = np.sort(np.asarray(a), axis=1), np.sort(np.asarray(b), axis=1)
    return a.shape == b.shape and np.array_equal(a[np.lexsort(a.T[::-1])], b[np.lexsort(b.T[::-1])])


def choose(build: Builder, layout: Layout, labels: np.ndarray | None, columns: Callable[[Layout], Any]) -> tuple[Any, np.ndarray, Any, Layout]:
    """The cheaper of ``layout`` (traversal order) and its output-order twin, built by ``build``.

    ``columns(layout)`` gives the coded frames of a layout.  Returns ``(model,
    tq, cfg, layout)`` of the one to code.  Without a choice (no copies, or
    output order asked for) ``layout`` is built as it is.
    """
    model, tq, cfg_out = build(columns(layout), layout.welded(layout.surface.polygons.fans()[0]),
                               labels, layout)
    if not layout.ordered:
        return model, tq, cfg_out, layout
    other = output_order_layout(layout)
    twin = renumbered(model, tq, cfg_out, other, columns(other))
    if twin is not None:
        (alt, alt_tq), alt_cfg = twin, cfg_out
    else:               # the other numbering chose another triangulation: fitted on its own
        alt_labels = transferred_labels(model.skin.labels, layout, other)
        alt, alt_tq, alt_cfg = build(columns(other), other.welded(other.surface.polygons.fans()[0]),
                                     alt_labels, other)
    # The segments' prices are independent: with --jobs the twin's is coded in a forked
    # worker beside the traversal's, and is waited for only when it is needed.
    seq = model.ctx.seq
    own, alt_payload = payload_bits(model), payload_bits(alt)
    with workers.in_fork(lambda: _priced(alt, alt_cfg), work=seq.num_vertices * seq.num_frames) as twin:
        segment = segment_bits(model, cfg_out)
        if alt_payload - own > PAYLOAD_MARGIN * segment:   # the twin loses on its payloads alone
            return model, tq, cfg_out, layout
        alt_segment, primed = twin.result()
    if primed is not None:
        key, (cfg_primed, coded, recon) = primed
        coded.ctx = alt.ctx
        alt.primed[key] = (cfg_primed, coded, recon)
    if own - alt_payload > PAYLOAD_MARGIN * segment or alt_payload + alt_segment < own + segment:
        return alt, alt_tq, alt_cfg, other             # ties: the traversal
    return model, tq, cfg_out, layout


def _priced(model: Any, cfg: Any) -> tuple[int, tuple[tuple[int, int], tuple] | None]:
    """:func:`segment_bits` and the segment it primed (None: none), as a worker process sends
    them back (the payload without its decoding context, which the parent has)."""
    bits = segment_bits(model, cfg)
    key = (0, cfg.linear_bits)
    if key not in model.primed:
        return bits, None
    cfg_primed, segment, recon = model.primed.pop(key)
    segment.ctx = None
    return bits, (key, (cfg_primed, segment, recon))


__all__ = ["PAYLOAD_MARGIN", "choose", "output_order_layout", "payload_bits", "renumbered", "segment_bits",
           "transferred_labels"]
