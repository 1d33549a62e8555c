"""Models the rate control builds once and codes at several residual steps (issue 15 item 1).

An encode is its model — the grid, the segmentation, the transform fit and the
skinning weights (:func:`famc.encoder.pipeline.build_model`, about 80 % of
the encoder's time) — and then the segments.  ``residual_qstep`` enters none
of the model: the segmentation bound, the grid and the transform precision
come from ``qp`` (:meth:`~famc.encoder.config.EncoderConfig.resolved`), the
weights from the transforms; the step only scales the residual quantiser,
the transforms' RD quantiser (λ ∝ step², per segment) and the range checks.
So the rate control's fine steps re-code the segments on the model it has,
through :func:`~famc.encoder.pipeline.encode_animation` itself (its
``model_builder`` hook): everything downstream of the model — the vertex
order priced at the new step, the segments, the stream, the checks — runs as
in a plain encode, and the stream is the one ``encode_animation`` writes for
the recorded configuration.
"""
from __future__ import annotations

import copy
import hashlib
from dataclasses import replace
from typing import Any

import numpy as np

from famc.encoder.config import EncoderConfig
from famc.encoder.progress import Progress
from famc.encoder.representable import check_reach


def _digest(*arrays: np.ndarray | None) -> str:
    """A short fingerprint of some integer arrays (None counts as absent)."""
    h = hashlib.blake2b(digest_size=16)
    for a in arrays:
        h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes() + str(a.shape).encode())
    return h.hexdigest()


class ModelCache:
    """:func:`~famc.encoder.pipeline.build_model` for one input, each model built once.

    Called with ``build_model``'s arguments; a configuration that differs from an
    earlier one only in ``residual_qstep`` (or ``jobs``, which no stream depends on)
    gets that model back with the new step in its configuration and range checks
    (:func:`~famc.encoder.representable.check_reach` runs again: a finer step reaches
    less).  Valid for the frames and faces of one animation only: the rate control
    makes one per call.
    """

    def __init__(self) -> None:
        self._built: dict[tuple, tuple[Any, np.ndarray, EncoderConfig]] = {}
        self.builds = 0         # models built (the rest were reused)
        self.reused = 0

    def __call__(self, frames: Any, faces: np.ndarray, cfg: EncoderConfig, fps: float | None,
                 labels: np.ndarray | None = None, layout: Any = None,
                 progress: Progress | None = None) -> tuple[Any, np.ndarray, EncoderConfig]:
        from famc.encoder import pipeline
        key = (replace(cfg, residual_qstep=None, jobs=None), fps, tuple(frames.shape),
               _digest(faces, None if labels is None else np.asarray(labels)),
               None if layout is None else (layout.ordered, _digest(layout.kept, layout.coded_index)))
        if key not in self._built:
            self._built[key] = pipeline.build_model(frames, faces, cfg, fps, labels, layout, progress)
            self.builds += 1
            return self._built[key]
        model, tq, built = self._built[key]
        g = model.geometry
        qstep = cfg.residual_qstep
        if qstep is None:       # the rule's step, from the diagonal measured in grid steps
            qstep = cfg.resolved(diagonal_steps=max(g.diagonal / g.step, 1.0)).residual_qstep
        geometry = replace(g, qstep=qstep, qstep_given=cfg.residual_qstep is not None)
        check_reach(model.grid, model.mesh.q1, geometry, min(cfg.segment_frames, model.ctx.seq.num_frames))
        again = copy.copy(model)            # shares the decoded-side state, never written by coding
        again.geometry = geometry
        self.reused += 1
        return again, tq, replace(built, residual_qstep=qstep, jobs=cfg.jobs)

