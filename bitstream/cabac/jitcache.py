"""Coherence of numba's on-disk cache across the modules of this package.

Numba caches a compiled function together with everything it calls (and the
global arrays it reads) but decides whether the cache is current from the
function's own source file only.  The adapters of ``coder.py`` embed
``binarization.py``, which embeds ``engine.py``, which embeds ``tables.py``: an
edit of one of them would leave the others' cached code silently stale.

:func:`refresh` keeps a digest of the package's sources beside the cache and,
when it changes, deletes the package's cache files before anything is loaded
from them (the package ``__init__`` calls it at import, before any compiled call).
Modules elsewhere whose cached kernels call the engine can do the same with
:func:`sources_digest` of their own files plus :data:`CABAC_SOURCES`.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

_HERE = Path(__file__).resolve().parent

#: The sources whose code ends up inside compiled functions of this package.
CABAC_SOURCES = tuple(_HERE / name for name in
                      ("tables.py", "engine.py", "binarization.py", "coder.py", "sink.py"))
_STAMP = "famc-cabac-sources.sha256"


def sources_digest(paths: tuple[Path, ...] | list[Path]) -> str:
    """SHA-256 over the names and contents of ``paths``."""
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def refresh(cache_dir: Path, paths: tuple[Path, ...] | list[Path] = CABAC_SOURCES,
            modules: tuple[str, ...] | None = None, stamp_name: str = _STAMP) -> bool:
    """Delete the numba cache files of ``modules`` in ``cache_dir`` if ``paths`` changed.

    ``modules`` are the module names that prefix numba's ``*.nbi`` / ``*.nbc`` file
    names (default: the stems of ``paths``).  Returns True when files were deleted.
    A cache location that cannot be read or written is left alone: numba then
    compiles in memory, which is slower but never stale.
    """
    names = set(modules if modules is not None else (p.stem for p in paths))
    digest = sources_digest(paths)
    stamp = cache_dir / stamp_name
    try:
        if stamp.read_text(encoding="ascii").strip() == digest:
            return False
    except OSError:
        pass
    try:
        removed = False
        if cache_dir.is_dir():
            for f in cache_dir.iterdir():
                if f.suffix in (".nbi", ".nbc") and f.name.split(".", 1)[0] in names:
                    f.unlink(missing_ok=True)
                    removed = True
        cache_dir.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest + "\n", encoding="ascii")
        return removed
    except OSError:
        return False


def refresh_kernels(module_file: str, probe: object, depends: tuple[str, ...] = ()) -> bool:
    """Keep the cache of a kernel module outside this package coherent (call at its import).

    ``module_file`` is the module's ``__file__`` and ``probe`` one of its cached
    functions (it tells where numba keeps the module's cache).  The module's
    cache files are deleted when the module or the CABAC sources it inlines
    changed; each module keeps its own stamp, so modules sharing a cache folder
    do not invalidate each other.  ``depends`` are the files of other modules whose
    constants the kernels freeze in (e.g. mesh_kernels' context offsets): numba itself
    checks only the module's own source.
    """
    path = getattr(getattr(probe, "_cache", None), "cache_path", None)
    if not path:
        return False
    src = Path(module_file).resolve()
    extra = tuple(Path(d).resolve() for d in depends)
    return refresh(Path(path), (src, *extra, *CABAC_SOURCES), modules=(src.stem,),
                   stamp_name=f"famc-{src.stem}-sources.sha256")


def package_cache_dir() -> Path | None:
    """Where numba caches this package's functions (it honours NUMBA_CACHE_DIR)."""
    from famc.bitstream.cabac import engine
    cache = getattr(engine.enc_init, "_cache", None)
    path = getattr(cache, "cache_path", None)
    return Path(path) if path else None


__all__ = ["CABAC_SOURCES", "sources_digest", "refresh", "refresh_kernels", "package_cache_dir"]
