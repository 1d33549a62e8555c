"""Crash-safe file output shared by the encoder and the decoder.

Every file famc writes (bitstreams, decoded animations, reports) goes through
:func:`atomic_write`: the bytes go to a temporary file beside the target,
are flushed to disk and only then renamed over the target.  A failure at any
point — an exception, Ctrl-C, a full disk — leaves either the previous file
untouched or no file at all, never half a file.

This module lives in ``famc.bitstream`` because it is the one thing the
encoder and the decoder share besides the normative bitstream code, and the
two packages must not import each other (BRIEF §6).
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from typing import IO

from famc.bitstream.errors import FamcError

__all__ = ["OutputError", "atomic_write", "refuse_overwrite_input"]

PathLike = str | os.PathLike


class OutputError(FamcError):
    """An output cannot be written as asked (it would overwrite an input, bad arguments, ...)."""


_MODES = ("wb", "w")


def _default_permissions(target: str) -> int:
    """Permissions the output should get: those of the file it replaces, else 0o666 minus umask.

    ``mkstemp`` creates files readable by the owner only; without this an
    output would silently become private.
    """
    try:
        return os.stat(target).st_mode & 0o7777
    except OSError:
        pass
    # os.umask can only be read by setting it; restore at once.
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync_directory(directory: str) -> None:
    """Make the rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_write(path: PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open ``path`` for writing so that it appears complete or not at all.

    Yields a file object on a temporary file in the target's directory (so
    the final ``os.replace`` is a same-filesystem rename).  On normal exit
    the file is flushed, fsynced and renamed onto ``path``; on any exception
    (``KeyboardInterrupt`` included) the temporary is removed and the
    exception propagates, leaving an existing ``path`` unchanged.

    ``mode`` is ``"wb"`` (bytes) or ``"w"`` (UTF-8 text, ``\\n`` line ends on
    every platform, so outputs are byte-identical everywhere).  A symbolic
    link at ``path`` is followed: the file it points to is replaced.
    """
    if mode not in _MODES:
        raise OutputError(f"atomic_write: mode {mode!r} is not supported; use 'wb' or 'w'")
    target = os.fspath(path)
    if os.path.islink(target):
        target = os.path.realpath(target)
    directory = os.path.dirname(os.path.abspath(target))
    if not os.path.isdir(directory):
        raise OutputError(f"cannot write {os.fspath(path)!r}: directory {directory!r} does not exist")
    if os.path.isdir(target):
        raise OutputError(f"cannot write {os.fspath(path)!r}: it is a directory")
    permissions = _default_permissions(target)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix="." + os.path.basename(target) + ".",
                               suffix=".tmp")
    try:
        # Once fdopen succeeds the file object owns fd and closes it itself.
        handle = (os.fdopen(fd, "wb") if mode == "wb"
                  else os.fdopen(fd, "w", encoding="utf-8", newline="\n"))
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, permissions)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_directory(directory)


def _same_path(a: str, b: str) -> bool:
    """True when ``a`` and ``b`` name the same file (hard links and symlinks included)."""
    if os.path.exists(a) and os.path.exists(b):
        with contextlib.suppress(OSError):
            return os.path.samefile(a, b)
    return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def refuse_overwrite_input(output: PathLike, *inputs: PathLike | None) -> None:
    """Raise :class:`OutputError` when ``output`` is one of ``inputs``.

    Writing a decoded animation over the file it was compared with, or a
    bitstream over the mesh it encodes, destroys the user's data; this check
    runs before any work starts.  ``None`` inputs (optional arguments not
    given) are skipped.  Paths that do not exist yet are compared after
    resolving symlinks and ``..``.
    """
    out = os.fspath(output)
    for item in inputs:
        if item is None:
            continue
        src = os.fspath(item)
        if _same_path(out, src):
            raise OutputError(f"output {out!r} is the same file as input {src!r}; "
                              "choose another output path so the input is not overwritten")
