"""Morph targets of famc's GLB: the quantised layout (``KHR_mesh_quantization``) and the float one.

Both cut the animation into *chunks* of at most ``max_targets`` morph
targets (one glTF mesh and node each, see :mod:`famc.decoder.formats.gltf`);
a chunk's frame ``j`` is ``base + Σ_k weights[j, k] · targets[k]`` in the
node's units (glTF 2.0 spec, "Morph Targets", "Applying Morph Data"),
before the node's scale ``S`` and translation.

Quantised layout (the default).  Every coordinate is coded on the grid
``S = 2 · max_error`` relative to the chunk's first frame (the base, kept as
float32), closed loop, so no decoded coordinate moves by more than
``max_error``:

* *key frames* every ``g`` frames (the cheapest ``g`` of :data:`GROUPS`):
  ``K_b = round(x_b - base)``, the displacement from the base;
* each frame ``t`` between keys ``a < t < b``: the residual
  ``R_t = round(x_t - base - α K_a - β K_b)`` after the linear interpolation
  of its two keys (``α = (b - t) / (b - a)``, ``β = (t - a) / (b - a)``, the
  weights of the two key targets in frame ``t``'s row).

A residual is stored as the cheapest of: nothing (all zero); non-normalised
BYTE, padded to 4 bytes per vertex (glTF "Data Alignment"); BYTE plus a
sparse *fix* target holding ``D - clip(D)`` for the few vertices beyond
±127 (glTF "Sparse Accessors"); a sparse target alone; SHORT (8 bytes);
FLOAT (only when SHORT overflows: the exact difference).  At most six
targets have a non-zero weight in any frame and eight between two frames,
the number glTF clients "SHOULD support" ("Applying Morph Data").

Float layout (``quantize=False``): target ``j`` of a chunk is frame
``first + j + 1`` minus the base, float32; weights are one-hot.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Target", "Chunk", "GROUPS", "quantised_chunks", "float_chunks"]

GROUPS = (2, 3, 4, 6, 8)          # key spacings tried per chunk (each costs one pass of numpy work)
_I8, _I16 = 127, 32767
_TARGET_OVERHEAD = 300            # JSON bytes of one more accessor + bufferView, about


@dataclass
class Target:
    """One morph target's POSITION displacements (dense ``(V, 3)`` or sparse ``(n, 3)``)."""
    name: str
    values: np.ndarray                      # int8, int16 or float32
    indices: np.ndarray | None = None       # sparse: strictly increasing vertex indices

    def nbytes(self, num_vertices: int) -> int:
        """Bytes in the binary chunk (dense rows padded to 4 bytes, glTF "Data Alignment")."""
        size = self.values.dtype.itemsize
        if self.indices is None:
            return num_vertices * -(-3 * size // 4) * 4
        return len(self.indices) * (_index_size(num_vertices) + 3 * size)


@dataclass
class Chunk:
    """Frames ``[first, first + len(weights))`` as one mesh: base, targets and one weight row per frame."""
    first: int
    base: np.ndarray                        # (V, 3) float32, node units
    targets: list[Target]
    weights: np.ndarray                     # (n, T) float32
    scale: float = 1.0                      # node scale: the dequantisation (KHR_mesh_quantization)
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def count(self) -> int:
        return len(self.weights)

    def nbytes(self) -> int:
        V = len(self.base)
        return (12 * V + sum(t.nbytes(V) + _TARGET_OVERHEAD for t in self.targets)
                + 8 * np.count_nonzero(self.weights))


def _index_size(num_vertices: int) -> int:
    return 2 if num_vertices <= 65536 else 4


def _sparse(name: str, D: np.ndarray, rows: np.ndarray) -> Target:
    """The rows ``rows`` of ``D`` as a sparse target, BYTE when they fit, else SHORT."""
    vals = D[rows]
    small = vals.min() >= -128 and vals.max() <= _I8
    return Target(name, vals.astype(np.int8 if small else np.int16), rows.astype(np.uint32))


def _residual(name: str, diff: np.ndarray) -> tuple[list[Target], np.ndarray]:
    """The cheapest targets for ``diff`` (V, 3) in grid units, and what they add up to.

    Rounding ``diff`` to integers is the only loss (at most half a grid unit
    per coordinate); FLOAT stores ``diff`` itself when SHORT would overflow.
    """
    V = len(diff)
    D = np.rint(diff)
    m = np.abs(D).max(axis=1)
    if not m.any():
        return [], np.zeros_like(diff)
    if m.max() > _I16:
        values = diff.astype(np.float32)
        return [Target(name, values)], values.astype(np.float64)
    idx = 2 if V <= 65536 else 4
    nz, big = np.flatnonzero(m), np.flatnonzero(m > _I8)
    cost = {"i16": 8 * V, "sparse": len(nz) * (idx + (3 if m.max() <= _I8 else 6))}
    if len(big) == 0:
        cost["i8"] = 4 * V
    else:
        fix_small = np.abs(D[big]).max() <= 2 * _I8
        cost["i8+fix"] = 4 * V + _TARGET_OVERHEAD + len(big) * (idx + (3 if fix_small else 6))
    kind = min(cost, key=cost.__getitem__)
    if kind == "sparse":
        targets = [_sparse(name, D, nz)]
    elif kind == "i16":
        targets = [Target(name, D.astype(np.int16))]
    else:
        dense = np.clip(D, -128, _I8)
        targets = [Target(name, dense.astype(np.int8))]
        if len(big):
            targets.append(_sparse(name + "_fix", D - dense, big))
    return targets, D


@dataclass
class _Coder:
    """Closed-loop coding of the chunk starting at ``frames[first]``, in grid units, key spacing ``g``."""
    frames: np.ndarray                      # (F, V, 3) float32, the whole animation
    first: int
    origin: np.ndarray
    step: float
    names: list[str]
    g: int
    max_targets: int
    targets: list[Target] = field(default_factory=list)
    rows: list[dict[int, float]] = field(default_factory=list)

    def x(self, t: int) -> np.ndarray:
        """Local frame ``t`` in grid units, float64 (one frame at a time: memory stays one frame)."""
        return (self.frames[self.first + t].astype(np.float64) - self.origin) / self.step

    def code(self) -> int:
        """Code groups of ``g`` frames while they fit in ``max_targets``; return the last frame coded."""
        self.base = self.x(0).astype(np.float32).astype(np.float64)
        keys: dict[int, tuple[np.ndarray, list[int]]] = {0: (np.zeros_like(self.base), [])}
        self.rows = [{}]
        a, last = 0, len(self.frames) - 1 - self.first
        while a < last:
            b = min(a + self.g, last)
            mark = (len(self.targets), len(self.rows))
            keys[b] = self._key(b)
            for t in range(a + 1, b):
                self._between(t, a, b, keys)
            self.rows.append({k: 1.0 for k in keys[b][1]})
            if len(self.targets) > self.max_targets:
                # The group does not fit: the chunk ends at key a (the next chunk starts there).
                del self.targets[mark[0]:], self.rows[mark[1]:]
                break
            keys.pop(a)
            a = b
        return a

    def _add(self, targets: list[Target]) -> list[int]:
        self.targets += targets
        return list(range(len(self.targets) - len(targets), len(self.targets)))

    def _key(self, b: int) -> tuple[np.ndarray, list[int]]:
        targets, recon = _residual(self.names[self.first + b], self.x(b) - self.base)
        return recon, self._add(targets)

    def _between(self, t: int, a: int, b: int, keys: dict) -> None:
        # The float32 weights the file stores are the ones the prediction uses (closed loop).
        alpha, beta = np.float32((b - t) / (b - a)), np.float32((t - a) / (b - a))
        (ka, ta), (kb, tb) = keys[a], keys[b]
        pred = self.base + float(alpha) * ka + float(beta) * kb
        targets, _ = _residual(self.names[self.first + t] + "_res", self.x(t) - pred)
        row = {k: float(alpha) for k in ta} | {k: float(beta) for k in tb}
        self.rows.append(row | {k: 1.0 for k in self._add(targets)})


def _weights(rows: list[dict[int, float]], num_targets: int) -> np.ndarray:
    w = np.zeros((len(rows), num_targets), dtype=np.float32)
    for j, row in enumerate(rows):
        for k, value in row.items():
            w[j, k] = value
    return w


def _quantised_chunk(frames: np.ndarray, first: int, step: float, g: int, max_targets: int,
                     names: list[str]) -> Chunk:
    """The chunk starting at frame ``first`` with key spacing ``g`` (as many frames as fit)."""
    lo, hi = frames[first].min(axis=0).astype(np.float64), frames[first].max(axis=0).astype(np.float64)
    origin = (lo + hi) / 2          # centred: the float32 base keeps the most precision
    coder = _Coder(frames, first, origin, step, names, g, max_targets)
    end = coder.code()
    return Chunk(first, coder.base.astype(np.float32), coder.targets,
                 _weights(coder.rows[:end + 1], len(coder.targets)), step, origin)


def quantised_chunks(frames: np.ndarray, max_error: float, max_targets: int, names: list[str]) -> list[Chunk]:
    """Chunks covering ``frames`` (F, V, 3) float32 with every coordinate within ``max_error``.

    Consecutive chunks share a frame (the last of one is the base of the next)
    so that playback interpolates across the switch.  Each chunk takes the key
    spacing of :data:`GROUPS` that costs the fewest bytes per frame.
    """
    step, F = 2.0 * max_error, len(frames)
    chunks, first = [], 0
    while first < F - 1:
        options = [_quantised_chunk(frames, first, step, g, max_targets, names)
                   for g in GROUPS if 2 * g <= max_targets] or \
                  [_quantised_chunk(frames, first, step, 1, max_targets, names)]
        best = min(options, key=lambda c: c.nbytes() / (c.count - 1))
        if not best.targets:
            # A still chunk keeps one (zero) target so that its animation, and the duration, exist.
            best.targets = [Target(names[first + best.count - 1], np.zeros_like(frames[0], np.int8))]
            best.weights = np.zeros((best.count, 1), np.float32)
        chunks.append(best)
        first += best.count - 1
    return chunks


def float_chunks(frames: np.ndarray, max_targets: int, names: list[str]) -> list[Chunk]:
    """Chunks of ``frames`` (F, V, 3) float32: one float32 target per frame after the base, one-hot weights."""
    F = len(frames)
    starts = list(range(0, max(F - 1, 1), max_targets))
    chunks = []
    for a in starts:
        b = min(a + max_targets, F - 1)
        targets = [Target(names[t], (frames[t] - frames[a]).astype(np.float32)) for t in range(a + 1, b + 1)]
        w = np.zeros((b - a + 1, b - a), dtype=np.float32)
        w[np.arange(1, b - a + 1), np.arange(b - a)] = 1.0
        chunks.append(Chunk(a, frames[a].astype(np.float32), targets, w))
    return chunks
