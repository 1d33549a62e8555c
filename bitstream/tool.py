"""What every ``famc-*`` command line does the same way: exit codes, errors, signals.

Exit codes (docs/robustness.md):

* 0 — success;
* 1 — a data error: a :class:`FamcError` (bad input, corrupt stream, an
  output that cannot be written) or an operating-system error on a file,
  reported as one line ``PROG: error: MESSAGE``;
* 2 — a usage error (argparse's convention: a wrong or missing option);
* 130 — interrupted by Ctrl-C (SIGINT), 143 — terminated (SIGTERM).

Both signals raise :class:`Interrupted` in the main thread, so every
``finally`` and :func:`famc.bitstream.fileio.atomic_write` runs: temporary
files are removed and the previous output stays intact.

This module lives in ``famc.bitstream`` for the reason :mod:`fileio` does:
the encoder and the decoder share nothing else (BRIEF §6).  The decoder
never runs it as part of decoding; it is not normative.
"""
from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from collections.abc import Callable, Iterator

from famc.bitstream.errors import FamcError

__all__ = ["EXIT_OK", "EXIT_DATA", "EXIT_USAGE", "EXIT_INTERRUPT", "Interrupted", "run", "one_line",
           "version", "add_version"]

EXIT_OK, EXIT_DATA, EXIT_USAGE, EXIT_INTERRUPT = 0, 1, 2, 130
_INTERRUPTED = "interrupted; no partial output is left and existing files are unchanged"


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which (the exit code is 128 + signum)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def version() -> str:
    """The installed distribution's version (``famc --version``, ``famc.<pkg>.__version__``)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version
    try:
        return dist_version("famc")
    except PackageNotFoundError:          # run from a source tree that is not installed
        return "unknown"


def add_version(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``--version``: print ``PROG VERSION`` and exit 0, as every famc-* tool does."""
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    return parser


def one_line(message: object) -> str:
    """A message on one line: the errors of famc are read in terminals and logs."""
    return " ".join(str(message).split())


@contextlib.contextmanager
def _signals() -> Iterator[list[int]]:
    """SIGINT and SIGTERM raise :class:`Interrupted`; yields the list of signals received."""
    received: list[int] = []

    def handler(signum: int, _frame: object) -> None:
        received.append(signum)
        raise Interrupted(signum)

    try:
        previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:          # not the main thread (an embedding application): leave signals alone
        yield received
        return
    try:
        yield received
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _interrupt_code(received: list[int]) -> int:
    return 128 + received[-1] if received else EXIT_INTERRUPT


def run(prog: str, body: Callable[[], int]) -> int:
    """Run a command's ``body`` and turn every outcome into an exit code and at most one line.

    ``body`` returns its exit code; argparse's own ``SystemExit(2)`` passes
    through.  A ``SystemError`` raised while a signal was being handled (numba
    reports an exception raised in its compiled code that way) counts as the
    interruption it is.
    """
    with _signals() as received:
        try:
            return body()
        except FamcError as exc:
            print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
            return EXIT_DATA
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"{prog}: error: {where}{one_line(exc.strerror or exc)}", file=sys.stderr)
            return EXIT_DATA
        except KeyboardInterrupt:
            print(f"{prog}: {_INTERRUPTED}", file=sys.stderr)
            return _interrupt_code(received)
        except SystemError:
            if not received:
                raise
            print(f"{prog}: {_INTERRUPTED}", file=sys.stderr)
            return _interrupt_code(received)
