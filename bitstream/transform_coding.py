"""Coding of the per-part affine transforms of an animation segment (clause 7.4.3, docs/transforms.md).

:class:`TransformCodec` is the block codec of ``segment_transforms`` inside the
ANIMATION_SEGMENT payload's CABAC block (``rw.ae_block(s, "tq", codec)``).  Its
sizes come from the decoding context only: N frames from
``ctx.seq.segment_range(s.segment_index)``, K parts from the SKINNING_MODEL unit,
and the first frame's grid ``q1`` from the MESH unit gives the identity
transforms that predict the segment's first frame (so that every segment
decodes on its own).  The part graph's tree (:func:`part_parents`, from the
MESH faces and the SKINNING_MODEL labels) selects the contexts.  The syntax itself is
the one compiled walk of :mod:`famc.bitstream.transform_kernels` (which also
predicts from the parent's innovation with the segment's ``parent_innovation_weight``), which decodes,
encodes, counts (:func:`count_transforms`, the encoder's rate model) and traces
(:meth:`TransformCodec.decode_elements`, ``famc-trace --elements``).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import transform_kernels as tk
from famc.bitstream.cabac import sink
from famc.bitstream.derived import derived
from famc.bitstream.errors import BitstreamError
from famc.bitstream.process import identity_transforms, part_centroids
from famc.bitstream.units import UnitType

__all__ = ["TransformCodec", "NUM_CONTEXTS", "transform_limits", "segment_sizes", "part_parents", "part_edge_counts",
           "PRE_CTX_STATE", "encode_transforms", "decode_transforms",
           "count_transforms"]

#: Contexts of the codec: magnitude sets (class × magnitude × direction × prefix bin), signs, modes,
#: parent weights.
NUM_CONTEXTS = tk.WEIGHT_CTX_OFFSET + tk.NUM_CLASSES * tk.WEIGHT_CTX_PER_CLASS


def _pre_ctx_state() -> np.ndarray:
    """preCtxState of the codec's contexts (docs/transforms.md 7.4.3.3).

    Value sets: bin 0 says whether ``Abs(r) >> kR`` is 0.  With the context
    magnitude 0 (magnitude set 0, any direction) a zero is likely (preCtxState
    40: MPS 0, p(LPS) ~ 0.2); elsewhere bins start equiprobable (64) and adapt.
    Signs, modes and parent weights start equiprobable.
    """
    pre = np.full(NUM_CONTEXTS, 64, dtype=np.uint8)
    for c in range(tk.NUM_CLASSES):
        for d in range(tk.NUM_DIRECTIONS):
            pre[((c * tk.NUM_MAG_SETS) * tk.NUM_DIRECTIONS + d) * tk.CTX_PER_SET] = 40
    return pre


PRE_CTX_STATE = _pre_ctx_state()

_BLOCK = "segment_transforms"


def transform_limits(bl: int, bt: int) -> tuple[int, int]:
    """7.4.3.4: largest |linear entry| = 2^(bl+3) - 1, largest |translation| = 2^(20+bt) - 1."""
    return (1 << (bl + 3)) - 1, (1 << (20 + bt)) - 1


def segment_sizes(s: Any) -> tuple[int, int]:
    """(N, K) of the segment ``s`` from its decoding context (never from the block itself)."""
    first, end = s.ctx.seq.segment_range(int(s.segment_index))
    model = s.ctx.get(UnitType.SKINNING_MODEL)
    N, K = int(end - first), int(model.num_parts)
    if N < 1 or K < 1:
        raise BitstreamError("segment without frames or parts", element="segment_transforms",
                             value=(N, K), allowed="N >= 1, K >= 1")
    return N, K


def _precisions(s: Any) -> tuple[int, int]:
    """(bl, bt) of the segment, checked (7.4.1 gives their ranges)."""
    bl, bt = int(s.transform_linear_bits), int(s.transform_translation_bits)
    if not 0 <= bl <= 20:
        raise BitstreamError("transform precision out of range", element="transform_linear_bits",
                             value=bl, allowed="0..20")
    if not 0 <= bt <= 8:
        raise BitstreamError("transform precision out of range", element="transform_translation_bits",
                             value=bt, allowed="0..8")
    return bl, bt


def _identity(s: Any, K: int) -> np.ndarray:
    """7.4.3.2: the transforms of no motion, predicting the segment's first frame."""
    mesh = s.ctx.get(UnitType.MESH)
    model = s.ctx.get(UnitType.SKINNING_MODEL)
    labels = np.asarray(model.labels, dtype=np.int64)
    q1 = np.asarray(mesh.q1, dtype=np.int64)
    bl, bt = _precisions(s)
    return identity_transforms(part_centroids(q1, labels, K), bl, bt)


def part_edge_counts(faces: np.ndarray, labels: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """7.4.3.1: the part graph as ``(j, k, count)`` with j < k, by k then j: each edge (i0, i1),
    (i1, i2), (i2, i0) of each face whose two vertices lie in parts j and k counts once."""
    lf = np.asarray(labels, dtype=np.int64)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    a, b = lf.ravel(), np.roll(lf, -1, axis=1).ravel()
    cut = a != b
    hi, lo = np.maximum(a[cut], b[cut]), np.minimum(a[cut], b[cut])
    keys, counts = np.unique(hi * K + lo, return_counts=True)
    return keys % K, keys // K, counts.astype(np.int64)


def part_parents(faces: np.ndarray, labels: np.ndarray, K: int) -> np.ndarray:
    """7.4.3.1: the (K,) int64 tree of the part graph, ``-1 <= parent[k] < k``.

    Each edge (i0, i1), (i1, i2), (i2, i0) of each face whose two vertices lie
    in different parts j < k counts once for the pair (j, k).  ``parent[k]`` is
    the j < k of the largest count (the smallest j among equals); a part with
    no count towards a lower one takes ``k - 1``; ``parent[0] = -1``.  Parts
    are decoded in the order 0..K-1, so a part's parent is decoded before it
    in every frame.
    """
    lo, hi, counts = part_edge_counts(faces, labels, K)
    order = np.lexsort((lo, -counts, hi))          # by part, then most edges, then lowest index
    hi, lo = hi[order], lo[order]
    first = np.ones(hi.size, dtype=bool)
    first[1:] = hi[1:] != hi[:-1]
    parent = np.arange(K, dtype=np.int64) - 1
    parent[hi[first]] = lo[first]
    return parent


def _checked_parents(parent: Any, K: int) -> np.ndarray:
    arr = np.ascontiguousarray(parent, dtype=np.int64)
    if arr.shape != (K,) or np.any(arr < -1) or np.any(arr >= np.arange(K)):
        raise BitstreamError("not a part tree", element="parent", value=arr.shape,
                             allowed=f"({K},) with -1 <= parent[k] < k")
    return arr


def _checked_per_class(values: Any, top: int, element: str, what: str) -> np.ndarray:
    """(3,) integers 0..top, one per parameter class (the encoder's choice, never the writer's)."""
    arr = np.asarray([] if values is None else values)
    if arr.shape != (tk.NUM_CLASSES,) or arr.dtype.kind not in "iu" or np.any((arr < 0) | (arr > top)):
        raise BitstreamError(f"{what} missing or out of range", element=element,
                             value=None if values is None else arr.tolist(),
                             allowed=f"({tk.NUM_CLASSES},) integers 0..{top}")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _checked_modes(modes: Any) -> np.ndarray:
    """7.4.3.2: ``transform_pred_mode`` (3,), each 0..MAX_MODE."""
    return _checked_per_class(modes, tk.MAX_MODE, "transform_pred_mode", "transform prediction modes")


def _checked_weights(weights: Any) -> np.ndarray:
    """7.4.3.2: ``parent_innovation_weight`` (3,), each 0..MAX_WEIGHT."""
    return _checked_per_class(weights, tk.MAX_WEIGHT, "parent_innovation_weight", "parent innovation weights")


def _weights_or_zero(weights: Any) -> np.ndarray:
    """The weights of the low-level entry points: None is the weight 0 of every class (temporal only)."""
    if weights is None:
        return np.zeros(tk.NUM_CLASSES, dtype=np.int64)
    return _checked_weights(weights)


def _parents(s: Any, K: int) -> np.ndarray:
    """7.4.3.1: the part tree of the segment's context (MESH faces, SKINNING_MODEL labels)."""
    mesh, model = s.ctx.get(UnitType.MESH), s.ctx.get(UnitType.SKINNING_MODEL)
    return derived(s.ctx, f"part_parents/{K}", (mesh, model), lambda: part_parents(
        np.asarray(mesh.coded_faces, dtype=np.int64), np.asarray(model.labels, dtype=np.int64), K))


def encode_transforms(enc: Any, tq: np.ndarray, ident: np.ndarray, modes: np.ndarray, parent: np.ndarray,
                      ctx_base: int = 0, trace: np.ndarray | None = None, weights: Any = None) -> None:
    """Code ``modes``, ``weights`` (3,) (None: all 0) and ``tq`` (N, K, 12) int64 into the open block
    ``enc`` with :func:`tk.walk_transforms`.  Ranges and the part tree are the caller's to check."""
    sink.encode_walk(enc, tk.encode_transforms, tq, ident, modes, _weights_or_zero(weights), parent,
                     np.zeros_like(tq), np.int64(ctx_base),
                     np.int64(0), np.int64(0), np.zeros(5, dtype=np.int64), trace=trace, element=_BLOCK)


def decode_transforms(dec: Any, shape: tuple[int, int], ident: np.ndarray, parent: np.ndarray,
                      limits: tuple[int, int], ctx_base: int = 0,
                      trace: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Decode ``transform_pred_mode``, ``parent_innovation_weight`` (3,) and the (N, K, 12) ``tq``
    from the open block ``dec``: ``(tq, modes, weights, trace rows written)``.

    ``limits`` = (lin_max, tr_max) of 7.4.3.4.  With a ``trace`` buffer
    (:func:`sink.new_trace`), every element is recorded there with its indices,
    value, context and cost.  Corrupt data raises BitstreamError naming the value.
    """
    tq = np.zeros(tuple(shape) + (12,), dtype=np.int64)
    modes = np.zeros(tk.NUM_CLASSES, dtype=np.int64)
    weights = np.zeros(tk.NUM_CLASSES, dtype=np.int64)
    where = np.zeros(5, dtype=np.int64)
    try:
        code, rows = sink.decode_walk(dec, tk.decode_transforms, tq, ident, modes, weights,
                                      parent, np.zeros_like(tq), np.int64(ctx_base), np.int64(limits[0]),
                                      np.int64(limits[1]), where, trace=trace, element=_BLOCK)
    except BitstreamError as exc:   # engine error: name the value it stopped at
        raise _renamed(exc, _where_name(where)) from None
    n, k, e, pos = (int(v) for v in where[:4])
    if code == tk.TERR_RANGE:
        top = limits[1] if e >= 9 else limits[0]
        raise BitstreamError("decoded transform entry out of range", element=f"tq[{n}][{k}][{e}]",
                             bitpos=pos, value=int(where[4]), allowed=f"-{top}..{top}")
    if code != tk.TERR_NONE:
        raise BitstreamError(f"transform decoding error {code}", element=_where_name(where), bitpos=pos)
    return tq, modes, weights, rows


def count_transforms(ctx: np.ndarray, tq: np.ndarray, ident: np.ndarray, modes: np.ndarray,
                     parent: np.ndarray, ctx_base: int = 0, weights: Any = None) -> float:
    """Bits ``modes``, ``weights`` (None: all 0) and ``tq`` cost from the context states ``ctx``
    (advanced in place as the encoder would): the same walk as the coder, through the counting sink."""
    tq = np.ascontiguousarray(tq, dtype=np.int64)
    ident = np.ascontiguousarray(ident, dtype=np.int64)
    modes = np.ascontiguousarray(modes, dtype=np.int64)
    if tq.ndim != 3 or tq.shape[2] != 12 or ident.shape != (tq.shape[1], 12) or modes.shape != (tk.NUM_CLASSES,):
        raise ValueError("tq must be (N, K, 12), ident (K, 12) and modes (3,)")
    return sink.count_bits(tk.count_transforms, ctx, tq, ident, modes, _weights_or_zero(weights),
                           _checked_parents(parent, tq.shape[1]),
                           np.zeros_like(tq), np.int64(ctx_base), np.int64(0), np.int64(0),
                           np.zeros(5, dtype=np.int64), contexts=int(ctx_base) + NUM_CONTEXTS)


def _element_name(row: np.ndarray) -> str:
    name = tk.ELEMENT_NAMES.get(int(row[sink.T_ELEMENT]), "element")
    return name + "".join(f"[{int(i)}]" for i in row[sink.T_I0:sink.T_I2 + 1] if i >= 0)


def _element_value(row: np.ndarray) -> str:
    ctx = int(row[sink.T_CTX])
    where = f"ctx {ctx}, " if ctx >= 0 else ""
    return f"{int(row[sink.T_VALUE])}  ({where}{row[sink.T_COST] / sink.ONE_BIT:.3f} bits)"


class TransformCodec:
    """The block codec of ``segment_transforms()`` (7.4.3) on contexts ``ctx_base`` ... + NUM_CONTEXTS - 1."""

    num_contexts = NUM_CONTEXTS

    def __init__(self, ctx_base: int = 0) -> None:
        if not isinstance(ctx_base, (int, np.integer)) or ctx_base < 0:
            raise ValueError(f"ctx_base must be an int >= 0, got {ctx_base!r}")
        self.ctx_base = int(ctx_base)
        self.pre_ctx_state = PRE_CTX_STATE.copy()

    def _check_contexts(self, ctx: np.ndarray) -> None:
        if self.ctx_base + NUM_CONTEXTS > ctx.shape[0]:
            raise BitstreamError("CABAC block has too few contexts for segment_transforms",
                                 element="segment_transforms", value=ctx.shape[0],
                                 allowed=f">= {self.ctx_base + NUM_CONTEXTS}")

    def encode(self, enc: Any, s: Any, tq: Any) -> None:
        """Code ``s.transform_pred_mode``, ``s.parent_innovation_weight`` (3,) and ``tq`` (N, K, 12)
        int64 of segment ``s``, all chosen by the encoder (the writer decides nothing); the ranges
        are checked first."""
        self._check_contexts(enc.ctx)
        N, K = segment_sizes(s)
        tq = self._checked(tq, N, K, *_precisions(s))
        modes = _checked_modes(getattr(s, "transform_pred_mode", None))
        weights = _checked_weights(getattr(s, "parent_innovation_weight", None))
        encode_transforms(enc, tq, _identity(s, K), modes, _parents(s, K), self.ctx_base, weights=weights)

    @staticmethod
    def _checked(tq: Any, N: int, K: int, bl: int, bt: int) -> np.ndarray:
        arr = np.asarray(tq)
        if arr.shape != (N, K, 12) or arr.dtype.kind not in "iu":
            raise BitstreamError("transforms have the wrong shape or type", element="tq",
                                 value=f"{arr.shape} {arr.dtype}", allowed=f"({N}, {K}, 12) integers")
        arr = np.ascontiguousarray(arr, dtype=np.int64)
        lin_max, tr_max = transform_limits(bl, bt)
        for cols, top, what in ((slice(0, 9), lin_max, "linear"), (slice(9, 12), tr_max, "translation")):
            bad = np.argwhere(np.abs(arr[..., cols]) > top)
            if bad.size:
                n, k, e = (int(i) for i in bad[0])
                e += cols.start
                raise BitstreamError(f"{what} transform entry out of range", element=f"tq[{n}][{k}][{e}]",
                                     value=int(arr[n, k, e]), allowed=f"-{top}..{top}")
        return arr

    def _decode(self, dec: Any, s: Any, trace: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        self._check_contexts(dec.ctx)
        N, K = segment_sizes(s)
        tq, s.transform_pred_mode, s.parent_innovation_weight, rows = decode_transforms(
            dec, (N, K), _identity(s, K), _parents(s, K), transform_limits(*_precisions(s)), self.ctx_base, trace)
        return tq, rows

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        """Decode segment ``s``'s ``transform_pred_mode`` and ``parent_innovation_weight`` (stored in
        ``s``) and return its (N, K, 12)
        int64 ``tq``; corrupt data raises BitstreamError."""
        return self._decode(dec, s)[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list]:
        """``tq`` of segment ``s`` and one trace line per syntax element (``famc-trace --elements``).

        The trace buffer holds the most elements the block can have (3 modes, 3 weights, then
        prefix, lsb and sign of each of the 12·N·K values), so one decode suffices.
        """
        from famc.bitstream.syntax import TraceLine
        N, K = segment_sizes(s)
        trace = sink.new_trace(2 * tk.NUM_CLASSES + 3 * 12 * N * K)
        tq, rows = self._decode(dec, s, trace)
        return tq, [TraceLine(int(r[sink.T_BITPOS]), _element_name(r), None, _element_value(r))
                    for r in trace[:rows]]

    def summary(self, tq: Any) -> str:
        arr = np.asarray(tq)
        if arr.ndim != 3 or arr.size == 0:
            return f"transforms {arr.shape}"
        return (f"transforms {arr.shape[0]} frames x {arr.shape[1]} parts, "
                f"|linear| <= {int(np.abs(arr[..., :9]).max())}, "
                f"|translation| <= {int(np.abs(arr[..., 9:]).max())}")


def _where_name(where: np.ndarray) -> str:
    n, k, e = (int(v) for v in where[:3])
    if n < 0:
        return "transform_pred_mode" if n == -1 else "parent_innovation_weight"
    return f"transform_residual[{n}][{k}][{e}]"


def _renamed(exc: BitstreamError, element: str) -> BitstreamError:
    """The same error, naming the value being decoded instead of the whole block."""
    message = str(exc).split(f" (element {_BLOCK}", 1)[0]
    return type(exc)(message, element=element, bitpos=exc.bitpos, value=exc.value,
                     allowed=exc.allowed)
