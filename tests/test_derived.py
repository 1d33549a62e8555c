"""famc.bitstream.derived: per-stream values are computed once and follow their source units."""
from __future__ import annotations

import types

from famc.bitstream.derived import derived
from famc.bitstream.stream import DecodingContext


def test_computed_once_per_source_and_again_for_another():
    ctx, calls = DecodingContext(), []
    mesh_a, mesh_b = object(), object()

    def compute(tag):
        calls.append(tag)
        return [tag]

    first = derived(ctx, "x", (mesh_a,), lambda: compute("a"))
    assert derived(ctx, "x", (mesh_a,), lambda: compute("again")) is first
    assert derived(ctx, "x", (mesh_b,), lambda: compute("b")) == ["b"]
    assert derived(ctx, "y", (mesh_b,), lambda: compute("y")) == ["y"]
    assert calls == ["a", "b", "y"]


def test_a_context_without_a_cache_computes_every_time():
    ctx, calls = types.SimpleNamespace(), []
    for _ in range(2):
        derived(ctx, "x", (), lambda: calls.append(1))
    assert calls == [1, 1]
