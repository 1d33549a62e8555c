"""Array helpers shared by the bitstream's derived structures and the encoder."""
from __future__ import annotations

import numpy as np


def sorted_unique(a: np.ndarray) -> np.ndarray:
    """``np.unique(a)`` of a 1-D integer array, by sorting a copy.

    The same values in the same order; numpy 2.4's ``np.unique`` hashes when
    no indices are asked for, which on a mesh's 10⁶ edge keys is ~15× slower
    than a sort (1.6 s against 0.1 s).
    """
    s = np.sort(np.asarray(a).ravel())
    if s.size == 0:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]
