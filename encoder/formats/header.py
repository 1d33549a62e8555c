"""Reading the fixed header of a binary point cache (PC2, MDD) with uniform messages."""
from __future__ import annotations

import struct
from typing import BinaryIO

from famc.encoder.errors import InputError


def read_cache_header(f: BinaryIO, name: str, size: int, layout: struct.Struct,
                      kind: str) -> tuple[bytes, tuple]:
    """``(header bytes, unpacked header)`` of the ``kind`` file ``f`` of ``size`` bytes.

    Empty files and files shorter than the header each get their own message,
    before anything else is read.
    """
    if size == 0:
        raise InputError(f"{name}: the file is empty")
    head = f.read(layout.size)
    if len(head) < layout.size:
        raise InputError(f"{name}: truncated {kind} header: {size} bytes, the header alone is "
                         f"{layout.size}")
    return head, layout.unpack(head)
