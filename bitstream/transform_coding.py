"""Coding of the per-part affine transforms of an animation segment (clause 7.4.3, docs/transforms.md).

:class:`TransformCodec` is the block codec of ``segment_transforms`` inside the
ANIMATION_SEGMENT payload's CABAC block (``rw.ae_block(s, "tq", codec)``).  Its
sizes come from the decoding context only: N frames from
``ctx.seq.segment_range(s.segment_index)``, K parts from the SKINNING_MODEL unit,
and the first frame's grid ``q1`` from the MESH unit gives the identity
transforms that predict the segment's first frame (so that every segment
decodes on its own).  The value coding itself runs in
:mod:`famc.bitstream.transform_kernels`.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import transform_kernels as tk
from famc.bitstream.errors import BitstreamError
from famc.bitstream.process import identity_transforms, part_centroids
from famc.bitstream.units import UnitType

__all__ = ["TransformCodec", "NUM_CONTEXTS", "transform_limits", "segment_sizes",
           "choose_modes", "predict_frame", "ENTRY_CLASS", "PRE_CTX_STATE"]

#: Contexts of the codec: residual sets (class × magnitude set × prefix bin), then modes.
NUM_CONTEXTS = tk.NUM_VALUE_CONTEXTS + tk.NUM_CLASSES * tk.MODE_CTX_PER_CLASS


def _pre_ctx_state() -> np.ndarray:
    """preCtxState of the codec's contexts (docs/transforms.md 7.4.3.3).

    Value sets: bin 0 says whether ``Abs(r) >> kR`` is 0.  With the previous
    residual 0 (set 0) a zero is likely (preCtxState 40: MPS 0, p(LPS) ~ 0.2);
    elsewhere bins start equiprobable (64) and adapt.  Modes start equiprobable.
    """
    pre = np.full(NUM_CONTEXTS, 64, dtype=np.uint8)
    for c in range(tk.NUM_CLASSES):
        pre[(c * tk.NUM_MAG_SETS) * tk.CTX_PER_SET] = 40
    return pre


PRE_CTX_STATE = _pre_ctx_state()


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


#: Parameter class of each of the 12 entries (7.4.3.1): diagonal 0, off-diagonal 1, translation 2.
ENTRY_CLASS = np.array([0, 1, 1, 1, 0, 1, 1, 1, 0, 2, 2, 2], dtype=np.int64)


def predict_frame(tq: np.ndarray, n: int, ident: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """7.4.3.2: the (K, 12) int64 prediction of frame ``n`` from the decoded frames ``tq[:n]``.

    The same values as the kernels' ``prediction`` (numpy, for the encoder's
    closed-loop quantiser, which chooses frame ``n`` once frames < n are fixed).
    """
    if n == 0:
        return np.asarray(ident, dtype=np.int64).copy()
    x1 = np.asarray(tq[n - 1], dtype=np.int64)
    if n == 1:
        return x1.copy()
    m = np.asarray(modes, dtype=np.int64)[ENTRY_CLASS]
    return x1 + ((m * (x1 - np.asarray(tq[n - 2], dtype=np.int64))) >> 1)


def _residuals(tq: np.ndarray, ident: np.ndarray, mode: int) -> np.ndarray:
    """The residuals of 7.4.3.2 for one prediction mode, all entries (numpy, encoder side)."""
    pred = np.empty_like(tq)
    pred[0] = ident
    if tq.shape[0] > 1:
        pred[1] = tq[0]
    if tq.shape[0] > 2:
        x1, x2 = tq[1:-1], tq[:-2]
        pred[2:] = x1 + ((mode * (x1 - x2)) >> 1)
    return tq - pred


def choose_modes(tq: np.ndarray, ident: np.ndarray) -> np.ndarray:
    """Encoder decision (informative): per class the mode of least ``Σ log2(1 + |r|)``."""
    entries = [np.array([0, 4, 8]), np.array([1, 2, 3, 5, 6, 7]), np.arange(9, 12)]
    cost = np.empty((tk.NUM_CLASSES, tk.MAX_MODE + 1))
    for mode in range(tk.MAX_MODE + 1):
        r = np.abs(_residuals(tq, ident, mode)).astype(np.float64)
        for c, cols in enumerate(entries):
            cost[c, mode] = np.log2(1.0 + r[..., cols]).sum()
    return np.argmin(cost, axis=1).astype(np.int64)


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
        """Code ``tq`` (N, K, 12) int64 of segment ``s``; the ranges are checked first."""
        self._check_contexts(enc.ctx)
        N, K = segment_sizes(s)
        tq = self._checked(tq, N, K, *_precisions(s))
        ident = _identity(s, K)
        modes = choose_modes(tq, ident)
        res = np.zeros_like(tq)
        enc.run(tk.encode_transforms, tq, ident, modes, res, np.int64(self.ctx_base),
                element="segment_transforms")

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

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        """Decode the (N, K, 12) int64 ``tq`` of segment ``s``; corrupt data raises BitstreamError."""
        self._check_contexts(dec.ctx)
        N, K = segment_sizes(s)
        bl, bt = _precisions(s)
        ident = _identity(s, K)
        tq = np.zeros((N, K, 12), dtype=np.int64)
        res = np.zeros((N, K, 12), dtype=np.int64)
        modes = np.zeros(tk.NUM_CLASSES, dtype=np.int64)
        where = np.zeros(5, dtype=np.int64)
        lin_max, tr_max = transform_limits(bl, bt)
        try:
            code = dec.run(tk.decode_transforms, tq, ident, modes, res, np.int64(self.ctx_base),
                           np.int64(lin_max), np.int64(tr_max), where, element=_BLOCK)
        except BitstreamError as exc:   # engine error: name the value it stopped at
            raise _renamed(exc, _where_name(where)) from None
        n, k, e, pos = (int(v) for v in where[:4])
        if code == tk.TERR_RANGE:
            top = tr_max if e >= 9 else lin_max
            raise BitstreamError("decoded transform entry out of range", element=f"tq[{n}][{k}][{e}]",
                                 bitpos=pos, value=int(where[4]), allowed=f"-{top}..{top}")
        if code != tk.TERR_NONE:
            raise BitstreamError(f"transform decoding error {code}", element=_where_name(where),
                                 bitpos=pos)
        return tq

    def summary(self, tq: Any) -> str:
        arr = np.asarray(tq)
        if arr.ndim != 3 or arr.size == 0:
            return f"transforms {arr.shape}"
        return (f"transforms {arr.shape[0]} frames x {arr.shape[1]} parts, "
                f"|linear| <= {int(np.abs(arr[..., :9]).max())}, "
                f"|translation| <= {int(np.abs(arr[..., 9:]).max())}")


_BLOCK = "segment_transforms"


def _where_name(where: np.ndarray) -> str:
    n, k, e = (int(v) for v in where[:3])
    return "transform_pred_mode" if n < 0 else f"transform_residual[{n}][{k}][{e}]"


def _renamed(exc: BitstreamError, element: str) -> BitstreamError:
    """The same error, naming the value being decoded instead of the whole block."""
    message = str(exc).split(f" (element {_BLOCK}", 1)[0]
    return type(exc)(message, element=element, bitpos=exc.bitpos, value=exc.value,
                     allowed=exc.allowed)
