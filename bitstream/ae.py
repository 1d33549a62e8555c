"""Binarisations of ``ae(v)`` syntax elements (clause 9.5), as descriptors for syntax structures.

A structure names an element's binarisation and contexts once, e.g.
``rw.ae(s, "num_parts", UEGk(k=0, ucoff=8, ctx_base=0, n_ctx=4), 1, 256)``;
the reader decodes it with the CABAC decoder of the open block, the writer
encodes it, and the specification generator prints its binarisation.  Bulk
data (millions of coefficients) is coded by compiled kernels instead, but with
the same binarisations (``famc.bitstream.cabac.binarization``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


class Binarization(Protocol):
    def encode(self, enc, value: int, element: str | None = None) -> None: ...
    def decode(self, dec, element: str | None = None) -> int: ...


@dataclass(frozen=True)
class FL:
    """Fixed length, ``nbits`` bypass bins, most significant first (9.5.1)."""
    nbits: int

    def encode(self, enc, value: int, element: str | None = None) -> None:
        enc.fl(value, self.nbits, element=element)

    def decode(self, dec, element: str | None = None) -> int:
        return dec.fl(self.nbits, element=element)


@dataclass(frozen=True)
class Flag:
    """One context-coded bin with context ``ctx``."""
    ctx: int

    def encode(self, enc, value: int, element: str | None = None) -> None:
        enc.decision(self.ctx, int(value), element=element)

    def decode(self, dec, element: str | None = None) -> int:
        return dec.decision(self.ctx, element=element)


@dataclass(frozen=True)
class TU:
    """Truncated unary with cMax ``cmax``; bin i uses context ``ctx_base + min(i, n_ctx - 1)`` (9.5.3, contexts 9.5.6)."""
    cmax: int
    ctx_base: int
    n_ctx: int

    def encode(self, enc, value: int, element: str | None = None) -> None:
        enc.tu(value, self.ctx_base, self.n_ctx, self.cmax, element=element)

    def decode(self, dec, element: str | None = None) -> int:
        return dec.tu(self.ctx_base, self.n_ctx, self.cmax, element=element)


@dataclass(frozen=True)
class EGk:
    """k-th order Exp-Golomb, bypass bins (9.5.4)."""
    k: int

    def encode(self, enc, value: int, element: str | None = None) -> None:
        enc.egk(value, self.k, element=element)

    def decode(self, dec, element: str | None = None) -> int:
        return dec.egk(self.k, element=element)


@dataclass(frozen=True)
class UEGk:
    """UEGk (9.5.5): TU prefix (cutoff ``ucoff``, contexts as TU), EGk bypass suffix, bypass sign."""
    k: int
    ucoff: int
    ctx_base: int
    n_ctx: int
    signed: bool = False

    def encode(self, enc, value: int, element: str | None = None) -> None:
        enc.uegk(value, self.ctx_base, self.n_ctx, self.k, self.ucoff, self.signed, element=element)

    def decode(self, dec, element: str | None = None) -> int:
        return dec.uegk(self.ctx_base, self.n_ctx, self.k, self.ucoff, self.signed, element=element)
