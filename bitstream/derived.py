"""Values every segment derives from the sequence-level units, computed once per stream."""
from __future__ import annotations

from typing import Any, Callable

__all__ = ["derived"]


def derived(ctx: Any, name: str, sources: tuple, compute: Callable[[], Any]) -> Any:
    """``compute()``, a value derived from earlier units, once per decoding context.

    Every segment of a stream derives the same things from the MESH and
    SKINNING_MODEL units (neighbour lists, the part tree); this keeps them.
    ``sources`` are the payload objects the value derives from: when one of them
    is another object, the value is computed again.  The value is shared, so
    callers must not modify it.  A context without a cache computes every time.
    """
    cache = getattr(ctx, "derived_cache", None)
    if cache is None:
        return compute()
    hit = cache.get(name)
    if hit is not None and len(hit[0]) == len(sources) and all(a is b for a, b in zip(hit[0], sources)):
        return hit[1]
    value = compute()
    cache[name] = (sources, value)
    return value
