"""Fill numba's on-disk cache once before the xdist workers start (tests/conftest.py runs it).

On a cold cache every worker compiled the same encoder and decoder kernels for itself:
the first encode of a tiny sample costs about 115 s of CPU and the first decode of the
conformance streams about 70 s, against 1 s warm, and each of the two workers paid both.
Run as three processes at once (two cores), each compiling its own part, the kernels are
compiled once and the workers load them from the cache (the kernels are all ``cache=True``).

``python tests/numba_warmup.py encode``: an encode of a small sample on its own labels
(the skinning, mesh order, transform RD quantiser, RDOQ and every payload encoder).
``python tests/numba_warmup.py asset``: the Asset profile's encode (conformance stream
c20's builder: copies, polygons, texture coordinates, materials; about 50 s of CPU cold,
which the Asset tests of both workers otherwise paid: 66 s against 13 s warm for
tests/test_usd.py, test_gltf_input.py, test_assets_pipeline.py and test_obj_assets.py).
``python tests/numba_warmup.py decode``: the motion segmentation of the same sample and a
decode of every committed conformance stream (every payload decoder, Main and Asset).
Nothing is checked here; a failure only means the tests compile for themselves.
"""
from __future__ import annotations

import sys
from pathlib import Path


def _sample():
    from famc.encoder.samples import make_sample
    return make_sample("rigid_parts", parts=2, resolution=3, frames=6)


def encode() -> None:
    from famc.encoder.config import EncoderConfig
    from famc.encoder.pipeline import encode_animation
    s = _sample()
    encode_animation(s.frames, s.faces, EncoderConfig(qp=30), labels=s.labels)


def asset() -> None:
    # The Asset profile's encoder kernels (copies, polygons, texture coordinates,
    # materials, the vertex-order price): conformance stream c20's builder.
    from famc.conformance.generate import build, spec_by_name
    build(spec_by_name("famc_c20_asset_seams"))


def decode() -> None:
    import famc.conformance
    from famc.decoder import decode as decode_stream
    from famc.encoder.config import EncoderConfig
    from famc.encoder.segmentation import segment
    for path in sorted((Path(famc.conformance.__file__).parent / "streams").glob("*.famc")):
        decode_stream(path.read_bytes())
    s, cfg = _sample(), EncoderConfig().resolved()
    segment(s.frames, s.faces, cfg.max_error, criterion=cfg.criterion)


if __name__ == "__main__":
    {"encode": encode, "asset": asset, "decode": decode}[sys.argv[1]]()
