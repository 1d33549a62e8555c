"""Which animations a famc-batch command line names, and where each one's stream goes.

An INPUT is one of:

* a folder (a library): each ``BASE.obj`` with ``BASE.pc2`` or ``BASE.mdd``
  beside it, and each sub-folder of OBJ frames, is one animation; an OBJ
  without a cache beside it is left out (a rest pose or a prop, not an
  animation) with a note, a cache without its OBJ is a failed input;
* a glob (``'lib/*.obj'``, ``'lib/**/*.pc2'``): each match is one input as
  below, matches that are no animation file are left out with a note;
* a file or folder as famc-encode takes it: an ``.obj`` (with the cache
  beside it, else one frame), a ``.pc2`` / ``.mdd`` (with the ``.obj``
  beside it), a printf pattern ``'frames/%04d.obj'``, a folder of OBJ frames
  when it is a glob's match;
* a CSV manifest (``.csv``): one animation per row, columns ``input``
  (required), ``cache``, ``output`` (a stream name under ``--out``) and any
  encoder option by its long name (``qp``, ``segment-frames``, ``no-rdoq``,
  ``config``, ...) overriding the command line for that row.  Relative paths
  are relative to the manifest's folder.

Nothing is read here beyond folder listings and the manifests: a problem with
one animation becomes a :class:`Job` with an ``error``, reported in the CSV,
and never stops the others.
"""
from __future__ import annotations

import csv
import functools
import glob
import os
from collections.abc import Collection, Iterable
from dataclasses import dataclass, field

from famc.bitstream.errors import FamcError
from famc.encoder.batch.options import option_key
from famc.encoder.formats.sequence import is_pattern, natural_key

__all__ = ["BatchError", "Job", "discover", "job_files", "read_manifest"]

CACHES = (".pc2", ".mdd")
MANIFEST_COLUMNS = ("input", "cache", "output")
_GLOB_CHARS = frozenset("*?[")


class BatchError(FamcError):
    """The batch as a whole cannot run as asked, or some of its inputs failed."""


@dataclass(frozen=True)
class Job:
    """One animation: what famc-encode would get as ``-i``, ``--cache`` and ``-b``."""
    input: str
    cache: str | None
    output: str
    options: dict[str, str] = field(default_factory=dict)   # a manifest row's encoder options
    base: str = "."                                         # the folder relative options are in
    error: str | None = None                                # why it cannot be encoded

    @property
    def name(self) -> str:
        """How messages name the animation."""
        return self.input if self.cache is None else f"{self.input} + {self.cache}"


def _stream(out_dir: str, path: str) -> str:
    """``DIR/BASE.famc`` for an input (file, folder or printf pattern)."""
    path = os.path.normpath(os.path.dirname(path) if is_pattern(path) else path)
    return os.path.join(out_dir, os.path.splitext(os.path.basename(path))[0] + ".famc")


@functools.lru_cache(maxsize=64)
def _names(folder: str) -> tuple[str, ...]:
    """``os.listdir(folder)``, listed once per :func:`discover` (a library of thousands of pairs
    would otherwise be listed once per file)."""
    return tuple(os.listdir(folder))


def _beside(path: str, extensions: Iterable[str]) -> list[str]:
    """The files ``BASE.ext`` beside ``path`` (any case of ``ext``), for each ext that exists."""
    stem, folder = os.path.splitext(os.path.basename(path))[0], os.path.dirname(path) or "."
    wanted = {e.lower() for e in extensions}
    try:
        names = _names(folder)
    except OSError:
        return []
    found = [n for n in names if os.path.splitext(n)[0] == stem and os.path.splitext(n)[1].lower() in wanted]
    return sorted(os.path.join(os.path.dirname(path), n) for n in found)


def _obj_job(path: str, out_dir: str) -> Job:
    """An ``.obj`` with the cache beside it (none: one frame, as famc-encode -i)."""
    caches = _beside(path, CACHES)
    stream = _stream(out_dir, path)
    if len(caches) > 1:
        return Job(path, None, stream, error=f"{' and '.join(caches)} are both beside it; name the "
                                             "cache in a CSV manifest (columns input, cache)")
    return Job(path, caches[0] if caches else None, stream)


def _cache_job(path: str, out_dir: str) -> Job:
    """A ``.pc2`` / ``.mdd`` with the ``.obj`` beside it."""
    meshes = _beside(path, (".obj",))
    if not meshes:
        return Job(path, None, _stream(out_dir, path),
                   error="a point cache without its mesh: no .obj of the same name beside it")
    return Job(meshes[0], path, _stream(out_dir, path))


def _is_frames_folder(folder: str) -> bool:
    """A folder of OBJ frames: it holds .obj files and no point cache."""
    try:
        exts = {os.path.splitext(n)[1].lower() for n in os.listdir(folder)}
    except OSError:
        return False
    return ".obj" in exts and not exts & set(CACHES)


def _file_job(path: str, out_dir: str, notes: list[str]) -> Job | None:
    """One input named as famc-encode takes it (None: no animation file, with a note)."""
    ext = os.path.splitext(path)[1].lower()
    if os.path.isdir(path) or is_pattern(path):
        if os.path.isdir(path) and not _is_frames_folder(path):
            notes.append(f"{path}: left out: not a folder of OBJ frames")
            return None
        return Job(path, None, _stream(out_dir, path))
    if ext == ".obj":
        return _obj_job(path, out_dir)
    if ext in CACHES:
        return _cache_job(path, out_dir)
    notes.append(f"{path}: left out: not an .obj, .pc2, .mdd or a folder of OBJ frames")
    return None


def _library(folder: str, out_dir: str, notes: list[str]) -> list[Job]:
    """The animations of a folder: BASE.obj + BASE.pc2/.mdd pairs and sub-folders of OBJ frames.

    A folder that holds OBJ frames and nothing else of the above is itself one
    animation (as famc-encode -i takes it).
    """
    jobs: list[Job] = []
    lone: list[str] = []
    for name in sorted(_names(folder), key=natural_key):
        path = os.path.join(folder, name)
        ext = os.path.splitext(name)[1].lower()
        if os.path.isdir(path):
            if _is_frames_folder(path):
                jobs.append(Job(path, None, _stream(out_dir, path)))
        elif ext == ".obj":
            job = _obj_job(path, out_dir)
            if job.cache is None and job.error is None:
                lone.append(name)
            else:
                jobs.append(job)
        elif ext in CACHES and not _beside(path, (".obj",)):
            jobs.append(_cache_job(path, out_dir))
    if not jobs and lone:
        return [Job(folder, None, _stream(out_dir, folder))]
    if lone:
        shown = ", ".join(lone[:3]) + (", ..." if len(lone) > 3 else "")
        notes.append(f"{folder}: left out {len(lone)} .obj file(s) without a .pc2 or .mdd beside "
                     f"them ({shown}); name one alone to encode it as one frame")
    return jobs


def _expand_glob(pattern: str, out_dir: str, notes: list[str]) -> list[Job]:
    matches = sorted(glob.glob(pattern, recursive=True), key=natural_key)
    if not matches:
        return [Job(pattern, None, "", error="the glob matches no file")]
    found = [_file_job(m, out_dir, notes) for m in matches]
    return [j for j in found if j is not None]


def _manifest_columns(path: str, header: list[str], known: Collection[str]) -> dict[str, str]:
    """Column name -> key; BatchError for a manifest whose columns do not make sense."""
    columns = {name: option_key(name) for name in header}
    if "input" not in columns.values():
        raise BatchError(f"{path}: a manifest needs an 'input' column (got {', '.join(header) or 'none'})")
    unknown = [name for name, key in columns.items() if key not in known and key not in MANIFEST_COLUMNS]
    if unknown:
        # A misspelt option would otherwise be ignored on every row.
        raise BatchError(f"{path}: unknown column(s) {', '.join(map(repr, unknown))}; columns are "
                         f"{', '.join(MANIFEST_COLUMNS)} and the encoder options ({', '.join(sorted(known))})")
    return columns


def _row_job(values: dict[str, str], line: int, base: str, out_dir: str, notes: list[str]) -> Job:
    """The animation of one manifest row (``line`` for messages)."""
    def path(key: str) -> str | None:
        text = values.pop(key, "").strip()
        return os.path.join(base, text) if text else None

    source, cache, output = path("input"), path("cache"), values.pop("output", "").strip()
    if source is None:
        return Job(f"(row {line})", None, "", error=f"manifest row {line}: the input cell is empty")
    if cache is not None:
        job = Job(source, cache, _stream(out_dir, source))
    else:
        job = _file_job(source, out_dir, notes) or Job(
            source, None, "", error="not an .obj, .pc2, .mdd, an OBJ pattern or a folder of OBJ frames")
    stream = os.path.join(out_dir, output) if output else job.output
    return Job(job.input, job.cache, stream, values, base, job.error)


def read_manifest(path: str, out_dir: str, known: Collection[str], notes: list[str]) -> list[Job]:
    """The jobs of a CSV manifest (see the module docstring)."""
    base = os.path.dirname(path) or "."
    # utf-8-sig: spreadsheets save CSV with a byte-order mark.
    with open(path, newline="", encoding="utf-8-sig") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        columns = _manifest_columns(path, header, known)
        jobs = []
        for row in reader:
            if not any(cell.strip() for cell in row):
                continue
            if len(row) > len(header):
                jobs.append(Job(f"{path} row {reader.line_num}", None, "", error=f"manifest row "
                                f"{reader.line_num} has {len(row)} cells for {len(header)} columns"))
                continue
            values = {columns[name]: cell for name, cell in zip(header, row)}
            jobs.append(_row_job(values, reader.line_num, base, out_dir, notes))
    return jobs


def discover(inputs: Iterable[str], out_dir: str, known: Collection[str]) -> tuple[list[Job], list[str]]:
    """The jobs the command line's INPUTS name, in order, and notes on what was left out.

    ``known`` is the set of encoder option keys a manifest column may name.
    An input named twice (by two globs, a pair's .obj and .pc2) is one job.
    """
    jobs: list[Job] = []
    notes: list[str] = []
    _names.cache_clear()            # folders may have changed since the last call
    for item in inputs:
        if item.lower().endswith(".csv") and os.path.isfile(item):
            jobs += read_manifest(item, out_dir, known, notes)
        elif os.path.isdir(item):
            jobs += _library(item, out_dir, notes)
        elif not os.path.exists(item) and not is_pattern(item) and _GLOB_CHARS & set(item):
            jobs += _expand_glob(item, out_dir, notes)
        elif os.path.exists(item) or is_pattern(item):
            jobs += [j for j in [_file_job(item, out_dir, notes)] if j is not None]
        else:
            jobs.append(Job(item, None, "", error="no such file or folder"))
    seen: set[tuple] = set()
    unique = []
    for job in jobs:
        key = (os.path.realpath(job.input), job.cache and os.path.realpath(job.cache), job.output,
               tuple(sorted(job.options.items())))
        if key not in seen:
            seen.add(key)
            unique.append(job)
    return unique, notes


def job_files(job: Job) -> list[str]:
    """Every file ``job`` reads (each frame of a sequence), for the check that no output is one."""
    from famc.encoder.formats.sequence import sequence_files
    if job.cache is None and (is_pattern(job.input) or os.path.isdir(job.input)):
        return sequence_files(job.input)
    return [p for p in (job.input, job.cache) if p]
