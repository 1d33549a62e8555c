"""The segmentations of the rate control: one decimation, the part removal continued to any
coarser bound (issue 15 item 1).

A model build is mostly the segmentation (about 55 % of an encode on chicken
and dance, the skinning fit 15 %, the segments 20 %), and the rate control
needs the model of several qps.  As in :func:`famc.encoder.segmentation.iter_segmentations`
(which ``--effort`` uses), the decimation runs once, at the finest bound the
rate control may need, and the part removal is continued from a finer
partition to each coarser bound.  Unlike that generator, the bounds come one
at a time in any order: every partition reached is kept, and a new bound
continues from the nearest finer one (a copy: the removal masks rows of the
shared error matrix), so going back to a finer bound costs only the removal
from there.  Every result satisfies its own bound, E(Π) ≤ E_0.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.segmentation.api import canonical_motion, input_labels
from famc.encoder.segmentation.decimation import Criterion, decimate
from famc.encoder.segmentation.loose import loose_edges, loose_vertices
from famc.encoder.segmentation.merging import Partition, build_partition, canonical_order
from famc.encoder.segmentation.removal import remove_parts
from famc.encoder.segmentation.stats import singleton_stats


class BoundLadder:
    """Partitions of one animation at any bound ≥ the finest (relative RMS, as ``max_error``)."""

    def __init__(self, frames: np.ndarray, faces: np.ndarray, finest: float,
                 criterion: str = "paper") -> None:
        frames = np.ascontiguousarray(frames, dtype=np.float64)
        F, V, _ = frames.shape
        # The numbering and normalisation of iter_segmentations.
        self.rank, frames, faces, diag, scale, self.motion = canonical_motion(frames, faces)
        self.loose = loose_vertices(faces, V)
        self.unit = (diag / scale) ** 2 * V * F          # E_0 = bound² · unit
        self.finest = float(finest)
        dec = decimate(singleton_stats(self.motion.x, self.motion.y), faces, self._budget(finest),
                       Criterion(criterion), loose_edges(self.motion.y, faces))
        self.parts: dict[float, Partition] = {}
        self._start = build_partition(self.motion, dec.labels)
        self._labels: dict[float, np.ndarray] = {}

    def _budget(self, bound: float) -> float:
        return float(bound) ** 2 * self.unit

    def partition_at(self, bound: float) -> np.ndarray:
        """(V,) part labels (numbered by first vertex, as the segmentation's) at ``bound``."""
        bound = max(float(bound), self.finest)
        if bound in self._labels:
            return self._labels[bound]
        finer = [b for b in self.parts if b <= bound]
        base = self.parts[max(finer)] if finer else self._start
        base = Partition(base.labels, base.stats, base.errors.copy(), base.DT.copy(), base.rows)
        part = canonical_order(remove_parts(self.motion, base, self._budget(bound), loose=self.loose))
        self.parts[bound] = part
        self._labels[bound] = input_labels(part, self.rank)[0].astype(np.int64)
        return self._labels[bound]
