"""The closing check of a streamed encode, a segment at a time (issue 15, item 3).

An in-memory encode keeps the (F, V, 3) reconstruction and checks it against
the input at the end (:func:`famc.encoder.representable.check_reconstruction`,
:func:`famc.encoder.metrics.compare`).  A streamed one cannot keep it (a
10k × 5000 capture's reconstruction alone is 600 MB), so
:class:`SegmentCheck` receives each segment's decoded positions as
:func:`famc.encoder.assembly.assemble_stream` produces them, compares them
with the same frames of the input and keeps only the sums: the largest vertex
error and where it is (the first, as the whole-array check finds it), the
input's largest magnitude (the binary32 term of the error bound), and the
squared error and spread of the KG error and RMSE (BRIEF §4).  The verdict
is the whole-array check's: the same error, position and refusal.
"""
from __future__ import annotations

import math

import numpy as np

from famc.encoder.framesource import FrameSource, block_frames
from famc.encoder.representable import Grid, UnrepresentableError, error_bound


#: Coordinates compared at a time (4 MB of float64 per temporary).
CHECK_VALUES = 1 << 19


class SegmentCheck:
    """Accumulates :func:`check_reconstruction` and the distortion over the segments, in order."""

    def __init__(self, original: FrameSource, geometry: Grid) -> None:
        self.original, self.geometry = original, geometry
        self.worst, self.at = -1.0, (1, 1)
        self.abs_max = 0.0
        self.sse = self.spread = 0.0

    def add(self, first: int, positions: np.ndarray) -> None:
        """Segment frames ``first..`` decoded as ``positions`` (n, V, 3) float32 (output vertices),
        compared a few frames at a time (a segment's float64 temporaries would each be as
        large as the segment: 77 MB at 50k vertices × 64 frames)."""
        step = block_frames(positions.shape[1], CHECK_VALUES)
        for a in range(0, positions.shape[0], step):
            self._add(first + a, positions[a:a + step])

    def _add(self, first: int, positions: np.ndarray) -> None:
        a = self.original[first:first + positions.shape[0]]
        d = positions.astype(np.float64)
        d -= a                                       # in place: the values positions − a has
        sq = np.einsum("tvi,tvi->tv", d, d)
        err = np.linalg.norm(d, axis=2)              # as check_reconstruction measures it
        flat = int(np.argmax(err))
        if float(err.flat[flat]) > self.worst:        # strictly: the first largest is kept
            t, v = np.unravel_index(flat, err.shape)
            self.worst, self.at = float(err.flat[flat]), (first + int(t) + 1, int(v) + 1)
        self.abs_max = max(self.abs_max, float(np.abs(a).max(initial=0.0)))
        self.sse += float(sq.sum())
        c = a - a.mean(axis=1, keepdims=True)
        self.spread += float(np.einsum("tvi,tvi->", c, c))

    def verdict(self) -> tuple[float, int, int]:
        """``(error, frame, vertex)`` as :func:`check_reconstruction` returns it, or its refusal."""
        g = self.geometry
        bound = error_bound(g, np.array([self.abs_max]))
        if not self.worst <= bound:
            frame, vertex = self.at
            raise UnrepresentableError(
                f"frame {frame}, vertex {vertex}: the stream would decode {self.worst / g.diagonal:.3g} "
                f"bounding-box diagonals from the input, beyond the {bound / g.diagonal:.3g} qp "
                f"{g.qp} allows; famc refuses rather than return a wrong animation "
                f"({g.advice(self.worst / bound)})")
        return self.worst / g.diagonal, self.at[0], self.at[1]

    def distortion(self) -> tuple[float, float]:
        """``(KG error %, RMSE relative to the first frame's diagonal)`` (BRIEF §4)."""
        F, V, _ = self.original.shape
        first = self.original[0]
        diagonal = float(np.linalg.norm(first.max(axis=0) - first.min(axis=0)))
        kg = (0.0 if self.sse == 0.0 else math.inf) if self.spread == 0.0 else \
            100.0 * math.sqrt(self.sse) / math.sqrt(self.spread)
        root = math.sqrt(self.sse / (F * V))
        rel = (0.0 if root == 0.0 else math.inf) if diagonal == 0.0 else root / diagonal
        return kg, rel
