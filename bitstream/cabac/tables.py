"""Probability-state tables of the CABAC engine (docs/cabac.md 9.2.2, Tables 9-1 and 9-2).

The values are those of ITU-T H.264 | ISO/IEC 14496-10, Table 9-44 (rangeTabLPS)
and Table 9-45 (transIdxLPS / transIdxMPS): famc's engine is the H.264 M-coder
unchanged, so that its bits can be checked against any H.264 CABAC transcription.

The arrays are read-only ``np.uint8``; numba freezes module-level arrays into the
compiled code as constants, which is why the engine reads them as globals.
"""
from __future__ import annotations

import numpy as np

#: Number of probability states pStateIdx (0 = p_LPS 0.5 .. 62 = p_LPS ~0.019; 63 is
#: the non-adapting state used only by the terminate bin).
NUM_STATES = 64

#: rangeTabLPS[pStateIdx][qCodIRangeIdx] (docs/cabac.md Table 9-1 = H.264 Table 9-44).
RANGE_TAB_LPS = np.array([
    [128, 176, 208, 240], [128, 167, 197, 227], [128, 158, 187, 216], [123, 150, 178, 205],
    [116, 142, 169, 195], [111, 135, 160, 185], [105, 128, 152, 175], [100, 122, 144, 166],
    [95, 116, 137, 158], [90, 110, 130, 150], [85, 104, 123, 142], [81, 99, 117, 135],
    [77, 94, 111, 128], [73, 89, 105, 122], [69, 85, 100, 116], [66, 80, 95, 110],
    [62, 76, 90, 104], [59, 72, 86, 99], [56, 69, 81, 94], [53, 65, 77, 89],
    [51, 62, 73, 85], [48, 59, 69, 80], [46, 56, 66, 76], [43, 53, 63, 72],
    [41, 50, 59, 69], [39, 48, 56, 65], [37, 45, 54, 62], [35, 43, 51, 59],
    [33, 41, 48, 56], [32, 39, 46, 53], [30, 37, 43, 50], [29, 35, 41, 48],
    [27, 33, 39, 45], [26, 31, 37, 43], [24, 30, 35, 41], [23, 28, 33, 39],
    [22, 27, 32, 37], [21, 26, 30, 35], [20, 24, 29, 33], [19, 23, 27, 31],
    [18, 22, 26, 30], [17, 21, 25, 28], [16, 20, 23, 27], [15, 19, 22, 25],
    [14, 18, 21, 24], [14, 17, 20, 23], [13, 16, 19, 22], [12, 15, 18, 21],
    [12, 14, 17, 20], [11, 14, 16, 19], [11, 13, 15, 18], [10, 12, 15, 17],
    [10, 12, 14, 16], [9, 11, 13, 15], [9, 11, 12, 14], [8, 10, 12, 14],
    [8, 9, 11, 13], [7, 9, 11, 12], [7, 9, 10, 12], [7, 8, 10, 11],
    [6, 8, 9, 11], [6, 7, 9, 10], [6, 7, 8, 9], [2, 2, 2, 2],
], dtype=np.uint8)

#: transIdxLPS[pStateIdx]: next state after a least probable symbol (Table 9-2 = H.264 Table 9-45).
TRANS_IDX_LPS = np.array([
    0, 0, 1, 2, 2, 4, 4, 5, 6, 7, 8, 9, 9, 11, 11, 12,
    13, 13, 15, 15, 16, 16, 18, 18, 19, 19, 21, 21, 22, 22, 23, 24,
    24, 25, 26, 26, 27, 27, 28, 29, 29, 30, 30, 30, 31, 32, 32, 33,
    33, 33, 34, 34, 35, 35, 35, 36, 36, 36, 37, 37, 37, 38, 38, 63,
], dtype=np.uint8)

#: transIdxMPS[pStateIdx]: next state after a most probable symbol (Table 9-2 = H.264 Table 9-45).
TRANS_IDX_MPS = np.array(
    [min(s + 1, 62) for s in range(63)] + [63], dtype=np.uint8)


def _packed_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tables indexed by a packed context ``(pStateIdx << 1) | valMPS`` (engine fast path).

    ``lps[packed * 4 + q]`` is rangeTabLPS; ``next_mps[packed]`` / ``next_lps[packed]``
    are the packed contexts after an MPS / LPS, the valMPS swap of 9.2.2 (an LPS in
    state 0) folded in.  Derived from the three tables above, so nothing new is normative.
    """
    packed = np.arange(2 * NUM_STATES)
    state, mps = packed >> 1, packed & 1
    lps = RANGE_TAB_LPS[state].reshape(-1).astype(np.uint8)
    next_mps = ((TRANS_IDX_MPS[state].astype(np.int64) << 1) | mps).astype(np.uint8)
    swapped = np.where(state == 0, 1 - mps, mps)
    next_lps = ((TRANS_IDX_LPS[state].astype(np.int64) << 1) | swapped).astype(np.uint8)
    return lps, next_mps, next_lps


PACKED_RANGE_LPS, PACKED_NEXT_MPS, PACKED_NEXT_LPS = _packed_tables()


def _renorm_shift() -> np.ndarray:
    """RENORM_SHIFT[r >> 3] = number of RenormD / RenormE shifts that bring r to >= 256.

    Exact for 4 <= r < 256 (within r >> 3 the position of the leading one is fixed
    from 8 up, and 4..7 all need 6 shifts); a decision bin leaves r >= 6 (Table 9-1).
    """
    shift = np.zeros(32, dtype=np.uint8)
    for i in range(32):
        r = max(i << 3, 6)
        n = 0
        while (r << n) < 256:
            n += 1
        shift[i] = n
    return shift


RENORM_SHIFT = _renorm_shift()

for _table in (RANGE_TAB_LPS, TRANS_IDX_LPS, TRANS_IDX_MPS, PACKED_RANGE_LPS,
               PACKED_NEXT_MPS, PACKED_NEXT_LPS, RENORM_SHIFT):
    _table.setflags(write=False)
del _table

__all__ = ["NUM_STATES", "RANGE_TAB_LPS", "TRANS_IDX_LPS", "TRANS_IDX_MPS",
           "PACKED_RANGE_LPS", "PACKED_NEXT_MPS", "PACKED_NEXT_LPS", "RENORM_SHIFT"]
