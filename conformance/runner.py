"""``famc-conformance`` / ``python -m famc.conformance``: decode every conformance bitstream
and compare the MD5 of its decoded output with the recorded one (docs/conformance.md).

By default the streams are those installed with the package (``famc.conformance``'s
``streams/`` folder, found through :mod:`importlib.resources`); a directory given
on the command line is used instead.  Each stream is also run through the
syntax checker (:mod:`famc.conformance.check`).  The exit status is 1 when any
stream fails, 0 when all pass.  ``--regenerate DIR`` rewrites the suite into DIR
(an explicit act: nothing else regenerates it).  ``--mutations`` runs the mutation
test of the suite instead (:mod:`famc.conformance.mutations`): every alternative
reading of the decoding process must make some stream fail.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TextIO

from famc.bitstream.errors import FamcError
from famc.conformance.generate import MD5_LIST, STREAM_SUFFIX

#: Set to a directory to make ``python -m famc.conformance`` regenerate the suite there.
REGENERATE_ENV = "FAMC_REGENERATE_CONFORMANCE"


@dataclass
class StreamResult:
    """The outcome of one conformance bitstream."""
    name: str
    passed: bool
    detail: str
    seconds: float = 0.0
    md5: str = ""


def package_streams() -> Path:
    """The folder of the installed conformance bitstreams."""
    root = resources.files("famc.conformance") / "streams"
    return Path(str(root))


def _md5_list(folder: Path) -> dict[str, str]:
    from famc.conformance.generate import read_md5_list
    return read_md5_list(folder)


def run_stream(path: Path, expected: str | None) -> StreamResult:
    """Check the syntax of ``path``, decode it and compare its output's MD5 with ``expected``."""
    from famc.conformance.check import check_stream
    from famc.conformance.output_hash import output_md5
    from famc.decoder import decode
    name = path.name
    start = time.perf_counter()
    try:
        data = path.read_bytes()
    except OSError as exc:
        return StreamResult(name, False, f"cannot read: {exc.strerror}")
    report = check_stream(data)
    if not report.ok:
        return StreamResult(name, False, f"syntax check: {report.violations[0]} "
                                         f"({len(report.violations)} violation(s))",
                            time.perf_counter() - start)
    try:
        decoded = decode(data)
        md5 = output_md5(decoded.frames, decoded.surface)
    except FamcError as exc:
        return StreamResult(name, False, f"decoding failed: {exc}", time.perf_counter() - start)
    seconds = time.perf_counter() - start
    if expected is None:
        return StreamResult(name, False, f"no MD5 recorded in {MD5_LIST} (decoded {md5})", seconds, md5)
    if md5 != expected:
        return StreamResult(name, False, f"MD5 {md5} differs from the recorded {expected}", seconds, md5)
    return StreamResult(name, True, md5, seconds, md5)


def run_folder(folder: Path, only: list[str] | None = None) -> list[StreamResult]:
    """Every ``*.famc`` of ``folder`` and every stream its MD5 list names (a listed stream
    that is missing fails)."""
    expected = _md5_list(folder)
    names = sorted({p.name for p in folder.glob(f"*{STREAM_SUFFIX}")} | set(expected))
    if only:
        names = [n for n in names if n in only or n.removesuffix(STREAM_SUFFIX) in only]
    results = []
    for name in names:
        path = folder / name
        if not path.is_file():
            results.append(StreamResult(name, False, f"listed in {MD5_LIST} but missing"))
            continue
        results.append(run_stream(path, expected.get(name)))
    return results


def report(results: list[StreamResult], out: TextIO) -> int:
    """Print one line per stream and a summary; returns the exit status."""
    for r in results:
        print(f"{'PASS' if r.passed else 'FAIL'}  {r.name:<40} {r.seconds:6.2f} s  {r.detail}", file=out)
    failed = sum(not r.passed for r in results)
    print(f"{len(results) - failed} of {len(results)} conformance bitstreams pass", file=out)
    return 1 if failed or not results else 0


def main(argv: list[str] | None = None) -> int:
    import os
    p = argparse.ArgumentParser(prog="famc-conformance", description=__doc__.split("\n\n")[0])
    p.add_argument("folder", nargs="?", type=Path,
                   help="folder of .famc streams and their md5.txt (default: the package's own)")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run (or regenerate) only these streams")
    p.add_argument("--regenerate", type=Path, metavar="DIR",
                   help=f"write the suite's streams, descriptions and {MD5_LIST} into DIR, then run them "
                        f"(also: environment variable {REGENERATE_ENV}=DIR)")
    m = p.add_argument_group("mutation test (famc.conformance.mutations)")
    m.add_argument("--mutations", action="store_true",
                   help="apply each alternative reading of the decoding process to a copy of the decoder "
                        "and report the stream that detects it, and the kill rate (exit status 1 below 100 %%)")
    m.add_argument("--mutation", nargs="+", metavar="NAME", help="only these mutations (see --list-mutations)")
    m.add_argument("--list-mutations", action="store_true", help="list the mutations and exit")
    m.add_argument("--jobs", type=int, default=2, choices=(1, 2), help="decoding subprocesses at a time")
    m.add_argument("--all-streams", action="store_true",
                   help="decode every stream for every mutation (slower; lists every stream that detects it)")
    from famc.bitstream.tool import add_version
    add_version(p)
    args = p.parse_args(argv)
    if args.mutations or args.list_mutations:
        from famc.conformance import mutations
        forwarded = (["--streams", str(args.folder)] if args.folder else []) \
            + (["--only", *args.only] if args.only else []) \
            + (["--mutation", *args.mutation] if args.mutation else []) \
            + ["--jobs", str(args.jobs)] + (["--all-streams"] if args.all_streams else []) \
            + (["--list"] if args.list_mutations else [])
        return mutations.main(forwarded)
    target = args.regenerate or (Path(os.environ[REGENERATE_ENV]) if os.environ.get(REGENERATE_ENV) else None)
    from famc.bitstream.tool import run
    return run("famc-conformance", lambda: _run(args, target))


def _run(args: argparse.Namespace, target: Path | None) -> int:
    if target is not None:
        from famc.conformance.generate import regenerate
        written = regenerate(target, args.only)
        print(f"famc-conformance: wrote {len(written)} streams to {target}", file=sys.stderr)
        folder = target
    else:
        folder = args.folder or package_streams()
    if not folder.is_dir():
        print(f"famc-conformance: error: {folder} is not a folder", file=sys.stderr)
        return 2
    return report(run_folder(folder, args.only), sys.stdout)


if __name__ == "__main__":
    sys.exit(main())
