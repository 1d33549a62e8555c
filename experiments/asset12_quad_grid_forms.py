"""Which form (fans or polygon_diagonals) a waving NX x NY grid of quads with UVs is coded in, and its bytes.

    python experiments/asset12_quad_grid_forms.py NX NY FRAMES [JITTER [SEED]]

tests/test_polygon_outputs.py's fixture is 5 4 4.  Run it on the tree before and after a
pricing change.  Measured (session 12), bytes and form, raw preCtxState start (main) against
the initialised states (b6a90ce, reverted): 5x4 323 diag / 323 fans, 6x4 344 diag / 341 fans,
6x5 369 / 364, 5x5 346 / 343, 8x6 467 diag / 449 fans; jittered (0.2-0.3) 5x4 and 6x5 keep
the fans with the initialised states.
"""
import sys, numpy as np
from famc.bitstream.surface import Polygons, Surface
from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.decoder import decode
NX, NY, FRAMES = [int(a) for a in sys.argv[1:4]]
xs, ys = np.meshgrid(np.arange(NX, dtype=np.float64), np.arange(NY, dtype=np.float64))
base = np.stack([xs.ravel(), ys.ravel(), np.zeros(NX * NY)], axis=1)
J = float(sys.argv[4]) if len(sys.argv) > 4 else 0.0
base[:, :2] += J * np.random.default_rng(int(sys.argv[5]) if len(sys.argv) > 5 else 0).normal(size=(NX * NY, 2))
lists = [[j * NX + i, j * NX + i + 1, (j + 1) * NX + i + 1, (j + 1) * NX + i] for j in range(NY - 1) for i in range(NX - 1)]
polygons = Polygons.from_lists(lists)
uv = (base[:, :2] / [NX - 1, NY - 1]).astype(np.float32)
surface = Surface(polygons, uv, polygons.corners.copy())
frames = np.stack([base + [0, 0, 1] * (0.3 * np.sin(0.7 * base[:, :1] + 0.5 * t)) for t in range(FRAMES)]).astype(np.float32)
r = encode_animation(frames, polygons.fans()[0], EncoderConfig(), surface=surface)
anim = decode(r.data)
print(len(r.data), r.unit_bytes.get("MESH"), "fans" if np.array_equal(anim.faces, anim.surface.polygons.fans()[0]) else "diag")
