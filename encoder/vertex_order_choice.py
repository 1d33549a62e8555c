"""``vertex_order_flag`` chosen by price (issue 11, docs/copies.md 8.1.5.1).

With vertex copies, the coded vertices are numbered either along the surface
(flag 1, the traversal of 8.1.5.1) or in the output's order (flag 0).  Every
per-vertex structure is coded in that numbering — the first frame's
prediction, the labels and influences, the transforms' part order and the
residuals' contexts — so which order is cheaper depends on the asset: the
traversal saved 2.4 % on dance's seams, output order 3.4 % on the held-out
cow's polygons.  The segmentation does not depend on the numbering
(:mod:`famc.encoder.segmentation.canonical`), so it runs once; the other
order's model is built on the same partition, and the two are priced with
the counting sink: their MESH and SKINNING_MODEL payloads and their first
animation segment coded at the configured transform precision (the
segments are alike, the first stands for all of them).  The cheaper model
is coded; ties keep the traversal.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable

import numpy as np

from famc.bitstream.units import UnitType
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


def model_bits(model: Any, cfg: Any) -> int:
    """Bits of ``model``'s MESH and SKINNING_MODEL payloads and of its first segment at
    ``cfg.linear_bits`` (what the coded vertex order changes)."""
    from famc.bitstream.stream import write_payload
    from famc.encoder.pipeline import encode_segment, quantised_transforms
    first, end = model.ctx.seq.segment_range(0)
    tq, modes = quantised_transforms(model, model.transforms[first:end], cfg.linear_bits, cfg)
    segment, _ = encode_segment(model, tq, 0, cfg, cfg.linear_bits, modes)
    return 8 * (len(write_payload(UnitType.MESH, model.mesh))
                + len(write_payload(UnitType.SKINNING_MODEL, model.skin))
                + len(write_payload(UnitType.ANIMATION_SEGMENT, segment)))


def transferred_labels(labels: np.ndarray, source: Layout, target: Layout) -> np.ndarray:
    """A partition of ``source``'s coded vertices as one of ``target``'s (same groups)."""
    return np.asarray(labels)[source.coded_index][target.kept]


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
    alt_labels = transferred_labels(model.skin.labels, layout, other)
    alt, alt_tq, alt_cfg = build(columns(other), other.welded(other.surface.polygons.fans()[0]),
                                 alt_labels, other)
    if model_bits(alt, alt_cfg) < model_bits(model, cfg_out):     # ties: the traversal
        return alt, alt_tq, alt_cfg, other
    return model, tq, cfg_out, layout


__all__ = ["choose", "model_bits", "output_order_layout", "transferred_labels"]
