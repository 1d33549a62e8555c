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
import stat
import sys
import tempfile
from collections.abc import Collection, Iterable, Iterator
from typing import IO

from famc.bitstream.errors import FamcError

__all__ = ["OutputError", "STDIO", "atomic_write", "check_output", "check_paths", "refuse_overwrite_input"]

PathLike = str | os.PathLike


class OutputError(FamcError):
    """An output cannot be written as asked (it would overwrite an input, bad arguments, ...)."""


_MODES = ("wb", "w")
#: The output name meaning standard output (and, for inputs, standard input).
STDIO = "-"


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


#: Longest file name most file systems allow (POSIX NAME_MAX); used where pathconf fails.
_NAME_MAX = 255
#: Characters ``mkstemp`` adds to a temporary's prefix (random part and suffix).
_TMP_EXTRA = 8 + len(".tmp")


def _name_max(directory: str) -> int:
    try:
        return int(os.pathconf(directory, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return _NAME_MAX


#: Folders of device and process files (``/dev/stdout``, ``/proc/self/fd/1``): what
#: they name is no ordinary file, so they are written in place, never renamed over.
_DEVICE_FOLDERS = ("/dev/", "/proc/")


def _is_stream(path: str) -> bool:
    """True for ``-``, a FIFO, a character device (``/dev/null``, a terminal) or a name
    under /dev or /proc: written in place."""
    if path == STDIO or os.path.abspath(path).startswith(_DEVICE_FOLDERS):
        return True
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)


def _special_kind(path: str) -> str | None:
    """'a block device' / 'a socket' for an existing special file famc must not write, else None."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return None


def _open_stream(target: str, mode: str) -> IO:
    if target == STDIO:
        return os.fdopen(os.dup(sys.stdout.fileno()), "wb") if mode == "wb" else \
            os.fdopen(os.dup(sys.stdout.fileno()), "w", encoding="utf-8", newline="\n")
    return open(target, "wb") if mode == "wb" else open(target, "w", encoding="utf-8", newline="\n")


@contextlib.contextmanager
def _write_in_place(target: str, mode: str) -> Iterator[IO]:
    """Standard output, a FIFO or a character device: written directly, never renamed over."""
    try:
        handle = _open_stream(target, mode)
    except OSError as exc:
        raise OutputError(f"cannot write {target!r}: {exc.strerror}") from None
    with handle:
        yield handle


def _temporary(target: str, display: str) -> tuple[int, str]:
    """A temporary file beside ``target`` whose name fits the directory's NAME_MAX."""
    directory = os.path.dirname(os.path.abspath(target))
    base = os.path.basename(target)
    room = _name_max(directory) - _TMP_EXTRA - 2
    if len(base.encode()) > _name_max(directory):
        raise OutputError(f"cannot write {display!r}: the file name is longer than the "
                          f"{_name_max(directory)} bytes the file system allows")
    try:
        return tempfile.mkstemp(dir=directory, prefix="." + base[:max(room, 1)] + ".", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"cannot write {display!r}: {exc.strerror}") from None


@contextlib.contextmanager
def atomic_write(path: PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open ``path`` for writing so that it appears complete or not at all.

    Yields a file object on a temporary file in the target's directory (so
    the final ``os.replace`` is a same-filesystem rename).  On normal exit
    the file is flushed, fsynced and renamed onto ``path``; on any exception
    (``KeyboardInterrupt`` and :class:`Interrupted` included) the temporary is
    removed and the exception propagates, leaving an existing ``path`` unchanged.

    ``mode`` is ``"wb"`` (bytes) or ``"w"`` (UTF-8 text, ``\\n`` line ends on
    every platform, so outputs are byte-identical everywhere).  A symbolic
    link at ``path`` is followed: the file it points to is replaced.  ``-``
    (:data:`STDIO`), a FIFO or a character device is written in place — a
    rename would replace the special file by a regular one; block devices and
    sockets are refused.
    """
    if mode not in _MODES:
        raise OutputError(f"atomic_write: mode {mode!r} is not supported; use 'wb' or 'w'")
    display = os.fspath(path)
    target = display
    if _is_stream(target):
        with _write_in_place(target, mode) as handle:
            yield handle
        return
    if os.path.islink(target):
        target = os.path.realpath(target)
    check_output(display)
    directory = os.path.dirname(os.path.abspath(target))
    permissions = _default_permissions(target)
    fd, tmp = _temporary(target, display)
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
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise OutputError(f"cannot write {display!r}: {exc.strerror or exc}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_directory(directory)


def _existing_ancestor(directory: str) -> str:
    while not os.path.exists(directory) and os.path.dirname(directory) != directory:
        directory = os.path.dirname(directory)
    return directory


def check_output(path: PathLike, create_dirs: bool = False) -> None:
    """Raise :class:`OutputError` unless ``path`` can be written (before any work starts).

    The directory must exist (with ``create_dirs``: its nearest existing
    ancestor) and be writable, ``path`` must not be a directory, a block
    device or a socket, and its name must fit the file system.  ``-``, FIFOs
    and character devices pass (they are written in place).
    """
    name = os.fspath(path)
    if _is_stream(name):
        return
    target = os.path.realpath(name) if os.path.islink(name) else name
    directory = os.path.dirname(os.path.abspath(target))
    if create_dirs:
        directory = _existing_ancestor(directory)
    if not os.path.isdir(directory):
        raise OutputError(f"cannot write {name!r}: directory {directory!r} does not exist")
    if os.path.isdir(target):
        raise OutputError(f"cannot write {name!r}: it is a directory")
    kind = _special_kind(target)
    if kind:
        raise OutputError(f"cannot write {name!r}: it is {kind}, not a file")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {name!r}: directory {directory!r} is not writable")
    if len(os.path.basename(target).encode()) > _name_max(directory):
        raise OutputError(f"cannot write {name!r}: the file name is longer than the "
                          f"{_name_max(directory)} bytes the file system allows")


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


def check_paths(outputs: Iterable[PathLike | None], inputs: Iterable[PathLike | None],
                create_dirs: Collection[str] = ()) -> None:
    """Check a command's outputs before it starts any work.

    Every output must be writable (:func:`check_output`), none may be the same
    file as an input (:func:`refuse_overwrite_input`: symlinks, hard links and
    ``..`` resolved) and no two outputs may be the same file, except devices
    such as ``/dev/null``.  ``None`` entries (options not given) and ``-`` as
    an input (standard input) are skipped; the outputs in ``create_dirs`` are
    written by a writer that makes their folders (the files of OBJ sequences).
    """
    outs = [os.fspath(o) for o in outputs if o is not None]
    ins = [os.fspath(i) for i in inputs if i is not None and os.fspath(i) != STDIO]
    seen: dict[object, str] = {}
    for out in outs:
        check_output(out, out in create_dirs)
        refuse_overwrite_input(out, *ins)
        if _is_device(out):
            continue
        key = _identity(out)
        if key in seen:
            raise OutputError(f"outputs {seen[key]!r} and {out!r} are the same file; "
                              "give each output its own path")
        seen[key] = out


def _identity(path: str) -> object:
    """What names one file: (device, inode) when it exists, else the resolved path."""
    if path == STDIO:
        return STDIO
    with contextlib.suppress(OSError):
        st = os.stat(path)
        return st.st_dev, st.st_ino
    return os.path.normcase(os.path.realpath(path))


def _is_device(path: str) -> bool:
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False
