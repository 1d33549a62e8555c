"""Python-level CABAC coders for header-level syntax (docs/cabac.md 9.3 to 9.5).

:class:`CabacEncoder` and :class:`CabacDecoder` wrap the compiled engine and
binarisations for a few thousand elements per block, and check what the
compiled code leaves unchecked: context indices, value ranges, the end of the
block.  Every failure raises :class:`~famc.bitstream.errors.BitstreamError`
(:class:`~famc.bitstream.errors.TruncatedError` when the block is read past its
end) naming the syntax element, if given, and the bit position.

Bulk coding (millions of residual coefficients) runs in numba kernels on the same
state: ``.es`` / ``.out`` / ``.ctx`` (encoder) and ``.ds`` / ``.data`` / ``.ctx``
(decoder), through :meth:`CabacEncoder.run` and :meth:`CabacDecoder.run`.
"""
from __future__ import annotations

import copy
from typing import Any, Callable

import numpy as np

from famc.bitstream.cabac import binarization as bz
from famc.bitstream.cabac import engine as en
from famc.bitstream.errors import BitstreamError, TruncatedError

_ENCODER_ERRORS = {en.EERR_VALUE: "value outside the range of its binarisation",
                   en.EERR_ARG: "impossible binarisation parameters"}


class _Checks:
    """Argument checks shared by both coders; errors carry the current bit position."""

    ctx: np.ndarray

    @property
    def bitpos(self) -> int:
        raise NotImplementedError

    def _int(self, value: Any, lo: int, hi: int, what: str, element: str | None) -> int:
        """``value`` as an int in lo..hi, else a BitstreamError naming it."""
        if isinstance(value, (bool, np.bool_)):
            value = int(value)
        if not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
            raise BitstreamError(f"{what} out of range", element=element, bitpos=self.bitpos,
                                 value=value, allowed=f"{lo}..{hi}")
        return int(value)

    def _check_ctx(self, ctx_base: int, n_ctx: int, element: str | None) -> tuple[int, int]:
        """(ctx_base, n_ctx) as ints when ctx_base .. ctx_base + n_ctx - 1 are contexts."""
        n = self.ctx.shape[0]
        count = self._int(n_ctx, 1, max(n, 1), "number of contexts", element)
        return self._int(ctx_base, 0, n - count, "context index", element), count


class CabacEncoder(_Checks):
    """Encodes one CABAC block; :meth:`finish` returns its bytes.

    The output buffer grows as needed: each call runs on a copy of the state and is
    rerun with a larger buffer if the buffer overflowed (encoding is deterministic).
    """

    def __init__(self, pre_ctx_state: np.ndarray, capacity: int = 1024) -> None:
        self.ctx = en.init_contexts(pre_ctx_state)
        self.es = en.new_encoder_state()
        self.out = np.zeros(max(int(capacity), 16), dtype=np.uint8)
        self._result: bytes | None = None

    # -- machinery ------------------------------------------------------------------------
    def run(self, kernel: Callable[..., Any], *args: Any, element: str | None = None) -> Any:
        """Run ``kernel(es, out, ctx, *args)`` and return its result.

        If the kernel overflows ``out`` it is rerun from the state before the call
        with a buffer of the capacity the first run asked for, which gives the
        same bits.  A kernel that leaves an error in ``es[E_ERR]`` raises.
        """
        if self.es[en.E_DONE]:
            raise BitstreamError("element coded after the end of the CABAC block", element=element,
                                 bitpos=self.bitpos)
        es0, ctx0 = self.es.copy(), self.ctx.copy()
        result = kernel(self.es, self.out, self.ctx, *args)
        if self.es[en.E_OVERFLOW]:
            need = en.enc_bytes_needed(self.es)
            out = np.zeros(max(need + 64, 2 * self.out.shape[0]), dtype=np.uint8)
            out[:es0[en.E_NBYTES]] = self.out[:es0[en.E_NBYTES]]
            self.es[:], self.ctx[:], self.out = es0, ctx0, out
            result = kernel(self.es, self.out, self.ctx, *args)
        err = int(self.es[en.E_ERR])
        if err:
            self.es[:], self.ctx[:] = es0, ctx0
            raise BitstreamError(_ENCODER_ERRORS.get(err, f"encoder error {err}"), element=element,
                                 bitpos=self.bitpos)
        return result

    def bit_estimate(self) -> int:
        """Bits of the block if it ended now, before the byte padding (9.4.5)."""
        return int(en.enc_bit_estimate(self.es))

    @property
    def bitpos(self) -> int:
        """Bits of the codeword produced so far (the end-of-block 9 bits not counted)."""
        return self.bit_estimate() - (0 if self.es[en.E_DONE] else 9)

    @property
    def bins(self) -> int:
        """Bins coded so far."""
        return int(self.es[en.E_BINS])

    # -- bins -----------------------------------------------------------------------------
    def decision(self, ctx_idx: int, bin_val: int, element: str | None = None) -> None:
        """One context-coded bin (9.4.2)."""
        ctx_idx = self._check_ctx(ctx_idx, 1, element)[0]
        b = self._int(bin_val, 0, 1, "bin", element)
        self.run(_k_decision, ctx_idx, b, element=element)

    def bypass(self, bin_val: int, element: str | None = None) -> None:
        """One bypass bin (9.4.3)."""
        self.run(_k_bypass, self._int(bin_val, 0, 1, "bin", element), element=element)

    def terminate(self, bin_val: int, element: str | None = None) -> None:
        """One terminate bin (9.4.4); 1 ends the block (then call :meth:`finish`)."""
        self.run(_k_terminate, self._int(bin_val, 0, 1, "bin", element), element=element)

    # -- binarisations (9.5) --------------------------------------------------------------
    def fl(self, value: int, nbits: int, element: str | None = None) -> None:
        n = self._int(nbits, 0, bz.FL_MAX_BITS, "FL length", element)
        v = self._int(value, 0, (1 << n) - 1, f"FL({n}) value", element)
        self.run(_k_fl, v, n, element=element)

    def tu(self, value: int, ctx_base: int, n_ctx: int, cmax: int,
           element: str | None = None) -> None:
        ctx_base, n_ctx = self._check_ctx(ctx_base, n_ctx, element)
        c = self._int(cmax, 0, bz.U_MAX, "TU cMax", element)
        v = self._int(value, 0, c, "TU value", element)
        self.run(_k_tu, v, ctx_base, n_ctx, c, element=element)

    def unary(self, value: int, ctx_base: int, n_ctx: int, element: str | None = None) -> None:
        ctx_base, n_ctx = self._check_ctx(ctx_base, n_ctx, element)
        v = self._int(value, 0, bz.U_MAX, "U value", element)
        self.run(_k_unary, v, ctx_base, n_ctx, element=element)

    def egk(self, value: int, k: int, element: str | None = None) -> None:
        kk = self._int(k, 0, bz.K_MAX, "Exp-Golomb order k", element)
        v = self._int(value, 0, bz.EGK_MAX, f"EG{kk} value", element)
        self.run(_k_egk, v, kk, element=element)

    def uegk(self, value: int, ctx_base: int, n_ctx: int, k: int, ucoff: int,
             signed: bool = False, element: str | None = None) -> None:
        ctx_base, n_ctx = self._check_ctx(ctx_base, n_ctx, element)
        kk = self._int(k, 0, bz.K_MAX, "Exp-Golomb order k", element)
        u = self._int(ucoff, 0, bz.U_MAX, "uCoff", element)
        top = u + bz.EGK_MAX
        v = self._int(value, -top if signed else 0, top, f"UEG{kk} value", element)
        self.run(_k_uegk, v, ctx_base, n_ctx, kk, u, bool(signed), element=element)

    # -- end ------------------------------------------------------------------------------
    def finish(self) -> bytes:
        """Terminate bin 1 (unless coded), EncodeFlush, padding: the block's bytes (9.4.4)."""
        if self._result is None:
            if not self.es[en.E_DONE]:
                self.run(_k_finish, element="cabac_end")
            # run() reran any call that overflowed, so all the bytes are in ``out``.
            self._result = self.out[:int(self.es[en.E_NBYTES])].tobytes()
        return self._result


def _read_only_bytes(data: bytes | bytearray | memoryview | np.ndarray) -> np.ndarray:
    """``data`` as a read-only 1-D uint8 array, without a copy when it already is bytes.

    Always read-only, so that the compiled decoder has one specialisation (numba
    types read-only and writable arrays apart) and a stream is never copied per block.
    """
    if isinstance(data, np.ndarray):
        arr = np.ascontiguousarray(data, dtype=np.uint8).reshape(-1).view()
    else:
        arr = np.frombuffer(memoryview(data).cast("B"), dtype=np.uint8).view()
    arr.flags.writeable = False
    return arr


class CabacDecoder(_Checks):
    """Decodes one CABAC block ``data[start_byte:end_byte]`` (the caller knows its length)."""

    def __init__(self, data: bytes | bytearray | memoryview | np.ndarray, start_byte: int = 0,
                 end_byte: int | None = None, *, pre_ctx_state: np.ndarray) -> None:
        self.data = _read_only_bytes(data)
        n = self.data.shape[0]
        end = n if end_byte is None else end_byte
        if not (isinstance(start_byte, (int, np.integer)) and isinstance(end, (int, np.integer))
                and 0 <= start_byte <= end <= n):
            raise BitstreamError("CABAC block outside the data", element="cabac_block",
                                 value=(start_byte, end_byte), allowed=f"0 <= start <= end <= {n}")
        self.ctx = en.init_contexts(pre_ctx_state)
        self.ds = en.new_decoder_state()
        en.dec_init(self.ds, self.data, int(start_byte), int(end))
        self._finished = False
        self._check("cabac_init")

    # -- machinery ------------------------------------------------------------------------
    def _check(self, element: str | None) -> None:
        ds = self.ds
        code = int(en.dec_status(ds))
        if code == 0:
            return
        start = int(ds[en.D_START])
        if code == en.DERR_OVERREAD:
            end = int(ds[en.D_END])
            raise TruncatedError(f"CABAC block read past its end (byte {end // 8}, "
                                 f"{int(ds[en.D_OVERREAD])} bit(s) over)", element=element,
                                 bitpos=end, allowed=f"block bits {start}..{end}")
        pos = int(ds[en.D_ERR_POS])
        raise BitstreamError(f"{en.DECODER_ERRORS.get(code, f'decoder error {code}')} "
                             f"(byte {pos // 8} bit {pos % 8})", element=element, bitpos=pos)

    def fork(self) -> CabacDecoder:
        """A decoder at the same point of the same data, whose state moves independently."""
        twin = copy.copy(self)
        twin.ds, twin.ctx = self.ds.copy(), self.ctx.copy()
        return twin

    def run(self, kernel: Callable[..., Any], *args: Any, element: str | None = None) -> Any:
        """Run ``kernel(ds, data, ctx, *args)``; raise if it over-read or left an error."""
        if self._finished or self.ds[en.D_DONE]:
            raise BitstreamError("element read after the end of the CABAC block",
                                 element=element, bitpos=int(self.ds[en.D_POS]))
        result = kernel(self.ds, self.data, self.ctx, *args)
        self._check(element)
        return result

    @property
    def bitpos(self) -> int:
        """Absolute bit position of the next bit the engine will read."""
        return int(self.ds[en.D_POS])

    @property
    def bins(self) -> int:
        """Bins decoded so far."""
        return int(self.ds[en.D_BINS])

    # -- bins -----------------------------------------------------------------------------
    def decision(self, ctx_idx: int, element: str | None = None) -> int:
        ctx_idx = self._check_ctx(ctx_idx, 1, element)[0]
        return int(self.run(_k_dec_decision, ctx_idx, element=element))

    def bypass(self, element: str | None = None) -> int:
        return int(self.run(_k_dec_bypass, element=element))

    def terminate(self, element: str | None = None) -> int:
        """A terminate bin; after a 1 only :meth:`finish` may follow."""
        return int(self.run(_k_dec_terminate, element=element))

    # -- binarisations (9.5) --------------------------------------------------------------
    def fl(self, nbits: int, element: str | None = None) -> int:
        n = self._int(nbits, 0, bz.FL_MAX_BITS, "FL length", element)
        return int(self.run(_k_dec_fl, n, element=element))

    def tu(self, ctx_base: int, n_ctx: int, cmax: int, element: str | None = None) -> int:
        ctx_base, n_ctx = self._check_ctx(ctx_base, n_ctx, element)
        c = self._int(cmax, 0, bz.U_MAX, "TU cMax", element)
        return int(self.run(bz.dec_tu, ctx_base, n_ctx, c, element=element))

    def unary(self, ctx_base: int, n_ctx: int, element: str | None = None) -> int:
        ctx_base, n_ctx = self._check_ctx(ctx_base, n_ctx, element)
        return int(self.run(bz.dec_unary, ctx_base, n_ctx, element=element))

    def egk(self, k: int, element: str | None = None) -> int:
        kk = self._int(k, 0, bz.K_MAX, "Exp-Golomb order k", element)
        return int(self.run(_k_dec_egk, kk, element=element))

    def uegk(self, ctx_base: int, n_ctx: int, k: int, ucoff: int, signed: bool = False,
             element: str | None = None) -> int:
        ctx_base, n_ctx = self._check_ctx(ctx_base, n_ctx, element)
        kk = self._int(k, 0, bz.K_MAX, "Exp-Golomb order k", element)
        u = self._int(ucoff, 0, bz.U_MAX, "uCoff", element)
        return int(self.run(bz.dec_uegk, ctx_base, n_ctx, kk, u, bool(signed), element=element))

    # -- end ------------------------------------------------------------------------------
    def finish(self, element: str | None = "cabac_end") -> None:
        """Decode the final terminate bin (unless decoded); check the block ends there (9.3.6)."""
        if self._finished:
            return
        en.dec_finish(self.ds, self.data)
        self._finished = True
        self._check(element)


# Adapters giving the engine's per-bin functions and the bypass-only binarisations the
# kernel signature of ``run``: (state, buffer, ctx, *args).  They are numba functions so
# that one call from Python is one dispatch.

@en.cabac_jit
def _k_decision(es, out, ctx, ctx_idx, bin_val):
    en.enc_decision(es, out, ctx, ctx_idx, bin_val)


@en.cabac_jit
def _k_bypass(es, out, ctx, bin_val):
    en.enc_bypass(es, out, bin_val)


@en.cabac_jit
def _k_terminate(es, out, ctx, bin_val):
    en.enc_terminate(es, out, bin_val)


@en.cabac_jit
def _k_fl(es, out, ctx, value, nbits):
    return bz.enc_fl(es, out, value, nbits)


@en.cabac_jit
def _k_egk(es, out, ctx, value, k):
    return bz.enc_egk(es, out, value, k)


@en.cabac_jit
def _k_finish(es, out, ctx):
    return en.enc_finish(es, out)


@en.cabac_jit
def _k_tu(es, out, ctx, value, ctx_base, n_ctx, cmax):
    return bz.enc_tu(es, out, ctx, value, ctx_base, n_ctx, cmax)


@en.cabac_jit
def _k_unary(es, out, ctx, value, ctx_base, n_ctx):
    return bz.enc_unary(es, out, ctx, value, ctx_base, n_ctx)


@en.cabac_jit
def _k_uegk(es, out, ctx, value, ctx_base, n_ctx, k, ucoff, signed):
    return bz.enc_uegk(es, out, ctx, value, ctx_base, n_ctx, k, ucoff, signed)


@en.cabac_jit
def _k_dec_decision(ds, data, ctx, ctx_idx):
    return en.dec_decision(ds, data, ctx, ctx_idx)


@en.cabac_jit
def _k_dec_bypass(ds, data, ctx):
    return en.dec_bypass(ds, data)


@en.cabac_jit
def _k_dec_terminate(ds, data, ctx):
    return en.dec_terminate(ds, data)


@en.cabac_jit
def _k_dec_fl(ds, data, ctx, nbits):
    return bz.dec_fl(ds, data, nbits)


@en.cabac_jit
def _k_dec_egk(ds, data, ctx, k):
    return bz.dec_egk(ds, data, k)


__all__ = ["CabacEncoder", "CabacDecoder"]
