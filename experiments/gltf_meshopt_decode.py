"""famc's EXT_meshopt_compression decoder against the official encoder (npm ``meshoptimizer``).

Random vertex buffers (strides 4..64, smooth, noisy, constant and mixed
bytes, counts around the block and group sizes) and index sequences
(triangle lists, random jumps up to 2^29: the mode keeps deltas of 30 bits) are encoded by meshoptimizer's
``encodeVertexBufferLevel(..., version 0)`` and ``encodeIndexSequence``
under node, then decoded by ``famc.encoder.formats.gltf_meshopt``; the
script prints how many of them come back byte for byte (issue 16).

    python experiments/gltf_meshopt_decode.py [MESHOPTIMIZER_PACKAGE_DIR]
"""
from __future__ import annotations

import base64
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from famc.encoder.formats.gltf_container import Gltf
from famc.encoder.formats.gltf_meshopt import decode_view

_SCRIPT = """
import fs from 'fs';
const root = process.argv[2];
const { MeshoptEncoder } = await import(root + '/meshopt_encoder.js');
await MeshoptEncoder.ready;
const cases = JSON.parse(fs.readFileSync(process.argv[3], 'utf8'));
const out = cases.map((c) => {
  const src = Buffer.from(c.data, 'base64');
  const bytes = new Uint8Array(src.buffer, src.byteOffset, src.length);
  const enc = c.mode === 'ATTRIBUTES'
    ? MeshoptEncoder.encodeVertexBufferLevel(bytes, c.count, c.stride, 2, 0)
    : MeshoptEncoder.encodeIndexSequence(bytes, c.count, c.stride);
  return Buffer.from(enc).toString('base64');
});
console.log(JSON.stringify(out));
"""


def cases(rng: np.random.Generator) -> list[tuple[str, int, int, bytes]]:
    """(mode, count, stride, raw bytes) of the test buffers."""
    out = []
    for stride in (4, 8, 12, 16, 20, 32, 64):
        for count in (1, 15, 16, 17, 255, 256, 257, 1000):
            smooth = np.cumsum(rng.integers(-3, 4, (count, stride)), axis=0).astype(np.uint8)
            noisy = rng.integers(0, 256, (count, stride), dtype=np.uint8)
            mixed = np.where(rng.random((count, stride)) < 0.1, noisy, smooth).astype(np.uint8)
            for data in (smooth, noisy, mixed, np.full((count, stride), 7, np.uint8)):
                out.append(("ATTRIBUTES", count, stride, data.tobytes()))
    for count in (3, 300, 3000):
        tris = (np.arange(count) // 3 + rng.integers(0, 5, count)).astype(np.uint32)
        jumps = rng.integers(0, 2**29, count, dtype=np.uint32)     # INDICES keeps 30-bit deltas
        for data in (tris, jumps):
            out.append(("INDICES", count, 4, data.tobytes()))
        out.append(("INDICES", count, 2, tris.astype(np.uint16).tobytes()))
    return out


def main(argv: list[str]) -> None:
    root = Path(argv[1] if len(argv) > 1 else ".cache/node/node_modules/meshoptimizer").resolve()
    todo = cases(np.random.default_rng(16))
    folder = Path(tempfile.mkdtemp())
    (folder / "enc.mjs").write_text(_SCRIPT)
    (folder / "cases.json").write_text(json.dumps([{"mode": m, "count": c, "stride": s,
                                                    "data": base64.b64encode(d).decode()} for m, c, s, d in todo]))
    done = subprocess.run(["node", str(folder / "enc.mjs"), str(root), str(folder / "cases.json")],
                          capture_output=True, text=True, check=True)
    good = 0
    for (mode, count, stride, raw), enc in zip(todo, json.loads(done.stdout)):
        packed = base64.b64decode(enc)
        gltf = Gltf("case", {"buffers": [{"byteLength": len(packed)}]}, [packed])
        view = {"buffer": 0, "byteLength": len(packed), "count": count, "byteStride": stride, "mode": mode}
        good += decode_view(gltf, 0, view) == raw
    print(f"{good} of {len(todo)} buffers decoded byte for byte "
          f"({sum(m == 'ATTRIBUTES' for m, *_ in todo)} ATTRIBUTES v0, "
          f"{sum(m == 'INDICES' for m, *_ in todo)} INDICES)")


if __name__ == "__main__":
    main(sys.argv)
