"""A plain-Python reading of docs/texcoords.md 8.1.6 (corner_texcoords( )), no compiled code.

Used by tests/test_texcoords.py twice: as an encoder that lists every bin (ctxIdx or None
for bypass, bin value), coded one by one with the Python CabacEncoder and compared with
the compiled walk's bytes; and as a decoder driven by the traced element values alone
(trace completeness).  Written from the text, sharing nothing with texcoord_kernels but
the context constants' values (Table 7-3).
"""
from __future__ import annotations

from math import isqrt

import numpy as np

def _ctx_base() -> int:
    from famc.bitstream.mesh_kernels import CTX_TEXCOORD
    return CTX_TEXCOORD


class Layout:
    """Table 7-3's ctxIdx of corner_texcoords( ), from its base."""

    def __init__(self) -> None:
        b = _ctx_base()
        self.vidx, self.newf, self.newd, self.oldd = b, b + 8, b + 10, b + 12
        self.tlen, self.tmsb = b + 16, b + 16 + 13 * 8


L = Layout()


def tu_bins(value: int, base: int, n_ctx: int, cmax: int) -> list:
    return [(base + min(i, n_ctx - 1), 1 if i < value else 0) for i in range(min(value + 1, cmax))]


def uegk_bins(value: int, base: int, n_ctx: int, k: int, ucoff: int, signed: bool) -> list:
    mag = abs(value)
    bins = tu_bins(min(mag, ucoff), base, n_ctx, ucoff)
    if mag >= ucoff:
        rest = mag - ucoff
        while rest >= (1 << k):
            bins.append((None, 1))
            rest -= 1 << k
            k += 1
        bins.append((None, 0))
        bins += [(None, (rest >> i) & 1) for i in range(k - 1, -1, -1)]
    if signed and mag:
        bins.append((None, 1 if value < 0 else 0))
    return bins


def residual_bins(r: int, cset: int, bits: int) -> list:
    mag = abs(r)
    n = mag.bit_length()
    bins = tu_bins(n, L.tlen + 8 * cset, 8, bits)
    if n >= 2:
        bins.append((L.tmsb + min(n, 9) - 2, (mag >> (n - 2)) & 1))
        bins += [(None, (mag >> i) & 1) for i in range(n - 3, -1, -1)]
    if n:
        bins.append((None, 1 if r < 0 else 0))
    return bins


class State:
    """The decoding state of 8.1.6 over the polygons decoded so far."""

    def __init__(self, polygons, coded, q1, bits: int, N: int) -> None:
        self.off = polygons.offsets.tolist()
        self.corners = polygons.corners.tolist()
        self.coded, self.q1, self.bits, self.N = list(coded), np.asarray(q1).tolist(), bits, N
        self.top = (1 << bits) - 1
        self.entry = [None] * len(self.corners)
        self.vlist: dict[int, list[int]] = {}
        self.alloc: set[int] = set()
        self.known: dict[int, list[int]] = {}
        self.res: dict[int, list[int]] = {}
        self.incident: dict[int, list[tuple[int, int]]] = {}   # entry -> [(tri, i)], most recent first
        self.tris: list[tuple[int, int, int]] = []
        self.last_new = self.prev_entry = self.last_value = -1

    # -- a: entries
    def linked(self, e: int, f: int) -> bool:
        for t, _ in self.incident.get(e, [])[:16]:
            if f in (self.entry[c] for c in self.tris[t]):
                return True
        return False

    def candidates(self, v: int) -> tuple[list[int], int]:
        lst = self.vlist.get(v, [])
        yes = [e for e in lst if self.linked(e, self.prev_entry)]
        return yes + [e for e in lst if e not in yes], len(yes)

    def use(self, c: int, v: int, e: int) -> None:
        lst = self.vlist.setdefault(v, [])
        if e in lst:
            lst.remove(e)
        elif len(lst) == 4:
            lst.pop()
        lst.insert(0, e)
        self.entry[c] = e
        self.prev_entry = e

    # -- c: references
    def opposite(self, ea: int, eb: int) -> int:
        for orient in (0, 1):
            for t, i in self.incident.get(ea, [])[:16]:
                tri = self.tris[t]
                if orient == 0 and self.entry[tri[(i + 2) % 3]] == eb:
                    return tri[(i + 1) % 3]
                if orient == 1 and self.entry[tri[(i + 1) % 3]] == eb:
                    return tri[(i + 2) % 3]
        return -1

    def try_triangle(self, c0: int, d: int, k: int, m: int):
        if k == 0:
            ka, kb, ko = m, m + 1, -1
        elif k == m:
            ka, kb, ko = m + 1, 0, (m + 2 if m + 1 <= d - 2 else -1)
        else:
            ka, kb, ko = 0, m, (m - 1 if m >= 2 else -1)
        ca, cb = c0 + ka, c0 + kb
        if self.entry[ca] not in self.known or self.entry[cb] not in self.known:
            return None
        if ko >= 0 and self.entry[c0 + ko] in self.known:
            return ca, cb, c0 + ko
        co = self.opposite(self.entry[ca], self.entry[cb])
        return None if co < 0 else (ca, cb, co)

    def references(self, c0: int, d: int, k: int):
        tries = [1, d - 2] if k == 0 else [m for m in (k - 1, k) if 1 <= m <= d - 2]
        for m in dict.fromkeys(tries):
            ref = self.try_triangle(c0, d, k, m)
            if ref is not None:
                return ref
        return None

    def pos(self, c: int) -> list[int]:
        return self.q1[self.coded[self.corners[c]]]

    def unfold(self, ca: int, cb: int, co: int, cx: int):
        a, b, o, x = self.pos(ca), self.pos(cb), self.pos(co), self.pos(cx)
        e = [b[i] - a[i] for i in range(3)]
        dd = [x[i] - a[i] for i in range(3)]
        g = [o[i] - a[i] for i in range(3)]
        sh = max(0, max(abs(t) for t in e + dd + g).bit_length() - 14)
        e, dd, g = [t >> sh for t in e], [t >> sh for t in dd], [t >> sh for t in g]
        ee = sum(t * t for t in e)
        if ee == 0:
            return None

        def cross(p, q):
            return [p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0]]
        nd = isqrt(sum(t * t for t in cross(dd, e)))
        ng = isqrt(sum(t * t for t in cross(g, e)))
        if ng == 0:
            return None
        lim = 1 << 19
        tx = min(max(sum(p * q for p, q in zip(dd, e)) * 65536 // ee, -lim), lim)
        to = min(max(sum(p * q for p, q in zip(g, e)) * 65536 // ee, -lim), lim)
        rho = min(nd * 65536 // ng, lim)
        return tx + (to * rho >> 16), rho

    def prediction(self, c0: int, d: int, k: int):
        """(pred u, pred v, set u, kind) of corner k's new entry; set v follows from res u."""
        ref = self.references(c0, d, k)
        if ref is not None:
            ca, cb, co = ref
            ea, eb, eo = (self.entry[c] for c in ref)
            coef = self.unfold(ca, cb, co, c0 + k)
            pred = []
            for i in range(2):
                ua, ub, uo = self.known[ea][i], self.known[eb][i], self.known[eo][i]
                p = ua + ub - uo if coef is None else ua + ((coef[0] * (ub - ua) - coef[1] * (uo - ua) + 32768) >> 16)
                pred.append(min(max(p, 0), self.top))
            s = sum(self.res[ea]) + sum(self.res[eb]) + sum(self.res[eo])
            return pred, min((s // 6).bit_length(), 3), "unfold"
        near = [(k - 1) % d, (k + 1) % d, (k - 2) % d, (k + 2) % d][:min(d - 1, 4)]
        vals = [self.known[self.entry[c0 + j]] for j in near if self.entry[c0 + j] in self.known]
        if vals:
            n = len(vals)
            return [(2 * sum(v[i] for v in vals) + n) // (2 * n) for i in range(2)], 4, "mean"
        if self.last_value >= 0:
            return list(self.known[self.last_value]), 5, "last"
        return [(self.top + 1) >> 1] * 2, 5, "last"

    def set_value(self, e: int, value: list[int], res: list[int]) -> None:
        self.known[e] = value
        self.res[e] = [abs(r) for r in res]
        self.last_value = e

    def register(self, p: int) -> None:
        c0, d = self.off[p], self.off[p + 1] - self.off[p]
        for m in range(1, d - 1):
            self.tris.append((c0, c0 + m, c0 + m + 1))
            t = len(self.tris) - 1
            for i in range(3):
                self.incident.setdefault(self.entry[self.tris[t][i]], []).insert(0, (t, i))


def second_set(kind: str, len0: int) -> int:
    return {"unfold": 6 + min(len0, 4), "mean": 11, "last": 12}[kind]


def reference_bins(polygons, coded, q1, bits: int, corner_tc, values) -> list:
    """Every bin of corner_texcoords( ) for the given value, as 8.1.6 reads."""
    N = len(values)
    s = State(polygons, coded, q1, bits, N)
    ctc = [int(x) for x in corner_tc]
    vals = [[int(a), int(b)] for a, b in np.asarray(values)]
    bins: list = []
    for p in range(len(s.off) - 1):
        c0, d = s.off[p], s.off[p + 1] - s.off[p]
        new = []
        for k in range(d):
            c, v, e = c0 + k, s.corners[c0 + k], ctc[c0 + k]
            cand, m = s.candidates(v)
            n = len(cand)
            if n:
                state = 0 if k == 0 else (1 if m else 2)
                pos = cand.index(e) if e in cand else n
                bins.append((L.vidx + (0 if n == 1 else 3) + state, 1 if pos else 0))
                if pos and n > 1:
                    bins += tu_bins(pos - 1, L.vidx + 6, 2, n - 1)
            if not n or pos == n:
                is_new = e not in s.alloc
                if 0 < len(s.alloc) < N:
                    bins.append((L.newf + (0 if n == 0 else 1), 1 if is_new else 0))
                if is_new:
                    bins += uegk_bins(e - (s.last_new + 1), L.newd, 2, 2, 2, True)
                    s.alloc.add(e)
                    s.last_new = e
                    new.append(k)
                else:
                    bins += uegk_bins(e - (s.prev_entry + 1), L.oldd, 4, 2, 4, True)
            s.use(c, v, e)
        for k in new:
            e = ctc[c0 + k]
            pred, set0, kind = s.prediction(c0, d, k)
            res = [vals[e][i] - pred[i] for i in range(2)]
            bins += residual_bins(res[0], set0, bits)
            bins += residual_bins(res[1], second_set(kind, abs(res[0]).bit_length()), bits)
            s.set_value(e, vals[e], res)
        s.register(p)
    return bins


def from_elements(lines: list, polygons, coded, q1, bits: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """(corner_tc, values) rebuilt from traced element values alone (famc-trace --elements)."""
    el: dict[tuple, int] = {}
    low: dict[tuple[int, int], list[int]] = {}
    for line in lines:
        name, _, rest = line.element.partition("[")
        idx = tuple(int(x) for x in rest.rstrip("]").split("]["))
        value = int(str(line.value).split()[0])
        if name == "tc_res_low_bit":
            low.setdefault(idx[:2], []).append(value)
        else:
            el[(name,) + idx] = value
    s = State(polygons, coded, q1, bits, N)

    def residual(c: int, i: int) -> int:
        n = el[("tc_res_len", c, i)]
        if n == 0:
            return 0
        m = 1 if n == 1 else (2 | el[("tc_res_msb_bit", c, i)])
        for b in low.get((c, i), []):
            m = (m << 1) | b
        return -m if el[("tc_res_sign_flag", c, i)] else m

    for p in range(len(s.off) - 1):
        c0, d = s.off[p], s.off[p + 1] - s.off[p]
        new = []
        for k in range(d):
            c, v = c0 + k, s.corners[c0 + k]
            cand, _ = s.candidates(v)
            pos = el.get(("tc_vertex_idx", c), len(cand))
            if pos < len(cand):
                e = cand[pos]
            else:
                flag = el.get(("tc_new_flag", c), 1 if not s.alloc else 0)
                if flag:
                    e = s.last_new + 1 + el[("tc_new_delta", c)]
                    s.alloc.add(e)
                    s.last_new = e
                    new.append(k)
                else:
                    e = s.prev_entry + 1 + el[("tc_old_delta", c)]
            s.use(c, v, e)
        for k in new:
            pred, _, _ = s.prediction(c0, d, k)
            res = [residual(c0 + k, i) for i in range(2)]
            s.set_value(s.entry[c0 + k], [pred[i] + res[i] for i in range(2)], res)
        s.register(p)
    values = np.array([s.known[e] for e in range(N)], dtype=np.int64)
    return np.array(s.entry, dtype=np.int64), values
