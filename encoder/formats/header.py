"""Reading the fixed header of a binary point cache (PC2, MDD) with uniform messages."""
from __future__ import annotations

import os
import struct

from famc.encoder.errors import InputError


def read_cache_header(path: str | os.PathLike, layout: struct.Struct, kind: str) -> tuple[str, int, bytes, tuple]:
    """``(name, file size, header bytes, unpacked header)`` of the ``kind`` file at ``path``.

    Missing files, directories, empty files and files shorter than the header
    each get their own message, before anything else is read.
    """
    name = os.fspath(path)
    try:
        size = os.path.getsize(name)
        with open(name, "rb") as f:
            head = f.read(layout.size)
    except FileNotFoundError:
        raise InputError(f"{name}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{name}: is a directory, expected a .{kind.lower()} file") from None
    if size == 0:
        raise InputError(f"{name}: the file is empty")
    if len(head) < layout.size:
        raise InputError(f"{name}: truncated {kind} header: {size} bytes, the header alone is "
                         f"{layout.size}")
    return name, size, head, layout.unpack(head)
