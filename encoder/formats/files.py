"""Opening the encoder's input files: the one place where the operating system's refusals become messages.

Every reader (OBJ, PC2, MDD, the ``-c`` config file) opens its file through
:func:`open_input`, and directory listings go through :func:`list_directory`,
so that any :class:`OSError` — a missing file, a directory, a name too long
(ENAMETOOLONG), a symlink loop (ELOOP), a permission (EACCES), an I/O error
while reading — becomes one error naming the path and the reason, instead of
a traceback from whichever reader met it first.

Only regular files are read.  A FIFO without a writer would block the open
for ever, a device such as ``/dev/zero`` never ends, and a point cache is
checked against its size before anything is allocated — which a pipe cannot
tell.  The file is opened non-blocking so that even a FIFO swapped in after
the check cannot hang the open.
"""
from __future__ import annotations

import errno
import os
import stat
from contextlib import contextmanager
from typing import BinaryIO, Iterator

from famc.bitstream.errors import FamcError
from famc.encoder.errors import InputError

__all__ = ["input_name", "reported_os_errors", "open_input", "read_input", "read_exactly",
           "list_directory"]

_FILE_TYPES = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
               (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def input_name(path: object, error: type[FamcError] = InputError) -> str:
    """``path`` as a str for messages and system calls; refuses what cannot name a file."""
    try:
        name = os.fsdecode(path)  # type: ignore[arg-type]
    except TypeError:
        raise error(f"an input path must be a str or os.PathLike, got {type(path).__name__}") from None
    if "\0" in name:
        # open() would raise ValueError, which is not an OSError.
        raise error(f"{name!r}: a file name cannot contain a NUL byte")
    return name


def _reason(exc: OSError, expected: str) -> str:
    """The part of the message after the path, for an OSError met while reading an input."""
    if exc.errno == errno.ENOENT:
        return "no such file"
    if exc.errno == errno.EISDIR:
        return f"is a directory, expected {expected}"
    return f"cannot be read: {exc.strerror or exc}"


@contextmanager
def reported_os_errors(name: str, expected: str,
                       error: type[FamcError] = InputError) -> Iterator[None]:
    """Turn an :class:`OSError` raised in the block into ``error("NAME: reason")``."""
    try:
        yield
    except OSError as exc:
        raise error(f"{name}: {_reason(exc, expected)}") from None


def _not_regular(mode: int) -> str | None:
    """What a non-regular file is ("a FIFO (named pipe)", ...), or ``None`` for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a directory"
    return next((what for test, what in _FILE_TYPES if test(mode)), "not a regular file")


def _refuse_special(name: str, mode: int, expected: str, error: type[FamcError]) -> None:
    """Raise ``error`` unless ``mode`` is a regular file's."""
    what = _not_regular(mode)
    if what == "a directory":
        raise error(f"{name}: is a directory, expected {expected}")
    if what is not None:
        raise error(f"{name}: is {what}, expected {expected}; famc reads its inputs from regular "
                    "files only")


@contextmanager
def open_input(path: object, expected: str,
               error: type[FamcError] = InputError) -> Iterator[tuple[str, BinaryIO, int]]:
    """Open a regular input file: yields ``(name, binary file, size in bytes)``.

    ``expected`` completes messages such as "is a directory, expected an .obj
    file".  Any OSError, at the open or inside the ``with`` block (reads),
    becomes ``error`` naming the file.
    """
    name = input_name(path, error)
    with reported_os_errors(name, expected, error):
        # Look before opening: opening a device can have side effects, a FIFO can block.
        _refuse_special(name, os.stat(name).st_mode, expected, error)
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            info = os.fstat(fd)          # the file actually opened, if it changed since the stat
            _refuse_special(name, info.st_mode, expected, error)
            yield name, f, info.st_size


def read_input(path: object, expected: str,
               error: type[FamcError] = InputError) -> tuple[str, bytes]:
    """``(name, content)`` of a whole regular input file (see :func:`open_input`)."""
    with open_input(path, expected, error) as (name, f, _):
        return name, f.read()


def read_exactly(f: BinaryIO, n: int, name: str, kind: str) -> bytearray:
    """The next ``n`` bytes of ``f`` in a writable buffer; :class:`InputError` if fewer are left.

    The size was checked against the header before the call, so a short read
    means that the file shrank while it was read.
    """
    buf = bytearray(n)
    got = f.readinto(buf)
    if got != n:
        raise InputError(f"{name}: {kind} file truncated while reading: expected {n} more bytes, "
                         f"got {got}")
    return buf


def list_directory(folder: str) -> list[str]:
    """``os.listdir(folder)`` with its OSError (EACCES, ELOOP, ...) reported as :class:`InputError`."""
    with reported_os_errors(folder, "a directory"):
        return os.listdir(folder)
