"""7.3 skinning_model(): the partition of the vertices, their influences and weights.

The payload states the number of parts K, the weight precision W and the most
influences a vertex may have; a CABAC block then carries every vertex's part
(``part_labels``) and, when W > 0, which of its candidate parts θ(v) influence
it and with which weights (``vertex_influences``).  θ(v) is derived from the
mesh and the decoded labels (:mod:`famc.bitstream.influences`, 8.2.2); the
vertex's own weight is derived from the coded ones so that every row of
weights sums to 2^W exactly (8.2.5).  Each block is one compiled walk of
:mod:`famc.bitstream.skinning_kernels`, run here to decode, encode, count bits
(``count``, for the encoder's decisions) or trace every element
(``decode_elements``, for ``famc-trace --elements``); docs/skinning-model.md is
the clause.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from famc.bitstream import skinning_kernels as sk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacEncoder
from famc.bitstream.derived import derived
from famc.bitstream.errors import BitstreamError
from famc.bitstream.influences import part_graph, vertex_adjacency
from famc.bitstream.levels import get_level
from famc.bitstream.stream import DecodingContext, register_payload
from famc.bitstream.syntax import SyntaxEngine, TraceLine, syntax_structure
from famc.bitstream.units import UnitType

#: Largest weight_bits (weights in units of 2^-W).
MAX_WEIGHT_BITS = 12
#: Non-own weights satisfy |w| < 2^(W + WEIGHT_RANGE_BITS) (8.2.5).
WEIGHT_RANGE_BITS = 3

#: preCtxState of the block's contexts (Table 7-4).  Rank bin 0 after unanimous
#: neighbours and the "unused" flags of candidates no neighbour uses start skewed;
#: the rest start equiprobable.
PRE_CTX_STATE = np.full(sk.NUM_CTX, 64, dtype=np.uint8)
PRE_CTX_STATE[sk.CTX_RANK + 0] = 20          # unanimous neighbours: rank 0 is likely
PRE_CTX_STATE[sk.CTX_USED + 2 * 1 + 0] = 30  # same-part neighbours do not use k: likely unused
PRE_CTX_STATE[sk.CTX_USED + 2 * 1 + 1] = 30
PRE_CTX_STATE[sk.CTX_USED + 2 * 0 + 0] = 90  # a same-part neighbour uses k: likely used
PRE_CTX_STATE[sk.CTX_USED + 2 * 0 + 1] = 90
PRE_CTX_STATE.setflags(write=False)


@dataclass
class SkinningModelPayload:
    """Partition ``labels`` (V,), ``influences`` (V, L) and ``weights`` (V, L), L = max_influences.

    ``influences[v]`` is the own part, then the used candidates in increasing
    part index, then -1; ``weights[v]`` the matching integer weights in units of
    2^-W (0 in unused columns), ``weights[v, 0] = 2^W - sum(weights[v, 1:])``.
    With W = 0 the model is one-hot: ``influences[:, 1:] = -1``, ``weights[:, 0] = 1``.
    """
    ctx: DecodingContext | None = field(default=None, repr=False, compare=False)
    num_parts: int = 1
    weight_bits: int = 0
    max_influences: int = 1
    labels: Any = None
    influences: Any = None
    weights: Any = None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SkinningModelPayload):
            return NotImplemented
        return ((self.num_parts, self.weight_bits, self.max_influences)
                == (other.num_parts, other.weight_bits, other.max_influences)
                and all(np.array_equal(a, b) for a, b in (
                    (self.labels, other.labels), (self.influences, other.influences),
                    (self.weights, other.weights))))


def _mesh(s: SkinningModelPayload) -> tuple[int, np.ndarray]:
    """(V, faces) from the decoding context: the sequence header and the mesh unit."""
    ctx = s.ctx
    mesh = ctx.get(UnitType.MESH) if ctx is not None else None
    if ctx is None or ctx.seq is None or mesh is None or getattr(mesh, "faces", None) is None:
        raise BitstreamError("skinning_model needs the sequence header and the mesh unit before it",
                             element="skinning_model")
    V = int(ctx.seq.num_vertices)
    faces = np.asarray(mesh.coded_faces)
    if (faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer)
            or (faces.size and (faces.min() < 0 or faces.max() >= V))):
        raise BitstreamError("mesh faces do not index the sequence's vertices", element="faces",
                             value=f"shape {faces.shape}", allowed=f"(T, 3) in 0..{V - 1}")
    return V, faces.astype(np.int64)


def _adjacency(s: SkinningModelPayload, V: int, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """8.2.2 vertex adjacency, derived once per mesh (both blocks and the encoder's passes use it)."""
    mesh = s.ctx.get(UnitType.MESH)
    return derived(s.ctx, f"vertex_adjacency/{V}", (mesh,), lambda: vertex_adjacency(faces, V))


def _fail(element: str, message: str, bitpos: int | None, value: object, allowed: str) -> None:
    raise BitstreamError(message, element=element, bitpos=bitpos, value=value, allowed=allowed)


def _int_array(value: Any, shape: tuple[int, ...], element: str, bitpos: int | None) -> np.ndarray:
    """``value`` as a writable C int64 array: the walks have one numba signature for every mode."""
    a = np.asarray(value) if value is not None else None
    if a is None or a.shape != shape or not (np.issubdtype(a.dtype, np.integer) or a.size == 0):
        _fail(element, "array has the wrong shape or type", bitpos,
              None if a is None else f"{a.dtype} {a.shape}", f"int {shape}")
    a = np.ascontiguousarray(a, dtype=np.int64)
    return a if a.flags.writeable else a.copy()


def _label_bits(num_parts: int) -> int:
    """Bits of part_label_value: Ceil(Log2(K))."""
    return int(num_parts - 1).bit_length()


# -- running the walks of skinning_kernels (famc.bitstream.cabac.sink, "running a walk") ------

def _decode(dec: Any, kernel: Any, args: tuple, rows: int, element: str) -> np.ndarray:
    """Decode with ``kernel``; the trace of every element when ``rows`` (a bound) > 0."""
    trace = sink.new_trace(rows) if rows > 0 else None
    _, n = sink.decode_walk(dec, kernel, *args, trace=trace, element=element)
    return trace[:n] if trace is not None else sink.new_trace()


def _trace_lines(trace: np.ndarray) -> list[TraceLine]:
    """One line per traced element: name[vertex][part], value, ctxIdx of its first bin
    (``+``: its later bins use the following contexts) and its cost in bits."""
    lines = []
    for el, v, k, _, value, ctx, cost, pos in trace.tolist():
        name = sk.ELEMENT_NAMES[el] + f"[{v}]" + (f"[{k}]" if k >= 0 else "")
        where = "" if ctx < 0 else f"ctx {ctx}{'+' if el in sk.MULTI_CTX_ELEMENTS else ''}, "
        lines.append(TraceLine(pos, name, None, f"{value}  ({where}{cost / sink.ONE_BIT:.3f} bits)"))
    return lines


class PartLabelsCodec:
    """7.3.2 part_labels( ): the part of every vertex (walk: skinning_kernels.walk_labels)."""

    element = "part_labels"

    def _args(self, s: SkinningModelPayload, value: Any, bitpos: int | None) -> tuple:
        """The walk's arguments: ``value`` checked, or zeros to decode into (``value`` None),
        K, the vertex adjacency, two scratch arrays, the label bits, the status."""
        V, faces = _mesh(s)
        K = int(s.num_parts)
        if value is None:
            labels = np.zeros(V, dtype=np.int64)
        else:
            labels = _int_array(value, (V,), "labels", bitpos)
            if labels.min() < 0 or labels.max() >= K:
                _fail("labels", "part label out of range", bitpos,
                      int(labels.min() if labels.min() < 0 else labels.max()), f"0..{K - 1}")
            _check_nonempty(labels, K, bitpos)
        scratch = np.zeros(K, np.int64), np.zeros(K, np.int64)
        return (labels, K, *_adjacency(s, V, faces), *scratch, _label_bits(K),
                np.zeros(3, np.int64))

    def encode(self, enc: CabacEncoder, s: SkinningModelPayload, value: Any) -> None:
        sink.encode_walk(enc, sk.encode_labels, *self._args(s, value, enc.bitpos), element=self.element)

    def count(self, ctx: np.ndarray, s: SkinningModelPayload, value: Any) -> float:
        """Bits ``value`` costs from the context states ``ctx`` (advanced in place)."""
        return sink.count_bits(sk.count_labels, ctx, *self._args(s, value, None), contexts=sk.NUM_CTX)

    def decode(self, dec: Any, s: SkinningModelPayload) -> np.ndarray:
        return self._decode(dec, s, traced=False)[0]

    def decode_elements(self, dec: Any, s: SkinningModelPayload) -> tuple[np.ndarray, list]:
        """The labels and one trace line per element (``famc-trace --elements``)."""
        labels, trace = self._decode(dec, s, traced=True)
        return labels, _trace_lines(trace)

    def _decode(self, dec: Any, s: SkinningModelPayload, traced: bool) -> tuple[np.ndarray, np.ndarray]:
        args = self._args(s, None, None)
        labels, K = args[0], args[1]
        # At most three elements per vertex: rank, previous-label flag, value.
        trace = _decode(dec, sk.decode_labels, args, 3 * labels.size if traced else 0, self.element)
        code, v, val = (int(x) for x in args[-1])
        if code == sk.ST_LABEL_RANGE:
            _fail("part_label_value", f"part label of vertex {v} out of range", dec.bitpos,
                  val, f"0..{K - 1}")
        if code == sk.ST_LABEL_REDUNDANT:
            _fail("part_label_value", f"part label of vertex {v} coded as a value although "
                  "part_label_rank or part_label_prev_flag codes it", dec.bitpos, val,
                  "a label neither ranked nor the previous vertex's")
        _check_nonempty(labels, K, dec.bitpos)
        return labels, trace

    def summary(self, value: Any) -> str:
        a = np.asarray(value)
        return f"{a.size} labels in {int(a.max()) + 1 if a.size else 0} parts"


def _check_nonempty(labels: np.ndarray, K: int, bitpos: int | None) -> None:
    empty = np.flatnonzero(np.bincount(labels, minlength=K) == 0)
    if empty.size:
        _fail("part_labels", f"{empty.size} part(s) without a vertex", bitpos, int(empty[0]),
              f"every part 0..{K - 1} has a vertex")


class VertexInfluencesCodec:
    """7.3.3 vertex_influences( ): used candidates and weights (sets ``s.weights`` too;
    walk: skinning_kernels.walk_influences)."""

    element = "vertex_influences"

    def _args(self, s: SkinningModelPayload, value: Any, bitpos: int | None) -> tuple:
        """The walk's arguments: labels, influences and weights (checked; -1 / 0 when
        decoding, ``value`` None), W, the vertex adjacency, the part graph, the status."""
        V, faces = _mesh(s)
        K, W, M = int(s.num_parts), int(s.weight_bits), int(s.max_influences)
        labels = _int_array(s.labels, (V,), "labels", bitpos)
        cptr, cand = part_graph(faces, labels, K)
        if value is None:
            infl, wts = np.full((V, M), -1, dtype=np.int64), np.zeros((V, M), dtype=np.int64)
        else:
            infl = _int_array(value, (V, M), "influences", bitpos)
            wts = _int_array(s.weights, (V, M), "weights", bitpos)
            check_influences(labels, infl, wts, K, W, cptr, cand, bitpos)
        return labels, infl, wts, W, *_adjacency(s, V, faces), cptr, cand, np.zeros(3, np.int64)

    def encode(self, enc: CabacEncoder, s: SkinningModelPayload, value: Any) -> None:
        sink.encode_walk(enc, sk.encode_influences, *self._args(s, value, enc.bitpos), element=self.element)

    def count(self, ctx: np.ndarray, s: SkinningModelPayload, value: Any) -> float:
        """Bits ``value`` (with ``s.weights``) costs from the context states ``ctx`` (advanced in place)."""
        return sink.count_bits(sk.count_influences, ctx, *self._args(s, value, None), contexts=sk.NUM_CTX)

    def decode(self, dec: Any, s: SkinningModelPayload) -> np.ndarray:
        return self._decode(dec, s, traced=False)[0]

    def decode_elements(self, dec: Any, s: SkinningModelPayload) -> tuple[np.ndarray, list]:
        """The influences and one trace line per element (``famc-trace --elements``)."""
        infl, trace = self._decode(dec, s, traced=True)
        return infl, _trace_lines(trace)

    def _decode(self, dec: Any, s: SkinningModelPayload, traced: bool) -> tuple[np.ndarray, np.ndarray]:
        args = self._args(s, None, dec.bitpos)
        labels, infl, wts, W = args[:4]
        rows = 0
        if traced:          # at most a flag per candidate of θ(v) and L - 1 weights per vertex
            theta = np.diff(args[6])[labels]
            rows = int((theta + np.minimum(theta, infl.shape[1] - 1)).sum())
        trace = _decode(dec, sk.decode_influences, args, rows, self.element)
        code, v, val = (int(x) for x in args[-1])
        if code == sk.ST_WEIGHT_RANGE:
            lim = 1 << (W + WEIGHT_RANGE_BITS)
            _fail("weight_delta", f"influence weight of vertex {v} out of range", dec.bitpos,
                  val, f"{-lim + 1}..{lim - 1}")
        infl[:, 0] = labels
        wts[:, 0] = (1 << W) - wts[:, 1:].sum(axis=1)
        s.weights = wts
        return infl, trace

    def summary(self, value: Any) -> str:
        a = np.asarray(value)
        used = int((a[:, 1:] >= 0).sum()) if a.ndim == 2 else 0
        return f"{used} influences besides the own parts of {a.shape[0]} vertices"


def check_influences(labels: np.ndarray, infl: np.ndarray, wts: np.ndarray, K: int, W: int,
                     cptr: np.ndarray, cand: np.ndarray, bitpos: int | None) -> None:
    """The writer's checks of 7.3.3 semantics: what the decoder would reconstruct is ``infl``/``wts``."""
    V, M = infl.shape
    if not np.array_equal(infl[:, 0], labels):
        v = int(np.flatnonzero(infl[:, 0] != labels)[0])
        _fail("influences", f"column 0 of vertex {v} is not its own part", bitpos,
              int(infl[v, 0]), str(int(labels[v])))
    rest = infl[:, 1:]
    used = rest >= 0
    bad = (rest < -1) | (rest >= K)
    # Used columns come first, in strictly increasing part index.
    bad[:, 1:] |= (used[:, 1:] & ~used[:, :-1]) | (used[:, 1:] & (rest[:, 1:] <= rest[:, :-1]))
    keys = np.where(used, labels[:, None] * K + rest, -1)
    row = np.repeat(np.arange(K, dtype=np.int64), np.diff(cptr))
    bad |= used & ~np.isin(keys, row * K + cand)
    lim = 1 << (W + WEIGHT_RANGE_BITS)
    w = wts[:, 1:]
    bad |= np.where(used, np.abs(w) >= lim, w != 0)
    if bad.any():
        v = int(np.flatnonzero(bad.any(axis=1))[0])
        _fail("influences", f"vertex {v}: influences must be candidate parts θ(v) in increasing "
              f"order, then -1; their weights |w| < {lim}, 0 when unused", bitpos,
              (infl[v].tolist(), wts[v].tolist()), "see 7.3.3")
    own = (1 << W) - w.sum(axis=1)
    if not np.array_equal(wts[:, 0], own):
        v = int(np.flatnonzero(wts[:, 0] != own)[0])
        _fail("weights", f"own weight of vertex {v} is not 2^W minus the others", bitpos,
              int(wts[v, 0]), str(int(own[v])))


def one_hot_influences(rw: SyntaxEngine, s: SkinningModelPayload) -> None:
    """W = 0 (8.2.5): nothing is coded; influences = (label, -1, ...), weights = (1, 0, ...).

    Does nothing when W > 0 (vertex_influences( ) coded them).
    """
    if s.weight_bits > 0:
        return
    V = len(s.labels)
    infl = np.full((V, int(s.max_influences)), -1, dtype=np.int64)
    infl[:, 0] = s.labels
    wts = np.zeros_like(infl)
    wts[:, 0] = 1
    if rw.reading:
        s.influences, s.weights = infl, wts
    elif not (np.array_equal(s.influences, infl) and np.array_equal(s.weights, wts)):
        raise BitstreamError("with weight_bits 0 the model is one-hot", element="influences",
                             allowed="influences (label, -1, ...), weights (1, 0, ...)")


LABELS = PartLabelsCodec()
INFLUENCES = VertexInfluencesCodec()


@syntax_structure("skinning_model")
def skinning_model(rw: SyntaxEngine, s: SkinningModelPayload) -> None:
    num_vertices, _ = _mesh(s)
    level = get_level(s.ctx.seq.level_idc)
    rw.ue(s, "num_parts", 1, min(num_vertices, level.max_parts))
    rw.u(s, "weight_bits", 4, 0, 12)   # MAX_WEIGHT_BITS
    rw.ue(s, "max_influences", 1, level.max_influences)
    rw.cabac_begin("skinning_model_data", PRE_CTX_STATE)
    rw.ae_block(s, "labels", LABELS, name="part_labels")
    if s.weight_bits > 0:
        rw.ae_block(s, "influences", INFLUENCES, name="vertex_influences")
    one_hot_influences(rw, s)   # W = 0: influences and weights inferred (8.2.5)
    rw.cabac_end("skinning_model_data")


register_payload(UnitType.SKINNING_MODEL, skinning_model, SkinningModelPayload)

__all__ = ["SkinningModelPayload", "skinning_model", "PartLabelsCodec", "VertexInfluencesCodec",
           "LABELS", "INFLUENCES", "PRE_CTX_STATE", "MAX_WEIGHT_BITS", "WEIGHT_RANGE_BITS",
           "check_influences"]
