"""The rate control's cheap trial: a few patches of the mesh coded at the whole's settings
(issue 15 item 1).

The error famc reaches at a setting is a property of the animation — chicken's
relative RMSE is 0.13 δ at the rules of every qp, cow's 0.34 δ, the
procedural samples' 0.11-0.30 δ (δ the rules' residual step) — which no
formula of the input predicts to the ±10 % the landing needs.  It can be
measured on a part of the mesh: most of an encode's work is per vertex (the
decimation, the skinning fit, the mesh coding; a temporal excerpt of 64 of
204 frames still cost 60 % of cow's encode), so the trial codes, with all
the frames, about :data:`FRACTION` of the vertices — :data:`PATCHES` patches
grown breadth-first around seeds spread over the first frame (more seeds on
a mesh of many small pieces) — at the whole's *absolute* settings: its grid
step, residual step, segmentation bound (as an RMS in input units) and
transform precision.  Measured at the rules of qp 30 against the whole's
relative RMSE: 0.96-1.04 on the four test captures, 0.89-1.12 on the held-out
procedural clips of ``benchmarks/transfer.py``, at 13-34 % of an encode's CPU
(more on small clips, whose fixed costs weigh).  The error along the rules is a
staircase (nearly flat inside one first-frame grid, a jump at each grid
change), so the prediction is where the qp search starts, not where it ends.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from famc.bitstream import process
from famc.bitstream.limits import MAX_POSITION_BITS
from famc.encoder.config import QSTEP_MAX, EncoderConfig
from famc.encoder.geometry import quantise_first_frame

#: Share of the coded vertices the trial codes, and the patches they are grown in.
FRACTION = 0.2
PATCHES = 4
#: Fewest vertices a trial codes (all of them below this), and most seeds tried.
MIN_VERTICES = 200
MAX_SEEDS = 64


def patch_vertices(first: np.ndarray, faces: np.ndarray, count: int, patches: int = PATCHES) -> np.ndarray:
    """Sorted indices of about ``count`` vertices in ``patches`` breadth-first patches.

    Seeds are taken farthest-first over the first frame ``first`` (V, 3), each
    patch stopping at ``count / patches`` vertices or at its connected piece's
    end; seeds are added until ``count`` vertices are taken (a mesh of many small
    pieces gets many), at most :data:`MAX_SEEDS`.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order
    V = len(first)
    if count >= V:
        return np.arange(V)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]) if len(faces) else \
        np.zeros((0, 2), dtype=np.int64)
    adjacency = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(V, V)).tocsr()
    adjacency = adjacency + adjacency.T
    per = max(1, count // patches)
    taken = np.zeros(V, dtype=bool)
    distance = np.full(V, np.inf)
    seed = 0
    for _ in range(MAX_SEEDS):
        order = breadth_first_order(adjacency, seed, directed=False, return_predecessors=False)
        order = order[~taken[order]][:per]
        taken[order] = True
        distance = np.minimum(distance, np.linalg.norm(first - first[seed], axis=1))
        if taken.sum() >= count:
            break
        distance[taken] = -1.0          # a seed outside every patch so far
        seed = int(np.argmax(distance))
    return np.flatnonzero(taken)


class PatchTrial:
    """The patches of one animation (its coded vertices), coded at any setting of the whole."""

    def __init__(self, frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig) -> None:
        """``frames`` (F, V, 3) and ``faces`` are the coded vertices' (welded, as the encoder
        codes them); ``cfg`` gives the options the trial keeps (weights, influences, ...)."""
        V = frames.shape[1]
        first = np.asarray(frames[0], dtype=np.float64)
        count = V if V <= MIN_VERTICES else max(MIN_VERTICES, round(FRACTION * V))
        self.vertices = patch_vertices(first, np.asarray(faces, dtype=np.int64), count)
        index = np.full(V, -1, dtype=np.int64)
        index[self.vertices] = np.arange(self.vertices.size)
        sub = index[np.asarray(faces, dtype=np.int64)]
        self.faces = sub[(sub >= 0).all(axis=1)] if len(sub) else sub.reshape(0, 3)
        self.frames = np.ascontiguousarray(frames[:, self.vertices])
        self.first = first
        self.sub_first = first[self.vertices]
        self.diagonal = _diagonal(first)
        self.cfg = replace(cfg, weld=False, hashes=False, crc=False, effort=0, grid_trial=False,
                           rate_landing=False)
        self.trials = 0

    def setting(self, whole: EncoderConfig) -> EncoderConfig:
        """The patches' configuration of the whole's explicit ``whole``: the same grid step
        (as near as a power of two allows), residual step and bound in input units."""
        bits = whole.position_bits
        step = _step(self.first, bits)
        extent = float(np.ptp(self.first, axis=0).max())
        sub_extent = float(np.ptp(self.sub_first, axis=0).max())
        if extent > 0 and sub_extent > 0:
            bits = min(MAX_POSITION_BITS, max(1, round(bits - math.log2(extent / sub_extent))))
        sub_step = _step(self.sub_first, bits)
        qstep = min(QSTEP_MAX, max(1, round(whole.residual_qstep * step / sub_step)))
        sub_diagonal = _diagonal(self.sub_first)
        bound = whole.max_error * self.diagonal / sub_diagonal if sub_diagonal > 0 else whole.max_error
        return replace(self.cfg, qp=whole.qp, position_bits=bits, max_error=bound,
                       linear_bits=whole.linear_bits, translation_bits=whole.translation_bits,
                       residual_qstep=qstep)

    def error(self, whole: EncoderConfig) -> float:
        """Relative RMSE (the whole's first-frame diagonal) of the patches coded at ``whole``."""
        from famc.encoder.pipeline import encode_animation
        self.trials += 1
        result = encode_animation(self.frames, self.faces, self.setting(whole))
        miss = result.reconstruction.astype(np.float64) - self.frames
        rmse = math.sqrt(float(np.einsum("fvi,fvi->", miss, miss)) / (miss.shape[0] * miss.shape[1]))
        return rmse / self.diagonal if self.diagonal > 0 else 0.0


def _diagonal(first: np.ndarray) -> float:
    return float(np.linalg.norm(first.max(axis=0) - first.min(axis=0)))


def _step(first: np.ndarray, bits: int) -> float:
    """The grid step :func:`~famc.encoder.geometry.quantise_first_frame` gives ``first`` at ``bits``."""
    return float(process.float32_from_bits(quantise_first_frame(first, bits)[1]))
