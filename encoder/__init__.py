"""famc.encoder — the non-normative encoder: inputs, segmentation, fitting, rate control.

The Python API (:mod:`famc.encoder.api`): ``encode(frames, faces, **options)
-> bytes`` or ``encode("base.obj", cache="base.pc2", **options)``, and
``encode_result(...) -> Encoded`` (the stream, the reconstruction, the bytes
per component, KG, RMSE, largest error, bpvf).  The options are those of
``famc-encode`` (``qp``, ``segment_frames``, ``fps``, ``config`` ...), listed
with their types and ranges by ``help(famc.encoder.encode)``.  They are
imported on first use, so ``import famc.encoder`` stays light.
"""
from __future__ import annotations

from typing import Any

from famc.bitstream.tool import version as _version

__version__ = _version()

#: Names served lazily from famc.encoder.api (PEP 562).
_API = ("encode", "encode_result", "Encoded")

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        from famc.encoder import api
        return getattr(api, name)
    raise AttributeError(f"module 'famc.encoder' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
