"""famc.decoder — parses with famc.bitstream, runs its reconstruction process and writes outputs.

``decode(data, frames=None) -> Animation`` is the Python API; ``famc-decode``
is the command line around it.
"""
from __future__ import annotations

from typing import Any


def decode(data: bytes, frames: tuple[int, int] | None = None) -> Any:
    """Decode a famc stream; see :func:`famc.decoder.api.decode`."""
    from famc.decoder.api import decode as _decode
    return _decode(data, frames)


from famc.bitstream.tool import version as _version

__version__ = _version()

__all__ = ["__version__", "decode"]
