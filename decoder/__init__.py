"""famc.decoder — parses with famc.bitstream, runs its reconstruction process and writes outputs.

The Python API (:mod:`famc.decoder.api`):

* ``decode(source, frames=None) -> Animation``: the decoded frames (F, V, 3)
  float32, the faces, the frame rate; ``source`` is the stream as bytes, a
  path or a binary file object;
* ``iter_frames(source, frames=None) -> (Animation, blocks)``: the streaming
  reader, the description first and then the frames one segment at a time
  (memory: one segment).

``famc-decode`` is the command line around them.  They are imported on first
use, so ``import famc.decoder`` stays light.
"""
from __future__ import annotations

from typing import Any

from famc.bitstream.tool import version as _version

__version__ = _version()

#: Names served lazily from famc.decoder.api (PEP 562).
_API = ("decode", "iter_frames", "Animation")

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        from famc.decoder import api
        return getattr(api, name)
    raise AttributeError(f"module 'famc.decoder' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
