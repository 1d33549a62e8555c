"""A pure-Python CABAC engine transcribed line by line from H.264 9.3 (tests only).

Deliberately naive: separate pStateIdx / valMPS per context, bit-at-a-time
RenormE / RenormD, a list of bits as output.  It uses only the three normative
tables of famc (themselves checked against invariants), none of the engine's
derived fast-path tables, so agreement with :mod:`famc.bitstream.cabac.engine`
means the fast engine computes the spec.

Bins are described as tuples: ``("d", ctx_idx, bin)`` decision, ``("b", bin)``
bypass, ``("t", bin)`` terminate.  The ``bins_*`` functions give the bin strings
of the binarisations (docs/cabac.md 9.4) straight from their definitions.
"""
from __future__ import annotations

from famc.bitstream.cabac.tables import RANGE_TAB_LPS, TRANS_IDX_LPS, TRANS_IDX_MPS


class RefEncoder:
    """H.264 9.3.4: InitEncoder, EncodeDecision, EncodeBypass, EncodeTerminate, EncodeFlush."""

    def __init__(self, pre_ctx_state) -> None:
        self.state = [63 - p if p <= 63 else p - 64 for p in pre_ctx_state]
        self.mps = [0 if p <= 63 else 1 for p in pre_ctx_state]
        self.low, self.range = 0, 510
        self.first, self.outstanding = True, 0
        self.bits: list[int] = []

    def _put_bit(self, b: int) -> None:
        if self.first:
            self.first = False
        else:
            self.bits.append(b)
        while self.outstanding > 0:
            self.bits.append(1 - b)
            self.outstanding -= 1

    def _renorm(self) -> None:
        while self.range < 256:
            if self.low < 256:
                self._put_bit(0)
            elif self.low >= 512:
                self.low -= 512
                self._put_bit(1)
            else:
                self.low -= 256
                self.outstanding += 1
            self.range <<= 1
            self.low <<= 1

    def decision(self, ctx_idx: int, b: int) -> None:
        s = self.state[ctx_idx]
        lps = int(RANGE_TAB_LPS[s][(self.range >> 6) & 3])
        self.range -= lps
        if b != self.mps[ctx_idx]:
            self.low += self.range
            self.range = lps
            if s == 0:
                self.mps[ctx_idx] = 1 - self.mps[ctx_idx]
            self.state[ctx_idx] = int(TRANS_IDX_LPS[s])
        else:
            self.state[ctx_idx] = int(TRANS_IDX_MPS[s])
        self._renorm()

    def bypass(self, b: int) -> None:
        self.low <<= 1
        if b:
            self.low += self.range
        if self.low >= 1024:
            self._put_bit(1)
            self.low -= 1024
        elif self.low < 512:
            self._put_bit(0)
        else:
            self.low -= 512
            self.outstanding += 1

    def terminate(self, b: int) -> None:
        self.range -= 2
        if b:
            self.low += self.range
            self.range = 2
            self._renorm()
            self._put_bit((self.low >> 9) & 1)
            v = ((self.low >> 7) & 3) | 1
            self.bits += [(v >> 1) & 1, v & 1]
        else:
            self._renorm()

    def code(self, bins) -> None:
        for item in bins:
            if item[0] == "d":
                self.decision(item[1], item[2])
            elif item[0] == "b":
                self.bypass(item[1])
            else:
                self.terminate(item[1])

    def finish(self) -> bytes:
        """Terminate bin 1 (EncodeFlush), zero bits to the byte boundary, the bytes."""
        self.terminate(1)
        bits = self.bits + [0] * (-len(self.bits) % 8)
        return bytes(int("".join(map(str, bits[i:i + 8])), 2) for i in range(0, len(bits), 8))


class RefDecoder:
    """H.264 9.3.1.2 and 9.3.3.2: bit-at-a-time decoding, zeros past the end."""

    def __init__(self, data: bytes, pre_ctx_state) -> None:
        self.bits = [(byte >> (7 - i)) & 1 for byte in data for i in range(8)]
        self.pos = 0
        self.state = [63 - p if p <= 63 else p - 64 for p in pre_ctx_state]
        self.mps = [0 if p <= 63 else 1 for p in pre_ctx_state]
        self.range = 510
        self.offset = self._read(9)

    def _read(self, n: int) -> int:
        v = 0
        for _ in range(n):
            v = (v << 1) | (self.bits[self.pos] if self.pos < len(self.bits) else 0)
            self.pos += 1
        return v

    def _renorm(self) -> None:
        while self.range < 256:
            self.range <<= 1
            self.offset = (self.offset << 1) | self._read(1)

    def decision(self, ctx_idx: int) -> int:
        s = self.state[ctx_idx]
        lps = int(RANGE_TAB_LPS[s][(self.range >> 6) & 3])
        self.range -= lps
        if self.offset >= self.range:
            b = 1 - self.mps[ctx_idx]
            self.offset -= self.range
            self.range = lps
            if s == 0:
                self.mps[ctx_idx] = 1 - self.mps[ctx_idx]
            self.state[ctx_idx] = int(TRANS_IDX_LPS[s])
        else:
            b = self.mps[ctx_idx]
            self.state[ctx_idx] = int(TRANS_IDX_MPS[s])
        self._renorm()
        return b

    def bypass(self) -> int:
        self.offset = (self.offset << 1) | self._read(1)
        if self.offset >= self.range:
            self.offset -= self.range
            return 1
        return 0

    def terminate(self) -> int:
        self.range -= 2
        if self.offset >= self.range:
            return 1
        self._renorm()
        return 0

    def decode_like(self, bins) -> list:
        """Decode the kinds and contexts of ``bins``; returns the same tuples with decoded bins."""
        result = []
        for item in bins:
            if item[0] == "d":
                result.append(("d", item[1], self.decision(item[1])))
            elif item[0] == "b":
                result.append(("b", self.bypass()))
            else:
                result.append(("t", self.terminate()))
        return result


# ---- binarisations (docs/cabac.md 9.4), straight from the definitions --------------------

def _ctx(ctx_base: int, n_ctx: int, bin_idx: int) -> int:
    return ctx_base + min(bin_idx, n_ctx - 1)


def bins_fl(value: int, nbits: int) -> list:
    return [("b", (value >> (nbits - 1 - i)) & 1) for i in range(nbits)]


def bins_tu(value: int, ctx_base: int, n_ctx: int, cmax: int) -> list:
    ones = [1] * value + ([0] if value < cmax else [])
    return [("d", _ctx(ctx_base, n_ctx, i), b) for i, b in enumerate(ones)]


def bins_unary(value: int, ctx_base: int, n_ctx: int) -> list:
    return bins_tu(value, ctx_base, n_ctx, value + 1)


def bins_egk(value: int, k: int) -> list:
    """H.264 9.3.2.3 suffix pseudo-code, as printed."""
    out = []
    while True:
        if value >= (1 << k):
            out.append(("b", 1))
            value -= 1 << k
            k += 1
        else:
            out.append(("b", 0))
            while k:
                k -= 1
                out.append(("b", (value >> k) & 1))
            return out


def bins_uegk(value: int, ctx_base: int, n_ctx: int, k: int, ucoff: int, signed: bool) -> list:
    mag = abs(value)
    out = bins_tu(min(mag, ucoff), ctx_base, n_ctx, ucoff)
    if mag >= ucoff:
        out += bins_egk(mag - ucoff, k)
    if signed and value != 0:
        out.append(("b", 1 if value < 0 else 0))
    return out
