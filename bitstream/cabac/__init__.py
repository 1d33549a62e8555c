"""CABAC: the H.264/AVC binary arithmetic coding engine (M-coder), contexts and binarisations.

Normative clause: docs/cabac.md (Clause 9).  Modules:

* :mod:`~famc.bitstream.cabac.tables` — rangeTabLPS, transIdxLPS / transIdxMPS (9.2.2);
* :mod:`~famc.bitstream.cabac.engine` — context initialisation (9.2.1), the decoding
  engine (9.3) and the encoding engine (9.4) as numba functions over arrays;
* :mod:`~famc.bitstream.cabac.binarization` — FL, U, TU, EGk, UEGk (9.5), compiled;
* :mod:`~famc.bitstream.cabac.coder` — :class:`CabacEncoder` / :class:`CabacDecoder`,
  checked Python-level coders for header syntax, and the hosts of bulk kernels;
* :mod:`~famc.bitstream.cabac.jitcache` — keeps numba's cache of these modules coherent.
"""
from famc.bitstream.cabac import jitcache as _jitcache
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.cabac.engine import cabac_jit, init_contexts

# Before any compiled call loads from the cache: drop it if one of our sources changed.
_cache_dir = _jitcache.package_cache_dir()
if _cache_dir is not None:
    _jitcache.refresh(_cache_dir)
del _cache_dir

__all__ = ["CabacEncoder", "CabacDecoder", "init_contexts", "cabac_jit"]
